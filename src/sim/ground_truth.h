#pragma once
// Ground truth by simulation (issue 18; DESIGN.md §7): the cloth, at rest on the body in its
// rest pose, is carried to a target pose by the body's motion and left to settle — the
// dynamics the paper's PhysBAM data came from, with no part of the KDSM in it (the rig is
// built from the body and the cloth alone).
//
// Per pose θ:
//   drive   the body moves from the rest pose to θ over `drive_time` seconds: every joint's
//           local rotation slerped from identity, the root translation lerped, by the eased
//           parameter s(t) = 3τ² − 2τ³ (τ = t / drive_time: the body starts and stops at
//           rest). The body mesh is skinned with its own weights at every frame's end and
//           goes there in a straight line over the frame's substeps: a moving collider
//           (sim::MeshCollider: exact closest point, Coulomb friction against its surface
//           velocity).
//   bound   no body vertex may move more than `max_body_step` in one substep (so a
//           contact is never overtaken: the collider pushes out anything within the
//           contact distance, and anything inside a limb to the side it came from): a pose
//           whose drive would move one faster gets a longer drive (the frames needed,
//           measured on the skinned body before the simulation starts).
//   hold    the body stays at θ; the cloth settles. Settled: at most `settle_share` of the
//           vertices moved more than `settle_motion` over the last frame. The simulation
//           stops when settled or after `max_settle_frames` frames of holding.
//   body    before any of it, the body in θ is judged on its own: body edges under the cloth
//           (both ends within `under_cloth` of the rest cloth, in the rest pose) that cross
//           another body triangle — an arm pushed into the torso, where the sleeve would
//           have to be. Beyond limits.max_body_self_piercing (none by default) the pose is
//           rejected without being simulated: no cloth can lie there.
//   judge   the plausibility figures (sim/piercing.h; strain, depth): cloth edges piercing
//           the body, cloth edges piercing other cloth triangles, settled or not, the
//           triangles' principal strains; a pose beyond `limits` is rejected with its
//           reason (implausible()).
//
// Determinism: one pose is simulated in a fixed order; run_ground_truth threads over poses,
// so any thread count gives the same bytes.
#include <cstdint>
#include <climits>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "body/body.h"
#include "sim/cloth_sim.h"
#include "sim/collision_body.h"
#include "sim/delta_mush.h"

namespace kdsm::sim {

// The simulator's revision: raised whenever a change gives other bytes for the same inputs
// and settings. It is part of `kdsm generate`'s run key (GroundTruthSource::describe), so a
// resumed run cannot mix ground truth from two revisions.
//   1  up to 2026-12-21 (stop 28)
//   2  edge–edge self-contact across one ring (self_collision.h), a 120-frame hold
//   3  strain limiting by position passes after the body contacts (cloth_sim.h)
//   4  the body skinned by unfused float products and sums (kernels/lbs_cpu.cpp: the same
//      bits as the Vulkan kernel; the compiler had fused some into multiply-adds)
inline constexpr int kSimulatorRevision = 4;

// Rejection thresholds (GarmentCodeData's limits by default: 35 body-piercing and 300
// self-piercing edges; the aim is 0).
struct PlausibilityLimits {
  uint32_t max_body_piercing = 35;
  uint32_t max_self_piercing = 300;
  // Body edges under the cloth crossing the body (the pose's own self-intersection, judged
  // before simulating): none by default. The count follows the collision body's
  // triangulation more than the pose — one pose went 0 → 34 and another 88 → 28 when the
  // decimation changed (RESULTS.md, issue 18, fifth part) — so it is recorded, and rejects
  // (unsimulated) only when a limit is set.
  uint32_t max_body_self_piercing = UINT32_MAX;
  double max_strain = 1.0;         // the largest principal strain of any triangle
  bool require_settled = false;    // an unsettled pose is recorded; rejected only if true
};

struct GroundTruthConfig {
  SimConfig sim;
  double drive_time = 0.4;          // seconds from the rest pose to the target (at least)
  double max_body_step = 0.01;      // metres a body vertex may move in one substep
  // Frames of holding at most (2 s at 60 fps). The eased shirt at rest needs ~46; three of
  // seed 5's twelve poses were still creeping after 60 and settled in 64–70.
  int max_settle_frames = 120;
  int min_settle_frames = 3;        // frames of holding at least
  double settle_motion = 3e-4;      // metres a vertex may move in a frame and count as still
  double settle_share = 0.015;      // share of vertices allowed to move more and be settled
  CollisionBodyConfig collision;    // the decimated body the cloth collides with
  double under_cloth = 0.05;        // metres: the body this near the rest cloth is "under" it
  // Delta mush passes over the skinned collision body (sim/delta_mush.h: skinning's pleats
  // smoothed, the rest detail kept); 0: the body exactly as linear blend skinning gives it.
  int body_smoothing = 8;
  PlausibilityLimits limits;

