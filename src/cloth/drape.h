#pragma once
// Ground-truth drape (DESIGN.md §7): a quasi-static cloth solve per pose, so that the
// sample has cloth that skinning alone does not produce — sagging, folds, contact.
//
// Projective dynamics (Bouaziz et al. 2014) stepped to rest, quasi-statically:
//
//   start  x = Σ λ_k v_k(θ): the rest cloth embedded in the rest KDSM (λ, one tet per
//          vertex), the tet vertices skinned by LBS — the cloth "skinned through the KDSM";
//   step   y = x + (1 − damping)·h·v + h²·g;  then `iterations` local/global rounds:
//            local   every link's target vector p = rest length · (x_a − x_b)/|x_a − x_b|:
//                      stretch  on every edge (weight k_s),
//                      bending  across every interior edge — the two vertices opposite it
//                               (cross-edge springs, weight k_b ≪ k_s), which resists
//                               folding without forbidding it;
//            global  (M/h² + k_s L_s + k_b L_b) x = M/h² y + k_s D_sᵀp_s + k_b D_bᵀp_b by a
//                    sparse Cholesky factor, with the bending Laplacian split (its diagonal
//                    in the matrix, the rest from the current iterate) so the factor keeps
//                    the edge graph's sparsity (unit masses; weights are relative to M/h²,
//                    so dimensionless);
//            contact vertices whose predicted position (x + (1 − damping)·h·v + h²g) lies within
//                    contact_margin of their contact distance join the global step with
//                    weight k_c ≫ k_s, pulled toward where they were at the step's start
//                    moved by `contact_slip` of their motion since, pushed out to
//                    n·(x − q) = thickness: friction as a slip fraction (viscous, not
//                    Coulomb; 0 sticks). The matrix is refactored when the contact set
//                    changes (its pattern is analysed once per pose). A contact the
//                    solve leaves above its target — the cloth pulls it off — is released
//                    at the next contact refresh: contacts push, never pull;
//          every vertex is finally pushed out to the contact distance; v = (x − x_prev)/h.
//   end    after a fixed budget of `steps` steps (no convergence test: every pose costs
//          the same and the result does not depend on timing).
//
// The global solve carries the support of the shoulders through the whole cloth at once —
// what Gauss–Seidel position-based sweeps cannot do in a budget (measured: XPBD with 90 small
// steps let the hanging shirt stretch by 10×, bench/RESULTS.md).
//
// Collision: the body's T-pose mesh, restricted to triangles with a corner inside the rest
// cloth's bounding box padded by `body_reach` (read when the rig is built), is skinned with its own weights for the pose; vertex
// normals are area-weighted. Each cloth vertex keeps a nearest body vertex, updated by a
// greedy walk over the body's vertex graph from the last one (seeded by the rest
// cloth's nearest body vertex), and every `contact_refresh` steps takes the closest point
// on that vertex's triangles as its contact plane: point q, and n the unit direction from q
// to the vertex (the distance field's gradient), signed by the surface normal interpolated
// at q (which is n itself when the vertex is on the surface). After the last step every
// vertex is pushed out once more against the exact closest point (a grid query bounded by
// the walk's distance and 1.5 cm), which the walk can miss where the skinned body folds
// into itself (armpits). No self-collision.
//
// Deterministic: one pose is sequential in a fixed order; poses are independent, so
// run_drape threads over poses and any thread count gives the same bytes.
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "body/skeleton.h"
#include "kdsm/kdsm.h"

namespace kdsm::cloth {

struct DrapeResult;

struct DrapeConfig {
  int steps = 12;                 // fixed step budget per pose
  int iterations = 3;             // local/global rounds per step
  double dt = 1.0 / 30;           // h, seconds per step
  double gravity = 9.81;          // m/s², along −Y
  double damping = 0.2;           // fraction of the velocity removed each step
  double stretch_weight = 2e4;    // k_s relative to M/h² (stiff)
  double bending_weight = 20;     // k_b relative to M/h²
  double thickness = 0.004;       // contact distance from the body surface, metres
  double contact_weight = 1e6;    // k_c relative to M/h² (≫ k_s: the cloth cannot pull a contact in)
  double contact_slip = 0.1;      // share of a contact's motion it keeps each round (0: sticks)
  double contact_margin = 0.002;  // a vertex this near its contact distance is a contact, m
  int contact_refresh = 2;        // steps between contact-plane and contact-set updates
  double body_reach = 0.20;       // body triangles within this of the cloth's box, metres

