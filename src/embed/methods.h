#pragma once
// The three methods side by side per pose, and the paper's Table 1 over a set of poses
// (paper §6, Table 1; DESIGN.md §6).
//
//   vertex error  u^m embedded in the rest KDSM (embed_points: deepest tet, or the nearest,
//                 clamped) and skinned through the deformed KDSM — the inference path —
//                 against the GT vertex; Method 1 over its defined vertices only.
//   ‖Δd‖          |d_a − d_b| over the cloth's edges (Method 1: edges with both defined).
#include <algorithm>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "embed/embed.h"
#include "embed/hybrid.h"
#include "embed/method2.h"
#include "kdsm/kdsm.h"
#include "kernels/kernels.h"

namespace kdsm::embed {

struct MethodStats {
  double max_error = 0, sum_error = 0, max_dd = 0, sum_dd = 0;  // metres
  size_t vertices = 0, edges = 0;                                // counted terms
  // Where max_dd was met: the pose (its index in run order) and the edge's two vertices.
  size_t worst_pose = 0;
  uint32_t worst_a = 0, worst_b = 0;
  // Where max_error was met: the pose and the cloth vertex.
  size_t worst_error_pose = 0;
  uint32_t worst_error_vertex = 0;
  double mean_error() const { return vertices ? sum_error / double(vertices) : 0.0; }
  double mean_dd() const { return edges ? sum_dd / double(edges) : 0.0; }
  // Per pose: each pose's max and mean, then over the poses that have any (error_poses with
  // a vertex error, dd_poses with an edge): the sums of the poses' maxima and means, and the
  // largest pose mean. (The largest pose maximum is max_error / max_dd.)
  size_t error_poses = 0, dd_poses = 0;
  double sum_pose_max_error = 0, sum_pose_mean_error = 0, max_pose_mean_error = 0;
  double sum_pose_max_dd = 0, sum_pose_mean_dd = 0, max_pose_mean_dd = 0;
  // A one-pose MethodStats: its per-pose terms from its own max and mean.
  void close_pose();
  // One vertex's error (metres), vertex p of the pose.
  void add_error(double err, size_t pose, uint32_t p) {
    if (err > max_error) {
      worst_error_pose = pose;
      worst_error_vertex = p;
    }
    max_error = std::max(max_error, err);
    sum_error += err;
    ++vertices;
  }
};

// Pooled (every vertex·pose, every edge·pose: today's and the README's figures) and per pose
// (MethodStats' per-pose terms: the paper's "maximum L² and L∞ norms" read per pose).
struct Table1 {
  size_t poses = 0;
  size_t evaluated = 0;  // poses whose vertex errors are in (‖Δd‖ and states: every pose)
  MethodStats method1, method2, hybrid;
  // The two trivial rows a reader needs to judge the others, vertex errors over the
  // evaluated poses: d = 0 (the rest cloth embedded in the rest KDSM and skinned through
  // it; ‖Δd‖ 0), and the rest cloth skinned with the body's own weights (blended at each
  // vertex's Method 2 anchor, as LBS of the corners' weights blended by the anchor's
  // barycentrics; no d, so no ‖Δd‖).
  MethodStats rest_cloth, body_weights;
  size_t single = 0, chosen = 0, validated = 0, morphed = 0;  // hybrid vertex states
  size_t guarded = 0;  // of the morphed, given Method 2's value by the guard
  size_t method1_undefined = 0;                               // vertices with no candidate
  int most_rounds = 0;
  // The hybrid's morph solves (HybridResult): in all, stopped at the sweep cap without
  // converging, and the most sweeps of one.
  size_t morph_solves = 0, morph_unconverged = 0;
  uint32_t morph_most_sweeps = 0;
  HybridState worst_state_a = HybridState::kSingle, worst_state_b = HybridState::kSingle;  // at hybrid.worst_a/b
  HybridState worst_error_state = HybridState::kSingle;  // at hybrid.worst_error_vertex
  // The hybrid's settings the table was made under, for its text (not in serialize()).
  float threshold = HybridConfig{}.threshold;
  HybridValidation validation = HybridConfig{}.validation;
  void describe(const HybridConfig& c) {
    threshold = c.threshold;
    validation = c.validation;
  }
  void add(const Table1& other);  // the union of two pose sets (max of maxima, sums of sums)
  // Every field as one line of numbers (exact: %.17g), and back; parse throws kdsm::Error
  // (kInput) on a malformed line. For chunk records and shard merges.
  std::string serialize() const;
  static Table1 parse(const std::string& line);
  std::string markdown() const;  // the table and the hybrid's shares, cm
  std::string json() const;
};

struct PoseMethods {
  Method1Result method1;
  Method2Result method2;
  HybridResult hybrid;
  Table1 table;  // this pose's terms of Table 1
  // Wall milliseconds of this pose's stages: KDSM skinning + Method 1 (point-in-tet, prune,
  // choice), Method 2, the Hybrid, and the Table 1 terms (errors and ‖Δd‖).
  double ms_method1 = 0, ms_method2 = 0, ms_hybrid = 0, ms_table = 0;
};

// What every runner of one KDSM and cloth builds alike: the rest KDSM's BVH and Method 2's
// anchor region. A caller with several runners (generate's workers) builds it once.
struct RunnerSetup {
  kernels::TetBvh bvh;
  AnchorRegion region;
};
RunnerSetup runner_setup(const build::Kdsm& kdsm, std::span<const float> rest_cloth);

// Built once per KDSM and cloth; run() per pose, accumulating into table().
class MethodsRunner {
 public:
  // kernels: one backend's kernels, used for the KDSM's skinning (kernels.lbs: its rig
  // set here), the body's (a kernel of kernels.make_lbs), the point-in-tet query (its mesh
  // set here) and the morph's solve (kernels.jacobi). kdsm, the cloth spans and kernels
  // must outlive the runner; kernels serves no other runner. setup: runner_setup(kdsm,
  // rest_cloth) when the caller has built it once for several runners; null builds it here.
  MethodsRunner(const build::Kdsm& kdsm, std::span<const float> rest_cloth,
                std::span<const uint32_t> triangles, kernels::Kernels& kernels,
                uint64_t seed = 1, const HybridConfig& hybrid = {}, const RunnerSetup* setup = nullptr);

