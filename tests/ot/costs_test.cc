#include "ot/costs.h"

#include "common/check.h"
#include "tests/ot/fixture.h"

#include <gtest/gtest.h>

namespace cotreg::ot {
namespace {

using testing::fixture_dir;
using testing::npy_matrix;

// Eq. 10-11 against the reference's scipy cdist build (lam = 0.1).
TEST(Costs, MatchReferenceBuild) {
  for (const char* name : {"paper_raw_12x10_s1", "paper_raw_40x32_s9"}) {
    const std::string dir = fixture_dir(name);
    const Mat<double> f = npy_matrix(dir + "/f.npy"), g = npy_matrix(dir + "/g.npy");
    const Mat<double> p = npy_matrix(dir + "/p.npy"), q = npy_matrix(dir + "/q.npy");
    EXPECT_LE((cost_feature<double>(f, g) - npy_matrix(dir + "/Cpq.npy")).cwiseAbs().maxCoeff(), 1e-13) << name;
    EXPECT_LE((cost_structure<double>(p, f, 0.1) - npy_matrix(dir + "/Cp.npy")).cwiseAbs().maxCoeff(), 1e-13);
    EXPECT_LE((cost_structure<double>(q, g, 0.1) - npy_matrix(dir + "/Cq.npy")).cwiseAbs().maxCoeff(), 1e-13);
    const Mat<float> Cf = cost_feature<float>(f.cast<float>(), g.cast<float>());
    EXPECT_LE((Cf.cast<double>() - npy_matrix(dir + "/Cpq.npy")).cwiseAbs().maxCoeff(), 1e-5);
  }
}

TEST(Costs, EuclideanMatchesDirectSumIncludingTinyDistances) {
  Mat<double> X(3, 4), Y(3, 4);
  X << 1, 2, 3, 4, 0, 0, 0, 1, 5, 5, 5, 5;
  Y = X;
  Y(1, 3) += 1e-9;  // a distance GEMM alone would lose to cancellation
  const Mat<double> D = cost_euclidean<double>(X, Y);
  for (long i = 0; i < 3; ++i)
    for (long j = 0; j < 3; ++j) EXPECT_NEAR(D(i, j), (X.row(i) - Y.row(j)).norm(), 1e-15 * (1 + D(i, j)));
  EXPECT_NEAR(D(1, 1), 1e-9, 1e-15);  // GEMM alone gives ~1e-8 here
  EXPECT_EQ(D(0, 0), 0.0);
}

TEST(Costs, BadInputThrows) {
  Mat<double> f = Mat<double>::Ones(3, 4), g = Mat<double>::Ones(2, 4);
  f(1, 2) = NAN;
  EXPECT_THROW(cost_feature<double>(f, g), Error);
  f = Mat<double>::Ones(3, 4);
  f.row(2).setZero();
  EXPECT_THROW(cost_feature<double>(f, g), Error);  // cannot normalise
  EXPECT_THROW(cost_feature<double>(Mat<double>::Ones(3, 4), Mat<double>::Ones(2, 5)), Error);
  EXPECT_THROW(cost_structure<double>(Mat<double>::Ones(3, 3), Mat<double>::Ones(4, 4), 0.1), Error);
  EXPECT_THROW(cost_structure<double>(Mat<double>::Ones(3, 3), Mat<double>::Ones(3, 4), 1.5), Error);
}

}  // namespace
}  // namespace cotreg::ot
