#include "embed/morph_laplacian.h"

#include <algorithm>
#include <cmath>

#include "mesh/topology.h"

namespace kdsm::embed {
namespace {

// The system's pattern: each vertex's neighbours, ascending, with zero weights.
kernels::PoissonJacobiSystem pattern(const mesh::Topology& topology) {
  const size_t nv = topology.num_vertices();
  kernels::PoissonJacobiSystem s;
  s.offsets.assign(nv + 1, 0);
  const std::vector<std::vector<uint32_t>> ring = topology.neighbours();
  for (size_t v = 0; v < nv; ++v) {
    s.offsets[v + 1] = s.offsets[v] + uint32_t(ring[v].size());
    s.neighbours.insert(s.neighbours.end(), ring[v].begin(), ring[v].end());
  }
  s.weights.assign(s.neighbours.size(), 0.0f);
  s.fixed.assign(nv, 0);
  return s;
}

}  // namespace

kernels::PoissonJacobiSystem uniform_laplacian(std::span<const uint32_t> triangles, size_t num_vertices) {
  kernels::PoissonJacobiSystem s = pattern(mesh::Topology(triangles, num_vertices, "morph", "the cloth"));
  std::fill(s.weights.begin(), s.weights.end(), 1.0f);
  return s;
}

kernels::PoissonJacobiSystem cotangent_laplacian(std::span<const float> v, std::span<const uint32_t> triangles,
                                                 float floor) {
  const mesh::Topology topology(triangles, v.size() / 3, "morph", "the cloth");
  kernels::PoissonJacobiSystem s = pattern(topology);
  auto entry = [&](uint32_t a, uint32_t b) {
    const auto first = s.neighbours.begin() + s.offsets[a], last = s.neighbours.begin() + s.offsets[a + 1];
    return size_t(std::lower_bound(first, last, b) - s.neighbours.begin());
  };
  // Σ ½ cot of the angle opposite the edge in each of its triangles (a sum of two: its
  // order does not change it).
  for (const mesh::Edge& e : topology.edges()) {
    for (const uint32_t o : e.opposite) {
      if (o == mesh::kNone) continue;
      double e1[3], e2[3];
      for (int k = 0; k < 3; ++k) {
        e1[k] = double(v[3 * size_t(e.a) + size_t(k)]) - v[3 * size_t(o) + size_t(k)];
        e2[k] = double(v[3 * size_t(e.b) + size_t(k)]) - v[3 * size_t(o) + size_t(k)];
      }
      const double dot = e1[0] * e2[0] + e1[1] * e2[1] + e1[2] * e2[2];
      const double cx = e1[1] * e2[2] - e1[2] * e2[1], cy = e1[2] * e2[0] - e1[0] * e2[2],
                   cz = e1[0] * e2[1] - e1[1] * e2[0];
      const double cross = std::sqrt(cx * cx + cy * cy + cz * cz);
      const float half_cot = cross > 0 ? float(0.5 * dot / cross) : 0.0f;
      s.weights[entry(e.a, e.b)] += half_cot;
      s.weights[entry(e.b, e.a)] += half_cot;
    }
  }
  for (float& w : s.weights) w = std::max(w, floor);
  return s;
}

}  // namespace kdsm::embed