  // gt: #P×3 the GT cloth in `pose`; pose_index seeds Method 1's choice and names the pose
  // in Table 1. errors: measure vertex errors too (three embeddings in the rest KDSM, the
  // costly part of Table 1); ‖Δd‖ and the hybrid's states are always counted.
  PoseMethods run(const body::Pose& pose, std::span<const float> gt, uint64_t pose_index,
                  bool errors = true);
  // The device path's batch pre-pass for poses[b] (pose index pose_indices[b], ground truth
  // gts[b]): the KDSM's skinning of every pose in one LBS run, Method 1's point-in-tet query
  // of every pose's ground truth in one batched run that reads the skinned KDSM where the
  // LBS left it on the device (kernels/device_array.h), the body's skinning of every pose in
  // one more LBS run, Method 2's frames of every pose in one run on a device that makes them
  // (Kernels::make_uvn: the body and the ground truth read where the LBS and the query left
  // them), Method 1's choice (and Method 2 elsewhere) per pose, and the hybrid of every pose
  // with each round's morphs in one batched Jacobi solve (run_hybrid_batch). A later run()
  // of the same pose index and gt takes its three methods from here and adds Table 1's
  // terms. Drops what an earlier prepare()
  // left unused. The results are the same as run()'s own, bit for bit.
  // Method 1's choice and Method 2 run on set_host_threads() threads, the poses in
  // parallel. A failure leaves no pose prepared.
  void prepare(std::span<const body::Pose* const> poses, std::span<const std::span<const float>> gts,
               std::span<const uint64_t> pose_indices);
  // Whether prepare() gives Method 2's offsets o (PoseMethods::method2.offsets, the
  // baseline's target) as well as u^m and d; default true. On a device that makes the frames
  // (Kernels::make_uvn), false leaves them empty and saves their read-back.
  void set_method2_offsets(bool wanted) { uvn_offsets_ = wanted; }
  // The threads prepare()'s host stages use (default 1; at least 1).
  void set_host_threads(int threads) { host_threads_ = std::max(1, threads); }
  // The device memory one pose of a prepare() batch takes (bytes, an upper estimate): the
  // skinned KDSM and body, and the point-in-tet query's arrays for the pose (its vertices,
  // BVH boxes, points, counts and 4 candidate entries a point, the first run's room).
  uint64_t device_bytes_per_pose() const;
  const Table1& table() const { return table_; }
  // Where each stage of run() ran and what it cost, over the runs so far (kernel_tally.h):
  // the KDSM's and the body's skinning (LBS), Method 1's point-in-tet query (refit, query,
  // pruning: one kernel run) and the Hybrid's morph (Jacobi) on the kernels' backend; Method
  // 2's frames on the device where the backend makes them (Kernels::make_uvn), else on the
  // CPU; Method 1's choice and the Hybrid's validation on the CPU (no Vulkan twin);
  // Table 1's rest embeddings (point-in-tet), the rest cloth's skinning with the body's
  // weights (LBS) and its errors. A host stage's time leaves out the kernel runs inside it.
  std::vector<kernels::StageTally> stages() const;

