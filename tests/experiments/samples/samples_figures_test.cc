#include "experiments/samples/samples_figures.h"

#include <gtest/gtest.h>

#include "common/check.h"

namespace cotreg {
namespace {

// A method summary with IR = ir[k] and RANSAC RR = rr[k] at samples[k] (estimators SVD, RANSAC).
EvalMethodSummary method(const std::string& id, int pairs, const std::vector<int>& samples, const std::vector<double>& ir,
                         const std::vector<double>& rr) {
  EvalMethodSummary m;
  m.method = id;
  m.pairs = pairs;
  for (size_t k = 0; k < samples.size(); ++k) {
    EvalSamplesSummary c;
    c.samples = samples[k];
    c.inlier_ratio = ir[k];
    EvalEstimatorSummary svd, ransac;
    svd.estimator = Estimator::kSvd;
    svd.rr = 0.01;  // never the one plotted
    ransac.estimator = Estimator::kRansac;
    ransac.rr = rr[k];
    c.estimates = {svd, ransac};
    m.by_samples.push_back(c);
  }
  return m;
}

struct Fixture {
  EvalTableOptions o;
  EvalTableMeta meta;
  EvalGroupSummary g;
  Fixture() {
    o.samples = {5000, 1000, 300};
    o.estimators = {Estimator::kSvd, Estimator::kRansac};
    meta.model_name = "m1";
    g.group = "3DMatch";
    g.with_gt = 4;
    g.methods = {method("cotreg-cot", 4, o.samples, {0.1, 0.2, 0.3}, {0.25, 0.5, 0.75}),
                 method("cotreg-mnn", 0, o.samples, {0.9, 0.9, 0.9}, {1, 1, 1}),  // no pairs: not drawn
                 method(kEvalMethodFpfh, 4, o.samples, {0.05, 0.06, 0.07}, {1.0, 0.5, 0.0})};
  }
};

TEST(SamplesFigures, RrSeriesAreRansacRecallInPercentPerMethodWithThePaperDashed) {
  const Fixture f;
  const PlotSpec p = samples_metric_plot(f.o, f.meta, f.g, "rr");
  EXPECT_EQ(p.title, "Registration recall (RANSAC-50k) vs #samples, 3DMatch (4 pairs)");
  EXPECT_TRUE(p.log_x);
  EXPECT_EQ(p.x_ticks, (std::vector<double>{5000, 1000, 300}));
  ASSERT_EQ(p.series.size(), 3u);
  EXPECT_EQ(p.series[0].name, "COTReg m1 (COT)");
  EXPECT_EQ(p.series[1].name, "FPFH");
  EXPECT_EQ(p.series[0].x, (std::vector<double>{5000, 1000, 300}));
  EXPECT_EQ(p.series[0].y, (std::vector<double>{25, 50, 75}));
  EXPECT_EQ(p.series[1].y, (std::vector<double>{100, 50, 0}));
  EXPECT_EQ(p.series[0].style.color, 0);
  EXPECT_EQ(p.series[1].style.color, 1);
  // The paper's COTReg where Table 1 has the column (300 is not one of its #samples).
  const PlotSeries& paper = p.series[2];
  EXPECT_EQ(paper.name, "COTReg (paper)");
  EXPECT_TRUE(paper.style.dashed);
  EXPECT_EQ(paper.style.color, 2);
  EXPECT_EQ(paper.x, (std::vector<double>{5000, 1000}));
  EXPECT_EQ(paper.y, (std::vector<double>{93.1, 92.9}));
  EXPECT_NO_THROW(p.validate());
}

TEST(SamplesFigures, IrSeriesAreTheInlierRatioAndNoRansacMeansNoRrSeries) {
  Fixture f;
  const PlotSpec ir = samples_metric_plot(f.o, f.meta, f.g, "ir");
  EXPECT_EQ(ir.ylabel, "IR (%)");
  ASSERT_EQ(ir.series.size(), 3u);
  EXPECT_NEAR(ir.series[0].y[2], 30.0, 1e-12);
  EXPECT_NEAR(ir.series[1].y[0], 5.0, 1e-12);
  EXPECT_EQ(ir.series[2].y, (std::vector<double>{85.4, 86.1}));
  // Without RANSAC there is no RR of ours; a group the paper lacks has no paper series either.
  f.o.estimators = {Estimator::kSvd};
  f.g.group = "all";
  EXPECT_TRUE(samples_metric_plot(f.o, f.meta, f.g, "rr").series.empty());
  EXPECT_THROW(samples_metric_plot(f.o, f.meta, f.g, "fmr"), Error);
}

TEST(SamplesFigures, LabelsNameTheMatcherAndTheModel) {
  EvalTableMeta meta;
  meta.model_name = "v2";
  EXPECT_EQ(samples_method_label("cotreg-mnn", meta), "COTReg v2 feats + mutual NN");
  EXPECT_EQ(samples_method_label("cotreg-cot-pm", meta), "COTReg v2 (COT, PM only)");
  EXPECT_EQ(samples_method_label("other", meta), "other");
}

}  // namespace
}  // namespace cotreg
