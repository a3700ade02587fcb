#include "pipeline/io/plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <tuple>

#include "common/check.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/plot_font.h"

#define STB_IMAGE_WRITE_IMPLEMENTATION
#define STB_IMAGE_WRITE_STATIC
#include <stb/stb_image_write.h>

namespace cotreg {
namespace {

constexpr int kSS = 2;  // supersampling factor: drawn at kSS x the output size, then box-filtered
constexpr int kTextScale = 2;  // font pixel = 2x2 output pixels (12 px per character)
constexpr int kTickLen = 5;

struct Rgb {
  uint8_t r, g, b;
};
Rgb rgb_of(uint32_t c) { return {uint8_t(c >> 16), uint8_t(c >> 8), uint8_t(c)}; }
const Rgb kWhite{255, 255, 255};
const Rgb kInk{25, 25, 25};
const Rgb kGrid{228, 228, 228};
const Rgb kLegendEdge{170, 170, 170};

// The hi-res drawing surface; every coordinate below is in hi-res pixels unless it says "output".
struct Canvas {
  int w = 0, h = 0;
  std::vector<uint8_t> rgb;  // (h, w, 3)
  int clip_x0 = 0, clip_y0 = 0, clip_x1 = 0, clip_y1 = 0;  // [x0, x1) x [y0, y1)

