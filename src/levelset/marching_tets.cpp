// Marching tetrahedra (marching_tets.h).
#include "levelset/marching_tets.h"

#include <algorithm>
#include <array>
#include <unordered_map>

namespace kdsm::levelset {
namespace {

class Mesher {
 public:
  Mesher(const Grid3& grid, double clamp) : g_(grid), clamp_(clamp) {}

  Surface run() {
    Surface s;
    // Cube corners c0..c7 (bit 0: +x, bit 1: +y, bit 2: +z); six tets around c0–c7.
    static const int kTets[6][4] = {{0, 1, 3, 7}, {0, 3, 2, 7}, {0, 2, 6, 7},
                                    {0, 6, 4, 7}, {0, 4, 5, 7}, {0, 5, 1, 7}};
    for (int k = 0; k + 1 < g_.dims.z(); ++k) {
      for (int j = 0; j + 1 < g_.dims.y(); ++j) {
        for (int i = 0; i + 1 < g_.dims.x(); ++i) {
          size_t corner[8];
          for (int c = 0; c < 8; ++c) corner[c] = g_.index(i + (c & 1), j + ((c >> 1) & 1), k + ((c >> 2) & 1));
          for (const auto& t : kTets) tet(corner[t[0]], corner[t[1]], corner[t[2]], corner[t[3]], s);
        }
      }
    }
    return s;
  }

 private:
  // No node exactly on the surface: zero counts as positive, nudged off it for the
  // interpolation, so no triangle collapses.
  double value(size_t id) const {
    const double v = g_.values[id];
    return v == 0.0 ? 1e-12 : v;
  }
  std::array<int64_t, 3> ijk(size_t id) const {
    const int64_t nx = g_.dims.x(), ny = g_.dims.y();
    return {int64_t(id) % nx, int64_t(id) / nx % ny, int64_t(id) / (nx * ny)};
  }
  Eigen::Vector3d position(size_t id) const {
    const auto p = ijk(id);
    return g_.node(int(p[0]), int(p[1]), int(p[2]));
  }
  // Orientation of four grid nodes, exact (integer grid coordinates).
  int64_t orientation(size_t a, size_t b, size_t c, size_t d) const {
    const auto pa = ijk(a), pb = ijk(b), pc = ijk(c), pd = ijk(d);
    int64_t u[3], v[3], w[3];
    for (int i = 0; i < 3; ++i) {
      u[i] = pb[size_t(i)] - pa[size_t(i)];
      v[i] = pc[size_t(i)] - pa[size_t(i)];
      w[i] = pd[size_t(i)] - pa[size_t(i)];
    }
    return u[0] * (v[1] * w[2] - v[2] * w[1]) - u[1] * (v[0] * w[2] - v[2] * w[0]) +
           u[2] * (v[0] * w[1] - v[1] * w[0]);
  }
  uint32_t edge_vertex(size_t a, size_t b, Surface& s) {
    if (a > b) std::swap(a, b);
    const uint64_t key = uint64_t(a) * g_.values.size() + b;
    auto [it, inserted] = edges_.try_emplace(key, uint32_t(s.vertices.size() / 3));
    if (inserted) {
      const double va = value(a), vb = value(b);
      const double t = std::clamp(va / (va - vb), clamp_, 1.0 - clamp_);
      const Eigen::Vector3d p = position(a) + t * (position(b) - position(a));
      for (int c = 0; c < 3; ++c) s.vertices.push_back(float(p[c]));
    }
    return it->second;
  }
  // For a positively oriented (a, b, c, d):
  //   a alone negative:  (ab, ac, ad) faces away from a;
  //   a, b negative:     (ac, ad, bd) and (ac, bd, bc) face away from a and b.
  void tet(size_t v0, size_t v1, size_t v2, size_t v3, Surface& s) {
    const size_t v[4] = {v0, v1, v2, v3};
    size_t in[4], out[4];
    int n_in = 0, n_out = 0;
    for (size_t x : v) (value(x) < 0 ? in[n_in++] : out[n_out++]) = x;
    if (n_in == 0 || n_out == 0) return;
    if (n_in == 1 || n_out == 1) {
      const bool lone_inside = n_in == 1;
      size_t rest[3];
      for (int i = 0; i < 3; ++i) rest[i] = lone_inside ? out[i] : in[i];
      const size_t a = lone_inside ? in[0] : out[0];
      if (orientation(a, rest[0], rest[1], rest[2]) < 0) std::swap(rest[1], rest[2]);
      const uint32_t ab = edge_vertex(a, rest[0], s), ac = edge_vertex(a, rest[1], s),
                     ad = edge_vertex(a, rest[2], s);
      if (lone_inside) {
        s.triangles.insert(s.triangles.end(), {ab, ac, ad});
      } else {
        s.triangles.insert(s.triangles.end(), {ab, ad, ac});
      }
      return;
    }
    if (orientation(in[0], in[1], out[0], out[1]) < 0) std::swap(out[0], out[1]);
    const uint32_t ac = edge_vertex(in[0], out[0], s), ad = edge_vertex(in[0], out[1], s);
    const uint32_t bd = edge_vertex(in[1], out[1], s), bc = edge_vertex(in[1], out[0], s);
    s.triangles.insert(s.triangles.end(), {ac, ad, bd, ac, bd, bc});
  }

  const Grid3& g_;
  double clamp_;
  std::unordered_map<uint64_t, uint32_t> edges_;
};

}  // namespace

Surface marching_tets(const Grid3& grid, double edge_clamp) { return Mesher(grid, edge_clamp).run(); }

}  // namespace kdsm::levelset
