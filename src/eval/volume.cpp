#include "eval/volume.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <string>

#include "mesh/topology.h"

namespace kdsm::eval {

namespace {

std::vector<std::vector<uint32_t>> loops_of(std::span<const uint32_t> triangles) {
  const size_t nv = triangles.empty() ? 0 : size_t(*std::max_element(triangles.begin(), triangles.end())) + 1;
  return mesh::Topology(triangles, nv, "eval", "the cloth").boundary_loops();
}

}  // namespace

CappedVolume::CappedVolume(std::span<const uint32_t> triangles)
    : triangles_(triangles.begin(), triangles.end()), loops_(loops_of(triangles)) {}

double CappedVolume::operator()(std::span<const float> x) const {
  auto p = [&](uint32_t i) { return std::array<double, 3>{x[3 * size_t(i)], x[3 * size_t(i) + 1], x[3 * size_t(i) + 2]}; };
  auto det = [](const std::array<double, 3>& a, const std::array<double, 3>& b, const std::array<double, 3>& c) {
    return a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) + a[2] * (b[0] * c[1] - b[1] * c[0]);
  };
  double v = 0;
  for (size_t f = 0; f + 2 < triangles_.size(); f += 3) v += det(p(triangles_[f]), p(triangles_[f + 1]), p(triangles_[f + 2]));
  for (const std::vector<uint32_t>& loop : loops_) {
    std::array<double, 3> c{0, 0, 0};
    for (uint32_t i : loop) {
      for (int a = 0; a < 3; ++a) c[size_t(a)] += p(i)[size_t(a)] / double(loop.size());
    }
    // The loop runs the way its triangles do; the cap closes the surface going back.
    for (size_t k = 0; k < loop.size(); ++k) v += det(p(loop[(k + 1) % loop.size()]), p(loop[k]), c);
  }
  return std::abs(v) / 6.0;
}

}  // namespace kdsm::eval
