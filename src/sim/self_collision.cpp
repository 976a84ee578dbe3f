// Cloth–cloth vertex–triangle contact (self_collision.h).
#include "sim/self_collision.h"

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <string>

#include "error.h"

namespace kdsm::sim {
namespace {

using Vec3 = Eigen::Vector3d;

Vec3 at(std::span<const double> x, size_t i) { return {x[3 * i], x[3 * i + 1], x[3 * i + 2]}; }

// Vertices at which a pass runs on every thread (below: one thread, the hash's overhead).
constexpr size_t kParallelVertices = 2048;

}  // namespace

SelfCollision::SelfCollision(std::span<const double> rest, std::span<const uint32_t> triangles, int rings)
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
  // The vertices within `rings` edges of each vertex (itself included), by breadth-first
  // rings over the edge graph.
  std::vector<std::vector<uint32_t>> adjacent(nv);
  for (size_t f = 0; f < nf; ++f) {
    for (int e = 0; e < 3; ++e) {
      const uint32_t a = triangles_[3 * f + size_t(e)], b = triangles_[3 * f + size_t(e + 1) % 3];
      adjacent[a].push_back(b);
      adjacent[b].push_back(a);
    }
  }
  near_start_.assign(1, 0);
  std::vector<uint32_t> seen(nv, UINT32_MAX), ring, next;
  for (uint32_t v = 0; v < nv; ++v) {
    const size_t first = near_.size();
    ring.assign(1, v);
    seen[v] = v;
    near_.push_back(v);
    for (int r = 0; r < std::max(rings, 1); ++r) {
      next.clear();
      for (uint32_t u : ring) {
        for (uint32_t w : adjacent[u]) {
          if (seen[w] == v) continue;
          seen[w] = v;
          next.push_back(w);
          near_.push_back(w);
        }
      }
      ring.swap(next);
    }
    std::sort(near_.begin() + std::ptrdiff_t(first), near_.end());
    near_start_.push_back(uint32_t(near_.size()));
  }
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

void SelfCollision::build_grid(std::span<const double> x, std::span<const double> x_prev, double grow) {
  const size_t nf = triangles_.size() / 3;
  start_.assign(size_t(mask_) + 2, 0);
  // Two sweeps over the same boxes: count, then fill (in triangle order).
  for (int sweep = 0; sweep < 2; ++sweep) {
    if (sweep == 1) {
      for (size_t b = 0; b + 1 < start_.size(); ++b) start_[b + 1] += start_[b];
      items_.resize(start_.back());
    }
    std::vector<uint32_t> fill;
    if (sweep == 1) fill.assign(start_.begin(), start_.end() - 1);
    for (size_t f = 0; f < nf; ++f) {
      Vec3 lo = Vec3::Constant(1e300), hi = Vec3::Constant(-1e300);
      for (int c = 0; c < 3; ++c) {
        const uint32_t v = triangles_[3 * f + size_t(c)];
        lo = lo.cwiseMin(at(x, v)).cwiseMin(at(x_prev, v));
        hi = hi.cwiseMax(at(x, v)).cwiseMax(at(x_prev, v));
      }
      const Eigen::Array3d a = ((lo.array() - grow) / cell_).floor(), b = ((hi.array() + grow) / cell_).floor();
      // A box wider than 8 cells a side is a blown-up triangle: binned by its corners only.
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

uint32_t SelfCollision::resolve(std::span<double> x, std::span<const double> x_prev, std::span<const double> inv_mass,
                                const SelfContactConfig& config, std::span<double> moved) {
  const size_t nv = rest_.size() / 3;
  if (x.size() != 3 * nv || x_prev.size() != 3 * nv || inv_mass.size() != nv || (!moved.empty() && moved.size() != nv)) {
    throw Error("sim", ErrorKind::kInternal, "self-collision: array sizes do not match the cloth");
  }
  const double thickness = config.thickness, reach = std::max(config.reach, thickness);
  build_grid(x, x_prev, reach + thickness);
  const bool parallel = nv >= kParallelVertices;
  uint32_t first_pass = 0;
  for (int pass = 0; pass < config.passes; ++pass) {
    // Find: every vertex its contacts, into its own slots.
#pragma omp parallel for schedule(static) if (parallel)
    for (ptrdiff_t iv = 0; iv < ptrdiff_t(nv); ++iv) {
      const size_t v = size_t(iv);
      const Vec3 p = at(x, v), p0 = at(x_prev, v);
      const auto near_begin = near_.begin() + near_start_[v], near_end = near_.begin() + near_start_[v + 1];
      auto near = [&](uint32_t u) { return std::binary_search(near_begin, near_end, u); };
      int found = 0;
      const Eigen::Array3d c = (p.array() / cell_).floor();
      const uint32_t key = bucket(int64_t(c.x()), int64_t(c.y()), int64_t(c.z()));
      for (uint32_t e = start_[key]; e < start_[key + 1] && found < kSlots; ++e) {
        const uint32_t f = items_[e];
        const uint32_t* t = &triangles_[3 * size_t(f)];
        if (near(t[0]) || near(t[1]) || near(t[2])) continue;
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