  Canvas(int w_, int h_) : w(w_), h(h_), rgb(size_t(w_) * h_ * 3, 255) { clip_none(); }
  void clip_none() { clip_x0 = 0, clip_y0 = 0, clip_x1 = w, clip_y1 = h; }
  void clip(int x0, int y0, int x1, int y1) {
    clip_x0 = std::max(0, x0), clip_y0 = std::max(0, y0);
    clip_x1 = std::min(w, x1), clip_y1 = std::min(h, y1);
  }
  void set(int x, int y, Rgb c) {
    if (x < clip_x0 || x >= clip_x1 || y < clip_y0 || y >= clip_y1) return;
    uint8_t* p = &rgb[(size_t(y) * w + x) * 3];
    p[0] = c.r, p[1] = c.g, p[2] = c.b;
  }
};

void fill_rect(Canvas& cv, int x0, int y0, int x1, int y1, Rgb c) {
  for (int y = std::max(y0, cv.clip_y0); y < std::min(y1, cv.clip_y1); ++y)
    for (int x = std::max(x0, cv.clip_x0); x < std::min(x1, cv.clip_x1); ++x) cv.set(x, y, c);
}

// Thick segment a→b (round caps) of width `lw`; dashed: on for `dash_on`, off for `dash_off`,
// measured along the polyline from `offset` (so dashes continue across segments).
void draw_segment(Canvas& cv, double ax, double ay, double bx, double by, double lw, Rgb c, bool dashed,
                  double offset, double dash_on, double dash_off) {
  const double hw = lw / 2;
  const double dx = bx - ax, dy = by - ay, len2 = dx * dx + dy * dy, len = std::sqrt(len2);
  const int x0 = std::max(cv.clip_x0, int(std::floor(std::min(ax, bx) - hw)));
  const int x1 = std::min(cv.clip_x1, int(std::ceil(std::max(ax, bx) + hw)) + 1);
  const int y0 = std::max(cv.clip_y0, int(std::floor(std::min(ay, by) - hw)));
  const int y1 = std::min(cv.clip_y1, int(std::ceil(std::max(ay, by) + hw)) + 1);
  for (int y = y0; y < y1; ++y) {
    for (int x = x0; x < x1; ++x) {
      const double px = x + 0.5 - ax, py = y + 0.5 - ay;
      const double t = len2 > 0 ? std::clamp((px * dx + py * dy) / len2, 0.0, 1.0) : 0.0;
      const double ex = px - t * dx, ey = py - t * dy;
      if (ex * ex + ey * ey > hw * hw) continue;
      if (dashed && std::fmod(offset + t * len, dash_on + dash_off) > dash_on) continue;
      cv.set(x, y, c);
    }
  }
}

// Marker of radius r centred at (cx, cy).
void draw_marker(Canvas& cv, PlotMarker m, double cx, double cy, double r, Rgb c) {
  if (m == PlotMarker::kNone) return;
  const double arm = std::max(1.5, r * 0.35);  // half-thickness of the cross / plus strokes
  for (int y = int(std::floor(cy - r - 1)); y <= int(std::ceil(cy + r + 1)); ++y) {
    for (int x = int(std::floor(cx - r - 1)); x <= int(std::ceil(cx + r + 1)); ++x) {
      const double dx = x + 0.5 - cx, dy = y + 0.5 - cy;
      bool in = false;
      switch (m) {
        case PlotMarker::kCircle: in = dx * dx + dy * dy <= r * r; break;
        case PlotMarker::kSquare: in = std::abs(dx) <= 0.85 * r && std::abs(dy) <= 0.85 * r; break;
        case PlotMarker::kDiamond: in = std::abs(dx) + std::abs(dy) <= 1.2 * r; break;
        case PlotMarker::kTriangle:  // apex up at -r, base at +0.75 r
          in = dy >= -r && dy <= 0.75 * r && std::abs(dx) <= (dy + r) * 0.62;
          break;
        case PlotMarker::kCross:
          in = std::abs(dx) <= r && std::abs(dy) <= r &&
               (std::abs(dx - dy) <= arm * 1.41 || std::abs(dx + dy) <= arm * 1.41);
          break;
        case PlotMarker::kPlus:
          in = (std::abs(dx) <= arm && std::abs(dy) <= r) || (std::abs(dy) <= arm && std::abs(dx) <= r);
          break;
        case PlotMarker::kNone: break;
      }
      if (in) cv.set(x, y, c);
    }
  }
}

// ---------------------------------------------------------------- text (output-pixel layout)

int text_width(const std::string& s, int scale) {
  return s.empty() ? 0 : (int(s.size()) * kFontAdvance - 1) * scale;
}
int text_height(int scale) { return kFontGlyphH * scale; }

// Draws `s` with its top-left corner at output pixel (x, y). rotated: reads bottom-to-top, with
// (x, y) the bottom-left corner of the rotated box (the box is text_height wide).
void draw_text(Canvas& cv, int x, int y, const std::string& s, int scale, Rgb c, bool rotated = false) {
  const int px = scale * kSS;
  for (size_t k = 0; k < s.size(); ++k) {
    for (int row = 0; row < kFontGlyphH; ++row) {
      for (int col = 0; col < kFontGlyphW; ++col) {
        if (!font_pixel(s[k], col, row)) continue;
        const int u = int(k) * kFontAdvance + col;  // along the text
        const int v = row;                         // down the glyph
        if (!rotated) {
          fill_rect(cv, x * kSS + u * px, y * kSS + v * px, x * kSS + (u + 1) * px, y * kSS + (v + 1) * px, c);
        } else {
          fill_rect(cv, x * kSS + v * px, y * kSS - (u + 1) * px, x * kSS + (v + 1) * px, y * kSS - u * px, c);
        }
      }
    }
  }
}

// ---------------------------------------------------------------- axes

struct Axis {
  double lo = 0, hi = 1;  // in axis space (log10 of the value on a log axis)
  bool log = false;
  std::vector<double> ticks;  // in axis space
  std::vector<std::string> labels;
};

double to_axis(double v, bool log) { return log ? std::log10(v) : v; }

// Smallest number of decimals that prints `step` exactly (up to 6).
int decimals_for(double step) {
  for (int d = 0; d <= 6; ++d) {
    const double s = step * std::pow(10.0, d);
    if (std::abs(s - std::round(s)) < 1e-6 * std::max(1.0, std::abs(s))) return d;
  }
  return 6;
}

std::string format_g(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%g", v);
  return buf;
}

std::string format_fixed(double v, int decimals) {
  char buf[48];
  if (std::abs(v) < 0.5 * std::pow(10.0, -decimals)) v = 0;  // no "-0.0"
  std::snprintf(buf, sizeof(buf), "%.*f", decimals, v);
  return buf;
}

// Heckbert's "nice number": 1, 2, 2.5, 5 or 10 times a power of ten, close to `x`.
double nice_step(double x) {
  const double e = std::floor(std::log10(x));
  const double f = x / std::pow(10.0, e);
  const double nf = f < 1.5 ? 1 : f < 2.25 ? 2 : f < 3.5 ? 2.5 : f < 7.5 ? 5 : 10;
  return nf * std::pow(10.0, e);
}

// Data range [lo, hi] of an axis (axis space), padded by 5% on the sides not fixed by the user.
void axis_range(double dmin, double dmax, double user_min, double user_max, bool log, Axis* a) {
  double lo = dmin, hi = dmax;
  if (hi - lo <= 1e-12 * std::max(1.0, std::abs(hi))) {
    const double pad = log ? 0.5 : std::max(std::abs(lo) * 0.1, 1.0);
    lo -= pad, hi += pad;
  } else {
    const double pad = 0.05 * (hi - lo);
    lo -= pad, hi += pad;
  }
  if (!std::isnan(user_min)) lo = to_axis(user_min, log);
  if (!std::isnan(user_max)) hi = to_axis(user_max, log);
  if (hi <= lo) hi = lo + 1;
  a->lo = lo, a->hi = hi, a->log = log;
}

void axis_ticks(const std::vector<double>& explicit_ticks, Axis* a) {
  a->ticks.clear();
  a->labels.clear();
  const double eps = 1e-9 * (a->hi - a->lo);
  if (!explicit_ticks.empty()) {
    for (double v : explicit_ticks) {
      const double t = to_axis(v, a->log);
      if (t >= a->lo - eps && t <= a->hi + eps) a->ticks.push_back(t), a->labels.push_back(format_g(v));
    }
    return;
  }
  if (a->log) {
    // Decades; with fewer than 3 of them in range add 2x and 5x, and if still sparse every integer.
    const int k0 = int(std::floor(a->lo)), k1 = int(std::ceil(a->hi));
    int every = std::max(1, (k1 - k0) / 8);
    for (const std::vector<double>& mant : {std::vector<double>{1}, {1, 2, 5}, {1, 2, 3, 4, 5, 6, 7, 8, 9}}) {
      a->ticks.clear(), a->labels.clear();
      for (int k = k0; k <= k1; ++k) {
        if (mant.size() == 1 && (k - k0) % every != 0) continue;
        for (double m : mant) {
          const double v = m * std::pow(10.0, k), t = std::log10(v);
          if (t >= a->lo - eps && t <= a->hi + eps) a->ticks.push_back(t), a->labels.push_back(format_g(v));
        }
      }
      if (a->ticks.size() >= 3) break;
    }
    return;
  }
  const double step = nice_step((a->hi - a->lo) / 5);
  const double maxabs = std::max(std::abs(a->lo), std::abs(a->hi));
  const bool sci = maxabs >= 1e6 || step < 1e-4;
  const int d = decimals_for(step);
  for (double t = std::ceil((a->lo - eps) / step) * step; t <= a->hi + eps; t += step) {
    a->ticks.push_back(t);
    char buf[32];
    if (sci) std::snprintf(buf, sizeof(buf), "%.3g", t);
    a->labels.push_back(sci ? std::string(buf) : format_fixed(t, d));
  }
}

bool is_bar(const PlotSpec& s) { return !s.categories.empty(); }

struct Layout {
  PlotFrame frame;
  Axis ax, ay;
  int title_scale = kTextScale;
};

Layout layout_of(const PlotSpec& spec) {
  Layout L;
  const bool bars = is_bar(spec);
  // ---- data ranges (axis space)
  double xmin = INFINITY, xmax = -INFINITY, ymin = INFINITY, ymax = -INFINITY;
  for (const PlotSeries& s : spec.series) {
    for (double v : s.x) xmin = std::min(xmin, to_axis(v, spec.log_x)), xmax = std::max(xmax, to_axis(v, spec.log_x));
    for (double v : s.y) ymin = std::min(ymin, to_axis(v, spec.log_y)), ymax = std::max(ymax, to_axis(v, spec.log_y));
  }
  if (bars) {
    const double n = double(spec.categories.size());
    L.ax.lo = -0.5, L.ax.hi = n - 0.5;
    for (size_t g = 0; g < spec.categories.size(); ++g) L.ax.ticks.push_back(double(g)), L.ax.labels.push_back(spec.categories[g]);
    if (!spec.log_y) ymin = std::min(ymin, 0.0), ymax = std::max(ymax, 0.0);
    axis_range(ymin, ymax, spec.y_min, spec.y_max, spec.log_y, &L.ay);
    if (!spec.log_y && ymin >= 0 && std::isnan(spec.y_min)) L.ay.lo = 0;  // bars stand on 0
    if (spec.bar_values && std::isnan(spec.y_max)) L.ay.hi += 0.06 * (L.ay.hi - L.ay.lo);  // room for labels
  } else {
    axis_range(xmin, xmax, spec.x_min, spec.x_max, spec.log_x, &L.ax);
    axis_range(ymin, ymax, spec.y_min, spec.y_max, spec.log_y, &L.ay);
    axis_ticks(spec.x_ticks, &L.ax);
  }
  axis_ticks({}, &L.ay);

  // ---- margins (output pixels)
  const int th = text_height(kTextScale);
  L.title_scale = text_width(spec.title, 3) <= spec.width - 40 ? 3 : kTextScale;
  int ytick_w = 0;
  for (const std::string& l : L.ay.labels) ytick_w = std::max(ytick_w, text_width(l, kTextScale));
  const int left = 10 + (spec.ylabel.empty() ? 0 : th + 10) + ytick_w + 6 + kTickLen;
  const int top = spec.title.empty() ? 16 : 12 + text_height(L.title_scale) + 12;
  const int bottom = kTickLen + 6 + th + (spec.xlabel.empty() ? 10 : 10 + th + 10);
  int right = 24;
  if (!L.ax.labels.empty()) right = std::max(right, text_width(L.ax.labels.back(), kTextScale) / 2 + 8);
  L.frame.left = left, L.frame.top = top;
  L.frame.right = spec.width - right, L.frame.bottom = spec.height - bottom;
  L.frame.x_lo = L.ax.lo, L.frame.x_hi = L.ax.hi, L.frame.y_lo = L.ay.lo, L.frame.y_hi = L.ay.hi;
  if (spec.log_x) L.frame.x_lo = std::pow(10.0, L.ax.lo), L.frame.x_hi = std::pow(10.0, L.ax.hi);
  if (spec.log_y) L.frame.y_lo = std::pow(10.0, L.ay.lo), L.frame.y_hi = std::pow(10.0, L.ay.hi);
  L.frame.log_x = spec.log_x && !bars, L.frame.log_y = spec.log_y;
  COTREG_CHECK(L.frame.right - L.frame.left >= 40 && L.frame.bottom - L.frame.top >= 40,
               "plot: " << spec.width << "x" << spec.height << " leaves no room for the axes (labels too long?)");
  return L;
}

// Output-pixel position of axis-space values.
double px_of(const PlotFrame& f, const Axis& a, double t) { return f.left + (t - a.lo) / (a.hi - a.lo) * (f.right - f.left); }
double py_of(const PlotFrame& f, const Axis& a, double t) { return f.bottom - (t - a.lo) / (a.hi - a.lo) * (f.bottom - f.top); }

Rgb series_color(const PlotSeries& s, int i) { return rgb_of(plot_palette_color(s.style.color >= 0 ? s.style.color : i)); }

// ---------------------------------------------------------------- legend

struct LegendBox {
  int x = 0, y = 0, w = 0, h = 0;  // output pixels
  std::vector<int> entries;        // series indices
  int name_chars = 0;              // names are cut to this many characters
};

std::string legend_name(const std::string& name, int max_chars) {
  if (int(name.size()) <= max_chars) return name;
  return name.substr(0, max_chars - 2) + "..";
}
constexpr int kLegendRow = 22, kLegendSwatch = 28;

// Output-pixel sample points of the drawn data, to place the legend where it hides the least.
std::vector<std::pair<double, double>> data_samples(const PlotSpec& spec, const Layout& L) {
  std::vector<std::pair<double, double>> pts;
  if (is_bar(spec)) {
    const int k = int(spec.series.size());
    for (int i = 0; i < k; ++i)
      for (size_t g = 0; g < spec.categories.size(); ++g) {
        const double x = px_of(L.frame, L.ax, double(g) - 0.4 + (i + 0.5) * 0.8 / k);
        const double y0 = py_of(L.frame, L.ay, std::max(L.ay.lo, 0.0)), y1 = py_of(L.frame, L.ay, to_axis(spec.series[i].y[g], spec.log_y));
        for (int s = 0; s <= 10; ++s) pts.emplace_back(x, y0 + (y1 - y0) * s / 10.0);
        if (spec.bar_values)  // the value label above the bar
          for (int s = 1; s <= 3; ++s) pts.emplace_back(x, y1 - 7.0 * s);
      }
    return pts;
  }
  for (const PlotSeries& s : spec.series) {
    for (size_t j = 0; j < s.x.size(); ++j) {
      const double x = px_of(L.frame, L.ax, to_axis(s.x[j], spec.log_x)), y = py_of(L.frame, L.ay, to_axis(s.y[j], spec.log_y));
      pts.emplace_back(x, y);
      if (s.style.line && j + 1 < s.x.size()) {
        const double x2 = px_of(L.frame, L.ax, to_axis(s.x[j + 1], spec.log_x)), y2 = py_of(L.frame, L.ay, to_axis(s.y[j + 1], spec.log_y));
        for (int k = 1; k < 8; ++k) pts.emplace_back(x + (x2 - x) * k / 8.0, y + (y2 - y) * k / 8.0);
      }
    }
  }
  return pts;
}

LegendBox legend_box(const PlotSpec& spec, const Layout& L) {
  LegendBox b;
  int tw = 0;
  for (size_t i = 0; i < spec.series.size(); ++i)
    if (!spec.series[i].name.empty()) b.entries.push_back(int(i)), tw = std::max(tw, text_width(spec.series[i].name, kTextScale));
  if (b.entries.empty() || spec.legend == PlotLegend::kNone) return LegendBox{};
  const PlotFrame& f = L.frame;
  // Names longer than the axes are wide are cut (with "..") when drawn; see legend_name.
  b.name_chars = std::max(4, (f.right - f.left - 16 - (10 + kLegendSwatch + 8 + 10)) / (kFontAdvance * kTextScale));
  tw = std::min(tw, text_width(std::string(b.name_chars, 'x'), kTextScale));
  b.w = 10 + kLegendSwatch + 8 + tw + 10;
  b.h = 6 + int(b.entries.size()) * kLegendRow + 2;
  auto place = [&](PlotLegend p) {
    const bool right = p == PlotLegend::kTopRight || p == PlotLegend::kBottomRight;
    const bool topp = p == PlotLegend::kTopRight || p == PlotLegend::kTopLeft;
    return std::make_pair(right ? f.right - 8 - b.w : f.left + 8, topp ? f.top + 8 : f.bottom - 8 - b.h);
  };
  PlotLegend where = spec.legend;
  if (where == PlotLegend::kAuto) {
    const auto pts = data_samples(spec, L);
    size_t best = SIZE_MAX;
    for (PlotLegend p : {PlotLegend::kTopRight, PlotLegend::kTopLeft, PlotLegend::kBottomRight, PlotLegend::kBottomLeft}) {
      const auto [x, y] = place(p);
      size_t hidden = 0;
      for (const auto& [px, py] : pts) hidden += px >= x - 4 && px <= x + b.w + 4 && py >= y - 4 && py <= y + b.h + 4;
      if (hidden < best) best = hidden, where = p;
    }
  }
  std::tie(b.x, b.y) = place(where);
  return b;
}

// ---------------------------------------------------------------- drawing

void draw_series_lines(Canvas& cv, const PlotSpec& spec, const Layout& L) {
  for (size_t i = 0; i < spec.series.size(); ++i) {
    const PlotSeries& s = spec.series[i];
    const Rgb c = series_color(s, int(i));
    const double lw = s.style.line_width * kSS;
    double offset = 0;
    if (!s.style.line) continue;
    for (size_t j = 0; j + 1 < s.x.size(); ++j) {
      const double ax = kSS * px_of(L.frame, L.ax, to_axis(s.x[j], spec.log_x));
      const double ay = kSS * py_of(L.frame, L.ay, to_axis(s.y[j], spec.log_y));
      const double bx = kSS * px_of(L.frame, L.ax, to_axis(s.x[j + 1], spec.log_x));
      const double by = kSS * py_of(L.frame, L.ay, to_axis(s.y[j + 1], spec.log_y));
      draw_segment(cv, ax, ay, bx, by, lw, c, s.style.dashed, offset, 7.0 * kSS, 5.0 * kSS);
      offset += std::hypot(bx - ax, by - ay);
    }
  }
  for (size_t i = 0; i < spec.series.size(); ++i) {
    const PlotSeries& s = spec.series[i];
    for (size_t j = 0; j < s.x.size(); ++j)
      draw_marker(cv, s.style.marker, kSS * px_of(L.frame, L.ax, to_axis(s.x[j], spec.log_x)),
                  kSS * py_of(L.frame, L.ay, to_axis(s.y[j], spec.log_y)), s.style.marker_size * kSS,
                  series_color(s, int(i)));
  }
}

std::string bar_label(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), std::abs(v) >= 100 || v == std::round(v) ? "%.0f" : std::abs(v) >= 10 ? "%.1f" : "%.3g", v);
  return buf;
}

