#pragma once
// The cloth simulator (issue 18; DESIGN.md §7): implicit dynamics in SI units by projective
// dynamics (Bouaziz et al. 2014), every inner solve data-parallel (kernels/pd_chebyshev.h).
//
// Per substep of h = 1 / (frame_rate · substeps) seconds:
//   predict   s = x + h·v + h²·g
//   solve     minimise ½h⁻²‖x − s‖²_M + Σ E over x by `iterations` local/global rounds:
//     local   every triangle t (rest area A_t, deformation gradient F_t = [x₁−x₀, x₂−x₀]·D_t⁻¹,
//             3×2, D_t its rest edges in a 2D frame of the rest triangle):
//               membrane      E = ½ k A_t ‖F_t − R_t‖²,  R_t = U Vᵀ (F = UΣVᵀ): the
//                             as-rigid-as-possible energy; at small strain ε along one
//                             direction its stress is k·ε: k is the 2D Young's modulus
//                             (Fabric::stretch, N/m) with no Poisson coupling;
//               strain limit  E = ½ k_l A_t ‖F_t − U clamp(Σ, 1 ± ℓ) Vᵀ‖², k_l = limit_weight·k:
//                             zero while both principal stretches are within 1 ± ℓ;
//             every interior vertex i (Voronoi-ish area A_i = ⅓ Σ adjacent areas, cotangent
//             Laplacian row l_i, (L x)_i / A_i the mean-curvature normal 2H·n):
//               bending       E = ½ B A_i ‖(L x)_i / A_i − H⁰_i n_i‖², H⁰_i the rest
//                             (L x⁰)_i / A_i along the rest normal, n_i the current vertex
//                             normal: the rest curvature kept, signed (B = Fabric::bending);
//             pinned vertices: a stiff spring to their target.
//     global  (M/h² + Σ w SᵀS + E) x = M/h² s + Σ w Sᵀp: one constant matrix for the
//             three coordinates (built once), pins on its diagonal only, solved
//             for the correction x − s by `chebyshev` preconditioned Chebyshev steps
//             (kernels/pd_chebyshev.h), warm-started from the last round.
//   contact   every vertex nearer a collider than contact_thickness is pushed out along the
//             normal by d, and its tangential motion over the substep relative to the
//             surface is cut by μ·d (all of it when smaller: static friction), Coulomb's law
//             for the impulse the push stands for (Macklin et al. 2014); contacts push, never
//             pull. Outside the solve: a stiff contact spring inside it would need the
//             Chebyshev steps to converge on its rows, which a wide interval does not give.
//             Pinned vertices are set to their targets.
//   limit     strain limiting (Provot 1995; Wang, O'Brien & Ramamoorthi 2010's limits as
//             position corrections): the solve's few rounds leave the limit's energy soft,
//             so up to `strain_passes` Jacobi passes move the corners of every triangle with
//             a principal stretch outside 1 ± ℓ' (ℓ' = ℓ − strain_margin) to the nearest
//             shape within it, F_t → U clamp(Σ, 1 ± ℓ') Vᵀ about the triangle's mass centre
//             (momentum kept; its pinned corners' centre if it has any); a vertex takes the
//             mean of its triangles' corrections, times `strain_relaxation`; a pass after
//             the first looks only at the triangles around what the last one moved. After the body contacts (their static friction
//             would take the corrections back) and before the cloth–cloth ones (it would
//             push them through). The velocity follows the positions: an inelastic limit.
//   self      cloth–cloth vertex–triangle contact, Fabric::thickness apart (self_collision.h).
//   velocity  v = (x − x_prev)/h · exp(−damping·h).
//
// Colliders (colliders.h): analytic shapes and a moving closed mesh (the skinned body, set
// every substep with its velocity); the drive from the rest pose to a target pose is
// sim/ground_truth.h. Deterministic: the same bytes for any thread count.
#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <vector>

#include "kernels/pd_chebyshev.h"
#include "sim/colliders.h"
#include "sim/fabric.h"
#include "sim/self_collision.h"

