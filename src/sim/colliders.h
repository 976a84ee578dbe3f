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
struct ClosestPoint;
}

namespace kdsm::sim {

struct SurfaceContact {
  double distance = 1e30;                               // signed, metres, positive outside
  Eigen::Vector3d normal = Eigen::Vector3d::UnitY();    // outward, unit
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();   // of the surface there, m/s
  uint32_t feature = kNoFeature;                        // which part of the surface (a mesh's triangle)
  static constexpr uint32_t kNoFeature = UINT32_MAX;
};

class Collider {
 public:
  virtual ~Collider() = default;
  // The surface nearest p. Only distances below `reach` matter: an implementation may
  // return any distance ≥ reach without its normal when the surface is farther.
  virtual SurfaceContact query(const Eigen::Vector3d& p, double reach) const = 0;
  // The same, given the feature an earlier query of a point nearby returned (or kNoFeature):
  // the same answer, found faster where the hint is still near.
  virtual SurfaceContact query(const Eigen::Vector3d& p, double reach, uint32_t hint) const {
    (void)hint;
    return query(p, reach);
  }
  // The farthest any point of the surface moved in its last move (metres; 0 for a fixed
  // shape): lets the cloth skip queries for vertices that were farther than that.
  virtual double last_step() const { return 0.0; }
  // The same bound for the surface within kStepReach of p (at most last_step()).
  virtual double last_step_near(const Eigen::Vector3d& p) const {
    (void)p;
    return last_step();
  }
  static constexpr double kStepReach = 0.08;  // metres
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
  // The moves until the next sweep_to go in a straight line, vertex by vertex, from where
  // the mesh is to `end` (#V×3): the grid is binned once for all of them, and each move_to
  // recomputes only the normals (a move outside the sweep rebuilds the grid).
  void sweep_to(std::span<const float> end);
  SurfaceContact query(const Eigen::Vector3d& p, double reach) const override;
  SurfaceContact query(const Eigen::Vector3d& p, double reach, uint32_t hint) const override;
  double last_step() const override { return last_step_; }
  // From a grid of kStepReach cells holding the largest move of the vertices in them,
  // each cell raised to the largest within two cells (the surface within kStepReach of a
  // point has its corners there, edges being shorter than a cell; longer: last_step()).
  double last_step_near(const Eigen::Vector3d& p) const override;
  // The generalized winding number of the mesh at p (van Oosterom & Strackee's solid
  // angles over every triangle, / 4π): ~1 inside a closed mesh, ~0 outside, and still
  // meaningful where the mesh folds over itself, where the pseudo-normal's sign is not.
  // O(#F): for confirming a few points.
  double winding_number(const Eigen::Vector3d& p) const;

 private:
  void rebuild(bool grid = true);
  bool within_sweep(std::span<const float> vertices) const;
  void step_grid(std::span<const float> now);
  std::vector<double> step2_;                    // per vertex, its last move squared
  SurfaceContact contact(const Eigen::Vector3d& p, double reach, const body::ClosestPoint& q) const;
  // The angle-weighted normal of vertex v, summed when read: only the few points whose
  // closest feature is a vertex need one.
  Eigen::Vector3d vertex_normal(uint32_t v) const;
  double last_step_ = 0;
  std::vector<float> sweep_lo_, sweep_hi_;       // per coordinate, the sweep's box (empty: none)
  std::vector<Eigen::Vector3d> edge_sum_;
  Eigen::Vector3d step_origin_ = Eigen::Vector3d::Zero();
  Eigen::Vector3i step_dims_ = Eigen::Vector3i::Zero();
  std::vector<float> step_cell_;                 // the dilated largest move per cell (empty: use last_step_)
  double longest_edge_ = 0;
  std::vector<uint32_t> triangles_;
  std::vector<float> x_;
  std::vector<double> velocity_;                 // #V×3, m/s
  std::vector<Eigen::Vector3d> face_normal_, edge_normal_;  // edge: 3 per face
  // Vertex → its faces' corners (f, k) in increasing f, for vertex_normal.
  std::vector<uint32_t> corner_start_, corner_of_;
  std::vector<uint32_t> edge_of_;                // per face corner k: its edge k → k+1
  size_t num_edges_ = 0;
  std::unique_ptr<body::ClosestPointQuery> grid_;
};

}  // namespace kdsm::sim