void draw_bars(Canvas& cv, const PlotSpec& spec, const Layout& L) {
  const int k = int(spec.series.size());
  const double bw = 0.8 / k;
  const double base = py_of(L.frame, L.ay, spec.log_y ? L.ay.lo : std::clamp(0.0, L.ay.lo, L.ay.hi));
  for (int i = 0; i < k; ++i) {
    const PlotSeries& s = spec.series[i];
    const Rgb c = series_color(s, i);
    for (size_t g = 0; g < spec.categories.size(); ++g) {
      const double x0 = px_of(L.frame, L.ax, double(g) - 0.4 + i * bw), x1 = px_of(L.frame, L.ax, double(g) - 0.4 + (i + 1) * bw);
      const double y = py_of(L.frame, L.ay, to_axis(s.y[g], spec.log_y));
      fill_rect(cv, int(std::lround(kSS * x0)) + 1, int(std::lround(kSS * std::min(y, base))), int(std::lround(kSS * x1)) - 1,
                int(std::lround(kSS * std::max(y, base))), c);
    }
  }
  if (!spec.bar_values) return;
  cv.clip_none();
  for (int i = 0; i < k; ++i) {
    for (size_t g = 0; g < spec.categories.size(); ++g) {
      const std::string lab = bar_label(spec.series[i].y[g]);
      const double x0 = px_of(L.frame, L.ax, double(g) - 0.4 + i * bw), x1 = px_of(L.frame, L.ax, double(g) - 0.4 + (i + 1) * bw);
      const int scale = text_width(lab, kTextScale) <= x1 - x0 ? kTextScale : 1;
      const double y = py_of(L.frame, L.ay, to_axis(spec.series[i].y[g], spec.log_y));
      draw_text(cv, int(std::lround((x0 + x1) / 2 - text_width(lab, scale) / 2.0)), int(std::lround(y)) - 5 - 7 * scale, lab,
                scale, kInk);
    }
  }
}

