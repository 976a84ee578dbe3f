#include "cloth/pixel_image.h"

#include <algorithm>
#include <cmath>

#include "error.h"
#include "io/png.h"

namespace kdsm::cloth {
namespace {

// A vertex's pixel position on either side: the back image mirrors the front in x.
std::array<double, 2> on_side(const PixelMap& map, size_t v, int side) {
  double col = map.pixel[2 * v];
  if (map.side[v] != side) col = double(map.resolution) - col;
  return {col, map.pixel[2 * v + 1]};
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

void write_pixel_preview(const std::filesystem::path& path, const PixelImage& img, float range,
                         uint32_t zoom) {
  const uint32_t r = img.resolution;
  if (range <= 0) {
    for (size_t i = 0; i < img.data.size(); ++i) range = std::max(range, std::abs(img.data[i]));
    if (range <= 0) range = 1;
  }
  const uint32_t gap = 4, w = (2 * r + gap) * zoom, h = r * zoom;
  std::vector<uint8_t> rgb(size_t(w) * h * 3, 255);
  for (uint32_t side = 0; side < 2; ++side) {
    for (uint32_t y = 0; y < r; ++y) {
      for (uint32_t x = 0; x < r; ++x) {
        const size_t pix = size_t(y) * r + x;
        if (!img.mask[side * r * r + pix]) continue;
        uint8_t c[3];
        for (int ch = 0; ch < 3; ++ch) {
          const float v = img.data[(side * 3 + uint32_t(ch)) * r * r + pix] / range;
          c[ch] = uint8_t(std::clamp(127.5f + 127.5f * v, 0.0f, 255.0f));
        }
        for (uint32_t zy = 0; zy < zoom; ++zy) {
          for (uint32_t zx = 0; zx < zoom; ++zx) {
            const size_t o = (size_t(y * zoom + zy) * w + (side * (r + gap) + x) * zoom + zx) * 3;
            rgb[o] = c[0], rgb[o + 1] = c[1], rgb[o + 2] = c[2];
          }
        }
      }
    }
  }
  io::write_png(path, w, h, rgb);
}

}  // namespace kdsm::cloth