  static GroundTruthConfig defaults() { return {}; }
};

struct GroundTruthStats {
  int frames = 0;                  // simulated frames in all (drive + hold)
  int drive_frames = 0;            // of which the drive (stretched by max_body_step)
  bool settled = false;
  double moving_share = 0;         // share of vertices that moved > settle_motion in the last frame
  uint32_t body_piercing = 0;      // cloth edges crossing a body triangle
  uint32_t self_piercing = 0;      // cloth edges crossing a cloth triangle (not of their fan)
  uint32_t body_self_piercing = 0; // body edges under the cloth crossing the body, in the target pose
  bool simulated = true;           // false: rejected on the body alone, before simulating
  double max_penetration = 0;      // metres, deepest cloth vertex inside the body
  StrainStats strain;              // principal strains of the cloth's triangles
  double seconds = 0;              // wall time of this pose
  // Where it went: the cloth's substeps by phase; the body (skinning, delta mush, the
  // collider's normals and grid, the drive's bound); the judge.
  SubstepTimes substep_times;
  double body_seconds = 0;
  double judge_seconds = 0;
};

// Why `stats` is beyond `limits` ("" when it is not): every exceeded limit, "; "-separated.
std::string implausible(const GroundTruthStats& stats, const PlausibilityLimits& limits);

// The plausibility figures as CSV: the header's columns, and one pose's values.
extern const char* const kGroundTruthCsvColumns;  // "gt_frames,gt_settled,…" (no newline)
std::string ground_truth_csv(const GroundTruthStats& stats);

struct GroundTruthResult {
  std::vector<float> positions;    // #V×3, metres, model frame; empty when the pose failed or was not simulated
  GroundTruthStats stats;
  std::string error;               // why the pose failed (run_ground_truth), else empty
  std::string rejected;            // implausible(stats, limits), else empty
};

// A frame of a simulation as it runs: the cloth (#V×3) and the collision body (#B×3 over
// GroundTruthRig::body_triangles()), its index and whether the body is still driving.
struct SimFrame {
  int frame = 0;
  bool driving = true;
  std::span<const double> cloth;
  std::span<const float> body;
};
using FrameObserver = std::function<void(const SimFrame&)>;

// A frame of a motion clip simulated continuously (GroundTruthRig::simulate_motion).
struct MotionFrame {
  size_t index = 0;                // the clip's frame
  int substeps = 0;                // simulated since the last clip frame (0 for the first)
  bool slowed = false;             // more substeps than the clip's time gives: the body was too fast
  bool judged = false;             // stats hold the plausibility figures (else zeros)
  GroundTruthStats stats;          // body/self piercing, depth, strain when judged
  std::span<const double> cloth;   // #V×3
  std::span<const float> body;     // the collision body, #B×3 over body_triangles()
};
using MotionObserver = std::function<void(const MotionFrame&)>;

// Built once per body and cloth, shared by every pose (read-only, thread-safe).
class GroundTruthRig {
 public:
  // body: its rest mesh, weights and skeleton (copied); cloth_vertices #V×3 and
  // cloth_triangles #F×3: the rest cloth on the rest body (metres). Throws kdsm::Error
  // (stage "sim", kInput) for a cloth the simulator rejects (cloth_sim.h) or no body
  // triangle near the cloth. proxy: the collision body already made from this body (rigs
  // of one body at other settings share it; decimating the sample mannequin costs ~3 s);
  // none: make_collision_body(body, config.collision).
  GroundTruthRig(const body::Body& body, std::span<const float> cloth_vertices,
                 std::span<const uint32_t> cloth_triangles, const GroundTruthConfig& config = {},
                 const CollisionBody* proxy = nullptr);
  ~GroundTruthRig();

