#include "body/closest_point.h"

#include <algorithm>
#include <cmath>

#include "base/error.h"

namespace kdsm::body {

// Ericson, Real-Time Collision Detection §5.1.5: by Voronoi regions of the triangle.
ClosestPoint closest_on_triangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                 const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  ClosestPoint out;
  auto done = [&](double u, double v, double w) {
    out.barycentric = {u, v, w};
    out.point = u * a + v * b + w * c;
    out.distance = (p - out.point).norm();
    return out;
  };
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return done(1, 0, 0);
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return done(0, 1, 0);
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const double v = d1 / (d1 - d3);
    return done(1 - v, v, 0);
  }
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return done(0, 0, 1);
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const double w = d2 / (d2 - d6);
    return done(1 - w, 0, w);
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return done(0, 1 - w, w);
  }
  const double denom = va + vb + vc;
  if (!(std::abs(denom) > 0)) return done(1, 0, 0);  // degenerate triangle
  const double v = vb / denom, w = vc / denom;
  return done(1 - v - w, v, w);
}

Eigen::Vector3d ClosestPointQuery::corner(uint32_t t, int k) const {
  return Eigen::Map<const Eigen::Vector3f>(&vertices_[3 * triangles_[3 * t + uint32_t(k)]]).cast<double>();
}

ClosestPointQuery::ClosestPointQuery(std::span<const float> vertices,
                                     std::span<const uint32_t> triangles, double cell)
    : ClosestPointQuery(vertices, triangles, cell, vertices) {}

ClosestPointQuery::ClosestPointQuery(std::span<const float> vertices, std::span<const uint32_t> triangles, double cell,
                                     std::span<const float> swept_to)
    : vertices_(vertices), triangles_(triangles), cell_(cell) {
  if (triangles.empty()) throw Error("body", ErrorKind::kInput, "closest point query on an empty mesh");
  if (swept_to.size() != vertices.size()) throw Error("body", ErrorKind::kInput, "closest point query: a sweep to another vertex count");
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(INFINITY), hi = -lo;
  for (std::span<const float> x : {vertices, swept_to}) {
    for (size_t v = 0; v < x.size() / 3; ++v) {
      const Eigen::Vector3d p = Eigen::Map<const Eigen::Vector3f>(&x[3 * v]).cast<double>();
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
  }
  origin_ = lo;
  dims_ = ((hi - lo) / cell_).array().floor().cast<int>() + 1;
  const size_t cells = size_t(dims_.prod());
  const size_t nt = triangles.size() / 3;
  auto for_cells = [&](uint32_t t, auto&& f) {
    Eigen::Vector3d a = corner(t, 0), b = a;
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d at_end = Eigen::Map<const Eigen::Vector3f>(&swept_to[3 * triangles_[3 * t + uint32_t(k)]]).cast<double>();
      a = a.cwiseMin(corner(t, k)).cwiseMin(at_end);
      b = b.cwiseMax(corner(t, k)).cwiseMax(at_end);
    }
    // A margin over float rounding of the positions in between (kSweepMargin).
    a.array() -= kSweepMargin;
    b.array() += kSweepMargin;
    const Eigen::Vector3i i0 = ((a - origin_) / cell_).array().floor().cast<int>().max(0);
    const Eigen::Vector3i i1 = ((b - origin_) / cell_).array().floor().cast<int>().min(dims_.array() - 1);
    for (int z = i0.z(); z <= i1.z(); ++z)
      for (int y = i0.y(); y <= i1.y(); ++y)
        for (int x = i0.x(); x <= i1.x(); ++x) f((size_t(z) * size_t(dims_.y()) + size_t(y)) * size_t(dims_.x()) + size_t(x));
  };
  refit();
  std::vector<uint32_t> count(cells + 1, 0);
  for (uint32_t t = 0; t < nt; ++t) for_cells(t, [&](size_t c) { ++count[c + 1]; });
  for (size_t c = 0; c < cells; ++c) count[c + 1] += count[c];
  start_ = count;
  items_.resize(start_.back());
  std::vector<uint32_t> fill(start_.begin(), start_.end() - 1);
  for (uint32_t t = 0; t < nt; ++t) for_cells(t, [&](size_t c) { items_[fill[c]++] = t; });
}