void draw_legend(Canvas& cv, const PlotSpec& spec, const LegendBox& b) {
  if (b.entries.empty()) return;
  cv.clip_none();
  fill_rect(cv, kSS * b.x, kSS * b.y, kSS * (b.x + b.w), kSS * (b.y + b.h), kLegendEdge);
  fill_rect(cv, kSS * b.x + 2, kSS * b.y + 2, kSS * (b.x + b.w) - 2, kSS * (b.y + b.h) - 2, kWhite);
  for (size_t r = 0; r < b.entries.size(); ++r) {
    const PlotSeries& s = spec.series[b.entries[r]];
    const Rgb c = series_color(s, b.entries[r]);
    const int cy = b.y + 6 + int(r) * kLegendRow + kLegendRow / 2 - 2;
    const int sx = b.x + 10;
    if (is_bar(spec)) {
      fill_rect(cv, kSS * (sx + 4), kSS * (cy - 7), kSS * (sx + kLegendSwatch - 4), kSS * (cy + 7), c);
    } else {
      if (s.style.line)
        draw_segment(cv, kSS * sx, kSS * cy, kSS * (sx + kLegendSwatch), kSS * cy, s.style.line_width * kSS, c, s.style.dashed, 0,
                     7.0 * kSS, 5.0 * kSS);
      draw_marker(cv, s.style.marker, kSS * (sx + kLegendSwatch / 2.0), kSS * cy, s.style.marker_size * kSS, c);
    }
    draw_text(cv, sx + kLegendSwatch + 8, cy - 7, legend_name(s.name, b.name_chars), kTextScale, kInk);
  }
}

