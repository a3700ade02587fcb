// Parity of coupled_ot (Algorithm 1) with the numpy reference ../shared/peers/pot_coupled_ot.py:
// fixtures from tests/fixtures/gen_ot_coupled.py (seeded problems, both variants, raw and
// normalised marginals, the reference's switches). Gamma must match to ~1e-10 of its maximum.
#include "ot/coupled.h"
#include "ot/gw.h"
#include "ot/reference_params.h"
#include "tests/ot/fixture.h"

#include <gtest/gtest.h>

#include <cmath>

namespace cotreg::ot {
namespace {

using testing::fixture_dir;
using testing::npy_matrix;
using testing::npy_vector;

const char* kCases[] = {
    "paper_raw_12x10_s1",       "paper_raw_24x20_s2",          "paper_raw_40x32_s9",
    "paper_norm_16x14_s3",      "paper_norm_32x24_s4",         "entropic_norm_20x16_s5",
    "entropic_raw_12x10_s6",    "paper_switches_16x12_s7",     "paper_noprox_count20_14x12_s8",
    "paper_innertol_12x10_s10",
};


class CoupledParity : public ::testing::TestWithParam<const char*> {};

TEST_P(CoupledParity, PlanMatchesNumpyReference) {
  const std::string dir = fixture_dir(GetParam());
  const auto params = testing::read_json(dir + "/params.json");
  const CoupledOtOptions opt = coupled_options_from_reference(params);
  const Mat<double> Cpq = npy_matrix(dir + "/Cpq.npy"), Cp = npy_matrix(dir + "/Cp.npy"),
                    Cq = npy_matrix(dir + "/Cq.npy");
  // Raw overlap scores in, so Marginals::Normalised is exercised by the normalised cases.
  const Vec<double> o_p = npy_vector(dir + "/o_p.npy"), o_q = npy_vector(dir + "/o_q.npy");
  const auto res = coupled_ot<double>(Cpq, Cp, Cq, o_p, o_q, opt);
  ASSERT_EQ(res.status, CoupledStatus::Ok) << res.message;

  const Vec<double> mu = npy_vector(dir + "/mu.npy");
  EXPECT_LE((res.mu - mu).cwiseAbs().maxCoeff(), 1e-15 * mu.cwiseAbs().maxCoeff());

  const Mat<double> G = npy_matrix(dir + "/Gamma.npy");
  const double gmax = G.maxCoeff();
  EXPECT_LE((res.plan - G).cwiseAbs().maxCoeff(), 1e-10 * gmax) << GetParam();

  // log Gamma relative to its magnitude (far entries reach -1e4 and beyond)
  const Mat<double> L = npy_matrix(dir + "/log_Gamma.npy");
  double worst = 0;
  for (long t = 0; t < L.size(); ++t)
    worst = std::max(worst, std::abs(res.log_plan.data()[t] - L.data()[t]) / std::max(1.0, std::abs(L.data()[t])));
  EXPECT_LE(worst, 1e-11) << GetParam();
  EXPECT_LE((res.log_u - npy_vector(dir + "/log_u.npy")).cwiseAbs().maxCoeff(),
            1e-9 * std::max(1.0, res.log_u.cwiseAbs().maxCoeff()));

  // Per outer step: E (Eq. rotp), mass, inner steps, last changes.
  const Mat<double> diag = npy_matrix(dir + "/outer_diag.npy");  // columns: params outer_diag_columns
  ASSERT_EQ(long(res.history.size()), diag.rows());
  for (long it = 0; it < diag.rows(); ++it) {
    const auto& h = res.history[it];
    EXPECT_EQ(h.k, int(diag(it, 0)));
    EXPECT_DOUBLE_EQ(h.xi2, diag(it, 1));
    EXPECT_NEAR(h.E, diag(it, 2), 1e-10 * std::abs(diag(it, 2)) + 1e-13) << "outer " << it;
    EXPECT_NEAR(h.E_entropic, diag(it, 4), 1e-10 * std::abs(diag(it, 4)) + 1e-13) << "outer " << it;
    EXPECT_NEAR(h.mass, diag(it, 5), 1e-11 * diag(it, 5));
    EXPECT_EQ(h.inner_steps, int(diag(it, 8)));
    if (params["variant"] == "paper") {
      EXPECT_NEAR(h.du, diag(it, 9), 1e-8 * std::max(1.0, std::abs(diag(it, 9))));
      EXPECT_NEAR(h.res_u, diag(it, 11), 1e-8 * std::max(1.0, std::abs(diag(it, 11))));
      EXPECT_NEAR(h.prox_kl, diag(it, 13), 1e-9 * std::max(1.0, std::abs(diag(it, 13))));
    }
  }
}

TEST_P(CoupledParity, FloatTracksDouble) {
  // float32 cannot hold log G to 1e-10 at eps = 0.001 (entries of C/eps reach 1e4); it must
  // still give the same plan to float accuracy times the conditioning of 100 half-steps.
  const std::string dir = fixture_dir(GetParam());
  const CoupledOtOptions opt = coupled_options_from_reference(testing::read_json(dir + "/params.json"));
  const Mat<double> Cpq = npy_matrix(dir + "/Cpq.npy"), Cp = npy_matrix(dir + "/Cp.npy"),
                    Cq = npy_matrix(dir + "/Cq.npy");
  const Vec<double> o_p = npy_vector(dir + "/o_p.npy"), o_q = npy_vector(dir + "/o_q.npy");
  const auto rd = coupled_ot<double>(Cpq, Cp, Cq, o_p, o_q, opt);
  const auto rf = coupled_ot<float>(Cpq.cast<float>(), Cp.cast<float>(), Cq.cast<float>(), o_p.cast<float>(),
                                    o_q.cast<float>(), opt);
  ASSERT_EQ(rf.status, CoupledStatus::Ok);
  const double err = (rf.plan.cast<double>() - rd.plan).cwiseAbs().maxCoeff() / rd.plan.maxCoeff();
  EXPECT_LE(err, 2e-2) << GetParam();
  EXPECT_NEAR(rf.history.back().mass, rd.history.back().mass, 1e-2 * rd.history.back().mass);
}

INSTANTIATE_TEST_SUITE_P(Fixtures, CoupledParity, ::testing::ValuesIn(kCases));

TEST(CoupledParityFloor, TheFixturesReachTheSupportFloorPath) {
  // PlanMatchesNumpyReference covers the H steps that gw_h_support_floor makes sparse only if
  // some fixture has them: plans with more than kGwSparseFraction of their entries non-zero
  // (above exp's underflow) but few at or above the floor. Count those steps over the fixtures.
  long floor_steps = 0, steps = 0;
  for (const char* name : kCases) {
    const std::string dir = fixture_dir(name);
    const CoupledOtOptions opt = coupled_options_from_reference(testing::read_json(dir + "/params.json"));
    const Mat<double> Cpq = npy_matrix(dir + "/Cpq.npy"), Cp = npy_matrix(dir + "/Cp.npy"),
                      Cq = npy_matrix(dir + "/Cq.npy");
    const auto res = coupled_ot<double>(Cpq, Cp, Cq, npy_vector(dir + "/o_p.npy"), npy_vector(dir + "/o_q.npy"), opt);
    const double nm = double(Cpq.size());
    for (const auto& h : res.history) {
      ++steps;
      EXPECT_LE(h.h_nnz, h.h_sparse ? h.plan_nnz : long(nm)) << name << " outer " << h.k;
      floor_steps += h.h_sparse && double(h.plan_nnz) > kGwSparseFraction * nm;
    }
  }
  EXPECT_GE(floor_steps, 20) << "of " << steps << " outer steps";
}

TEST(CoupledParityFloor, MostFixturesEndWithTheObjectiveOnlyStep) {
  // PlanMatchesNumpyReference checks every step's E against the reference, the last one
  // included; that covers gw_objective_sparse only where the last plan is sparse. Count them.
  int objective_only = 0;
  for (const char* name : kCases) {
    const std::string dir = fixture_dir(name);
    const CoupledOtOptions opt = coupled_options_from_reference(testing::read_json(dir + "/params.json"));
    const auto res = coupled_ot<double>(npy_matrix(dir + "/Cpq.npy"), npy_matrix(dir + "/Cp.npy"),
                                        npy_matrix(dir + "/Cq.npy"), npy_vector(dir + "/o_p.npy"),
                                        npy_vector(dir + "/o_q.npy"), opt);
    for (size_t t = 0; t + 1 < res.history.size(); ++t) EXPECT_FALSE(res.history[t].h_objective_only) << name;
    objective_only += res.history.back().h_objective_only;
  }
  EXPECT_GE(objective_only, 8) << "of " << std::size(kCases) << " fixtures";
}

}  // namespace
}  // namespace cotreg::ot
