// Line plots and histograms as PNG (plot.h).
#include "io/plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "io/bitmap_font.h"
#include "io/png.h"

namespace kdsm::io {
namespace {

constexpr std::array<uint8_t, 3> kInk{40, 40, 40}, kGrid{225, 225, 225};
constexpr int kLeft = 70, kRight = 20, kTop = 34, kBottom = 48;

std::string number(double v) {
  char b[32];
  const double a = std::abs(v);
  if (a != 0 && (a < 1e-2 || a >= 1e5)) std::snprintf(b, sizeof b, "%.1e", v);
  else std::snprintf(b, sizeof b, "%.3g", v);
  std::string s = b;
  for (char& ch : s) ch = char(std::tolower(ch));
  return s;
}

// "Nice" ticks covering [lo, hi].
std::vector<double> ticks(double lo, double hi, int want) {
  if (!(hi > lo)) return {lo};
  const double raw = (hi - lo) / want, mag = std::pow(10.0, std::floor(std::log10(raw)));
  double step = mag;
  for (double f : {1.0, 2.0, 5.0, 10.0}) {
    if (f * mag >= raw) {
      step = f * mag;
      break;
    }
  }
  std::vector<double> out;
  for (double t = std::ceil(lo / step) * step; t <= hi + 1e-9 * step; t += step) out.push_back(std::abs(t) < 1e-12 * step ? 0 : t);
  return out;
}

struct Frame {
  double x0, x1, y0, y1;  // data range
  int w, h;
  double px(double x) const { return kLeft + (x - x0) / (x1 - x0) * (w - kLeft - kRight); }
  double py(double y) const { return h - kBottom - (y - y0) / (y1 - y0) * (h - kTop - kBottom); }
};

void axes(Canvas& c, const Frame& f, const PlotOptions& o, bool log_y) {
  for (double t : ticks(f.x0, f.x1, 8)) {
    const int x = int(std::lround(f.px(t)));
    c.line(x, kTop, x, f.h - kBottom, kGrid);
    const std::string s = number(t);
    c.text(x - text_width(s, 1) / 2, f.h - kBottom + 6, s, kInk);
  }
  for (double t : ticks(f.y0, f.y1, 6)) {
    const int y = int(std::lround(f.py(t)));
    c.line(kLeft, y, f.w - kRight, y, kGrid);
    const std::string s = log_y ? number(std::pow(10.0, t)) : number(t);
    c.text(kLeft - 6 - text_width(s, 1), y - 3, s, kInk);
  }
  c.line(kLeft, kTop, kLeft, f.h - kBottom, kInk);
  c.line(kLeft, f.h - kBottom, f.w - kRight, f.h - kBottom, kInk);
  c.text(kLeft, 10, o.title, kInk, 2);
  c.text((kLeft + f.w - kRight - text_width(o.x_label, 1)) / 2, f.h - 18, o.x_label, kInk);
  c.text(4, kTop - 14, o.y_label, kInk);
}

}  // namespace

Canvas::Canvas(uint32_t w, uint32_t h) : width(w), height(h), rgb(size_t(w) * h * 3, 255) {}

void Canvas::set(int x, int y, std::array<uint8_t, 3> c) {
  if (x < 0 || y < 0 || x >= int(width) || y >= int(height)) return;
  std::copy(c.begin(), c.end(), &rgb[(size_t(y) * width + size_t(x)) * 3]);
}

void Canvas::line(double x0, double y0, double x1, double y1, std::array<uint8_t, 3> c, int thickness) {
  const double n = std::max({std::abs(x1 - x0), std::abs(y1 - y0), 1.0});
  for (int i = 0; i <= int(n); ++i) {
    const double t = i / n;
    const int x = int(std::lround(x0 + t * (x1 - x0))), y = int(std::lround(y0 + t * (y1 - y0)));
    for (int dy = 0; dy < thickness; ++dy) {
      for (int dx = 0; dx < thickness; ++dx) set(x + dx - thickness / 2, y + dy - thickness / 2, c);
    }
  }
}

void Canvas::fill(int x0, int y0, int x1, int y1, std::array<uint8_t, 3> c) {
  for (int y = std::min(y0, y1); y <= std::max(y0, y1); ++y) {
    for (int x = std::min(x0, x1); x <= std::max(x0, x1); ++x) set(x, y, c);
  }
}

void Canvas::text(int x, int y, const std::string& s, std::array<uint8_t, 3> c, int scale) {
  draw_text(rgb, width, height, x, y, s, c, scale);
}

void Canvas::write_png(const std::filesystem::path& path) const { io::write_png(path, width, height, rgb); }

void write_line_plot(const std::filesystem::path& path, const std::vector<PlotSeries>& series, const PlotOptions& o) {
  Canvas c(o.width, o.height);
  Frame f{INFINITY, -INFINITY, INFINITY, -INFINITY, int(o.width), int(o.height)};
  auto yv = [&](double y) { return o.log_y ? std::log10(y) : y; };
  for (const PlotSeries& s : series) {
    for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
      if (!std::isfinite(s.y[i]) || (o.log_y && s.y[i] <= 0)) continue;
      f.x0 = std::min(f.x0, s.x[i]);
      f.x1 = std::max(f.x1, s.x[i]);
      f.y0 = std::min(f.y0, yv(s.y[i]));
      f.y1 = std::max(f.y1, yv(s.y[i]));
    }
  }
  if (!std::isfinite(f.x0)) f = {0, 1, 0, 1, f.w, f.h};
  if (f.x1 <= f.x0) f.x1 = f.x0 + 1;
  if (f.y1 <= f.y0) f.y1 = f.y0 + (o.log_y ? 1 : std::max(1.0, std::abs(f.y0)));
  const double pad = 0.05 * (f.y1 - f.y0);
  f.y0 -= pad;
  f.y1 += pad;
  axes(c, f, o, o.log_y);
  int legend_y = kTop + 6;
  for (const PlotSeries& s : series) {
    bool have = false;
    double lx = 0, ly = 0;
    for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
      if (!std::isfinite(s.y[i]) || (o.log_y && s.y[i] <= 0)) continue;
      const double x = f.px(s.x[i]), y = f.py(yv(s.y[i]));
      if (have) c.line(lx, ly, x, y, s.colour, 2);
      c.fill(int(x) - 2, int(y) - 2, int(x) + 2, int(y) + 2, s.colour);
      lx = x;
      ly = y;
      have = true;
    }
    const int lx0 = int(o.width) - kRight - 150;
    c.fill(lx0, legend_y + 2, lx0 + 16, legend_y + 4, s.colour);
    c.text(lx0 + 22, legend_y, s.name, kInk);
    legend_y += 12;
  }
  c.write_png(path);
}

void write_histogram(const std::filesystem::path& path, const std::vector<double>& counts, double lo, double hi,
                     const PlotOptions& o) {
  Canvas c(o.width, o.height);
  const double top = counts.empty() ? 1.0 : std::max(1.0, *std::max_element(counts.begin(), counts.end()));
  const Frame f{lo, hi > lo ? hi : lo + 1, 0, top * 1.05, int(o.width), int(o.height)};
  axes(c, f, o, false);
  const double bin = (f.x1 - f.x0) / double(std::max<size_t>(1, counts.size()));
  for (size_t i = 0; i < counts.size(); ++i) {
    const int x0 = int(std::lround(f.px(lo + i * bin))) + 1, x1 = int(std::lround(f.px(lo + (i + 1) * bin))) - 1;
    if (counts[i] > 0) c.fill(x0, int(std::lround(f.py(counts[i]))), std::max(x0, x1), int(std::lround(f.py(0))) - 1, {31, 119, 180});
  }
  c.write_png(path);
}

}  // namespace kdsm::io
