#include "cloth/pixel_map.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

namespace kdsm::cloth {

PixelMap make_pixel_map(std::span<const float> vertices, std::span<const uint32_t> triangles,
                        uint32_t resolution, float padding) {
  const size_t nv = vertices.size() / 3;
  auto at = [&](uint32_t v) { return Eigen::Map<const Eigen::Vector3f>(&vertices[3 * size_t(v)]).cast<double>(); };
  std::vector<Eigen::Vector3d> normal(nv, Eigen::Vector3d::Zero());
  for (size_t f = 0; f + 2 < triangles.size(); f += 3) {
    const Eigen::Vector3d n = (at(triangles[f + 1]) - at(triangles[f])).cross(at(triangles[f + 2]) - at(triangles[f]));
    for (int c = 0; c < 3; ++c) normal[triangles[f + size_t(c)]] += n;  // area-weighted
  }
  double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
  for (size_t v = 0; v < nv; ++v) {
    x0 = std::min(x0, double(vertices[3 * v]));
    x1 = std::max(x1, double(vertices[3 * v]));
    y0 = std::min(y0, double(vertices[3 * v + 1]));
    y1 = std::max(y1, double(vertices[3 * v + 1]));
  }
  const double usable = double(resolution) - 2.0 * padding;
  const double scale = usable / std::max(x1 - x0, y1 - y0);
  const double off_x = padding + 0.5 * (usable - (x1 - x0) * scale);
  const double off_y = padding + 0.5 * (usable - (y1 - y0) * scale);
  PixelMap map;
  map.resolution = resolution;
  map.side.resize(nv);
  map.pixel.resize(2 * nv);
  for (size_t v = 0; v < nv; ++v) {
    map.side[v] = normal[v].z() >= 0 ? 0 : 1;
    double col = off_x + (vertices[3 * v] - x0) * scale;
    if (map.side[v] == 1) col = double(resolution) - col;  // the back, seen from behind
    map.pixel[2 * v] = float(col);
    map.pixel[2 * v + 1] = float(off_y + (y1 - vertices[3 * v + 1]) * scale);
  }
  return map;
}

std::vector<float> atlas_uv(const PixelMap& map) {
  std::vector<float> uv(map.pixel.size());
  const float r = float(map.resolution);
  for (size_t v = 0; v < map.side.size(); ++v) {
    uv[2 * v] = (float(map.side[v]) + map.pixel[2 * v] / r) * 0.5f;
    uv[2 * v + 1] = 1.0f - map.pixel[2 * v + 1] / r;
  }
  return uv;
}

}  // namespace kdsm::cloth
