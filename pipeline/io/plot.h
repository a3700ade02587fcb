// PNG line / scatter / grouped-bar plots drawn by the project itself (stb_image_write for the PNG
// encoding, a built-in 5x9 bitmap font for the text; see plot_font.h). Used by experiments/ and
// `cotreg train` to write the figures of results/*.md.
//
//   PlotSpec s;
//   s.title = "RR vs #samples"; s.xlabel = "#samples"; s.ylabel = "RR (%)"; s.log_x = true;
//   s.series.push_back({"ours", {250, 500, 1000}, {60, 70, 75}});
//   plot_write_png(s, "rr.png");   // throws cotreg::Error on bad input or a failed write
//
// Layout: title on top, y label rotated on the left, x label below, legend in the corner of the
// axes with the fewest data points under it (or where PlotSpec::legend says). Rendered at 2x and
// box-filtered down, so lines and markers are anti-aliased; text is pixel-aligned and stays crisp.
#pragma once

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace cotreg {

enum class PlotMarker { kNone, kCircle, kSquare, kTriangle, kDiamond, kCross, kPlus };

// How one series is drawn. color < 0: the series' index in the palette (plot_palette_color).
struct PlotStyle {
  bool line = true;                         // connect the points in the given order
  bool dashed = false;                      // dashed line (e.g. a paper's reference value)
  PlotMarker marker = PlotMarker::kCircle;  // kNone: line only
  int color = -1;                           // palette index
  double line_width = 2.0;                  // output pixels
  double marker_size = 4.0;                 // marker radius, output pixels
};

struct PlotSeries {
  std::string name;       // legend entry; empty = not listed in the legend
  std::vector<double> x;  // (n,) line/scatter plots; must be empty for bar plots
  std::vector<double> y;  // (n,) one value per x, or one per PlotSpec::categories entry (bars)
  PlotStyle style{};
};

enum class PlotLegend { kAuto, kTopRight, kTopLeft, kBottomRight, kBottomLeft, kNone };

struct PlotSpec {
  std::string title, xlabel, ylabel;
  std::vector<PlotSeries> series;  // at least one
  // Grouped bar chart when non-empty: one group per category, one bar per series in each group;
  // every series has y.size() == categories.size() and empty x. Bars start at 0.
  std::vector<std::string> categories;
  bool bar_values = false;  // print each bar's value above it (bar charts only)
  bool log_x = false;       // log10 axes: every value on that axis must be > 0
  bool log_y = false;
  // Axis limits; NaN = from the data (+5% padding). Must satisfy min < max when both are set.
  double x_min = std::numeric_limits<double>::quiet_NaN();
  double x_max = std::numeric_limits<double>::quiet_NaN();
  double y_min = std::numeric_limits<double>::quiet_NaN();
  double y_max = std::numeric_limits<double>::quiet_NaN();
  std::vector<double> x_ticks;  // explicit x tick positions (empty = automatic "nice" ticks)
  PlotLegend legend = PlotLegend::kAuto;
  int width = 800, height = 520;  // output pixels, each in [240, 4000]

  // Throws cotreg::Error naming the problem (no series, empty/mismatched series, NaN/Inf,
  // non-positive values on a log axis, bad limits or size).
  void validate() const;
};

// The axes rectangle (output pixels; x grows right, y grows down) and the data range it shows:
// a value v on a linear x axis lands at column left + (v - x_lo) / (x_hi - x_lo) * (right - left)
// (log axes: the same with log10 of v, x_lo, x_hi). Bars: x_lo/x_hi span the category slots,
// group g is centred on x = g.
struct PlotFrame {
  int left = 0, top = 0, right = 0, bottom = 0;
  double x_lo = 0, x_hi = 1, y_lo = 0, y_hi = 1;
  bool log_x = false, log_y = false;
};

struct PlotImage {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;  // (height, width, 3), row-major
};

// The frame plot_render uses for `spec` (validates it).
PlotFrame plot_frame(const PlotSpec& spec);
// Output pixel (column, row) of data point (x, y) in `frame`.
void plot_to_pixel(const PlotFrame& frame, double x, double y, double* px, double* py);

PlotImage plot_render(const PlotSpec& spec);
// Renders and writes a PNG atomically (io_write_file_atomic).
void plot_write_png(const PlotSpec& spec, const std::string& path);

// Palette colour `i` (wraps around after 10): 0xRRGGBB, a colour-blind-friendly "tab10" order.
uint32_t plot_palette_color(int i);

}  // namespace cotreg
