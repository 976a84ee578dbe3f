// MeshCollider (colliders.h): closest point, pseudo-normal sign, surface velocity.
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <map>
#include <string>

#include "base/error.h"
#include "body/closest_point.h"
#include "sim/colliders.h"

namespace kdsm::sim {

namespace {
constexpr double kCell = 0.02;  // metres, the closest-point grid's cell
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
  step2_.resize(x_.size() / 3);
  for (size_t i = 0; i < x_.size(); i += 3) {
    double d2 = 0;
    for (size_t c = i; c < i + 3; ++c) {
      const double d = double(vertices[c]) - double(x_[c]);
      d2 += d * d;
      velocity_[c] = dt > 0 ? d / dt : 0.0;
      x_[c] = vertices[c];
    }
    step2_[i / 3] = d2;
    step2 = std::max(step2, d2);
  }
  // A point inside a triangle moves by a convex combination of its corners' moves.
  last_step_ = std::sqrt(step2);
  step_grid(vertices);
  const bool swept = !sweep_lo_.empty() && within_sweep(x_);
  if (!swept) {
    sweep_lo_.clear();
    sweep_hi_.clear();
  }
  rebuild(!swept);
}

// The largest vertex move per kStepReach cell, dilated by two cells: a point's cell then
// covers at least 2·kStepReach around it, enough for the surface within kStepReach of it
// and the far corners of its triangles (edges under kStepReach). `now`: the new positions;
// step2_ holds the moves.
void MeshCollider::step_grid(std::span<const float> now) {
  step_cell_.clear();
  if (last_step_ == 0 || longest_edge_ >= kStepReach) return;
  const size_t nv = now.size() / 3;
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(INFINITY), hi = -lo;
  for (size_t v = 0; v < nv; ++v) {
    const Eigen::Vector3d p = corner(now, uint32_t(v));
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  step_origin_ = lo;
  step_dims_ = ((hi - lo) / kStepReach).array().floor().cast<int>() + 1;
  const auto cell_of = [&](const Eigen::Vector3d& p) {
    return ((p - step_origin_) / kStepReach).array().floor().cast<int>().max(0).min(step_dims_.array() - 1).matrix().eval();
  };
  const auto index = [&](const Eigen::Vector3i& c) {
    return (size_t(c.z()) * size_t(step_dims_.y()) + size_t(c.y())) * size_t(step_dims_.x()) + size_t(c.x());
  };
  std::vector<float> cell(size_t(step_dims_.prod()), 0.0f);
  for (size_t v = 0; v < nv; ++v) {
    const double d = std::sqrt(step2_[v]);
    float& c = cell[index(cell_of(corner(now, uint32_t(v))))];
    c = std::max(c, float(d * (1 + 1e-6)));  // rounded up: a bound
  }
  step_cell_.assign(cell.size(), 0.0f);
  for (int z = 0; z < step_dims_.z(); ++z)
    for (int y = 0; y < step_dims_.y(); ++y)
      for (int x = 0; x < step_dims_.x(); ++x) {
        float m = 0;
        for (int dz = -2; dz <= 2; ++dz)
          for (int dy = -2; dy <= 2; ++dy)
            for (int dx = -2; dx <= 2; ++dx) {
              const Eigen::Vector3i c(x + dx, y + dy, z + dz);
              if ((c.array() < 0).any() || (c.array() >= step_dims_.array()).any()) continue;
              m = std::max(m, cell[index(c)]);
            }
        step_cell_[index({x, y, z})] = m;
      }
}

double MeshCollider::last_step_near(const Eigen::Vector3d& p) const {
  if (step_cell_.empty()) return last_step_;
  const Eigen::Vector3d g = (p - step_origin_) / kStepReach;
  // Beyond the grid by more than a cell: the whole body's bound. Within it, the grid's edge
  // cells (dilated) hold whatever is near a point just outside.
  if ((g.array() < -1).any() || (g.array() >= step_dims_.cast<double>().array() + 1).any()) return last_step_;
  const Eigen::Vector3i c = g.array().floor().cast<int>().max(0).min(step_dims_.array() - 1);
  return std::min(last_step_, double(step_cell_[(size_t(c.z()) * size_t(step_dims_.y()) + size_t(c.y())) * size_t(step_dims_.x()) + size_t(c.x())]));
}

void MeshCollider::sweep_to(std::span<const float> end) {
  if (end.size() != x_.size()) throw Error("sim", ErrorKind::kInput, "mesh collider: swept to another vertex count");
  sweep_lo_.resize(x_.size());
  sweep_hi_.resize(x_.size());
  for (size_t i = 0; i < x_.size(); ++i) {
    sweep_lo_[i] = std::min(x_[i], end[i]);
    sweep_hi_[i] = std::max(x_[i], end[i]);
  }
  grid_ = std::make_unique<body::ClosestPointQuery>(x_, triangles_, kCell, end);
}

bool MeshCollider::within_sweep(std::span<const float> vertices) const {
  const double slack = 0.5 * body::ClosestPointQuery::kSweepMargin;
  for (size_t i = 0; i < vertices.size(); ++i) {
    if (!(vertices[i] >= sweep_lo_[i] - slack && vertices[i] <= sweep_hi_[i] + slack)) return false;
  }
  return true;
}

void MeshCollider::rebuild(bool grid) {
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
    corner_start_.assign(nv + 1, 0);
    for (uint32_t v : triangles_) ++corner_start_[v + 1];
    for (size_t v = 0; v < nv; ++v) corner_start_[v + 1] += corner_start_[v];
    corner_of_.resize(3 * nf);
    std::vector<uint32_t> fill(corner_start_.begin(), corner_start_.end() - 1);
    for (size_t i = 0; i < 3 * nf; ++i) corner_of_[fill[triangles_[i]]++] = uint32_t(i);
  }
  if (longest_edge_ == 0) {  // in the first pose; a body's triangles barely stretch
    for (size_t f = 0; f < nf; ++f) {
      for (int k = 0; k < 3; ++k) {
        const double l = (corner(x_, triangles_[3 * f + size_t(k)]) - corner(x_, triangles_[3 * f + size_t((k + 1) % 3)])).norm();
        longest_edge_ = std::max(longest_edge_, l);
      }
    }
  }
  face_normal_.assign(nf, Eigen::Vector3d::Zero());
  // Eigen's vectors start uninitialised: zeroed here.
  edge_sum_.assign(num_edges_, Eigen::Vector3d::Zero());
  std::vector<Eigen::Vector3d>& edge_sum = edge_sum_;
  for (size_t f = 0; f < nf; ++f) {
    const uint32_t* t = &triangles_[3 * f];
    const Eigen::Vector3d p[3] = {corner(x_, t[0]), corner(x_, t[1]), corner(x_, t[2])};
    const Eigen::Vector3d n = (p[1] - p[0]).cross(p[2] - p[0]);
    face_normal_[f] = n.norm() > 0 ? Eigen::Vector3d(n.normalized()) : Eigen::Vector3d::Zero();
    for (int k = 0; k < 3; ++k) edge_sum[edge_of_[3 * f + size_t(k)]] += face_normal_[f];
  }
  edge_normal_.resize(3 * nf);
  for (size_t i = 0; i < 3 * nf; ++i) edge_normal_[i] = edge_sum[edge_of_[i]];
  if (grid) {
    grid_ = std::make_unique<body::ClosestPointQuery>(x_, triangles_, kCell);
  } else {
    grid_->refit();  // within the sweep it was binned for
  }
}

Eigen::Vector3d MeshCollider::vertex_normal(uint32_t v) const {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (uint32_t i = corner_start_[v]; i < corner_start_[v + 1]; ++i) {
    const size_t f = corner_of_[i] / 3;
    const int k = int(corner_of_[i] % 3);
    const uint32_t* t = &triangles_[3 * f];
    const Eigen::Vector3d p[3] = {corner(x_, t[0]), corner(x_, t[1]), corner(x_, t[2])};
    const Eigen::Vector3d a = p[(k + 1) % 3] - p[k], b = p[(k + 2) % 3] - p[k];
    sum += std::atan2(a.cross(b).norm(), a.dot(b)) * face_normal_[f];
  }
  return sum;
}

SurfaceContact MeshCollider::query(const Eigen::Vector3d& p, double reach) const {
  return contact(p, reach, grid_->closest(p, reach));
}

SurfaceContact MeshCollider::query(const Eigen::Vector3d& p, double reach, uint32_t hint) const {
  if (hint >= triangles_.size() / 3) return query(p, reach);
  // The hinted triangle's distance bounds the search: the same closest point, from the
  // few cells within that distance instead of all within reach.
  const uint32_t* t = &triangles_[3 * hint];
  body::ClosestPoint near = body::closest_on_triangle(p, corner(x_, t[0]), corner(x_, t[1]), corner(x_, t[2]));
  near.triangle = hint;
  if (!(near.distance < reach)) return query(p, reach);
  const body::ClosestPoint q = grid_->closest(p, near.distance * (1 + 1e-12) + 1e-12);
  return contact(p, reach, q.triangle == body::ClosestPointQuery::kNoTriangle ? near : q);
}

SurfaceContact MeshCollider::contact(const Eigen::Vector3d& p, double reach, const body::ClosestPoint& q) const {
  SurfaceContact c;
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
    if (w[k] > 1 - kEps) pseudo = vertex_normal(t[k]);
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
  c.feature = q.triangle;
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
