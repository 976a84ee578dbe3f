// Red/green BCC tetrahedralization (red_green.h).
#include "tetmesh/red_green.h"

#include <algorithm>
#include <cmath>
#include <unordered_map>

#include "base/error.h"

namespace kdsm::tetmesh {
namespace {

using Point = std::array<int64_t, 3>;  // lattice coordinates in units of fine_cube / 4

struct RedTet {
  std::array<uint32_t, 4> v;
  int level;
  int64_t first_child = -1;  // index of the first of 8 children, -1 for a leaf
};

constexpr int kEdges[6][2] = {{0, 1}, {0, 2}, {0, 3}, {1, 2}, {1, 3}, {2, 3}};

class Builder {
 public:
  Builder(const RedGreenConfig& config, const levelset::LevelSet& ls) : config_(config), ls_(ls) {
    // Lattice unit: a quarter of the finest cube, so even the midpoints of finest-level
    // edges (looked up, never created) are exact lattice points.
    unit_ = config.fine_cube / 4;
    coarse_ = int64_t(4) << config.levels;  // coarse cube in lattice units
    origin_ = (ls.region_min.array() - config.fine_cube * (1 << config.levels)).matrix();
  }

  TetMesh run(RedGreenStats* stats);

 private:
  uint32_t vertex(const Point& p) {
    const uint64_t key = (uint64_t(p[0]) << 42) | (uint64_t(p[1]) << 21) | uint64_t(p[2]);
    auto [it, inserted] = ids_.try_emplace(key, uint32_t(points_.size()));
    if (inserted) {
      points_.push_back(p);
      phi_.push_back(ls_.thickened(position(p)));
    }
    return it->second;
  }
  // The vertex at p if it exists, else UINT32_MAX.
  uint32_t find(const Point& p) const {
    const uint64_t key = (uint64_t(p[0]) << 42) | (uint64_t(p[1]) << 21) | uint64_t(p[2]);
    const auto it = ids_.find(key);
    return it == ids_.end() ? UINT32_MAX : it->second;
  }
  Eigen::Vector3d position(const Point& p) const {
    return origin_ + unit_ * Eigen::Vector3d(double(p[0]), double(p[1]), double(p[2]));
  }
  Point midpoint_of(uint32_t a, uint32_t b) const {
    const Point& p = points_[a];
    const Point& q = points_[b];
    return {(p[0] + q[0]) / 2, (p[1] + q[1]) / 2, (p[2] + q[2]) / 2};
  }
  int64_t det(uint32_t a, uint32_t b, uint32_t c, uint32_t d) const {
    const Point &p = points_[a], &q = points_[b], &r = points_[c], &s = points_[d];
    const int64_t u[3] = {q[0] - p[0], q[1] - p[1], q[2] - p[2]};
    const int64_t v[3] = {r[0] - p[0], r[1] - p[1], r[2] - p[2]};
    const int64_t w[3] = {s[0] - p[0], s[1] - p[1], s[2] - p[2]};
    return u[0] * (v[1] * w[2] - v[2] * w[1]) - u[1] * (v[0] * w[2] - v[2] * w[0]) +
           u[2] * (v[0] * w[1] - v[1] * w[0]);
  }
  std::array<uint32_t, 4> oriented(uint32_t a, uint32_t b, uint32_t c, uint32_t d) const {
    return det(a, b, c, d) > 0 ? std::array<uint32_t, 4>{a, b, c, d}
                               : std::array<uint32_t, 4>{a, b, d, c};
  }

  // Whether tet t meets the refinement band, judged from φ_t at its corners and centroid,
  // widened by a quarter of its longest edge (φ is 1-Lipschitz; the full bound would
  // refine everything within a circumradius of the band and leave no coarse interior).
  bool meets_band(const RedTet& t) const {
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (uint32_t v : t.v) c += position(points_[v]) / 4.0;
    double edge = 0.0;
    for (const auto& e : kEdges) {
      edge = std::max(edge, (position(points_[t.v[size_t(e[0])]]) - position(points_[t.v[size_t(e[1])]])).norm());
    }
    const Eigen::Vector3d lo = ls_.region_min.array() - edge, hi = ls_.region_max.array() + edge;
    if ((c.array() < lo.array()).any() || (c.array() > hi.array()).any()) return false;
    double low = ls_.thickened(c), high = low;
    for (uint32_t v : t.v) {
      low = std::min(low, phi_[v]);
      high = std::max(high, phi_[v]);
    }
    const double slack = 0.25 * edge;
    // Band in φ_t: −δ − band_inside < φ_t < keep_band.
    return low - slack < config_.keep_band && high + slack > -ls_.thickness - config_.band_inside;
  }

