#pragma once
// Small charts as PNG, for results a person looks at: a loss curve (lines over epochs) and
// a histogram (bars). Axes with ticks and labels in the built-in bitmap font.
#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace kdsm::io {

struct PlotSeries {
  std::string name;
  std::vector<double> x, y;
  std::array<uint8_t, 3> colour{0, 0, 0};
};

struct PlotOptions {
  std::string title, x_label, y_label;
  bool log_y = false;  // y on a log₁₀ scale (values ≤ 0 are left out)
  uint32_t width = 720, height = 440;
};

// Lines through each series' points, a legend of their names. Written atomically.
void write_line_plot(const std::filesystem::path& path, const std::vector<PlotSeries>& series,
                     const PlotOptions& options);

// Bars of `counts` over equal bins from `lo` to `hi` on x. Written atomically.
void write_histogram(const std::filesystem::path& path, const std::vector<double>& counts, double lo,
                     double hi, const PlotOptions& options);

// RGB canvas drawing shared by the two (and by other previews): height × width × 3 bytes.
struct Canvas {
  uint32_t width = 0, height = 0;
  std::vector<uint8_t> rgb;
  Canvas(uint32_t w, uint32_t h);
  void set(int x, int y, std::array<uint8_t, 3> c);
  void line(double x0, double y0, double x1, double y1, std::array<uint8_t, 3> c, int thickness = 1);
  void fill(int x0, int y0, int x1, int y1, std::array<uint8_t, 3> c);  // inclusive box
  void text(int x, int y, const std::string& s, std::array<uint8_t, 3> c, int scale = 1);
  void write_png(const std::filesystem::path& path) const;
};

}  // namespace kdsm::io