  static DrapeConfig defaults() { return {}; }
};

// Built once per KDSM and cloth, shared by every pose (read-only, thread-safe).
class DrapeRig {
 public:
  // kdsm: the rest KDSM with its skinning weights and body (kept by reference: it must
  // outlive the rig); cloth_vertices #V×3 and cloth_triangles #F×3: the rest cloth (T-pose,
  // metres). Throws kdsm::Error (stage "drape", kInput) when cloth vertices lie outside the
  // rest KDSM (naming how many and the first), the cloth has no triangles or an index out
  // of range, or no body triangle lies near the cloth.
  // The factor depends on dt, stretch_weight and bending_weight of `config`: drape_pose
  // must be given a config with the same three.
  DrapeRig(const build::Kdsm& kdsm, std::span<const float> cloth_vertices,
           std::span<const uint32_t> cloth_triangles, const DrapeConfig& config = {});
  ~DrapeRig();

  size_t num_vertices() const { return rest_.size() / 3; }
  size_t num_edges() const { return stretch_.size(); }
  size_t num_bending() const { return bending_.size(); }
  size_t num_body_triangles() const { return body_triangles_.size() / 3; }

  // The rest cloth skinned through the KDSM in `pose`: #V×3 (the drape's start).
  std::vector<float> skin_through_kdsm(const body::Pose& pose) const;
  // The collision body skinned for `pose`: #B×3 vertices of body_triangles() (#T×3).
  std::vector<float> skin_body(const body::Pose& pose) const;
  std::span<const uint32_t> body_triangles() const { return body_triangles_; }
  std::span<const float> rest_cloth() const { return rest_; }
  std::span<const uint32_t> cloth_triangles() const { return triangles_; }

 private:
  friend DrapeResult drape_pose(const DrapeRig&, const DrapeConfig&, const body::Pose&);
  struct Link {
    uint32_t a, b;
    float rest;
  };
  const build::Kdsm& kdsm_;
  std::vector<float> rest_;                // #V×3
  std::vector<uint32_t> triangles_;        // #F×3
  std::vector<uint32_t> kdsm_indices_;     // tet vertices the cloth's tets use
  std::vector<uint32_t> embed_corner_;     // #V×4 indices into kdsm_indices_
  std::vector<float> embed_bary_;          // #V×4
  std::vector<Link> stretch_, bending_;
  std::vector<uint32_t> body_vertex_;      // collision vertex → body mesh vertex
  std::vector<uint32_t> body_triangles_;   // #T×3 over collision vertices
  std::vector<uint32_t> body_nbr_start_, body_nbr_;  // CSR vertex → neighbour vertices
  std::vector<uint32_t> body_tri_start_, body_tri_;  // CSR vertex → incident triangles
  std::vector<uint32_t> rest_nearest_;     // #V nearest collision vertex at rest
  struct Factor;                           // the global step's sparse Cholesky factor
  std::unique_ptr<Factor> factor_;
  double factor_dt_ = 0, factor_ks_ = 0, factor_kb_ = 0;
};

struct DrapeStats {
  double max_penetration = 0;      // metres, deepest vertex below the skinned body surface
                                   // (its exact closest point, signed by the normal there)
  double mean_from_start = 0;      // metres, mean |x − x_start|
  double max_strain = 0;           // largest |edge| / rest − 1
  double min_strain = 0;           // smallest (compression, negative)
  double mean_abs_strain = 0;
  uint32_t contacts = 0;           // vertices within thickness + 1 mm of the body at the end
  double seconds = 0;
};

struct DrapeResult {
  std::vector<float> positions;  // #V×3, metres, model frame; empty when the pose failed
  DrapeStats stats;
  std::string error;             // why the pose failed (run_drape), else empty
};

// One pose, on the calling thread (its LBS may use an OpenMP team when called outside a
// parallel region). Thread-safe for distinct calls. Throws kdsm::Error (kInternal) when
// the solve fails or diverges, or when config's dt or weights differ from the rig's.
DrapeResult drape_pose(const DrapeRig& rig, const DrapeConfig& config, const body::Pose& pose);

// Every pose, threads over poses (threads 0: all cores). done(i, result) is called once per
// pose as it finishes, in no fixed order, from worker threads one at a time (serialised:
// keep it short); results are not kept unless the callback keeps them. A pose whose drape
// throws kdsm::Error comes back with `error` set and no positions, and the batch goes on;
// an exception from the callback stops the batch and is rethrown.
void run_drape(const DrapeRig& rig, const DrapeConfig& config, std::span<const body::Pose> poses,
               int threads, const std::function<void(size_t, DrapeResult&&)>& done);

}  // namespace kdsm::cloth