void draw_axes(Canvas& cv, const PlotSpec& spec, const Layout& L) {
  const PlotFrame& f = L.frame;
  const int th = text_height(kTextScale);
  cv.clip_none();
  // frame: 1 output pixel wide, just outside the data rectangle
  fill_rect(cv, kSS * f.left - kSS, kSS * f.top - kSS, kSS * f.right + kSS, kSS * f.top, kInk);
  fill_rect(cv, kSS * f.left - kSS, kSS * f.bottom, kSS * f.right + kSS, kSS * f.bottom + kSS, kInk);
  fill_rect(cv, kSS * f.left - kSS, kSS * f.top - kSS, kSS * f.left, kSS * f.bottom + kSS, kInk);
  fill_rect(cv, kSS * f.right, kSS * f.top - kSS, kSS * f.right + kSS, kSS * f.bottom + kSS, kInk);
  const bool bars = is_bar(spec);
  int xscale = kTextScale;
  if (bars) {  // category labels shrink to the small font when they do not fit their slot
    const double slot = double(f.right - f.left) / spec.categories.size();
    for (const std::string& l : L.ax.labels)
      if (text_width(l, kTextScale) > slot - 4) xscale = 1;
  }
  for (size_t k = 0; k < L.ax.ticks.size(); ++k) {
    const int x = int(std::lround(px_of(f, L.ax, L.ax.ticks[k])));
    fill_rect(cv, kSS * x - 1, kSS * f.bottom, kSS * x + 1, kSS * (f.bottom + kTickLen), kInk);
    draw_text(cv, x - text_width(L.ax.labels[k], xscale) / 2, f.bottom + kTickLen + 6, L.ax.labels[k], xscale, kInk);
  }
  for (size_t k = 0; k < L.ay.ticks.size(); ++k) {
    const int y = int(std::lround(py_of(f, L.ay, L.ay.ticks[k])));
    fill_rect(cv, kSS * (f.left - kTickLen), kSS * y - 1, kSS * f.left, kSS * y + 1, kInk);
    const int w = text_width(L.ay.labels[k], kTextScale);
    draw_text(cv, f.left - kTickLen - 6 - w, y - 7, L.ay.labels[k], kTextScale, kInk);
  }
  if (!spec.title.empty())
    draw_text(cv, (spec.width - text_width(spec.title, L.title_scale)) / 2, 12, spec.title, L.title_scale, kInk);
  if (!spec.xlabel.empty())
    draw_text(cv, (f.left + f.right - text_width(spec.xlabel, kTextScale)) / 2, f.bottom + kTickLen + 6 + th + 10, spec.xlabel,
              kTextScale, kInk);
  if (!spec.ylabel.empty())
    draw_text(cv, 10, (f.top + f.bottom + text_width(spec.ylabel, kTextScale)) / 2, spec.ylabel, kTextScale, kInk, true);
}

