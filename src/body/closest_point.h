#pragma once
// Closest points on a triangle mesh, through a uniform grid of triangle boxes searched in
// growing shells. Exact (every triangle that could be nearer is tested).
#include <Eigen/Core>
#include <cstdint>
#include <span>
#include <vector>

namespace kdsm::body {

struct ClosestPoint {
  uint32_t triangle = 0;
  Eigen::Vector3d point = Eigen::Vector3d::Zero();
  Eigen::Vector3d barycentric = Eigen::Vector3d::Zero();  // of `point` in the triangle
  double distance = 0.0;
};

// Closest point to p on triangle (a, b, c), with its barycentrics.
ClosestPoint closest_on_triangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                 const Eigen::Vector3d& b, const Eigen::Vector3d& c);

class ClosestPointQuery {
 public:
  // vertices #V×3, triangles #F×3; both must outlive the query object.
  ClosestPointQuery(std::span<const float> vertices, std::span<const uint32_t> triangles,
                    double cell = 0.02);
  // A grid for a mesh that moves from `vertices` to `swept_to` (#V×3, the same mesh) in a
  // straight line, vertex by vertex: each triangle is binned over the box of its corners at
  // both ends, which holds it anywhere between (boxes are convex). After `vertices` is
  // overwritten with such an in-between position, refit() makes the queries exact for it.
  ClosestPointQuery(std::span<const float> vertices, std::span<const uint32_t> triangles, double cell,
                    std::span<const float> swept_to);
  // Re-reads the vertices (the triangles' bounding spheres); they must lie within what the
  // grid was binned for (the constructor's sweep).
  void refit();
  // Metres every triangle's box is widened by when binned: positions in between the sweep's
  // ends, computed in float, may pass them by rounding (refit's caller checks within half).
  static constexpr double kSweepMargin = 1e-5;
  // Ties between equally near triangles go to one of them, always the same one. Throws
  // kdsm::Error (kInput) for a non-finite p.
  ClosestPoint closest(const Eigen::Vector3d& p) const;
  // The closest point nearer than `bound` (metres), or triangle kNoTriangle if none is:
  // a known upper bound (a nearby surface point) makes the search cheap.
  ClosestPoint closest(const Eigen::Vector3d& p, double bound) const;
  static constexpr uint32_t kNoTriangle = UINT32_MAX;

 private:
  Eigen::Vector3d corner(uint32_t triangle, int k) const;
  std::span<const float> vertices_;
  std::span<const uint32_t> triangles_;
  Eigen::Vector3d origin_;
  double cell_;
  Eigen::Vector3i dims_;
  std::vector<uint32_t> start_, items_;
  // Per triangle: a bounding sphere (centroid, radius), a cheap lower bound on its distance
  // that skips most exact tests.
  std::vector<Eigen::Vector4d> sphere_;
};

}  // namespace kdsm::body