  void refine(size_t index);
  // Split-edge mask of a leaf (bit e for kEdges[e]), or -1 when a split edge is split again.
  int split_pattern(const RedTet& t) const;
  static bool green_pattern(int mask, int* face);
  void emit(const RedTet& t, TetMesh& mesh, RedGreenStats& stats);

  const RedGreenConfig& config_;
  const levelset::LevelSet& ls_;
  double unit_;
  int64_t coarse_;
  Eigen::Vector3d origin_;
  std::vector<Point> points_;
  std::vector<double> phi_;  // φ_t at each lattice vertex
  std::unordered_map<uint64_t, uint32_t> ids_;
  std::vector<RedTet> tets_;
};

void Builder::refine(size_t index) {
  const RedTet t = tets_[index];
  uint32_t m[6];
  for (int e = 0; e < 6; ++e) m[e] = vertex(midpoint_of(t.v[size_t(kEdges[e][0])], t.v[size_t(kEdges[e][1])]));
  const uint32_t a = t.v[0], b = t.v[1], c = t.v[2], d = t.v[3];
  const uint32_t ab = m[0], ac = m[1], ad = m[2], bc = m[3], bd = m[4], cd = m[5];
  const int level = t.level + 1;
  std::vector<std::array<uint32_t, 4>> kids = {
      oriented(a, ab, ac, ad), oriented(b, ab, bc, bd), oriented(c, ac, bc, cd), oriented(d, ad, bd, cd)};
  // The octahedron ab ac ad bc bd cd around its shortest diagonal.
  const std::array<std::array<uint32_t, 2>, 3> diagonals = {{{ab, cd}, {ac, bd}, {ad, bc}}};
  auto length2 = [&](const std::array<uint32_t, 2>& e) {
    int64_t s = 0;
    for (int i = 0; i < 3; ++i) {
      const int64_t dd = points_[e[0]][size_t(i)] - points_[e[1]][size_t(i)];
      s += dd * dd;
    }
    return s;
  };
  size_t best = 0;
  for (size_t i = 1; i < 3; ++i) {
    if (length2(diagonals[i]) < length2(diagonals[best])) best = i;
  }
  const uint32_t p = diagonals[best][0], q = diagonals[best][1];
  // The four other octahedron vertices form a ring around p–q.
  std::vector<uint32_t> ring;
  for (uint32_t x : {ab, ac, ad, bc, bd, cd}) {
    if (x != p && x != q) ring.push_back(x);
  }
  // Order the ring: consecutive ring vertices share an original face (are joined by an
  // edge of the octahedron, i.e. are not opposite).
  auto opposite = [&](uint32_t x) {
    for (const auto& dgn : diagonals) {
      if (dgn[0] == x) return dgn[1];
      if (dgn[1] == x) return dgn[0];
    }
    return x;
  };
  const uint32_t r0 = ring[0], r2 = opposite(r0);
  uint32_t r1 = UINT32_MAX, r3 = UINT32_MAX;
  for (uint32_t x : ring) {
    if (x == r0 || x == r2) continue;
    (r1 == UINT32_MAX ? r1 : r3) = x;
  }
  for (const auto& [x, y] : {std::pair{r0, r1}, std::pair{r1, r2}, std::pair{r2, r3}, std::pair{r3, r0}}) {
    kids.push_back(oriented(p, q, x, y));
  }
  tets_[index].first_child = int64_t(tets_.size());
  for (const auto& k : kids) tets_.push_back({k, level, -1});
}

int Builder::split_pattern(const RedTet& t) const {
  int mask = 0;
  for (int e = 0; e < 6; ++e) {
    const uint32_t a = t.v[size_t(kEdges[e][0])], b = t.v[size_t(kEdges[e][1])];
    const uint32_t m = find(midpoint_of(a, b));
    if (m == UINT32_MAX) continue;
    mask |= 1 << e;
    // A split half means a neighbour two levels finer: not a green pattern.
    if (find(midpoint_of(a, m)) != UINT32_MAX || find(midpoint_of(m, b)) != UINT32_MAX) return -1;
  }
  return mask;
}

// Faces as edge masks: face opposite vertex 3 (0,1,2) = edges 01 02 12, etc.
constexpr int kFaceMasks[4] = {(1 << 3) | (1 << 4) | (1 << 5),   // opposite 0: 12 13 23
                               (1 << 1) | (1 << 2) | (1 << 5),   // opposite 1: 02 03 23
                               (1 << 0) | (1 << 2) | (1 << 4),   // opposite 2: 01 03 13
                               (1 << 0) | (1 << 1) | (1 << 3)};  // opposite 3: 01 02 12

bool Builder::green_pattern(int mask, int* face) {
  if (mask == 0 || (mask & (mask - 1)) == 0) return true;  // none or one edge
  for (int f = 0; f < 4; ++f) {
    if (mask == kFaceMasks[f]) {
      *face = f;
      return true;
    }
  }
  return false;
}

void Builder::emit(const RedTet& t, TetMesh& mesh, RedGreenStats& stats) {
  const int mask = split_pattern(t);
  int face = -1;
  std::vector<std::array<uint32_t, 4>> out;
  bool green = false;
  if (mask == 0) {
    out.push_back(t.v);
  } else if ((mask & (mask - 1)) == 0) {
    const int e = __builtin_ctz(unsigned(mask));
    const uint32_t a = t.v[size_t(kEdges[e][0])], b = t.v[size_t(kEdges[e][1])];
    uint32_t others[2], n = 0;
    for (uint32_t v : t.v) {
      if (v != a && v != b) others[n++] = v;
    }
    const uint32_t m = find(midpoint_of(a, b));
    out.push_back(oriented(a, m, others[0], others[1]));
    out.push_back(oriented(m, b, others[0], others[1]));
    green = true;
    ++stats.green_one_edge;
  } else {
    green_pattern(mask, &face);
    const uint32_t d = t.v[size_t(face)];
    uint32_t f[3], n = 0;
    for (int i = 0; i < 4; ++i) {
      if (i != face) f[n++] = t.v[size_t(i)];
    }
    const uint32_t m01 = find(midpoint_of(f[0], f[1])), m12 = find(midpoint_of(f[1], f[2])),
                   m20 = find(midpoint_of(f[2], f[0]));
    out.push_back(oriented(d, f[0], m01, m20));
    out.push_back(oriented(d, f[1], m12, m01));
    out.push_back(oriented(d, f[2], m20, m12));
    out.push_back(oriented(d, m01, m12, m20));
    green = true;
    ++stats.green_one_face;
  }
  for (const auto& k : out) {
    double min_phi = INFINITY;
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (uint32_t v : k) {
      min_phi = std::min(min_phi, phi_[v]);
      c += position(points_[v]) / 4.0;
    }
    if (!(min_phi < config_.keep_band)) continue;
    if ((c.array() < ls_.region_min.array()).any() || (c.array() > ls_.region_max.array()).any()) continue;
    for (uint32_t v : k) mesh.tets.push_back(v);
    mesh.levels.push_back(uint8_t(t.level));
    mesh.green.push_back(green ? 1 : 0);
  }
}

TetMesh Builder::run(RedGreenStats* stats_out) {
  RedGreenStats stats;
  // Level 0: for every face shared by two coarse cubes, the four tets around the long edge
  // joining the cube centres, one per edge of the face.
  const double coarse_m = config_.fine_cube * (1 << config_.levels);
  const Eigen::Vector3d extent = ls_.region_max - origin_;
  const Eigen::Vector3i cubes = (extent / coarse_m).array().ceil().cast<int>() + 1;
  if (int64_t(cubes.maxCoeff()) * coarse_ >= (int64_t(1) << 20)) {
    throw Error("tetmesh", ErrorKind::kUsage, "region too large for the lattice at this cube size");
  }
  const int64_t h = coarse_ / 2;
  for (int k = 0; k < cubes.z(); ++k) {
    for (int j = 0; j < cubes.y(); ++j) {
      for (int i = 0; i < cubes.x(); ++i) {
        const Point c1 = {i * coarse_ + h, j * coarse_ + h, k * coarse_ + h};
        for (int axis = 0; axis < 3; ++axis) {
          Eigen::Vector3i next(i, j, k);
          next[axis] += 1;
          if (next[axis] >= cubes[axis]) continue;
          Point c2 = c1;
          c2[size_t(axis)] += coarse_;
          // The shared face lies at c1 + h along `axis`; its corners span the other axes.
          const int u = (axis + 1) % 3, w = (axis + 2) % 3;
          Point corner[4];
          const int du[4] = {-1, 1, 1, -1}, dw[4] = {-1, -1, 1, 1};
          for (int q = 0; q < 4; ++q) {
            corner[q] = c1;
            corner[q][size_t(axis)] += h;
            corner[q][size_t(u)] += du[q] * h;
            corner[q][size_t(w)] += dw[q] * h;
          }
          for (int q = 0; q < 4; ++q) {
            const uint32_t a = vertex(c1), b = vertex(c2), p = vertex(corner[q]), r = vertex(corner[(q + 1) % 4]);
            tets_.push_back({oriented(a, b, p, r), 0, -1});
          }
        }
      }
    }
  }
  // Band refinement, level by level.
  for (int level = 0; level < config_.levels; ++level) {
    const size_t n = tets_.size();
    for (size_t t = 0; t < n; ++t) {
      if (tets_[t].level == level && tets_[t].first_child < 0 && meets_band(tets_[t])) {
        refine(t);
        ++stats.red_refined;
      }
    }
  }
  // Closure: red-refine leaves whose split pattern is not green, until none is left.
  for (bool changed = true; changed;) {
    changed = false;
    const size_t n = tets_.size();
    for (size_t t = 0; t < n; ++t) {
      if (tets_[t].first_child >= 0) continue;
      int face = -1;
      const int mask = split_pattern(tets_[t]);
      if (mask < 0 || !green_pattern(mask, &face)) {
        if (tets_[t].level >= config_.levels) {
          throw Error("tetmesh", ErrorKind::kInternal, "closure reached below the finest level");
        }
        refine(t);
        ++stats.red_refined;
        ++stats.closure_refined;
        changed = true;
      }
    }
  }
  TetMesh mesh;
  for (const RedTet& t : tets_) {
    if (t.first_child < 0) emit(t, mesh, stats);
  }
  // Drop unused lattice vertices, keeping creation order (deterministic).
  std::vector<uint32_t> remap(points_.size(), UINT32_MAX);
  for (uint32_t v : mesh.tets) remap[v] = 0;
  uint32_t next = 0;
  for (size_t v = 0; v < points_.size(); ++v) {
    if (remap[v] == 0) {
      remap[v] = next++;
      const Eigen::Vector3d p = position(points_[v]);
      for (int c = 0; c < 3; ++c) mesh.vertices.push_back(float(p[c]));
    }
  }
  for (uint32_t& v : mesh.tets) v = remap[v];
  stats.tets_per_level.assign(size_t(config_.levels) + 1, 0);
  for (uint8_t l : mesh.levels) ++stats.tets_per_level[l];
  if (stats_out) *stats_out = stats;
  return mesh;
}

}  // namespace

TetMesh run_red_green(const RedGreenConfig& config, const levelset::LevelSet& level_set,
                      RedGreenStats* stats) {
  if (!(config.fine_cube >= 0.002 && config.fine_cube <= 0.2) || config.levels < 0 ||
      config.levels > 8) {
    throw Error("tetmesh", ErrorKind::kUsage, "fine cube must be 2 mm to 20 cm and levels 0..8");
  }
  TetMesh mesh = Builder(config, level_set).run(stats);
  if (mesh.num_tets() == 0) {
    throw Error("tetmesh", ErrorKind::kInput, "the thickened region holds no tet (region empty?)");
  }
  return mesh;
}

}  // namespace kdsm::tetmesh
