// MeshCollider (colliders.h): closest point, pseudo-normal sign, surface velocity.
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <map>
#include <string>

#include "body/closest_point.h"
#include "error.h"
#include "sim/colliders.h"

namespace kdsm::sim {

namespace {
Eigen::Vector3d corner(std::span<const float> x, uint32_t v) { return Eigen::Vector3f(x[3 * v], x[3 * v + 1], x[3 * v + 2]).cast<double>(); }
}  // namespace

MeshCollider::MeshCollider(std::span<const float> vertices, std::span<const uint32_t> triangles)
    : triangles_(triangles.begin(), triangles.end()), x_(vertices.begin(), vertices.end()) {
  if (triangles_.empty() || triangles_.size() % 3 || x_.size() % 3) {
    throw Error("sim", ErrorKind::kInput, "mesh collider: needs #V×3 vertices and #F×3 triangles");
  }
  for (uint32_t t : triangles_) {
    if (t >= x_.size() / 3) throw Error("sim", ErrorKind::kInput, "mesh collider: triangle index " + std::to_string(t) + " out of range");
  }
  velocity_.assign(x_.size(), 0.0);
  rebuild();
}

MeshCollider::~MeshCollider() = default;

void MeshCollider::move_to(std::span<const float> vertices, double dt) {
  if (vertices.size() != x_.size()) throw Error("sim", ErrorKind::kInput, "mesh collider: moved with another vertex count");
  double step2 = 0;
  for (size_t i = 0; i < x_.size(); i += 3) {
    double d2 = 0;
    for (size_t c = i; c < i + 3; ++c) {
      const double d = double(vertices[c]) - double(x_[c]);
      d2 += d * d;
      velocity_[c] = dt > 0 ? d / dt : 0.0;
      x_[c] = vertices[c];
    }
    step2 = std::max(step2, d2);
  }
  // A point inside a triangle moves by a convex combination of its corners' moves.
  last_step_ = std::sqrt(step2);
  rebuild();
}

void MeshCollider::rebuild() {
  const size_t nf = triangles_.size() / 3, nv = x_.size() / 3;
  if (edge_of_.empty()) {  // the topology, once: every face corner's edge (k → k+1)
    std::map<std::pair<uint32_t, uint32_t>, uint32_t> id;
    edge_of_.resize(3 * nf);
    for (size_t f = 0; f < nf; ++f) {
      for (int k = 0; k < 3; ++k) {
        const auto e = std::minmax(triangles_[3 * f + size_t(k)], triangles_[3 * f + size_t((k + 1) % 3)]);
        edge_of_[3 * f + size_t(k)] = id.try_emplace(e, uint32_t(id.size())).first->second;
      }
    }
    num_edges_ = id.size();
  }
  face_normal_.assign(nf, Eigen::Vector3d::Zero());
  vertex_normal_.assign(nv, Eigen::Vector3d::Zero());
  // Eigen's vectors start uninitialised: zeroed here.
  std::vector<Eigen::Vector3d> edge_sum(num_edges_, Eigen::Vector3d::Zero());
  for (size_t f = 0; f < nf; ++f) {
    const uint32_t* t = &triangles_[3 * f];
    const Eigen::Vector3d p[3] = {corner(x_, t[0]), corner(x_, t[1]), corner(x_, t[2])};
    const Eigen::Vector3d n = (p[1] - p[0]).cross(p[2] - p[0]);
    face_normal_[f] = n.norm() > 0 ? Eigen::Vector3d(n.normalized()) : Eigen::Vector3d::Zero();
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d a = p[(k + 1) % 3] - p[k], b = p[(k + 2) % 3] - p[k];
      const double angle = std::atan2(a.cross(b).norm(), a.dot(b));
      vertex_normal_[t[k]] += angle * face_normal_[f];
      edge_sum[edge_of_[3 * f + size_t(k)]] += face_normal_[f];
    }
  }
  edge_normal_.resize(3 * nf);
  for (size_t i = 0; i < 3 * nf; ++i) edge_normal_[i] = edge_sum[edge_of_[i]];
  grid_ = std::make_unique<body::ClosestPointQuery>(x_, triangles_);
}

SurfaceContact MeshCollider::query(const Eigen::Vector3d& p, double reach) const {
  SurfaceContact c;
  const body::ClosestPoint q = grid_->closest(p, reach);
  if (q.triangle == body::ClosestPointQuery::kNoTriangle) {
    c.distance = reach;
    return c;
  }
  const uint32_t* t = &triangles_[3 * q.triangle];
  const Eigen::Vector3d& w = q.barycentric;
  // The feature the point lies on: a vertex (one weight ~1), an edge (one weight ~0), or
  // the face; its pseudo-normal decides the side.
  constexpr double kEps = 1e-9;
  Eigen::Vector3d pseudo = face_normal_[q.triangle];
  for (int k = 0; k < 3; ++k) {
    if (w[k] > 1 - kEps) pseudo = vertex_normal_[t[k]];
  }
  if (pseudo == face_normal_[q.triangle]) {
    for (int k = 0; k < 3; ++k) {
      // The edge from corner k to k+1 has the weight of the third corner at 0.
      if (w[(k + 2) % 3] < kEps) pseudo = edge_normal_[3 * q.triangle + size_t(k)];
    }
  }
  const Eigen::Vector3d d = p - q.point;
  const double side = d.dot(pseudo) >= 0 ? 1.0 : -1.0;
  c.distance = side * q.distance;
  c.normal = q.distance > 1e-12 ? Eigen::Vector3d(side * d / q.distance) : Eigen::Vector3d(pseudo.normalized());
  c.velocity = Eigen::Vector3d::Zero();
  for (int k = 0; k < 3; ++k) {
    c.velocity += w[k] * Eigen::Vector3d(velocity_[3 * t[k]], velocity_[3 * t[k] + 1], velocity_[3 * t[k] + 2]);
  }
  return c;
}

double MeshCollider::winding_number(const Eigen::Vector3d& p) const {
  double sum = 0;
  for (size_t f = 0; f < triangles_.size(); f += 3) {
    const Eigen::Vector3d a = corner(x_, triangles_[f]) - p, b = corner(x_, triangles_[f + 1]) - p,
                          c = corner(x_, triangles_[f + 2]) - p;
    const double la = a.norm(), lb = b.norm(), lc = c.norm();
    sum += 2 * std::atan2(a.dot(b.cross(c)), la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb);
  }
  return sum / (4 * M_PI);
}

}  // namespace kdsm::sim