 private:
  MethodsRunner(const build::Kdsm& kdsm, std::span<const float> rest_cloth, std::span<const uint32_t> triangles,
                kernels::Kernels& kernels, uint64_t seed, const HybridConfig& hybrid, const RunnerSetup& setup);
  // A pose's skinned KDSM on the host. Every vertex on the CPU and from run()'s own
  // skinning; where prepare()'s batch stays on the device (LbsKernel::run_kept), only the
  // vertices fetched so far, NaN elsewhere: the host stages read the corners of a few tets
  // (the parents, the guard's and Table 1's embeddings), fetched before they read them.
  struct Skinned {
    std::vector<float> vertices;
    uint64_t batch = 0;  // the kept batch whose row it is (0: whole on the host)
    size_t slot = 0;     // its pose in that batch
    std::vector<float> transforms;  // its skinning transforms, to skin it again when the batch is gone
  };
  // Fetches, for each (pose, tets), the corners of the tets not yet on the host: one
  // read_rows for all of them. A pose whose batch the LBS no longer holds is skinned again.
  void fetch(std::span<const std::pair<Skinned*, std::span<const uint32_t>>> asks);
  // One prepared pose: its ground truth's address, the skinned KDSM and its three methods.
  struct Prepared {
    const float* gt = nullptr;
    size_t gt_size = 0;
    Skinned skinned;
    PoseMethods m;  // method1, method2, hybrid and their milliseconds
  };
  // HybridConfig::guard for a batch of poses: one batched rest embedding of every pose's
  // morphed vertices, at their morphed u^m and at Method 2's.
  struct GuardInput {
    HybridResult* hybrid;
    std::span<const float> um2;
    Skinned* skinned;
    std::span<const float> gt;
  };
  void guard(std::span<const GuardInput> poses);
  void prepare_batch(std::span<const body::Pose* const> poses, std::span<const std::span<const float>> gts,
                     std::span<const uint64_t> pose_indices);
  void accumulate(std::span<const float> um, std::span<const float> d,
                  std::span<const float> deformed, std::span<const float> gt, const Embedding* rest,
                  uint64_t pose_index, MethodStats& s);
  const build::Kdsm& kdsm_;
  std::span<const float> rest_cloth_;
  std::span<const uint32_t> triangles_;
  kernels::LbsKernel& lbs_;
  kernels::PointInTetKernel& kernel_;
  kernels::PoissonJacobiKernel& jacobi_;
  AnchorRegion region_;  // Method 2's anchors and the part of the body their frames read
  std::vector<AnchorFrame> rest_frames_;
  BodyPoser body_;       // skins region_'s vertices
  // Method 2's frames on the device (Kernels::make_uvn; else null): the region's own LBS rig,
  // its batch kept on the device for them.
  std::unique_ptr<kernels::UvnKernel> uvn_;
  std::unique_ptr<kernels::LbsKernel> region_lbs_;
  std::vector<uint32_t> region_joints_;
  std::vector<float> region_weights_;
  bool uvn_offsets_ = true;
  uint64_t seed_;
  HybridConfig hybrid_;
  kernels::PoissonJacobiSystem laplacian_;  // the morph's, built once
  std::vector<std::pair<uint32_t, uint32_t>> edges_;
  Table1 table_;
  // Table 1's trivial rows: the rest cloth's embedding in the rest KDSM (made with the first
  // evaluated pose's), a zero d, and an LBS rig of each cloth vertex three times, with the
  // body weights of each corner of its anchor's triangle.
  std::optional<Embedding> rest_embedding_;
  std::vector<float> zero_d_, cloth_rest_;
  std::vector<uint32_t> cloth_joints_;
  std::vector<float> cloth_weights_;
  std::unique_ptr<kernels::LbsKernel> cloth_lbs_;
  std::map<uint64_t, Prepared> prepared_;  // by pose index
  uint64_t kept_batch_ = 0;   // the batch lbs_ holds on the device (0: none)
  uint64_t batches_kept_ = 0;  // batches so far, to name them
  size_t bvh_nodes_ = 0;
  int host_threads_ = 1;  // prepare()'s
  std::string backend_;  // "vulkan" or "cpu": the kernels'
  kernels::KernelTally hybrid_guard_;
  kernels::KernelTally method1_query_, method1_choice_, method2_frames_, hybrid_validation_,
      table_embedding_, table_errors_;
};

}  // namespace kdsm::embed
