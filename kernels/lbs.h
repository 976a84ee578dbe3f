#pragma once
// Batched linear blend skinning of the KDSM's tet vertices (DESIGN.md §4; paper §3).
//
//   v_k(θ_b) = Σ_i w_ki · T_{j_ki}(θ_b) · v_k        for every pose b and vertex k
//
// One interface, two backends side by side: lbs_cpu.cpp (the oracle, OpenMP threaded) and
// lbs_vk.cpp + compute_shaders/lbs.comp. A kernel object keeps the rig (rest positions and
// influences, set once) and skins any number of pose batches against it, so a Vulkan
// backend uploads the rig once and reuses its pipeline for every batch.
//
// Weight rows must already sum to 1 (within kLbsWeightSumTolerance): set_rig rejects rows
// that do not, naming the vertex, rather than silently renormalising — a row that does not
// sum to 1 means the producer of the weights has a bug. normalize_lbs_weights() is there
// for producers that want to renormalise on purpose.

#include <cstdint>
#include <span>
#include <string_view>

#include "kernels/device_array.h"
#include "kernels/kernel_tally.h"

namespace kdsm::kernels {

inline constexpr uint32_t kLbsMaxInfluences = 8;
inline constexpr float kLbsWeightSumTolerance = 1e-4f;

// The rig: constant across poses.
struct LbsRig {
  std::span<const float> rest;       // #V×3 rest positions, metres, model frame
  std::span<const uint32_t> joints;  // #V×K joint index of each influence, < num_joints
  std::span<const float> weights;    // #V×K weights, ≥ 0, each row sums to 1
  uint32_t influences = 0;           // K, 1..kLbsMaxInfluences (unused slots: weight 0)
  uint32_t num_joints = 0;           // J
};

// Push-constant block of compute_shaders/lbs.comp (one dispatch = one chunk of a batch).
struct LbsParams {
  uint32_t num_out_vertices;      // #I of the whole batch (row length of the output)
  uint32_t influences;            // K
  uint32_t num_joints;            // J
  uint32_t use_indices;           // 1: output vertex i skins rest vertex indices[i]
  uint32_t vertex_begin;          // first output vertex of this chunk
  uint32_t vertex_count;          // output vertices in this chunk
  uint32_t pose_count;            // poses in this chunk
  uint32_t poses_per_invocation;  // poses one invocation loops over
  uint32_t transform_offset;      // vec4 offset of the chunk's first pose in binding 4
  uint32_t out_offset;            // float offset of the chunk's first output in binding 5
};
static_assert(sizeof(LbsParams) == 40, "must match the push-constant block of lbs.comp");

// Renormalises every row of `weights` (#V×K) to sum to 1; a row of zeros becomes
// (1, 0, …) on its first influence. Negative weights are clamped to 0 first.
void normalize_lbs_weights(std::span<float> weights, uint32_t influences);

// Checks a rig: shapes, K range, joint indices, finite non-negative weights summing to 1.
// Throws kdsm::Error (stage "lbs", kind kInput) naming the first offending vertex.
void validate_lbs_rig(const LbsRig& rig);

// The one-shot oracle: skins every pose of `transforms` (B×J×12: each T_j(θ_b) as a 3×4
// row-major matrix, rotation|translation, metres) at the vertices `indices` (#I, empty = all
// #V) into `out` (B×I×3, pose-major: out[(b·I + i)·3 + c]). Multi-threaded. Does not
// validate: call validate_lbs_rig / the kernel class for checked use.
void lbs_cpu(const LbsRig& rig, std::span<const float> transforms,
             std::span<const uint32_t> indices, std::span<float> out);

class LbsKernel {
 public:
  virtual ~LbsKernel() = default;

  // Validates and keeps the rig (the backend copies or uploads it; the spans may die).
  void set_rig(const LbsRig& rig);

  // Skins a batch against the rig. transforms: B×J×12 floats, finite; indices: #I vertex
  // indices < #V or empty for all; out: B×I×3 floats. Throws kdsm::Error on bad shapes.
  void run(std::span<const float> transforms, std::span<const uint32_t> indices,
           std::span<float> out);

