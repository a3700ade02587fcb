#include "pipeline/io/plot.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>

#include "common/check.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/plot_font.h"
#include "tests/error_message.h"
#include "tests/pipeline/test_util.h"

#define STB_IMAGE_IMPLEMENTATION
#define STB_IMAGE_STATIC
#include <stb/stb_image.h>

namespace cotreg {
namespace {

struct Png {
  int w = 0, h = 0;
  std::vector<uint8_t> rgb;
  uint32_t at(int x, int y) const {
    const uint8_t* p = &rgb[(size_t(y) * w + x) * 3];
    return (uint32_t(p[0]) << 16) | (uint32_t(p[1]) << 8) | p[2];
  }
  bool dark(int x, int y) const {
    const uint8_t* p = &rgb[(size_t(y) * w + x) * 3];
    return p[0] < 100 && p[1] < 100 && p[2] < 100;
  }
  // Number of dark pixels in [x0, x1) x [y0, y1).
  int dark_in(int x0, int y0, int x1, int y1) const {
    int n = 0;
    for (int y = std::max(0, y0); y < std::min(h, y1); ++y)
      for (int x = std::max(0, x0); x < std::min(w, x1); ++x) n += dark(x, y);
    return n;
  }
};

Png read_png(const std::string& path) {
  Png p;
  int comp = 0;
  uint8_t* data = stbi_load(path.c_str(), &p.w, &p.h, &comp, 3);
  EXPECT_NE(data, nullptr) << "stb_image could not read " << path;
  if (data == nullptr) return p;
  p.rgb.assign(data, data + size_t(p.w) * p.h * 3);
  stbi_image_free(data);
  return p;
}

PlotSpec two_series() {
  PlotSpec s;
  s.title = "RR vs samples";
  s.xlabel = "samples";
  s.ylabel = "RR (%)";
  s.series.push_back({"first", {1, 2, 3, 4}, {10, 30, 20, 40}});
  s.series.push_back({"second", {1, 2, 3, 4}, {5, 6, 7, 8}});
  s.series[1].style.marker = PlotMarker::kSquare;
  s.legend = PlotLegend::kNone;  // keep the data pixels unobstructed
  return s;
}

std::string written(const PlotSpec& s, const std::string& tag) {
  const std::string path = test::temp_path(tag + ".png");
  plot_write_png(s, path);
  return path;
}

// Writes `s` as a PNG, reads it back with stb_image and removes the file.
Png png_of(const PlotSpec& s, const std::string& tag) {
  const std::string path = written(s, tag);
  Png p = read_png(path);
  std::remove(path.c_str());
  return p;
}

TEST(Plot, PngHasRequestedSizeAndWhiteBackground) {
  PlotSpec s = two_series();
  s.width = 640, s.height = 400;
  const Png p = png_of(s, "size");
  ASSERT_EQ(p.w, 640);
  ASSERT_EQ(p.h, 400);
  EXPECT_EQ(p.at(1, 1), 0xffffffu);
  EXPECT_EQ(p.at(p.w - 2, p.h - 2), 0xffffffu);
}

TEST(Plot, MarkerCentreHasSeriesColourWhereThePointMustLand) {
  const PlotSpec s = two_series();
  const PlotFrame f = plot_frame(s);
  const Png p = png_of(s, "marker");
  // Expected pixel computed from the frame's rectangle and ranges alone (linear axes).
  for (int i = 0; i < 2; ++i) {
    for (size_t j = 0; j < s.series[i].x.size(); ++j) {
      const double x = s.series[i].x[j], y = s.series[i].y[j];
      const double px = f.left + (x - f.x_lo) / (f.x_hi - f.x_lo) * (f.right - f.left);
      const double py = f.bottom - (y - f.y_lo) / (f.y_hi - f.y_lo) * (f.bottom - f.top);
      EXPECT_EQ(p.at(int(px), int(py)), plot_palette_color(i)) << "series " << i << " point " << j;
    }
  }
  // The data range lies inside the frame.
  EXPECT_LT(f.x_lo, 1.0);
  EXPECT_GT(f.x_hi, 4.0);
  EXPECT_LT(f.y_lo, 5.0);
  EXPECT_GT(f.y_hi, 40.0);
}

// The colour of output pixel (x, y) of a rendered image.
uint32_t color_at(const PlotImage& img, double x, double y) {
  const uint8_t* q = &img.rgb[(size_t(y) * img.width + size_t(x)) * 3];
  return (uint32_t(q[0]) << 16) | (uint32_t(q[1]) << 8) | q[2];
}

// One series "a" without a legend, log axes as given.
PlotSpec one_series(const std::vector<double>& x, const std::vector<double>& y, bool log_x,
                    bool log_y) {
  PlotSpec s;
  s.log_x = log_x;
  s.log_y = log_y;
  s.series.push_back({"a", x, y});
  s.legend = PlotLegend::kNone;
  return s;
}

TEST(Plot, LogXPlacesDecadesEvenly) {
  const PlotSpec s = one_series({10, 100, 1000}, {1, 2, 3}, true, false);
  const PlotFrame f = plot_frame(s);
  double x10, x100, x1000, y;
  plot_to_pixel(f, 10, 1, &x10, &y);
  plot_to_pixel(f, 100, 1, &x100, &y);
  plot_to_pixel(f, 1000, 1, &x1000, &y);
  EXPECT_NEAR(x100 - x10, x1000 - x100, 1e-9);
  plot_to_pixel(f, 100, 2, &x100, &y);
  EXPECT_EQ(color_at(plot_render(s), x100, y), plot_palette_color(0));
}

// A log y axis: the frame reports values (not their log10) that bracket the data within its 5 %
// padding, decades are evenly spaced, and each marker lands where plot_to_pixel puts it.
TEST(Plot, LogYFrameSpansTheDataAndPlacesDecadesEvenly) {
  const PlotSpec s = one_series({1, 2, 3}, {10, 100, 1000}, false, true);
  const PlotFrame f = plot_frame(s);
  EXPECT_TRUE(f.log_y);
  EXPECT_GT(f.y_lo, 5.0);  // 10^(1 - 0.05 * 2) = 7.9
  EXPECT_LT(f.y_lo, 10.0);
  EXPECT_GT(f.y_hi, 1000.0);
  EXPECT_LT(f.y_hi, 2000.0);
  double x, y10, y100, y1000;
  plot_to_pixel(f, 1, 10, &x, &y10);
  plot_to_pixel(f, 1, 100, &x, &y100);
  plot_to_pixel(f, 1, 1000, &x, &y1000);
  EXPECT_NEAR(y10 - y100, y100 - y1000, 1e-9);
  const PlotImage img = plot_render(s);
  for (size_t j = 0; j < 3; ++j) {
    double px, py;
    plot_to_pixel(f, s.series[0].x[j], s.series[0].y[j], &px, &py);
    EXPECT_EQ(color_at(img, px, py), plot_palette_color(0)) << "point " << j;
  }
}

// Limits on a log axis are values, as the data are (experiment_lidar sets 1e-3 on both).
TEST(Plot, AxisLimitsOnALogAxisAreValues) {
  PlotSpec s = one_series({0.01, 0.1, 1}, {1, 2, 3}, true, false);
  s.x_min = 1e-3, s.x_max = 10;
  const PlotFrame f = plot_frame(s);
  EXPECT_NEAR(f.x_lo, 1e-3, 1e-12);
  EXPECT_NEAR(f.x_hi, 10, 1e-9);
  const PlotImage img = plot_render(s);
  double px, py;
  plot_to_pixel(f, 0.1, 2, &px, &py);
  EXPECT_NEAR(px, f.left + 2.0 / 4.0 * (f.right - f.left),
              1e-9);  // log10 0.1 = -1: halfway from -3 to 1
  EXPECT_EQ(color_at(img, px, py), plot_palette_color(0));
}

// An explicit tick on a log axis draws its grid line at the tick's value.
TEST(Plot, ExplicitTicksOnALogAxisStandAtTheirValues) {
  PlotSpec s = one_series({0.01, 10}, {0, 10}, true, false);
  s.x_ticks = {1};
  s.series[0].style.line = false;
  const PlotFrame f = plot_frame(s);
  const PlotImage img = plot_render(s);
  double px, py;
  plot_to_pixel(f, 1, 5, &px, &py);
  int grey = 0;
  for (int y = f.top + 2; y < f.bottom - 2; ++y)
    grey += color_at(img, std::lround(px), y) != 0xffffffu ||
            color_at(img, std::lround(px) - 1, y) != 0xffffffu;
  EXPECT_GT(grey, 0.9 * (f.bottom - f.top - 4));
}

// A series' own colour (PlotStyle::color) wins over its palette slot.
TEST(Plot, ASeriesOwnColourOverridesItsPaletteSlot) {
  PlotSpec s = two_series();
  s.series[0].style.color = 3;
  const PlotFrame f = plot_frame(s);
  const PlotImage img = plot_render(s);
  double px, py;
  plot_to_pixel(f, s.series[0].x[1], s.series[0].y[1], &px, &py);
  EXPECT_EQ(color_at(img, px, py), plot_palette_color(3));
}

// With three corners of the data occupied, the automatic legend takes the free one: it hides no
// point.
TEST(Plot, AnAutomaticLegendGoesToTheCornerWithoutData) {
  PlotSpec s;
  s.series.push_back({"a", {0, 1, 1}, {0, 0, 1}});  // bottom left, bottom right, top right
  s.series[0].style.line = false;
  s.legend = PlotLegend::kAuto;
  const PlotFrame f = plot_frame(s);
  const PlotImage img = plot_render(s);
  for (size_t j = 0; j < 3; ++j) {
    double px, py;
    plot_to_pixel(f, s.series[0].x[j], s.series[0].y[j], &px, &py);
    EXPECT_EQ(color_at(img, px, py), plot_palette_color(0)) << "point " << j << " is hidden";
  }
}

// Each bar's value label is its own value: the dark pixels above bar i are the glyph's of its
// value (a font pixel is 2 x 2 output pixels).
TEST(Plot, BarValueLabelsShowTheirOwnBarsValue) {
  PlotSpec s;
  s.categories = {"a"};
  s.series.push_back({"one", {}, {1}});
  s.series.push_back({"eight", {}, {8}});
  s.bar_values = true;
  s.legend = PlotLegend::kNone;
  const PlotFrame f = plot_frame(s);
  const PlotImage img = plot_render(s);
  auto glyph_pixels = [](char c) {
    int n = 0;
    for (int r = 0; r < kFontGlyphH; ++r)
      for (int col = 0; col < kFontGlyphW; ++col) n += font_pixel(c, col, r);
    return n;
  };
  ASSERT_NE(glyph_pixels('1'), glyph_pixels('8'));
  for (int i = 0; i < 2; ++i) {
    double px, py;
    plot_to_pixel(f, -0.4 + (i + 0.5) * 0.4, s.series[i].y[0], &px, &py);  // the bar's top centre
    int dark = 0;
    for (int y = int(py) - 24; y < int(py); ++y)
      for (int x = int(px) - 20; x < int(px) + 20; ++x) {
        const uint8_t* q = &img.rgb[(size_t(y) * img.width + size_t(x)) * 3];
        dark += q[0] < 100 && q[1] < 100 && q[2] < 100;
      }
    EXPECT_EQ(dark, 4 * glyph_pixels(i == 0 ? '1' : '8')) << "bar " << i;
  }
}

TEST(Plot, TitleTickAndAxisLabelTextIsDrawn) {
  PlotSpec s = two_series();
  const PlotFrame f = plot_frame(s);
  const Png p = png_of(s, "text");
  // Title band above the frame, y tick labels left of it, x tick labels + x label below it.
  EXPECT_GT(p.dark_in(0, 0, p.w, f.top - 4), 100);
  EXPECT_GT(p.dark_in(30, f.top, f.left - 8, f.bottom), 50);
  EXPECT_GT(p.dark_in(f.left, f.bottom + 8, f.right, f.bottom + 30), 50);
  EXPECT_GT(p.dark_in(f.left, f.bottom + 30, f.right, p.h), 30);
  // No title, no labels: those bands stay blank.
  s.title.clear(), s.xlabel.clear(), s.ylabel.clear();
  const PlotFrame g = plot_frame(s);
  const Png q = png_of(s, "notext");
  EXPECT_EQ(q.dark_in(g.left, 0, g.right, g.top - 4), 0);
  EXPECT_EQ(q.dark_in(0, g.bottom + 30, q.w, q.h), 0);
}

TEST(Plot, LegendListsNamedSeriesInTheirColours) {
  PlotSpec s = two_series();
  s.legend = PlotLegend::kTopLeft;
  const PlotFrame f = plot_frame(s);
  const Png with = png_of(s, "legend");
  s.legend = PlotLegend::kNone;
  const Png without = png_of(s, "nolegend");
  // The legend's box (top-left of the axes) holds text and both series' colours.
  int dark = 0, c0 = 0, c1 = 0;
  for (int y = f.top + 8; y < f.top + 60; ++y)
    for (int x = f.left + 8; x < f.left + 160; ++x) {
      dark += with.dark(x, y) && !without.dark(x, y);
      c0 += with.at(x, y) == plot_palette_color(0);
      c1 += with.at(x, y) == plot_palette_color(1);
    }
  EXPECT_GT(dark, 50);
  EXPECT_GT(c0, 10);
  EXPECT_GT(c1, 10);
}

TEST(Plot, GroupedBarsFillTheirSlotsUpToTheValue) {
  PlotSpec s;
  s.title = "time";
  s.categories = {"a", "b"};
  s.series.push_back({"model", {}, {1.0, 3.0}});
  s.series.push_back({"pose", {}, {2.0, 0.5}});
  s.legend = PlotLegend::kNone;
  const PlotFrame f = plot_frame(s);
  EXPECT_DOUBLE_EQ(f.y_lo, 0.0);  // bars stand on 0
  const PlotImage img = plot_render(s);
  auto color_at = [&](double px, double py) {
    const uint8_t* q = &img.rgb[(size_t(py) * img.width + size_t(px)) * 3];
    return (uint32_t(q[0]) << 16) | (uint32_t(q[1]) << 8) | q[2];
  };
  // Category 1 ("b"): series 0 bar centred at x = 1 - 0.2, series 1 at x = 1 + 0.2.
  double px, py_mid, py_above;
  plot_to_pixel(f, 0.8, 1.5, &px, &py_mid);
  plot_to_pixel(f, 0.8, 3.2, &px, &py_above);
  EXPECT_EQ(color_at(px, py_mid), plot_palette_color(0));
  EXPECT_EQ(color_at(px, py_above), 0xffffffu);
  plot_to_pixel(f, 1.2, 0.25, &px, &py_mid);
  plot_to_pixel(f, 1.2, 1.0, &px, &py_above);
  EXPECT_EQ(color_at(px, py_mid), plot_palette_color(1));
  EXPECT_NE(color_at(px, py_above), plot_palette_color(1));
}

TEST(Plot, WriteIsAtomicAndLeavesNoTemporary) {
  const std::string path = written(two_series(), "atomic");
  EXPECT_TRUE(io_is_file(path));
  EXPECT_FALSE(io_is_file(path + ".tmp." + std::to_string(::getpid())));
  std::remove(path.c_str());
}

TEST(Plot, BadInputIsRejectedWithAClearMessage) {
  auto expect_error = [](PlotSpec s, const std::string& needle) {
    try {
      plot_render(s);
      ADD_FAILURE() << "no error for: " << needle;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  const double nan = std::numeric_limits<double>::quiet_NaN();
  PlotSpec s = two_series();
  s.series.clear();
  expect_error(s, "no series");
  s = two_series();
  s.series[0].x.clear(), s.series[0].y.clear();
  expect_error(s, "is empty");
  s = two_series();
  s.series[1].y.pop_back();
  expect_error(s, "4 x but 3 y");
  s = two_series();
  s.series[0].y[2] = nan;
  expect_error(s, "not finite");
  s = two_series();
  s.series[0].x[1] = std::numeric_limits<double>::infinity();
  expect_error(s, "not finite");
  s = two_series();
  s.log_x = true;
  s.series[0].x[0] = 0;
  expect_error(s, "log axis");
  s = two_series();
  s.log_y = true;
  s.series[1].y[0] = 0;
  expect_error(s, "log axis");
  s = two_series();
  s.y_min = 5, s.y_max = 1;
  expect_error(s, "y_min 5 >= y_max 1");
  s = two_series();
  s.width = 10;
  expect_error(s, "outside [240, 4000]");
  s = two_series();
  s.categories = {"a", "b", "c"};
  s.series[0].x.clear();
  expect_error(s, "has 4 values for 3 categories");
  // A failed write names the file.
  const std::string msg2 =
      test::error_message([&] { plot_write_png(two_series(), "/nonexistent_dir_cotreg/x.png"); });
  EXPECT_NE(msg2.find("/nonexistent_dir_cotreg/x.png"), std::string::npos) << msg2;
}

TEST(PlotFont, EveryPrintableCharacterHasAGlyph) {
  for (int c = 33; c < 127; ++c) {
    int on = 0;
    for (int r = 0; r < kFontGlyphH; ++r)
      for (int col = 0; col < kFontGlyphW; ++col) on += font_pixel(char(c), col, r);
    EXPECT_GT(on, 0) << "character '" << char(c) << "'";
  }
  for (int r = 0; r < kFontGlyphH; ++r)
    for (int col = 0; col < kFontGlyphW; ++col) EXPECT_FALSE(font_pixel(' ', col, r));
  // Distinct glyphs for look-alikes; descenders reach below the cap height.
  auto same = [](char a, char b) {
    for (int r = 0; r < kFontGlyphH; ++r)
      for (int col = 0; col < kFontGlyphW; ++col)
        if (font_pixel(a, col, r) != font_pixel(b, col, r)) return false;
    return true;
  };
  EXPECT_FALSE(same('0', 'O'));
  EXPECT_FALSE(same('1', 'l'));
  EXPECT_FALSE(same('5', 'S'));
  EXPECT_TRUE(font_pixel('g', 1, 8) || font_pixel('g', 2, 8));
  EXPECT_TRUE(same('\x01', '?'));  // outside ASCII 32..126 → '?'
}

}  // namespace
}  // namespace cotreg
