#include "cloth/pixel_image.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "base/error.h"
#include "io/bitmap_font.h"
#include "io/png.h"

namespace kdsm::cloth {
namespace {

// A vertex's pixel position on either side: the back image mirrors the front in x.
std::array<double, 2> on_side(const PixelMap& map, size_t v, int side) {
  double col = map.pixel[2 * v];
  if (map.side[v] != side) col = double(map.resolution) - col;
  return {col, map.pixel[2 * v + 1]};
}

// A colour-bar end value: "+0.253", "-1.5e-05", three significant digits.
std::string tick_label(float v) {
  char text[32];
  std::snprintf(text, sizeof text, "%+.3g", double(v));
  return text;
}

}  // namespace

PixelImage encode_pixels(const PixelMap& map, std::span<const float> vertices,
                         std::span<const uint32_t> triangles, std::span<const float> values) {
  const uint32_t r = map.resolution;
  const size_t nv = map.side.size();
  if (values.size() != nv * 3 || vertices.size() != nv * 3) {
    throw Error("pixels", ErrorKind::kInput, "encode: " + std::to_string(values.size() / 3) +
                                                 " values for a map of " + std::to_string(nv) + " vertices");
  }
  PixelImage img;
  img.resolution = r;
  img.data.assign(6 * size_t(r) * r, 0.0f);
  img.mask.assign(2 * size_t(r) * r, 0);
  std::vector<float> depth(2 * size_t(r) * r, -INFINITY);
  for (size_t f = 0; f + 2 < triangles.size(); f += 3) {
    const uint32_t t[3] = {triangles[f], triangles[f + 1], triangles[f + 2]};
    for (int side = 0; side < 2; ++side) {
      if (map.side[t[0]] != side && map.side[t[1]] != side && map.side[t[2]] != side) continue;
      std::array<double, 2> p[3];
      for (int c = 0; c < 3; ++c) p[c] = on_side(map, t[c], side);
      const double area = (p[1][0] - p[0][0]) * (p[2][1] - p[0][1]) - (p[2][0] - p[0][0]) * (p[1][1] - p[0][1]);
      if (std::abs(area) < 1e-12) continue;
      const int x0 = std::max(0, int(std::floor(std::min({p[0][0], p[1][0], p[2][0]}) - 0.5)));
      const int x1 = std::min(int(r) - 1, int(std::ceil(std::max({p[0][0], p[1][0], p[2][0]}) - 0.5)));
      const int y0 = std::max(0, int(std::floor(std::min({p[0][1], p[1][1], p[2][1]}) - 0.5)));
      const int y1 = std::min(int(r) - 1, int(std::ceil(std::max({p[0][1], p[1][1], p[2][1]}) - 0.5)));
      for (int y = y0; y <= y1; ++y) {
        for (int x = x0; x <= x1; ++x) {
          const double cx = x + 0.5, cy = y + 0.5;
          double w[3];
          for (int e = 0; e < 3; ++e) {
            const auto& a = p[(e + 1) % 3];
            const auto& b = p[(e + 2) % 3];
            w[e] = ((b[0] - a[0]) * (cy - a[1]) - (b[1] - a[1]) * (cx - a[0])) / area;
          }
          if (w[0] < -1e-9 || w[1] < -1e-9 || w[2] < -1e-9) continue;
          // Depth: towards the side's viewer (+z for the front, −z for the back).
          double z = 0.0;
          for (int c = 0; c < 3; ++c) z += w[c] * vertices[3 * t[c] + 2];
          if (side == 1) z = -z;
          const size_t pix = size_t(y) * r + size_t(x);
          float& d = depth[size_t(side) * r * r + pix];
          if (z <= d) continue;
          d = float(z);
          img.mask[size_t(side) * r * r + pix] = 1;
          for (int ch = 0; ch < 3; ++ch) {
            double v = 0.0;
            for (int c = 0; c < 3; ++c) v += w[c] * values[3 * t[c] + size_t(ch)];
            img.data[(size_t(side) * 3 + size_t(ch)) * r * r + pix] = float(v);
          }
        }
      }
    }
  }
  // Triangles seen edge-on near the silhouette may cover no pixel centre: a vertex whose
  // own pixel is still uncovered writes its value there (averaged when several do).
  std::vector<float> splat_count(2 * size_t(r) * r, 0.0f);
  for (size_t v = 0; v < nv; ++v) {
    const size_t side = map.side[v];
    const int x = std::clamp(int(map.pixel[2 * v]), 0, int(r) - 1);
    const int y = std::clamp(int(map.pixel[2 * v + 1]), 0, int(r) - 1);
    const size_t pix = size_t(y) * r + size_t(x);
    float& n = splat_count[side * r * r + pix];
    if (img.mask[side * r * r + pix] && n == 0.0f) continue;  // covered by a triangle
    img.mask[side * r * r + pix] = 1;
    for (int ch = 0; ch < 3; ++ch) {
      float& d = img.data[(side * 3 + size_t(ch)) * r * r + pix];
      d = (d * n + values[3 * v + size_t(ch)]) / (n + 1.0f);
    }
    n += 1.0f;
  }
  return img;
}

std::vector<uint8_t> coverage_mask(const PixelMap& map, std::span<const float> vertices,
                                   std::span<const uint32_t> triangles) {
  return encode_pixels(map, vertices, triangles, std::vector<float>(vertices.size(), 0.0f)).mask;
}

std::vector<float> decode_pixels(const PixelMap& map, const PixelImage& img) {
  const uint32_t r = img.resolution;
  std::vector<float> out(map.side.size() * 3, 0.0f);
  for (size_t v = 0; v < map.side.size(); ++v) {
    const int side = map.side[v];
    const double fx = map.pixel[2 * v] - 0.5, fy = map.pixel[2 * v + 1] - 0.5;
    const int x0 = int(std::floor(fx)), y0 = int(std::floor(fy));
    const double tx = fx - x0, ty = fy - y0;
    double acc[3] = {0, 0, 0}, total = 0.0;
    for (int dy = 0; dy < 2; ++dy) {
      for (int dx = 0; dx < 2; ++dx) {
        const int x = std::clamp(x0 + dx, 0, int(r) - 1), y = std::clamp(y0 + dy, 0, int(r) - 1);
        const size_t pix = size_t(y) * r + size_t(x);
        if (!img.mask[size_t(side) * r * r + pix]) continue;
        const double w = (dx ? tx : 1 - tx) * (dy ? ty : 1 - ty) + 1e-12;
        for (int ch = 0; ch < 3; ++ch) acc[ch] += w * img.data[(size_t(side) * 3 + size_t(ch)) * r * r + pix];
        total += w;
      }
    }
    for (int ch = 0; ch < 3; ++ch) out[3 * v + size_t(ch)] = total > 0 ? float(acc[ch] / total) : 0.0f;
  }
  return out;
}

std::vector<uint8_t> render_pixel_preview(const PixelImage& img, float range, uint32_t zoom,
                                          uint32_t* width, uint32_t* height, std::string_view units) {
  const uint32_t r = img.resolution;
  zoom = std::max(zoom, 1u);
  if (range <= 0) {
    for (size_t i = 0; i < img.data.size(); ++i) range = std::max(range, std::abs(img.data[i]));
    if (range <= 0) range = 1;
  }
  // One value → byte mapping for the images and the colour bars alike.
  auto to_byte = [&](float v) { return uint8_t(std::clamp(127.5f + 127.5f * v / range, 0.0f, 255.0f)); };

  // Legend layout, in pixels: text at scale s grows with the image so labels stay legible;
  // each channel's bar gets a third of the width, less room for its end labels.
  const uint32_t gap = 4, image_w = (2 * r + gap) * zoom, image_h = r * zoom;
  const int s = std::clamp(int(image_w / 350), 1, 4);
  const std::string lo = tick_label(-range), hi = tick_label(range);
  const int pad = std::max(io::text_width(lo, s), io::text_width(hi, s)) / 2 + 8 * s;
  const uint32_t column = std::max(image_w / 3, uint32_t(2 * pad + 40 * s));
  const uint32_t w = std::max(image_w, 3 * column);
  const int text_h = io::kGlyphHeight * s, space = 3 * s, bar_h = 8 * s, tick_h = 3 * s;
  const int y_sides = int(image_h) + space;
  const int y_label = y_sides + text_h + 2 * space;
  const int y_bar = y_label + text_h + 2 * s;
  const int y_ticks = y_bar + bar_h;
  const int y_values = y_ticks + tick_h + s;
  const uint32_t h = uint32_t(y_values + text_h + space);

  std::vector<uint8_t> rgb(size_t(w) * h * 3, 255);
  for (uint32_t side = 0; side < 2; ++side) {
    for (uint32_t y = 0; y < r; ++y) {
      for (uint32_t x = 0; x < r; ++x) {
        const size_t pix = size_t(y) * r + x;
        if (!img.mask[side * r * r + pix]) continue;
        uint8_t c[3];
        for (int ch = 0; ch < 3; ++ch) c[ch] = to_byte(img.data[(side * 3 + uint32_t(ch)) * r * r + pix]);
        for (uint32_t zy = 0; zy < zoom; ++zy) {
          for (uint32_t zx = 0; zx < zoom; ++zx) {
            const size_t o = (size_t(y * zoom + zy) * w + (side * (r + gap) + x) * zoom + zx) * 3;
            rgb[o] = c[0], rgb[o + 1] = c[1], rgb[o + 2] = c[2];
          }
        }
      }
    }
  }

  const std::array<uint8_t, 3> ink = {40, 40, 40};
  auto fill = [&](int x0, int y0, int x1, int y1, std::array<uint8_t, 3> c) {  // [x0, x1) × [y0, y1)
    for (int y = std::max(y0, 0); y < std::min(y1, int(h)); ++y) {
      for (int x = std::max(x0, 0); x < std::min(x1, int(w)); ++x) {
        const size_t o = (size_t(y) * w + size_t(x)) * 3;
        rgb[o] = c[0], rgb[o + 1] = c[1], rgb[o + 2] = c[2];
      }
    }
  };
  auto centred = [&](int cx, int y, std::string_view text) {
    io::draw_text(rgb, w, h, cx - io::text_width(text, s) / 2, y, text, ink, s);
  };
  const char* const side_names[2] = {"front", "back"};
  for (uint32_t side = 0; side < 2; ++side) {
    centred(int((side * (r + gap) + r / 2) * zoom), y_sides, side_names[side]);
  }
  const char* const channel_names[3] = {"x", "y", "z"};
  for (int ch = 0; ch < 3; ++ch) {
    const int x0 = ch * int(column) + pad, x1 = (ch + 1) * int(column) - pad;
    std::string label = channel_names[ch];
    if (!units.empty()) label += " (" + std::string(units) + ")";
    centred((x0 + x1) / 2, y_label, label);
    // The colours channel `ch` alone takes, the other two at 0, framed in ink.
    fill(x0 - 1, y_bar - 1, x1 + 1, y_bar + bar_h + 1, ink);
    for (int x = x0; x < x1; ++x) {
      const float v = range * (2.0f * (float(x - x0) + 0.5f) / float(x1 - x0) - 1.0f);
      std::array<uint8_t, 3> c = {to_byte(0), to_byte(0), to_byte(0)};
      c[size_t(ch)] = to_byte(v);
      fill(x, y_bar, x + 1, y_bar + bar_h, c);
    }
    const int tick_w = std::max(1, s / 2);
    const int at[3] = {x0, (x0 + x1) / 2, x1 - 1};
    const std::string values[3] = {lo, "0", hi};
    for (int t = 0; t < 3; ++t) {
      fill(at[t] - tick_w / 2, y_ticks, at[t] - tick_w / 2 + tick_w, y_ticks + tick_h, ink);
      centred(at[t], y_values, values[t]);
    }
  }
  *width = w;
  *height = h;
  return rgb;
}

void write_pixel_preview(const std::filesystem::path& path, const PixelImage& img, float range,
                         uint32_t zoom, std::string_view units) {
  uint32_t w = 0, h = 0;
  const std::vector<uint8_t> rgb = render_pixel_preview(img, range, zoom, &w, &h, units);
  io::write_png(path, w, h, rgb);
}

}  // namespace kdsm::cloth