void draw_grid(Canvas& cv, const PlotSpec& spec, const Layout& L) {
  const PlotFrame& f = L.frame;
  if (!is_bar(spec))
    for (double t : L.ax.ticks) {
      const int x = int(std::lround(px_of(f, L.ax, t)));
      fill_rect(cv, kSS * x - 1, kSS * f.top, kSS * x + 1, kSS * f.bottom, kGrid);
    }
  for (double t : L.ay.ticks) {
    const int y = int(std::lround(py_of(f, L.ay, t)));
    fill_rect(cv, kSS * f.left, kSS * y - 1, kSS * f.right, kSS * y + 1, kGrid);
  }
}

void check_finite(const std::vector<double>& v, const std::string& what, bool log) {
  for (size_t j = 0; j < v.size(); ++j) {
    COTREG_CHECK(std::isfinite(v[j]), "plot: " << what << "[" << j << "] is not finite (" << v[j] << ")");
    COTREG_CHECK(!log || v[j] > 0, "plot: " << what << "[" << j << "] = " << v[j] << " on a log axis (must be > 0)");
  }
}

}  // namespace

// ---------------------------------------------------------------- public

uint32_t plot_palette_color(int i) {
  static const uint32_t kTab10[10] = {0x1f77b4, 0xff7f0e, 0x2ca02c, 0xd62728, 0x9467bd,
                                      0x8c564b, 0xe377c2, 0x7f7f7f, 0xbcbd22, 0x17becf};
  return kTab10[((i % 10) + 10) % 10];
}