namespace kdsm::sim {

// How the global step is solved: a sparse LDLᵀ factor of the constant matrix, made once and
// shared by copies (exact; the CPU's choice), or `chebyshev` preconditioned Chebyshev steps
// (kernels/pd_chebyshev.h: data-parallel, what a device runs; tests hold it to the factor).
enum class GlobalSolver { kDirect, kChebyshev };

struct SimConfig {
  Fabric fabric = Fabric::cotton_jersey();
  GlobalSolver solver = GlobalSolver::kDirect;
  double frame_rate = 60;            // frames per second
  // Substeps, rounds and Chebyshev steps: the global solve converges at a rate set by
  // κ ≈ stiffness·h²/mass (kernels/pd_chebyshev.h), so small substeps with few rounds beat
  // long ones with many (measured on a sheet draped over a box, bench/RESULTS.md, issue 18).
  int substeps = 16;                 // per frame
  int iterations = 2;                // local/global rounds per substep
  int chebyshev = 16;                // Chebyshev steps per global solve
  double damping = 1.0;              // 1/s, of the velocity
  Eigen::Vector3d gravity{0, -9.81, 0};  // m/s²
  double contact_thickness = 0.003;  // m, distance kept from colliders
  double contact_reach = 0.02;       // m, how deep inside a collider a vertex is still pushed out
  double limit_weight = 2;           // the strain limit's stiffness over the membrane's
  // Strain limiting: at most `strain_passes` passes a substep (0: none), each vertex moved by
  // `strain_relaxation` × the mean of its triangles' corrections, towards principal
  // stretches within 1 ± (ℓ − strain_margin). A pass moves only what exceeds that, so the
  // passes end on its boundary, and the cloth–cloth contacts after them stretch a little
  // more: aimed at ℓ itself, the sample's |strain| p99 came to 0.1000–0.1017; 0.5 % inside
  // it, up to 0.1001; 1 % inside, 0.068–0.096 (bench/RESULTS.md, issue 18, ninth part).
  int strain_passes = 8;
  double strain_relaxation = 1.6;
  double strain_margin = 0.01;
  double contact_weight = 100;       // a contact's or pin's spring over its vertex's diagonal
  bool bending = true;
  // Cloth–cloth contact (self_collision.h) after the body contacts, Fabric::thickness apart.
  // On by default: with its candidate lists it costs ~50 % a pose of the sample (one
  // thread) and takes the self-piercing edges of twelve sampled poses from 180 to 0 in all
  // (bench/RESULTS.md, issue 18, seventh and eighth parts); `--no-self-collision` turns it
  // off.
  bool self_collision = true;
  double self_reach = 0.004;         // m, how far across a triangle a vertex is taken back
  // Three, not two: after the strain limit's passes two left 1–2 edges through the cloth in
  // 2 of the sample's 20 poses (bench/RESULTS.md, issue 18, ninth part).
  int self_passes = 3;
  bool self_edges = true;            // edge–edge proximity too (self_collision.h)
  double self_margin = 0.004;        // m, the candidate lists' slack (self_collision.h)

  double substep() const { return 1.0 / (frame_rate * substeps); }
};

// Where a simulation's time went, summed over its substeps (seconds of wall time).
struct SubstepTimes {
  double local = 0;     // the triangles' projections, the bending targets, the right-hand side
  double solve = 0;     // the global solves
  double limit = 0;     // the strain-limiting passes
  double contact = 0;   // the collider contacts (closest points, push, friction)
  double self = 0;      // cloth–cloth contacts
  double total = 0;     // whole substeps
  uint64_t substeps = 0;
};

// Principal stretches of the triangles, as strains σ − 1.
struct StrainStats {
  double max = 0;       // the largest stretch strain
  double min = 0;       // the largest compression (negative)
  double p99_abs = 0;   // 99th percentile of the per-triangle largest |strain|
};

class ClothSim {
 public:
  // rest: #V×3 rest positions (metres), triangles #F×3. The cloth starts at rest, still.
  // Throws kdsm::Error (stage "sim", kInput) for an index out of range, a degenerate
  // triangle or a non-finite position, or a config whose values are out of range.
  ClothSim(std::span<const float> rest, std::span<const uint32_t> triangles, const SimConfig& config = {});

  size_t num_vertices() const { return x_.size() / 3; }
  const SimConfig& config() const { return config_; }

