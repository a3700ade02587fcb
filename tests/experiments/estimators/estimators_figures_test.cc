#include "experiments/estimators/estimators_figures.h"

#include <gtest/gtest.h>

#include "pipeline/io/file_util.h"
#include "tests/temp_dir.h"

namespace cotreg {
namespace {

EvalEstimatorSummary estimate(Estimator e, double rr, double pose_s) {
  EvalEstimatorSummary s;
  s.estimator = e;
  s.rr = rr;
  s.pose_s = pose_s;
  return s;
}

// samples {5000, 250}; at each, RANSAC (rr_r, pose_r) and SVD (rr_s, pose_s).
EvalMethodSummary method(const std::string& id, int pairs, double model_s, double rr_r, double rr_s, double pose_r,
                         double pose_s) {
  EvalMethodSummary m;
  m.method = id;
  m.pairs = pairs;
  m.model_s = model_s;
  for (int n : {5000, 250}) {
    EvalSamplesSummary c;
    c.samples = n;
    // A different RR at the other #samples: only the paper's setting may be plotted.
    const double off = n == 5000 ? 0.0 : 0.1;
    c.estimates = {estimate(Estimator::kRansac, rr_r - off, pose_r), estimate(Estimator::kSvd, rr_s + off, pose_s)};
    m.by_samples.push_back(c);
  }
  return m;
}

struct Fixture {
  EvalTableOptions o;
  EvalTableMeta meta;
  std::vector<EvalGroupSummary> groups;
  Fixture() {
    o.samples = {5000, 250};
    o.estimators = {Estimator::kRansac, Estimator::kSvd};
    meta.model_name = "m1";
    EvalGroupSummary a, b, err;
    a.group = "3DMatch", a.with_gt = 3;
    a.methods = {method("cotreg-cot", 3, 2.0, 0.6, 0.3, 0.5, 0.01), method(kEvalMethodFpfh, 3, 1.0, 0.9, 0.2, 0.4, 0.02)};
    b.group = "3DLoMatch", b.with_gt = 1;
    b.methods = {method(kEvalMethodFpfh, 1, 5.0, 0.5, 0.0, 0.8, 0.06)};  // no learned row here
    err.group = "errors", err.pairs = 1;
    groups = {a, b, err};
  }
};

TEST(EstimatorsFigures, RrBarsShowEachGroupsRecallAtThePapersTwoSettings) {
  const Fixture f;
  const EstimatorFigures fig = estimators_figures(f.o, f.meta, f.groups);
  ASSERT_TRUE(fig.any);
  EXPECT_EQ(fig.rr.categories,
            (std::vector<std::string>{"COT RANSAC@5000", "COT SVD@250", "FPFH RANSAC@5000", "FPFH SVD@250"}));
  EXPECT_EQ(fig.time.categories, fig.rr.categories);
  EXPECT_EQ(fig.rr.title, "Registration recall by estimator (m1)");
  ASSERT_EQ(fig.rr.series.size(), 2u);  // the errors group is not a series
  EXPECT_EQ(fig.rr.series[0].name, "3DMatch");
  const std::vector<double> m = {60, 40, 90, 30}, lo = {0, 0, 50, 10};
  for (int k = 0; k < 4; ++k) {
    EXPECT_NEAR(fig.rr.series[0].y[k], m[k], 1e-9) << k;
    EXPECT_NEAR(fig.rr.series[1].y[k], lo[k], 1e-9) << k;
  }
  EXPECT_NO_THROW(fig.rr.validate());
}

TEST(EstimatorsFigures, TimesArePairWeightedMeansOverTheGroups) {
  const Fixture f;
  const EstimatorFigures fig = estimators_figures(f.o, f.meta, f.groups);
  ASSERT_EQ(fig.time.series.size(), 2u);
  const PlotSeries& model = fig.time.series[0];
  const PlotSeries& pose = fig.time.series[1];
  EXPECT_EQ(model.name, "model (forward + matching)");
  // COT: 3 pairs in 3DMatch only. FPFH: 3 pairs at 1.0 s and 1 at 5.0 s: 2.0 s, not the 3.0 of
  // the groups' plain mean.
  EXPECT_NEAR(model.y[0], 2.0, 1e-12);
  EXPECT_NEAR(model.y[2], (3 * 1.0 + 5.0) / 4, 1e-12);
  EXPECT_NEAR(pose.y[0], 0.5, 1e-12);
  EXPECT_NEAR(pose.y[1], 0.01, 1e-12);
  EXPECT_NEAR(pose.y[2], (3 * 0.4 + 0.8) / 4, 1e-12);
  EXPECT_NEAR(pose.y[3], (3 * 0.02 + 0.06) / 4, 1e-12);
  EXPECT_NO_THROW(fig.time.validate());
}

TEST(EstimatorsFigures, OnlySettingsTheRunHasBecomeCategories) {
  Fixture f;
  f.o.estimators = {Estimator::kRansac};  // no SVD: only the RANSAC@5000 bars
  EXPECT_EQ(estimators_figures(f.o, f.meta, f.groups).rr.categories,
            (std::vector<std::string>{"COT RANSAC@5000", "FPFH RANSAC@5000"}));
  f.o.estimators = {Estimator::kRansac, Estimator::kSvd};
  f.o.samples = {1000};  // neither paper setting
  EXPECT_FALSE(estimators_figures(f.o, f.meta, f.groups).any);
  EXPECT_EQ(estimators_short_label("cotreg-cot-pm"), "COT-PM");
  EXPECT_EQ(estimators_short_label("cotreg-mnn"), "MNN");
}

// A run without ground truth has no RR figure: an earlier run's in the same folder is removed, and
// only the figures drawn are linked.
TEST(EstimatorsFigures, AFigureTheRunCannotDrawIsNeitherLinkedNorLeftFromAnEarlierRun) {
  const test::TempDir dir("estimators_figures");
  Fixture x;
  const EstimatorFigures with_gt = estimators_figures(x.o, x.meta, x.groups);
  ASSERT_FALSE(with_gt.rr.series.empty());
  const std::string both = estimators_write_figures(with_gt, dir.path);
  EXPECT_NE(both.find("(rr_by_estimator.png)"), std::string::npos);
  EXPECT_NE(both.find("(time_by_estimator.png)"), std::string::npos);
  EXPECT_TRUE(io_is_file(dir.file("rr_by_estimator.png")));
  for (EvalGroupSummary& g : x.groups) g.with_gt = 0;
  const EstimatorFigures without = estimators_figures(x.o, x.meta, x.groups);
  ASSERT_TRUE(without.rr.series.empty());
  const std::string time_only = estimators_write_figures(without, dir.path);
  EXPECT_EQ(time_only.find("rr_by_estimator"), std::string::npos) << time_only;
  EXPECT_NE(time_only.find("(time_by_estimator.png)"), std::string::npos);
  EXPECT_FALSE(io_is_file(dir.file("rr_by_estimator.png")));
  EXPECT_TRUE(io_is_file(dir.file("time_by_estimator.png")));
  EXPECT_EQ(estimators_write_figures(EstimatorFigures{}, dir.path), "");  // nothing to draw
  EXPECT_FALSE(io_is_file(dir.file("time_by_estimator.png")));
}

}  // namespace
}  // namespace cotreg