void PlotSpec::validate() const {
  COTREG_CHECK(width >= 240 && width <= 4000 && height >= 240 && height <= 4000,
               "plot: size " << width << "x" << height << " outside [240, 4000]");
  COTREG_CHECK(!series.empty(), "plot '" << title << "': no series");
  const bool bars = !categories.empty();
  for (size_t i = 0; i < series.size(); ++i) {
    const PlotSeries& s = series[i];
    const std::string name = "series " + std::to_string(i) + " '" + s.name + "'";
    COTREG_CHECK(!s.y.empty(), "plot '" << title << "': " << name << " is empty");
    if (bars) {
      COTREG_CHECK(s.x.empty(), "plot '" << title << "': " << name << " has x values in a bar chart");
      COTREG_CHECK(s.y.size() == categories.size(), "plot '" << title << "': " << name << " has " << s.y.size()
                                                               << " values for " << categories.size() << " categories");
    } else {
      COTREG_CHECK(s.x.size() == s.y.size(),
                   "plot '" << title << "': " << name << " has " << s.x.size() << " x but " << s.y.size() << " y values");
      check_finite(s.x, name + " x", log_x);
    }
    check_finite(s.y, name + " y", log_y);
    COTREG_CHECK(s.style.line_width > 0 && s.style.line_width <= 20 && s.style.marker_size >= 0 && s.style.marker_size <= 40,
                 "plot '" << title << "': " << name << " has line_width " << s.style.line_width << " / marker_size "
                          << s.style.marker_size << " outside (0, 20] / [0, 40]");
  }
  COTREG_CHECK(!(bars && log_x), "plot '" << title << "': log_x makes no sense for a bar chart");
  for (double v : x_ticks) COTREG_CHECK(std::isfinite(v) && (!log_x || v > 0), "plot '" << title << "': bad x tick " << v);
  auto check_limit = [&](double lo, double hi, bool log, const char* axis) {
    COTREG_CHECK(std::isnan(lo) || (std::isfinite(lo) && (!log || lo > 0)), "plot '" << title << "': bad " << axis << "_min " << lo);
    COTREG_CHECK(std::isnan(hi) || (std::isfinite(hi) && (!log || hi > 0)), "plot '" << title << "': bad " << axis << "_max " << hi);
    COTREG_CHECK(std::isnan(lo) || std::isnan(hi) || lo < hi, "plot '" << title << "': " << axis << "_min " << lo << " >= " << axis << "_max " << hi);
  };
  check_limit(x_min, x_max, log_x, "x");
  check_limit(y_min, y_max, log_y, "y");
}