  // Pins vertex v to `target` (metres); unpin releases it.
  void pin(uint32_t v, const Eigen::Vector3d& target);
  void unpin(uint32_t v);
  // Colliders are not owned: they must outlive the simulation (or be cleared).
  void add_collider(const Collider* c) {
    colliders_.push_back(c);
    clearance_.clear();
    hint_.clear();
  }
  void clear_colliders() {
    colliders_.clear();
    hint_.clear();
  }
  // Replaces the positions (#V×3) and zeroes the velocities.
  void set_positions(std::span<const double> x);

  void substep();
  void frame();  // `substeps` substeps

  // Makes the direct solver's factor for the present pins now, so copies share it (else
  // the first substep makes it, for that copy alone).
  void prepare();

  std::span<const double> positions() const { return x_; }
  std::span<const double> velocities() const { return v_; }
  double mass(size_t v) const { return mass_[v]; }
  double kinetic_energy() const;                 // J
  double max_speed() const;                      // m/s
  StrainStats strain() const;
  // The deepest vertex inside a collider (0 when none is), metres.
  double deepest_penetration() const;
  // Cloth–cloth contacts corrected in the last substep.
  uint32_t self_contacts() const { return self_contacts_; }
  // How often the self-collision's candidate lists were made (0 without it).
  uint64_t self_rebuilds() const { return self_ ? self_->rebuilds() : 0; }
  // Where the substeps' time went since construction (a copy starts from the original's).
  const SubstepTimes& times() const { return times_; }
  // The global step's matrix (kernels/pd_chebyshev.h), for tests and benchmarks.
  const kernels::PdChebyshevSystem& system() const { return system_; }

 private:
  void build_system();
  // factor_ made for the pin diagonal `extra` unless it already is.
  void ensure_factor(const std::vector<float>& extra) const;
  // The strain-limiting passes over x_ (the `limit` phase).
  void limit_strain();
  void local_step(std::span<const double> x, std::span<const double> x_prev, std::vector<double>& rhs,
                  std::vector<float>& extra) const;
  SurfaceContact nearest(const Eigen::Vector3d& p) const;
  // The same for vertex v, hinted by (and updating) the features its last query found.
  SurfaceContact nearest(const Eigen::Vector3d& p, size_t v);

  SimConfig config_;
  std::vector<uint32_t> triangles_;
  std::vector<double> rest_, x_, v_, mass_;
  // Per triangle: area and the gradients g₀, g₁, g₂ (2-vectors) of F in its corners.
  std::vector<double> area_, grad_;
  // Per triangle: its corners in the rest triangle's 2D frame (2×3).
  std::vector<double> rest2d_;
  std::vector<double> limit_delta_;  // limit_strain()'s scratch: per triangle its corners' corrections
  std::vector<uint8_t> limit_on_;    // and the pass that corrected it
  std::vector<uint8_t> limit_seen_;  // per vertex: the pass that last listed it as moved
  std::vector<uint32_t> limit_active_, limit_moved_;  // the triangles a pass looks at; the vertices it moves
  std::vector<double> limit_step_;
  // Per interior vertex: its Laplacian stencil (CSR: vertex, coefficient), area, rest H⁰.
  std::vector<uint32_t> bend_vertex_, bend_start_, bend_index_;
  std::vector<double> bend_coeff_, bend_area_, bend_rest_;
  // Vertex → (triangle, corner) incidences, for gathering the right-hand side.
  std::vector<uint32_t> corner_start_, corner_of_;
  // Vertex → (bending stencil, entry) incidences.
  std::vector<uint32_t> bend_in_start_, bend_in_;
  std::vector<uint32_t> bend_owner_;  // stencil entry → its stencil
  std::vector<double> pin_target_;
  std::vector<uint8_t> pinned_;
  std::vector<const Collider*> colliders_;
  std::vector<double> clearance_;  // per vertex: a lower bound on its gap beyond the contact distance
  std::vector<uint32_t> hint_;     // per collider and vertex: the feature its last query found
  std::optional<SelfCollision> self_;
  uint32_t self_contacts_ = 0;
  SubstepTimes times_;
  kernels::PdChebyshevSystem system_;
  struct Factor;                              // LDLᵀ of the matrix with a pin diagonal
  mutable std::shared_ptr<const Factor> factor_;  // shared by copies; remade when pins change
};

}  // namespace kdsm::sim