void ClosestPointQuery::refit() {
  const size_t nt = triangles_.size() / 3;
  sphere_.resize(nt);
  for (uint32_t t = 0; t < nt; ++t) {
    const Eigen::Vector3d c = (corner(t, 0) + corner(t, 1) + corner(t, 2)) / 3;
    double r = 0;
    for (int k = 0; k < 3; ++k) r = std::max(r, (corner(t, k) - c).norm());
    sphere_[t] << c, r;
  }
}

ClosestPoint ClosestPointQuery::closest(const Eigen::Vector3d& p) const {
  return closest(p, INFINITY);
}

ClosestPoint ClosestPointQuery::closest(const Eigen::Vector3d& p, double bound) const {
  if (!p.allFinite()) {
    throw Error("body", ErrorKind::kInput, "closest point query at a non-finite point");
  }
  // Search shells of cells around p's cell (clamped into the grid), skipping cells whose box
  // is farther than the best distance so far; stop once every unseen cell is.
  const Eigen::Vector3i home = ((p - origin_) / cell_).array().floor().cast<int>()
                                   .max(0).min(dims_.array() - 1);
  ClosestPoint best;
  best.distance = bound;
  best.triangle = kNoTriangle;
  auto box_distance = [&](int x, int y, int z) {
    const Eigen::Vector3d lo = origin_ + cell_ * Eigen::Vector3d(x, y, z);
    return (p - p.cwiseMax(lo).cwiseMin(lo + Eigen::Vector3d::Constant(cell_))).norm();
  };
  auto search_cell = [&](int x, int y, int z) {
    if (box_distance(x, y, z) >= best.distance) return;
    const size_t c = (size_t(z) * size_t(dims_.y()) + size_t(y)) * size_t(dims_.x()) + size_t(x);
    for (uint32_t k = start_[c]; k < start_[c + 1]; ++k) {
      const uint32_t t = items_[k];
      // Farther than the best even at its sphere's near side (with a margin far above
      // rounding, so a tie is still tested).
      if ((p - sphere_[t].head<3>()).norm() - sphere_[t][3] > best.distance + 1e-9) continue;
      ClosestPoint cp = closest_on_triangle(p, corner(t, 0), corner(t, 1), corner(t, 2));
      if (cp.distance < best.distance || (cp.distance == best.distance && best.triangle != kNoTriangle && t < best.triangle)) {
        cp.triangle = t;
        best = cp;
      }
    }
  };
  // A bound under a cell: only the cells the bound's box around p overlaps can hold a
  // nearer triangle (each is binned in every cell its box touches).
  if (bound < cell_) {
    const Eigen::Vector3i i0 = ((p.array() - bound - origin_.array()) / cell_).floor().cast<int>().max(0).min(dims_.array() - 1);
    const Eigen::Vector3i i1 = ((p.array() + bound - origin_.array()) / cell_).floor().cast<int>().max(0).min(dims_.array() - 1);
    for (int z = i0.z(); z <= i1.z(); ++z)
      for (int y = i0.y(); y <= i1.y(); ++y)
        for (int x = i0.x(); x <= i1.x(); ++x) search_cell(x, y, z);
    return best;
  }
  const int max_ring = dims_.maxCoeff();
  for (int ring = 0; ring <= max_ring; ++ring) {
    for (int z = home.z() - ring; z <= home.z() + ring; ++z) {
      if (z < 0 || z >= dims_.z()) continue;
      for (int y = home.y() - ring; y <= home.y() + ring; ++y) {
        if (y < 0 || y >= dims_.y()) continue;
        const bool face = std::abs(z - home.z()) == ring || std::abs(y - home.y()) == ring;
        for (int x = home.x() - ring; x <= home.x() + ring; ++x) {
          if (x < 0 || x >= dims_.x()) continue;
          if (!face && std::abs(x - home.x()) != ring) {  // inside the shell: seen already
            x = home.x() + ring - 1;
            continue;
          }
          search_cell(x, y, z);
        }
      }
    }
    // Every cell within `ring` of home has been seen: an unseen point lies beyond the
    // shell's boundary, on a side where the grid goes on.
    double unseen = INFINITY;
    for (int a = 0; a < 3; ++a) {
      if (home[a] - ring > 0) unseen = std::min(unseen, p[a] - (origin_[a] + cell_ * (home[a] - ring)));
      if (home[a] + ring < dims_[a] - 1) unseen = std::min(unseen, origin_[a] + cell_ * (home[a] + ring + 1) - p[a]);
    }
    if (best.distance <= unseen) break;
  }
  return best;
}

}  // namespace kdsm::body
