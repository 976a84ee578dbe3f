#pragma once
// What the cloth collides with (src/sim/cloth_sim.h): a signed distance, the outward
// normal and the surface's velocity at the nearest surface point. Analytic shapes for
// tests a reader can check by hand, and a moving closed triangle mesh (the skinned body).
#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

namespace kdsm::body {
class ClosestPointQuery;
}

namespace kdsm::sim {

struct SurfaceContact {
  double distance = 1e30;                               // signed, metres, positive outside
  Eigen::Vector3d normal = Eigen::Vector3d::UnitY();    // outward, unit
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();   // of the surface there, m/s
};

class Collider {
 public:
  virtual ~Collider() = default;
  // The surface nearest p. Only distances below `reach` matter: an implementation may
  // return any distance ≥ reach without its normal when the surface is farther.
  virtual SurfaceContact query(const Eigen::Vector3d& p, double reach) const = 0;
  // The farthest any point of the surface moved in its last move (metres; 0 for a fixed
  // shape): lets the cloth skip queries for vertices that were farther than that.
  virtual double last_step() const { return 0.0; }
};

// The half-space below the plane through `point` with unit normal `normal` (solid below).
class PlaneCollider final : public Collider {
 public:
  PlaneCollider(const Eigen::Vector3d& point, const Eigen::Vector3d& normal)
      : point_(point), normal_(normal.normalized()) {}
  SurfaceContact query(const Eigen::Vector3d& p, double) const override {
    return {(p - point_).dot(normal_), normal_, Eigen::Vector3d::Zero()};
  }

 private:
  Eigen::Vector3d point_, normal_;
};

// A solid ball.
class SphereCollider final : public Collider {
 public:
  SphereCollider(const Eigen::Vector3d& centre, double radius) : centre_(centre), radius_(radius) {}
  SurfaceContact query(const Eigen::Vector3d& p, double) const override {
    const Eigen::Vector3d d = p - centre_;
    const double r = d.norm();
    return {r - radius_, r > 0 ? Eigen::Vector3d(d / r) : Eigen::Vector3d::UnitY(), Eigen::Vector3d::Zero()};
  }

 private:
  Eigen::Vector3d centre_;
  double radius_;
};

// A solid axis-aligned box: exact signed distance (negative inside: to the nearest face).
class BoxCollider final : public Collider {
 public:
  BoxCollider(const Eigen::Vector3d& centre, const Eigen::Vector3d& half) : centre_(centre), half_(half) {}
  SurfaceContact query(const Eigen::Vector3d& p, double) const override;

 private:
  Eigen::Vector3d centre_, half_;
};

// A closed triangle mesh that moves (the skinned body, set every substep): the distance to
// the nearest surface point (an exact search over a grid of triangle boxes,
// body/closest_point.h), signed by the angle-weighted pseudo-normal of the feature it lies
// on — face, edge or vertex (Bærentzen & Aanæs 2005: correct for any closed, consistently
// oriented mesh, including at edges and corners) — and the surface's velocity there,
// interpolated from the vertices' motion since the last move.
class MeshCollider final : public Collider {
 public:
  // triangles: #F×3 over vertices (#V×3, metres), counter-clockwise seen from outside.
  // Throws kdsm::Error (stage "sim", kInput) for an index out of range or an empty mesh.
  MeshCollider(std::span<const float> vertices, std::span<const uint32_t> triangles);
  ~MeshCollider() override;
  // The mesh reached `vertices` (#V×3) `dt` seconds after its last positions (dt 0: it
  // jumped there, with no velocity).
  void move_to(std::span<const float> vertices, double dt);
  SurfaceContact query(const Eigen::Vector3d& p, double reach) const override;
  double last_step() const override { return last_step_; }
  // The generalized winding number of the mesh at p (van Oosterom & Strackee's solid
  // angles over every triangle, / 4π): ~1 inside a closed mesh, ~0 outside, and still
  // meaningful where the mesh folds over itself, where the pseudo-normal's sign is not.
  // O(#F): for confirming a few points.
  double winding_number(const Eigen::Vector3d& p) const;

 private:
  void rebuild();
  double last_step_ = 0;
  std::vector<uint32_t> triangles_;
  std::vector<float> x_;
  std::vector<double> velocity_;                 // #V×3, m/s
  std::vector<Eigen::Vector3d> face_normal_, vertex_normal_, edge_normal_;  // edge: 3 per face
  std::vector<uint32_t> edge_of_;                // per face corner k: its edge k → k+1
  size_t num_edges_ = 0;
  std::unique_ptr<body::ClosestPointQuery> grid_;
};

}  // namespace kdsm::sim
