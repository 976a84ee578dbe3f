#pragma once
// What the cloth collides with (src/sim/cloth_sim.h): a signed distance, the outward
// normal and the surface's velocity at the nearest surface point. Analytic shapes for
// tests a reader can check by hand; the skinned body mesh follows with the pipeline's
// simulator (issue 18).
#include <Eigen/Core>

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

}  // namespace kdsm::sim
