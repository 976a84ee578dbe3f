// Cloth–cloth vertex–triangle contact (self_collision.h).
#include "sim/self_collision.h"

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <string>

#include <omp.h>

#include "base/error.h"
#include "mesh/topology.h"

namespace kdsm::sim {
namespace {

using Vec3 = Eigen::Vector3d;

Vec3 at(std::span<const double> x, size_t i) { return {x[3 * i], x[3 * i + 1], x[3 * i + 2]}; }

// Vertices at which a pass runs on every thread (below: one thread, the hash's overhead).
constexpr size_t kParallelVertices = 2048;

}  // namespace

SelfCollision::SelfCollision(std::span<const double> rest, std::span<const uint32_t> triangles, int rings, int edge_rings)
    : rest_(rest.begin(), rest.end()), triangles_(triangles.begin(), triangles.end()) {
  const size_t nv = rest.size() / 3, nf = triangles.size() / 3;
  if (rest.size() % 3 || triangles.size() % 3 || nf == 0) {
    throw Error("sim", ErrorKind::kInput, "self-collision needs #V×3 positions and #F×3 triangles");
  }
  double edges = 0;
  for (size_t f = 0; f < nf; ++f) {
    for (int e = 0; e < 3; ++e) {
      const uint32_t a = triangles_[3 * f + size_t(e)], b = triangles_[3 * f + size_t(e + 1) % 3];
      if (a >= nv || b >= nv) throw Error("sim", ErrorKind::kInput, "triangle index out of range");
      edges += (at(rest_, a) - at(rest_, b)).norm();
    }
  }
  cell_ = edges / double(3 * nf);
  // The vertices within `rings` (and `edge_rings`) edges of each vertex, itself included,
  // by breadth-first rings over the edge graph.
  const mesh::Topology topology(triangles_, nv, "sim", "the cloth");
  const std::vector<std::vector<uint32_t>> adjacent = topology.neighbours();
  auto near_lists = [&](int r_max, std::vector<uint32_t>& start, std::vector<uint32_t>& list) {
    start.assign(1, 0);
    list.clear();
    std::vector<uint32_t> seen(nv, UINT32_MAX), ring, next;
    for (uint32_t v = 0; v < nv; ++v) {
      const size_t first = list.size();
      ring.assign(1, v);
      seen[v] = v;
      list.push_back(v);
      for (int r = 0; r < r_max; ++r) {
        next.clear();
        for (uint32_t u : ring) {
          for (uint32_t w : adjacent[u]) {
            if (seen[w] == v) continue;
            seen[w] = v;
            next.push_back(w);
            list.push_back(w);
          }
        }
        ring.swap(next);
      }
      std::sort(list.begin() + std::ptrdiff_t(first), list.end());
      start.push_back(uint32_t(list.size()));
    }
  };
  near_lists(std::max(rings, 1), near_start_, near_);
  near_lists(std::max(edge_rings, 0), edge_near_start_, edge_near_);
  // The edges, each once, and every triangle corner's.
  for (const mesh::Edge& e : topology.edges()) {
    edges_.push_back(e.a);
    edges_.push_back(e.b);
  }
  triangle_edge_ = topology.corner_edges();
  edge_slots_.resize(edges_.size() / 2 * kSlots);
  edge_count_.resize(edges_.size() / 2);
  uint32_t size = 1024;
  while (size < 8 * nf) size *= 2;
  mask_ = size - 1;
  slots_.resize(nv * kSlots);
  count_.resize(nv);
  delta_.resize(3 * nv);
  hits_.resize(nv);
}

uint32_t SelfCollision::bucket(int64_t i, int64_t j, int64_t k) const {
  const uint64_t h = uint64_t(i) * 73856093u ^ uint64_t(j) * 19349663u ^ uint64_t(k) * 83492791u;
  return uint32_t(h) & mask_;
}

void SelfCollision::make_boxes(std::span<const uint32_t> prims, int corners, std::span<const double> x) {
  const size_t np = prims.size() / size_t(corners);
  box_.resize(6 * np);
  for (size_t f = 0; f < np; ++f) {
    Vec3 lo = Vec3::Constant(1e300), hi = Vec3::Constant(-1e300);
    for (int c = 0; c < corners; ++c) {
      const uint32_t v = prims[size_t(corners) * f + size_t(c)];
      lo = lo.cwiseMin(at(x, v));
      hi = hi.cwiseMax(at(x, v));
    }
    for (int k = 0; k < 3; ++k) {
      box_[6 * f + size_t(k)] = lo[k];
      box_[6 * f + 3 + size_t(k)] = hi[k];
    }
  }
}

void SelfCollision::build_grid(double grow) {
  const size_t np = box_.size() / 6;
  start_.assign(size_t(mask_) + 2, 0);
  // Two sweeps over the same boxes: count, then fill (in primitive order).
  std::vector<uint32_t> fill;
  for (int sweep = 0; sweep < 2; ++sweep) {
    if (sweep == 1) {
      for (size_t b = 0; b + 1 < start_.size(); ++b) start_[b + 1] += start_[b];
      items_.resize(start_.back());
      fill.assign(start_.begin(), start_.end() - 1);
    }
    for (size_t f = 0; f < np; ++f) {
      const Vec3 lo = at(box_, 2 * f), hi = at(box_, 2 * f + 1);
      const Eigen::Array3d a = ((lo.array() - grow) / cell_).floor(), b = ((hi.array() + grow) / cell_).floor();
      // A box wider than 8 cells a side is a blown-up primitive: binned by its corners only.
      const bool huge = ((b - a) > 8).any();
      for (int64_t i = int64_t(a.x()); i <= int64_t(b.x()); ++i) {
        for (int64_t j = int64_t(a.y()); j <= int64_t(b.y()); ++j) {
          for (int64_t k = int64_t(a.z()); k <= int64_t(b.z()); ++k) {
            if (huge && !((i == int64_t(a.x()) || i == int64_t(b.x())) && (j == int64_t(a.y()) || j == int64_t(b.y())) &&
                          (k == int64_t(a.z()) || k == int64_t(b.z())))) {
              continue;
            }
            const uint32_t key = bucket(i, j, k);
            if (sweep == 0) {
              ++start_[key + 1];
            } else {
              items_[fill[key]++] = uint32_t(f);
            }
          }
        }
      }
    }
  }
}

namespace {

// Lists, for items 0..n−1, what `list(i, out, stamp)` appends, as CSR (start: n + 1). Each
// thread takes one contiguous range and its own stamp array (stamp_size entries, for
// deduplication); the ranges are joined in order, so the lists do not depend on threads.
template <class List>
void collect(size_t n, bool parallel, size_t stamp_size, std::vector<uint32_t>& start, std::vector<uint32_t>& out,
             const List& list) {
  const int most = parallel ? omp_get_max_threads() : 1;
  auto part = std::vector<std::vector<uint32_t>>(size_t(most));
  std::vector<size_t> bound(size_t(most) + 1, n);
  start.assign(n + 1, 0);
#pragma omp parallel num_threads(most) if (parallel)
  {
    const size_t nt = size_t(omp_get_num_threads()), t = size_t(omp_get_thread_num());
    const size_t lo = n * t / nt, hi = n * (t + 1) / nt;
    bound[t] = lo;
    std::vector<uint32_t> stamp(stamp_size, UINT32_MAX);
    std::vector<uint32_t>& mine = part[t];
    for (size_t i = lo; i < hi; ++i) {
      list(i, mine, stamp);
      start[i + 1] = uint32_t(mine.size());  // within the thread's range, for now
    }
  }
  size_t offset = 0;
  out.clear();
  for (size_t t = 0; t < part.size(); ++t) {
    const size_t lo = bound[t], hi = t + 1 < part.size() ? std::max(bound[t + 1], lo) : n;
    for (size_t i = lo; i < hi; ++i) start[i + 1] += uint32_t(offset);
    out.insert(out.end(), part[t].begin(), part[t].end());
    offset += part[t].size();
  }
}

// Whether the boxes [alo, ahi] and [blo, bhi] are more than r apart along some axis.
bool apart(const Vec3& alo, const Vec3& ahi, const Vec3& blo, const Vec3& bhi, double r) {
  return ((blo.array() - r) > ahi.array()).any() || ((bhi.array() + r) < alo.array()).any();
}

// The closest points a + s(b − a) and c + t(d − c) of two segments (Ericson §5.1.9), as
// (s, t); false when one is degenerate.
bool closest_on_segments(const Vec3& pa, const Vec3& pb, const Vec3& pc, const Vec3& pd, double& s, double& t) {
  const Vec3 d1 = pb - pa, d2 = pd - pc, r = pa - pc;
  const double aa = d1.dot(d1), ee = d2.dot(d2), ff = d2.dot(r), cc = d1.dot(r), bb = d1.dot(d2);
  if (!(aa > 1e-20 && ee > 1e-20)) return false;
  const double den = aa * ee - bb * bb;
  s = den > 1e-12 * aa * ee ? std::clamp((bb * ff - cc * ee) / den, 0.0, 1.0) : 0.0;
  t = (bb * s + ff) / ee;
  if (t < 0) {
    t = 0;
    s = std::clamp(-cc / aa, 0.0, 1.0);
  } else if (t > 1) {
    t = 1;
    s = std::clamp((bb - cc) / aa, 0.0, 1.0);
  }
  return true;
}

// The distance between segments ab and cd (infinite when one is degenerate).
double distance(const Vec3& pa, const Vec3& pb, const Vec3& pc, const Vec3& pd) {
  double s, t;
  if (!closest_on_segments(pa, pb, pc, pd, s, t)) return INFINITY;
  return ((pa + s * (pb - pa)) - (pc + t * (pd - pc))).norm();
}

}  // namespace

bool SelfCollision::stale(std::span<const double> x, double margin) const {
  // A pair's distance changes by at most the two vertices' relative move, |dᵥ − d_w| ≤
  // |dᵥ − c| + |d_w − c| for any c: the centre of the moves' box, so that the cloth carried
  // along as a whole (the torso turning) does not count.
  const size_t nv = base_.size() / 3;
  Vec3 lo = Vec3::Constant(1e300), hi = Vec3::Constant(-1e300);
  for (size_t v = 0; v < nv; ++v) {
    const Vec3 d = at(x, v) - at(base_, v);
    lo = lo.cwiseMin(d);
    hi = hi.cwiseMax(d);
  }
  const Vec3 c = 0.5 * (lo + hi);
  const double limit = 0.25 * margin * margin;
  for (size_t v = 0; v < nv; ++v) {
    if ((at(x, v) - at(base_, v) - c).squaredNorm() > limit) return true;
  }
  return false;
}

void SelfCollision::build_candidates(std::span<const double> x, double radius, double rest_gap) {
  const size_t nv = rest_.size() / 3, nf = triangles_.size() / 3, ne = edges_.size() / 2;
  const bool parallel = nv >= kParallelVertices;
  base_.assign(x.begin(), x.end());
  radius_ = radius;
  rest_gap_ = rest_gap;
  ++rebuilds_;
  // Vertex–triangle: the triangles binned by their boxes grown by the radius; each vertex
  // takes those of its cell whose box lies within the radius, none near it on the mesh.
  make_boxes(triangles_, 3, x);
  build_grid(radius);
  collect(nv, parallel, nf, vt_start_, vt_tri_, [&](size_t v, std::vector<uint32_t>& out, std::vector<uint32_t>& stamp) {
    const Vec3 p = at(x, v);
    const auto near_begin = near_.begin() + near_start_[v], near_end = near_.begin() + near_start_[v + 1];
    const Eigen::Array3d c = (p.array() / cell_).floor();
    const uint32_t key = bucket(int64_t(c.x()), int64_t(c.y()), int64_t(c.z()));
    for (uint32_t it = start_[key]; it < start_[key + 1]; ++it) {  // in triangle order
      const uint32_t f = items_[it];
      if (stamp[f] == v) continue;  // in the bucket twice (two of its cells hash alike)
      stamp[f] = uint32_t(v);
      if (apart(p, p, at(box_, 2 * size_t(f)), at(box_, 2 * size_t(f) + 1), radius)) continue;
      const uint32_t* t = &triangles_[3 * size_t(f)];
      if (std::binary_search(near_begin, near_end, t[0]) || std::binary_search(near_begin, near_end, t[1]) ||
          std::binary_search(near_begin, near_end, t[2])) {
        continue;
      }
      out.push_back(f);
    }
  });
  // Edge–edge: the edges binned by their grown boxes; each edge takes, from the cells its
  // own box covers, the edges of larger index within the radius with no end near its ends.
  make_boxes(edges_, 2, x);
  build_grid(radius);
  collect(ne, parallel, ne, ee_start_, ee_other_, [&](size_t e, std::vector<uint32_t>& out, std::vector<uint32_t>& stamp) {
    const uint32_t a = edges_[2 * e], b = edges_[2 * e + 1];
    const auto na0 = edge_near_.begin() + edge_near_start_[a], na1 = edge_near_.begin() + edge_near_start_[a + 1];
    const auto nb0 = edge_near_.begin() + edge_near_start_[b], nb1 = edge_near_.begin() + edge_near_start_[b + 1];
    auto near = [&](uint32_t u) { return std::binary_search(na0, na1, u) || std::binary_search(nb0, nb1, u); };
    const Vec3 pa = at(x, a), pb = at(x, b);
    const Vec3 elo = pa.cwiseMin(pb), ehi = pa.cwiseMax(pb);
    const Eigen::Array3d lo = (elo.array() / cell_).floor(), hi = (ehi.array() / cell_).floor();
    if (((hi - lo) > 8).any()) return;  // a blown-up edge: no contacts from it
    const size_t first = out.size();
    for (int64_t i = int64_t(lo.x()); i <= int64_t(hi.x()); ++i) {
      for (int64_t j = int64_t(lo.y()); j <= int64_t(hi.y()); ++j) {
        for (int64_t k = int64_t(lo.z()); k <= int64_t(hi.z()); ++k) {
          // A bucket lists its edges in increasing order: those of larger index than e
          // are its tail.
          const uint32_t key = bucket(i, j, k);
          const auto tail = std::upper_bound(items_.begin() + start_[key], items_.begin() + start_[key + 1], uint32_t(e));
          for (auto it = tail; it != items_.begin() + start_[key + 1]; ++it) {
            const uint32_t o = *it;
            if (stamp[o] == e) continue;
            stamp[o] = uint32_t(e);
            if (apart(elo, ehi, at(box_, 2 * size_t(o)), at(box_, 2 * size_t(o) + 1), radius)) continue;
            const uint32_t cv = edges_[2 * size_t(o)], dv = edges_[2 * size_t(o) + 1];
            if (near(cv) || near(dv)) continue;
            const Vec3 pc = at(x, cv), pd = at(x, dv);
            if (distance(pa, pb, pc, pd) > radius) continue;  // the segments themselves
            if (distance(at(rest_, a), at(rest_, b), at(rest_, cv), at(rest_, dv)) < rest_gap) continue;
            out.push_back(o);
          }
        }
      }
    }
    // In index order, as the vertices' lists are: the contacts, and so the sums, then do
    // not depend on the cells the edge covered when the list was made.
    std::sort(out.begin() + std::ptrdiff_t(first), out.end());
  });
}

void SelfCollision::find_edge_contacts(std::span<const double> x, std::span<const double> x_prev, double thickness,
                                       double reach) {
  const size_t ne = edges_.size() / 2;
  const bool parallel = rest_.size() / 3 >= kParallelVertices;
#pragma omp parallel for schedule(static) if (parallel)
  for (ptrdiff_t ie = 0; ie < ptrdiff_t(ne); ++ie) {
    const size_t e = size_t(ie);
    const uint32_t a = edges_[2 * e], b = edges_[2 * e + 1];
    const Vec3 pa = at(x, a), pb = at(x, b), pa0 = at(x_prev, a), pb0 = at(x_prev, b);
    int found = 0;
    for (uint32_t it = ee_start_[e]; it < ee_start_[e + 1] && found < kSlots; ++it) {
      const uint32_t o = ee_other_[it];
      const uint32_t cv = edges_[2 * size_t(o)], dv = edges_[2 * size_t(o) + 1];
      const Vec3 pc = at(x, cv), pd = at(x, dv);
      double sp, tp;
      if (!closest_on_segments(pa, pb, pc, pd, sp, tp)) continue;
      // Interior points only: an end near the other edge is a vertex–triangle case.
      if (sp <= 0 || sp >= 1 || tp <= 0 || tp >= 1) continue;
      const Vec3 gap = (pa + sp * (pb - pa)) - (pc + tp * (pd - pc));
      if (gap.squaredNorm() > reach * reach) continue;
      Vec3 side = (pa0 + sp * (pb0 - pa0)) - (at(x_prev, cv) + tp * (at(x_prev, dv) - at(x_prev, cv)));
      if (side.squaredNorm() < 1e-24) side = gap;
      if (side.squaredNorm() < 1e-24) continue;
      side.normalize();
      const double depth = thickness - gap.dot(side);
      if (depth <= 0) continue;
      EdgeContact& ct = edge_slots_[e * kSlots + size_t(found++)];
      ct.other = o;
      for (int q = 0; q < 3; ++q) ct.normal[q] = float(side[q]);
      ct.depth = float(depth);
      ct.s = float(sp);
      ct.t = float(tp);
    }
    edge_count_[e] = uint8_t(found);
  }
}

uint32_t SelfCollision::resolve(std::span<double> x, std::span<const double> x_prev, std::span<const double> inv_mass,
                                const SelfContactConfig& config, std::span<double> moved) {
  const size_t nv = rest_.size() / 3;
  if (x.size() != 3 * nv || x_prev.size() != 3 * nv || inv_mass.size() != nv || (!moved.empty() && moved.size() != nv)) {
    throw Error("sim", ErrorKind::kInternal, "self-collision: array sizes do not match the cloth");
  }
  const double thickness = config.thickness, reach = std::max(config.reach, thickness);
  const bool parallel = nv >= kParallelVertices;
  uint32_t first_pass = 0;
  const double margin = std::max(config.margin, 0.0);
  for (int pass = 0; pass < config.passes; ++pass) {
    if (radius_ != reach + margin || rest_gap_ != thickness || stale(x, margin)) {
      build_candidates(x, reach + margin, thickness);
    }
    // Find: every vertex its contacts, into its own slots.
#pragma omp parallel for schedule(static) if (parallel)
    for (ptrdiff_t iv = 0; iv < ptrdiff_t(nv); ++iv) {
      const size_t v = size_t(iv);
      const Vec3 p = at(x, v), p0 = at(x_prev, v);
      int found = 0;
      for (uint32_t it = vt_start_[v]; it < vt_start_[v + 1] && found < kSlots; ++it) {
        const uint32_t f = vt_tri_[it];
        const uint32_t* t = &triangles_[3 * size_t(f)];
        const Vec3 a = at(x, t[0]), e1 = at(x, t[1]) - a, e2 = at(x, t[2]) - a;
        Vec3 n = e1.cross(e2);
        const double n2 = n.squaredNorm();
        if (!(n2 > 1e-20)) continue;
        n /= std::sqrt(n2);
        const Vec3 w = p - a;
        const double d = w.dot(n);
        if (std::abs(d) > reach) continue;
        // Barycentric coordinates of the projection (inside: all ≥ 0).
        const double d11 = e1.dot(e1), d12 = e1.dot(e2), d22 = e2.dot(e2), dw1 = w.dot(e1), dw2 = w.dot(e2);
        const double den = d11 * d22 - d12 * d12;
        const double b1 = (d22 * dw1 - d12 * dw2) / den, b2 = (d11 * dw2 - d12 * dw1) / den, b0 = 1 - b1 - b2;
        if (!(b0 >= 0 && b1 >= 0 && b2 >= 0)) continue;
        // The side v was on at the substep's start.
        const Vec3 a0 = at(x_prev, t[0]);
        const Vec3 n0 = (at(x_prev, t[1]) - a0).cross(at(x_prev, t[2]) - a0);
        const double side = (p0 - a0).dot(n0) >= 0 ? 1.0 : -1.0;
        const double depth = thickness - side * d;
        if (depth <= 0) continue;
        Contact& ct = slots_[v * kSlots + size_t(found++)];
        ct.triangle = f;
        for (int k = 0; k < 3; ++k) ct.normal[k] = float(side * n[k]);
        ct.depth = float(depth);
        ct.bary[0] = float(b0), ct.bary[1] = float(b1), ct.bary[2] = float(b2);
      }
      count_[v] = uint8_t(found);
    }
    if (config.edges) find_edge_contacts(x, x_prev, thickness, reach);
    // Apply: in vertex order (the same sums for any thread count), averaged per vertex.
    std::fill(delta_.begin(), delta_.end(), 0.0);
    std::fill(hits_.begin(), hits_.end(), 0u);
    uint32_t contacts = 0;
    for (size_t v = 0; v < nv; ++v) {
      for (int s = 0; s < count_[v]; ++s) {
        const Contact& ct = slots_[v * kSlots + size_t(s)];
        const uint32_t* t = &triangles_[3 * size_t(ct.triangle)];
        double denom = inv_mass[v];
        for (int k = 0; k < 3; ++k) denom += double(ct.bary[k]) * ct.bary[k] * inv_mass[t[k]];
        if (!(denom > 0)) continue;
        const double lambda = double(ct.depth) / denom;
        for (int k = 0; k < 3; ++k) {
          delta_[3 * v + size_t(k)] += lambda * inv_mass[v] * ct.normal[k];
          for (int c = 0; c < 3; ++c) {
            delta_[3 * t[c] + size_t(k)] -= lambda * double(ct.bary[c]) * inv_mass[t[c]] * ct.normal[k];
          }
        }
        ++hits_[v];
        for (int c = 0; c < 3; ++c) ++hits_[t[c]];
        ++contacts;
      }
    }
    if (config.edges) {
      for (size_t e = 0; e < edge_count_.size(); ++e) {
        const uint32_t* p = &edges_[2 * e];
        for (int k = 0; k < edge_count_[e]; ++k) {
          const EdgeContact& ct = edge_slots_[e * kSlots + size_t(k)];
          const uint32_t* q = &edges_[2 * size_t(ct.other)];
          const uint32_t ends[4] = {p[0], p[1], q[0], q[1]};
          const double w[4] = {1 - double(ct.s), double(ct.s), -(1 - double(ct.t)), -double(ct.t)};
          double denom = 0;
          for (int i = 0; i < 4; ++i) denom += w[i] * w[i] * inv_mass[ends[i]];
          if (!(denom > 0)) continue;
          const double lambda = double(ct.depth) / denom;
          for (int i = 0; i < 4; ++i) {
            for (int c = 0; c < 3; ++c) delta_[3 * ends[i] + size_t(c)] += lambda * w[i] * inv_mass[ends[i]] * ct.normal[c];
            ++hits_[ends[i]];
          }
          ++contacts;
        }
      }
    }
    if (pass == 0) first_pass = contacts;
    if (contacts == 0) break;
    for (size_t v = 0; v < nv; ++v) {
      if (hits_[v] == 0) continue;
      const double scale = 1.0 / hits_[v];
      double len2 = 0;
      for (int k = 0; k < 3; ++k) {
        const double m = delta_[3 * v + size_t(k)] * scale;
        x[3 * v + size_t(k)] += m;
        len2 += m * m;
      }
      if (!moved.empty()) moved[v] += std::sqrt(len2);
    }
  }
  return first_pass;
}

}  // namespace kdsm::sim