PlotFrame plot_frame(const PlotSpec& spec) {
  spec.validate();
  return layout_of(spec).frame;
}

void plot_to_pixel(const PlotFrame& f, double x, double y, double* px, double* py) {
  const double tx = f.log_x ? std::log10(x) : x, ty = f.log_y ? std::log10(y) : y;
  const double x0 = f.log_x ? std::log10(f.x_lo) : f.x_lo, x1 = f.log_x ? std::log10(f.x_hi) : f.x_hi;
  const double y0 = f.log_y ? std::log10(f.y_lo) : f.y_lo, y1 = f.log_y ? std::log10(f.y_hi) : f.y_hi;
  *px = f.left + (tx - x0) / (x1 - x0) * (f.right - f.left);
  *py = f.bottom - (ty - y0) / (y1 - y0) * (f.bottom - f.top);
}

PlotImage plot_render(const PlotSpec& spec) {
  spec.validate();
  const Layout L = layout_of(spec);
  const LegendBox legend = legend_box(spec, L);
  Canvas cv(spec.width * kSS, spec.height * kSS);
  cv.clip(kSS * L.frame.left, kSS * L.frame.top, kSS * L.frame.right, kSS * L.frame.bottom);
  draw_grid(cv, spec, L);
  if (is_bar(spec)) {
    draw_bars(cv, spec, L);
  } else {
    draw_series_lines(cv, spec, L);
  }
  draw_axes(cv, spec, L);
  draw_legend(cv, spec, legend);

  PlotImage img;
  img.width = spec.width, img.height = spec.height;
  img.rgb.resize(size_t(img.width) * img.height * 3);
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x)
      for (int c = 0; c < 3; ++c) {
        int sum = 0;
        for (int dy = 0; dy < kSS; ++dy)
          for (int dx = 0; dx < kSS; ++dx) sum += cv.rgb[(size_t(y * kSS + dy) * cv.w + (x * kSS + dx)) * 3 + c];
        img.rgb[(size_t(y) * img.width + x) * 3 + c] = uint8_t((sum + kSS * kSS / 2) / (kSS * kSS));
      }
  return img;
}

void plot_write_png(const PlotSpec& spec, const std::string& path) {
  const PlotImage img = plot_render(spec);
  std::string bytes;
  auto append = [](void* ctx, void* data, int size) { static_cast<std::string*>(ctx)->append(static_cast<const char*>(data), size); };
  const int ok = stbi_write_png_to_func(append, &bytes, img.width, img.height, 3, img.rgb.data(), img.width * 3);
  COTREG_CHECK(ok != 0, "plot: PNG encoding failed for " << path);
  io_write_file_atomic(path, bytes);
}

}  // namespace cotreg