  // Skins a batch of all #V vertices as run() does but reads nothing back: the output stays
  // on the device (device_output()) for another kernel, and read_rows() fetches the rows the
  // host needs. Only where keeps(B) (a Vulkan backend whose one binding holds the B×V×3
  // output; never the CPU, whose run() writes the host array directly).
  void run_kept(std::span<const float> transforms);
  virtual bool keeps(size_t num_poses) const { return false; }
  // Rows of the last run's output to the host: out[3k .. 3k + 3) = output vertex rows[k],
  // row b·I + i for vertex i of pose b. Tallied apart from the runs (read_tally(): one run
  // a call, its bytes the rows up and out down), so a stage table can show both.
  void read_rows(std::span<const uint32_t> rows, std::span<float> out);
  const KernelTally& read_tally() const { return read_tally_; }

  virtual std::string_view backend_name() const = 0;
  // Time the device spent on the last run() in milliseconds: timestamp queries on
  // Vulkan, the compute loop's wall time on the CPU.
  double last_device_ms() const { return last_device_ms_; }
  const KernelTally& tally() const { return tally_; }  // kernel_tally.h: its runs so far
  // The last run's output (B×I×3 floats) where it still lies on the device, for another
  // kernel of this backend to read without a round trip through the host (point-in-tet's
  // run_batch); valid until the next run. Null on the CPU, and when the run was too large
  // to stay on the device whole.
  virtual const DeviceArray* device_output() const { return nullptr; }

  uint32_t num_vertices() const { return num_vertices_; }
  uint32_t num_joints() const { return num_joints_; }
  uint32_t influences() const { return influences_; }

 protected:
  virtual void do_set_rig(const LbsRig& rig) = 0;
  // out empty: run_kept (only where keeps(num_poses)).
  virtual void do_run(std::span<const float> transforms, std::span<const uint32_t> indices,
                      uint32_t num_poses, std::span<float> out) = 0;
  virtual void do_read_rows(std::span<const uint32_t> rows, std::span<float> out);
  double last_device_ms_ = 0.0;
  KernelTally tally_;
  KernelTally read_tally_;  // do_read_rows's stream adds to it

 private:
  uint32_t num_vertices_ = 0;
  uint32_t num_joints_ = 0;
  uint32_t influences_ = 0;
  uint64_t last_rows_ = 0;  // B×I of the last run
  size_t check_transforms(std::span<const float> transforms) const;  // B
};

}  // namespace kdsm::kernels

#include <memory>

namespace kdsm::kernels {

// The CPU backend (lbs_cpu.cpp).
std::unique_ptr<LbsKernel> make_lbs_cpu();
// The Vulkan backend on the process's device (lbs_vk.cpp; only in builds with KDSM_VULKAN).
// Throws kdsm::Error (kDevice) when no Vulkan device is usable.
std::unique_ptr<LbsKernel> make_lbs_vk();

}  // namespace kdsm::kernels

namespace kdsm::kernels {

// Element-wise comparison of two LBS outputs for the same batch, for conformance checks.
// The error of an output coordinate is |a − b| divided by the magnitude of the terms summed
// into it, s = Σ_i w_i (|T_c0 x| + |T_c1 y| + |T_c2 z| + |T_c3|) — the scale a float
// round-off error is proportional to — so a coordinate that cancels to near zero is not
// judged against its own tiny value.
struct LbsComparison {
  double max_rel_error = 0.0;
  size_t worst = 0;       // flat index into the output of the worst coordinate
  size_t non_finite = 0;  // coordinates where either side is NaN or ±inf
  size_t differing = 0;   // finite coordinates whose bits differ (the backends round alike: 0)
};
LbsComparison compare_lbs(const LbsRig& rig, std::span<const float> transforms,
                          std::span<const uint32_t> indices, std::span<const float> a,
                          std::span<const float> b);

}  // namespace kdsm::kernels
