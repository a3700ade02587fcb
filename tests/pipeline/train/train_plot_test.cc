#include "pipeline/train/train_plot.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <string>

#include "common/check.h"
#include "pipeline/io/file_util.h"

#define STB_IMAGE_IMPLEMENTATION
#define STB_IMAGE_STATIC
#include <stb/stb_image.h>

namespace cotreg {
namespace {

std::string temp(const std::string& tag) { return "/tmp/cotreg_test_" + std::to_string(::getpid()) + "_" + tag; }

const char* kHeader = "step,epoch,lr,total,coarse_circle,coarse_bce,fine_circle,fine_bce,grad_norm,seconds,pair\n";

std::string write_log(const std::string& tag, const std::string& body) {
  const std::string path = temp(tag);
  io_write_file_atomic(path, body);
  return path;
}

TEST(TrainPlot, ReadsLossColumnsByName) {
  const std::string p = write_log("log.csv", std::string(kHeader) +
                                                 "0,0,0.0005,4.5,1.0,1.5,1.25,0.75,15.5,4.698,a.ply#crop7\n"
                                                 "1,0,0.0005,4.0,0.5,1.5,1.25,0.75,40.9,0.042,b->c\n");
  const TrainLogRows r = train_log_read(p);
  std::remove(p.c_str());
  ASSERT_EQ(r.step.size(), 2u);
  EXPECT_EQ(r.step[1], 1.0);
  EXPECT_EQ(r.total[0], 4.5);
  EXPECT_EQ(r.coarse_circle[1], 0.5);
  EXPECT_EQ(r.coarse_bce[0], 1.5);
  EXPECT_EQ(r.fine_circle[0], 1.25);
  EXPECT_EQ(r.fine_bce[1], 0.75);
}

TEST(TrainPlot, MovingAverageIsTrailingAndShortAtTheStart) {
  const std::vector<double> m = train_moving_average({1, 2, 3, 4, 5}, 2);
  ASSERT_EQ(m.size(), 5u);
  EXPECT_DOUBLE_EQ(m[0], 1.0);
  EXPECT_DOUBLE_EQ(m[1], 1.5);
  EXPECT_DOUBLE_EQ(m[4], 4.5);
  EXPECT_EQ(train_moving_average({1, 2, 3}, 1), (std::vector<double>{1, 2, 3}));
  EXPECT_DOUBLE_EQ(train_moving_average({1, 2, 3}, 10)[2], 2.0);
  EXPECT_THROW(train_moving_average({1}, 0), Error);
}

TEST(TrainPlot, WritesAPngOfTheRequestedSize) {
  std::string body = kHeader;
  for (int i = 0; i < 120; ++i) {
    char line[200];
    std::snprintf(line, sizeof(line), "%d,0,0.0005,%.3f,%.3f,0.5,0.5,0.25,1.0,0.1,p%d\n", i, 3.0 - i * 0.01, 1.0 - i * 0.005, i);
    body += line;
  }
  const std::string csv = write_log("curve.csv", body), png = temp("curve.png");
  TrainPlotOptions o;
  o.width = 500, o.height = 300;
  train_log_plot(csv, png, o);
  int w = 0, h = 0, comp = 0;
  unsigned char* img = stbi_load(png.c_str(), &w, &h, &comp, 3);
  ASSERT_NE(img, nullptr);
  EXPECT_EQ(w, 500);
  EXPECT_EQ(h, 300);
  // The total-loss curve (palette colour 0, tab10 blue 0x1f77b4) is drawn somewhere.
  int blue = 0;
  for (int k = 0; k < w * h; ++k) blue += img[3 * k] == 0x1f && img[3 * k + 1] == 0x77 && img[3 * k + 2] == 0xb4;
  EXPECT_GT(blue, 100);
  stbi_image_free(img);
  std::remove(csv.c_str());
  std::remove(png.c_str());
}

// A 1-step run's log (one row) draws its values as markers on an axis of that step: with lines
// only it was an empty plot, its x axis -1..1 around step 0.
TEST(TrainPlot, AOneRowLogDrawsMarkersOnAnAxisOfItsStep) {
  const std::string csv = write_log(
      "one.csv", std::string(kHeader) + "0,0,0.0005,4.5,1.0,1.5,1.25,0.75,15.5,4.698,a\n");
  const PlotSpec s = train_log_plot_spec(train_log_read(csv));
  ASSERT_EQ(s.series.size(), 5u);
  for (const PlotSeries& p : s.series) EXPECT_NE(p.style.marker, PlotMarker::kNone) << p.name;
  const PlotFrame f = plot_frame(s);
  EXPECT_NEAR(f.x_lo, -0.5, 1e-12);
  EXPECT_NEAR(f.x_hi, 0.5, 1e-12);
  EXPECT_EQ(s.x_ticks, std::vector<double>{0.0});
  const std::string png = temp("one.png");
  train_log_plot(csv, png);
  int w = 0, h = 0, comp = 0;
  unsigned char* img = stbi_load(png.c_str(), &w, &h, &comp, 3);
  ASSERT_NE(img, nullptr);
  int blue = 0;  // the total's marker, palette colour 0 (0x1f77b4)
  for (int k = 0; k < w * h; ++k)
    blue += img[3 * k] == 0x1f && img[3 * k + 1] == 0x77 && img[3 * k + 2] == 0xb4;
  EXPECT_GT(blue, 10);
  stbi_image_free(img);
  std::remove(csv.c_str());
  std::remove(png.c_str());
  // Two rows are lines, their axis from the data, as before.
  const std::string two = write_log(
      "two.csv", std::string(kHeader) + "0,0,0.0005,4.5,1.0,1.5,1.25,0.75,15.5,4.698,a\n" +
                     "1,0,0.0005,4.0,1.0,1.5,1.25,0.75,15.5,4.698,b\n");
  const PlotSpec l = train_log_plot_spec(train_log_read(two));
  std::remove(two.c_str());
  EXPECT_EQ(l.series[0].style.marker, PlotMarker::kNone);
  EXPECT_TRUE(std::isnan(l.x_min));
}

TEST(TrainPlot, BadLogsAreRejectedNamingTheFile) {
  auto expect_error = [](const std::string& body, const std::string& needle) {
    const std::string p = write_log("bad.csv", body);
    try {
      train_log_read(p);
      ADD_FAILURE() << "no error for: " << needle;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(p), std::string::npos) << e.what();
    }
    std::remove(p.c_str());
  };
  expect_error(kHeader, "no rows");
  expect_error("step,epoch,lr,total\n0,0,1,2\n", "no 'coarse_circle' column");
  expect_error(std::string(kHeader) + "0,0,0.0005,abc,1,1,1,1,1,1,x\n", "number 'abc'");
  expect_error(std::string(kHeader) + "0,0,0.0005,nan,1,1,1,1,1,1,x\n", "non-finite number 'nan'");
  expect_error(std::string(kHeader) + "0,0,0.0005\n", ":2:");
  // every loss column present, grad_norm and seconds missing: short by more than the optional pair
  expect_error(std::string(kHeader) + "0,0,0.0005,1,1,1,1,1,1\n", ":2: 9 fields, header has 11");
  expect_error("", "empty");
  EXPECT_THROW(train_log_read(temp("missing.csv")), Error);
  TrainPlotOptions o;
  o.window = 0;
  EXPECT_THROW(o.validate(), Error);
}

}  // namespace
}  // namespace cotreg
