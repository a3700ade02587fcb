#include "ot/extract.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include "common/check.h"

namespace cotreg::ot {
namespace {

TEST(Extract, ArgmaxMutualAndTopK) {
  Mat<double> P(3, 4);
  P << 0.9, 0.1, 0.0, 0.0,   //
      0.0, 0.2, 0.7, 0.3,    //
      0.0, 0.6, 0.8, 0.1;
  const auto rows = extract_row_argmax(P, PlanScale::Linear);
  ASSERT_EQ(rows.size(), 3u);
  EXPECT_EQ(rows[0].j, 0);
  EXPECT_EQ(rows[1].j, 2);
  EXPECT_EQ(rows[2].j, 2);
  const auto cols = extract_col_argmax(P, PlanScale::Linear);
  ASSERT_EQ(cols.size(), 4u);
  EXPECT_EQ(cols[1].i, 2);
  EXPECT_EQ(cols[2].i, 2);
  EXPECT_EQ(cols[3].i, 1);
  const auto mnn = extract_mutual(P, PlanScale::Linear);
  ASSERT_EQ(mnn.size(), 2u);  // (0,0) and (2,2); row 1 points to column 2, whose best is row 2
  EXPECT_EQ(mnn[0].i, 0);
  EXPECT_EQ(mnn[1].i, 2);
  EXPECT_EQ(mnn[1].j, 2);
  const auto top = extract_top_k(P, 3, PlanScale::Linear);
  ASSERT_EQ(top.size(), 3u);
  EXPECT_DOUBLE_EQ(top[0].score, 0.9);
  EXPECT_DOUBLE_EQ(top[1].score, 0.8);
  EXPECT_DOUBLE_EQ(top[2].score, 0.7);
  EXPECT_EQ(extract_top_k(P, 100, PlanScale::Linear).size(), 8u);  // the 4 zeros carry no mass
}

TEST(Extract, LogPlanGivesTheSameMatches) {
  Mat<double> P(2, 3);
  P << 1e-300, 1e-310, 0, 0.5, 0.2, 0.3;
  Mat<double> L = P.array().log().matrix();  // -inf where P == 0
  const auto a = extract_mutual(P, PlanScale::Linear), b = extract_mutual(L, PlanScale::Log);
  ASSERT_EQ(a.size(), b.size());
  for (size_t t = 0; t < a.size(); ++t) EXPECT_EQ(a[t].j, b[t].j);
  EXPECT_EQ(extract_top_k(L, 10, PlanScale::Log).size(), 5u);  // the -inf entry is never returned
  EXPECT_EQ(extract_top_k(P, 10, PlanScale::Linear).size(), 5u);  // nor the 0 it comes from
}

TEST(Extract, TiesPickTheLowestIndexAndEmptyGivesNothing) {
  Mat<double> P = Mat<double>::Constant(2, 3, 0.5);
  EXPECT_EQ(extract_row_argmax(P, PlanScale::Linear)[1].j, 0);
  EXPECT_EQ(extract_col_argmax(P, PlanScale::Linear)[2].i, 0);
  // Top-k ties go to the lower storage index (column-major): down column 0 first, then column 1.
  const auto top = extract_top_k(P, 3, PlanScale::Linear);
  ASSERT_EQ(top.size(), 3u);
  EXPECT_EQ(top[0].i, 0);
  EXPECT_EQ(top[0].j, 0);
  EXPECT_EQ(top[1].i, 1);
  EXPECT_EQ(top[1].j, 0);
  EXPECT_EQ(top[2].i, 0);
  EXPECT_EQ(top[2].j, 1);
  EXPECT_TRUE(extract_row_argmax(Mat<double>(0, 3), PlanScale::Linear).empty());
  EXPECT_TRUE(extract_row_argmax(Mat<double>(3, 0), PlanScale::Log).empty());
  EXPECT_TRUE(extract_mutual(Mat<double>(3, 0), PlanScale::Log).empty());
}

TEST(Extract, EmptyRowsAndColumnsGiveNoMatchAndTopKSkipsZeroMassOnBothScales) {
  // Source 0 and target 0 empty (zero marginal entries: an all-0 row and column of G, all -inf
  // in log G). Their argmax was index 0 with score 0 / -inf, and mutual paired them: (0, 0).
  Mat<double> G(3, 4);
  G << 0, 0, 0, 0,     //
      0, 0.5, 0.1, 0,  //
      0, 0.2, 0.05, 0.3;
  const Mat<double> L = G.array().log().matrix();
  using IJ = std::vector<std::pair<int, int>>;
  const auto ij = [](const std::vector<Match<double>>& ms) {
    IJ out;
    for (const auto& m : ms) out.push_back({m.i, m.j});
    return out;
  };
  for (const auto& [P, scale] : {std::pair{G, PlanScale::Linear}, std::pair{L, PlanScale::Log}}) {
    const std::string what = scale == PlanScale::Linear ? "G" : "log G";
    EXPECT_EQ(ij(extract_row_argmax(P, scale)), (IJ{{1, 1}, {2, 3}})) << what;
    EXPECT_EQ(ij(extract_col_argmax(P, scale)), (IJ{{1, 1}, {1, 2}, {2, 3}})) << what;
    EXPECT_EQ(ij(extract_mutual(P, scale)), (IJ{{1, 1}, {2, 3}})) << what;
    // The 5 entries with mass, largest first; k past them gives no more.
    EXPECT_EQ(ij(extract_top_k(P, 100, scale)), (IJ{{1, 1}, {2, 3}, {2, 1}, {1, 2}, {2, 2}}))
        << what;
    for (const auto& m : extract_row_argmax(P, scale)) EXPECT_EQ(m.score, P(m.i, m.j)) << what;
  }
}

// log G passed as PlanScale::Linear: every entry is <= 0, so none "has mass" and every extract_*
// silently returned nothing. A negative entry under Linear is refused, saying it looks like log G.
TEST(Extract, LinearScaleRefusesNegativeEntriesOfALogPlan) {
  Mat<double> G(2, 3);
  G << 0.5, 0.1, 0.0, 0.2, 0.0, 0.3;
  const Mat<double> L = G.array().log().matrix();
  auto message = [](auto&& f) {
    try {
      f();
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  for (const auto& msg : {message([&] { extract_row_argmax(L, PlanScale::Linear); }),
                          message([&] { extract_col_argmax(L, PlanScale::Linear); }),
                          message([&] { extract_mutual(L, PlanScale::Linear); }),
                          message([&] { extract_top_k(L, 2, PlanScale::Linear); })})
    EXPECT_NE(msg.find("looks like log G"), std::string::npos) << msg;
  EXPECT_EQ(extract_mutual(L, PlanScale::Log).size(), extract_mutual(G, PlanScale::Linear).size());
  Mat<double> nan = G;
  nan(1, 1) = NAN;
  EXPECT_NE(message([&] { extract_mutual(nan, PlanScale::Linear); }).find("NaN"),
            std::string::npos);
}

}  // namespace
}  // namespace cotreg::ot