  const GroundTruthConfig& config() const { return config_; }
  size_t num_vertices() const { return rest_.size() / 3; }
  std::span<const float> rest_cloth() const { return rest_; }
  std::span<const uint32_t> cloth_triangles() const { return triangles_; }
  std::span<const uint32_t> cloth_edges() const { return edges_; }
  // The collision body: #T×3 over the skinned vertices skin_body() returns.
  std::span<const uint32_t> body_triangles() const { return body_triangles_; }
  std::vector<float> skin_body(const body::Pose& pose) const;
  // The pose a fraction s ∈ [0, 1] of the way from `from` to `to` (slerp, lerp).
  static body::Pose blend(const body::Pose& from, const body::Pose& to, double s);
  const body::Skeleton& skeleton() const { return skeleton_; }

  // The simulation of one pose from rest (thread-safe for distinct calls); observe, when
  // set, sees every frame. Throws kdsm::Error (stage "sim", kInput) for a pose with the
  // wrong joint count or non-finite values, (kInternal) when the cloth's positions stop
  // being finite.
  GroundTruthResult simulate(const body::Pose& pose, const FrameObserver& observe = {}) const;

  // A motion clip simulated continuously (`kdsm simulate`; the paper's sequences): the
  // lead-in — the drive from the rest pose to clip.frames[0] and the hold, as simulate()
  // does for a pose — then clip frame after clip frame, the body's pose slerped from one to
  // the next over the time between their `times` in substeps of the rig's length; where a
  // body vertex would move more than max_body_step in one, more substeps (the clip slowed
  // there, flagged in the frame). each(frame) sees every clip frame in order; every
  // judge_every-th (0: none) is judged. Returns the lead-in's figures (frames, settled) and
  // the wall time. Throws kdsm::Error (stage "sim", kInput) for an empty clip, poses
  // simulate() refuses or times that are not finite and non-decreasing; (kInternal) when
  // the cloth's positions stop being finite.
  GroundTruthStats simulate_motion(const body::Animation& clip, const MotionObserver& each, int judge_every = 1) const;

  // The plausibility figures of the cloth at `cloth` (#V×3) on the body in `pose`.
  GroundTruthStats judge(std::span<const double> cloth, const body::Pose& pose) const;
  // Body edges under the cloth that cross the body in `pose` (its self-intersection there).
  uint32_t body_self_piercing(const body::Pose& pose) const;
  // The body edges under the cloth (#E×2 over the collision body's vertices).
  std::span<const uint32_t> under_cloth_edges() const { return under_cloth_edges_; }

 private:
  struct Drive;
  struct FromRest;
  void lead_in(Drive& d, const body::Pose& pose, GroundTruthStats& s, const FrameObserver& observe) const;
  void hold(Drive& d, int cap, GroundTruthStats& s, const FrameObserver& observe) const;
  void judge_into(std::span<const double> cloth, const body::Pose& pose, GroundTruthStats& s) const;
  int drive_frames(const body::Pose& from, const body::Pose& to, double seconds) const;
  void check_pose(const body::Pose& pose) const;

  GroundTruthConfig config_;
  body::Skeleton skeleton_;
  std::vector<float> body_rest_;            // the body mesh's rest vertices (all)
  std::vector<uint32_t> body_joints_;
  std::vector<float> body_weights_;
  std::vector<uint32_t> body_vertex_;       // collision vertex → body mesh vertex
  std::vector<uint32_t> body_triangles_;    // #T×3 over collision vertices
  std::vector<uint32_t> under_cloth_edges_; // #E×2 collision-body edges under the rest cloth
  std::vector<float> rest_;                 // #V×3 the rest cloth
  std::vector<uint32_t> triangles_, edges_;
  std::unique_ptr<ClothSim> prototype_;     // the cloth at rest, its matrix built once
  std::unique_ptr<DeltaMush> mush_;         // none when body_smoothing is 0
};

// Every pose, threads over poses (threads 0: all cores). done(i, result) is called once per
// pose as it finishes, in no fixed order, serialised (keep it short). A pose whose
// simulation throws kdsm::Error comes back with `error` set and no positions, and the batch
// goes on; an exception from the callback stops the batch and is rethrown.
// observe(i), when set, gives pose i's frame observer (or none).
void run_ground_truth(const GroundTruthRig& rig, std::span<const body::Pose> poses, int threads,
                      const std::function<void(size_t, GroundTruthResult&&)>& done,
                      const std::function<FrameObserver(size_t)>& observe = {});

}  // namespace kdsm::sim
