#pragma once
// Point-in-tet candidates over the deformed KDSM, and their pruning to distinct parents
// (paper §5–6; DESIGN.md §5).
//
//   BVH      built once from the rest tets (TetBvh: a balanced binary tree, each node's
//            tets split at the median of their rest centroids along the longest axis,
//            leaves of ≤ leaf_size tets, stored breadth-first so a refit runs level by
//            level) and refit per pose: a leaf's
//            box bounds its deformed tets, thickened by `margin`; a parent's bounds its
//            two children. (A refit, not a rebuild: the topology is fixed, the KDSM moves
//            smoothly; bench_point_in_tet measures what that costs in query time.)
//   query    for every point p, every tet whose barycentric coordinates are all ≥ −ε
//            (ε in barycentric units, i.e. relative to the tet's size), with them.
//            Barycentrics in float by one formula in both backends (point_in_tet_bary):
//            w_a = det(B,C,D), w_b = det(A,D,C), w_c = det(A,B,D), w_d = det(A,C,B) with
//            A = a − p … D = d − p, λ = w / Σw; a tet with |Σw| ≤ 1e-30 is skipped.
//            Per point the candidates are listed by ascending tet index (CSR).
//   prune    paper §6: sort by minimum barycentric, largest first (ties: lower tet index);
//            keep the first; delete every later tet that shares a vertex with the face
//            opposite the kept tet's smallest-weight vertex (ties: the lower corner); keep
//            the next survivor; repeat. The survivors, in that order, are the parents.
//
// One interface, two backends: point_in_tet_cpu.cpp (the oracle; it walks a 4-wide
// collapse of the same tree with SSE box tests, or sweeps the leaves over a grid of the
// points — the same leaves either way, so the same candidates; see QueryStrategy) and
// point_in_tet_vk.cpp + compute_shaders/point_in_tet_*.comp.
#include <cstdint>
#include <memory>
#include <span>
#include <string_view>
#include <vector>

#include "kernels/device_array.h"
#include "kernels/kernel_tally.h"

namespace kdsm::kernels {

struct TetBvh {
  uint32_t leaf_size = 0;
  std::vector<uint32_t> leaf_tets;    // #T tet indices in leaf order
  // Node n: a leaf when count[n] > 0 (its tets: leaf_tets[first[n] .. first[n] + count[n]));
  // else its children are nodes first[n] and first[n] + 1. Node 0 is the root.
  std::vector<uint32_t> first, count;
  std::vector<uint32_t> level_start;  // nodes of depth d: [level_start[d], level_start[d+1])

  size_t num_nodes() const { return first.size(); }
  size_t depth() const { return level_start.size() - 1; }
};

// rest_vertices #V×3 (metres), tets #T×4. Deterministic (ties in Morton code by tet index).
// The default leaf of 16 tets (the CPU sweep's largest): on the sample KDSM (457 783 tets,
// 7 696 points, one thread) the sweep takes 5.0 ms against 5.4 at 8 and 6.1 at 4, its
// per-leaf work (box, cells, rows) done a quarter as often. The candidates do not depend on
// the leaf size.
TetBvh build_tet_bvh(std::span<const float> rest_vertices, std::span<const uint32_t> tets,
                     uint32_t leaf_size = 16);

// The four barycentrics of p in tet (a, b, c, d) by the formula above; false for a
// degenerate tet. Shared by the CPU backend and mirrored exactly in the shaders.
bool point_in_tet_bary(const float* p, const float* a, const float* b, const float* c,
                       const float* d, float* bary);

// Candidates per point, CSR.
struct TetCandidates {
  std::vector<uint32_t> offsets;  // #P+1
  std::vector<uint32_t> tets;     // tet of each entry
  std::vector<float> bary;        // 4 per entry
  size_t num_points() const { return offsets.empty() ? 0 : offsets.size() - 1; }
  size_t count(size_t p) const { return offsets[p + 1] - offsets[p]; }
};

// How the CPU backend finds each point's leaves (the Vulkan backend always traverses).
// Both test the same leaves' boxes and tets with the same operations, so they return the
// same candidates bit for bit (tests/test_point_in_tet.cpp checks it).
//   kTraverse  every point walks the tree (a 4-wide collapse, SSE box tests): cost ∝ points.
//   kSweep     every leaf visits the points in its box through a uniform grid over the
//              points (point_in_tet_cpu.cpp): cost ∝ tets, ~3× cheaper for a whole cloth.
//              Runs of 8 leaves whose vertices' box holds no point are skipped whole,
//              before any leaf box is made (exact: a leaf's box lies in its run's).
//   kAuto      kTraverse only when the tree's boxes are already fitted to these vertices
//              (the same vertices as the last run, e.g. repeated rest embeddings) and
//              points · kSweepTetsPerPoint < tets; else kSweep (leaves of ≤ 16 tets). A
//              refit costs more than a sweep: bench_point_in_tet's BM_point_in_tet/points/* and
//              BM_point_in_tet/same_pose/* measure the break-even.
enum class QueryStrategy { kAuto, kTraverse, kSweep };
inline constexpr size_t kSweepTetsPerPoint = 150;

struct PointInTetParams {
  float margin = 1e-3f;   // box thickening, metres
  float epsilon = 1e-4f;  // barycentric tolerance
  QueryStrategy strategy = QueryStrategy::kAuto;
  float sweep_cell = 1.0f;  // kSweep's grid cell: the points' box volume per point, cube root, times this
};

// Pruning of one point's candidates (entries [begin, end) of `in`), appended to `out_tets`
// and `out_bary` — the reference both backends follow. tets: #T×4 vertex indices.
void prune_candidates(std::span<const uint32_t> tets, const TetCandidates& in, size_t point,
                      std::vector<uint32_t>& out_tets, std::vector<float>& out_bary);

// One pose's answer in a batch (PointInTetKernel::run_batch).
struct PointInTetResult {
  TetCandidates candidates;  // offsets always (the counts); tets and bary when asked
  TetCandidates parents;     // when asked
  size_t inverted_tets = 0;  // the pose's tets of signed volume ≤ 0 (count_inverted_tets), when asked
};

// The vertices of a batch of B poses: `host` holds B×V×3 floats (pose-major), or V×3 that
// every pose shares (a rest KDSM: uploaded once for the batch). `device`, when set, is the
// same B×V×3 floats already in this backend's device memory (LbsKernel::device_output());
// a Vulkan kernel copies them there on the device instead of uploading `host`. `host` may
// be empty when `device` is set (LbsKernel::run_kept: the host never had them); the CPU
// backend then has nothing to read and throws.
struct BatchVertices {
  std::span<const float> host;
  const DeviceArray* device = nullptr;
  size_t floats() const { return host.empty() && device ? device->bytes() / 4 : host.size(); }
};

// What run_batch returns per pose.
struct PointInTetWant {
  bool candidate_lists = false;  // the candidates' tets and barycentrics, not only their counts
  bool parents = true;
  // The parents' barycentrics; false: parents.bary is empty (Method 1 recomputes the chosen
  // parent's in double, and a device does not read them back).
  bool parent_barycentrics = true;
  // Each pose's inverted tets (PointInTetResult::inverted_tets): on a device where the
  // vertices are, so the host needs none of them for the count.
  bool inverted_tets = false;
};

class PointInTetKernel {
 public:
  virtual ~PointInTetKernel() = default;

  // The mesh topology and its BVH (built from the rest positions); kept for every pose.
  // Throws kdsm::Error (stage "embed", kInput) on a tet index ≥ num_vertices.
  void set_mesh(std::span<const uint32_t> tets, uint32_t num_vertices, const TetBvh& bvh);

  // One pose: vertices #V×3 deformed positions, points #P×3. Fills the candidates and the
  // pruned parents (either may be null). Throws kdsm::Error on bad shapes.
  void run(std::span<const float> vertices, std::span<const float> points,
           const PointInTetParams& params, TetCandidates* candidates, TetCandidates* parents);

  // B poses at once (B = points.size(); points[b]: pose b's #P_b×3), the same candidates and
  // parents as B calls of run(). On Vulkan the whole batch is one submit (two when the
  // candidate arrays must grow), its vertices taken from vertices.device when given. One
  // tally run per batch. Throws kdsm::Error on bad shapes.
  void run_batch(const BatchVertices& vertices, std::span<const std::span<const float>> points,
                 const PointInTetParams& params, const PointInTetWant& want,
                 std::span<PointInTetResult> results);

  // Pose b's points of the last run or run_batch where they lie on this backend's device,
  // for another kernel to copy there instead of taking them from the host again (Method
  // 2's frames read the ground truth the query sent up); valid until the next run. Null on
  // the CPU, and for a pose with no points.
  virtual const DeviceArray* device_points(size_t b) const { return nullptr; }
  virtual std::string_view backend_name() const = 0;
  double last_device_ms() const { return last_device_ms_; }
  const KernelTally& tally() const { return tally_; }  // kernel_tally.h: its runs so far

 protected:
  virtual void do_set_mesh(std::span<const uint32_t> tets, const TetBvh& bvh) = 0;
  virtual void do_run(std::span<const float> vertices, std::span<const float> points,
                      const PointInTetParams& params, TetCandidates* candidates,
                      TetCandidates* parents) = 0;
  // Default: do_run per pose (the CPU backend; its query is threaded within a pose).
  // vertices.host has B×V×3 or V×3 floats (checked).
  virtual void do_run_batch(const BatchVertices& vertices, std::span<const std::span<const float>> points,
                            const PointInTetParams& params, const PointInTetWant& want,
                            std::span<PointInTetResult> results);
  double last_device_ms_ = 0.0;
  KernelTally tally_;
  uint32_t num_vertices_ = 0, num_tets_ = 0;
  std::vector<uint32_t> mesh_tets_;  // the mesh's, for the default run_batch's inverted-tet count
};

std::unique_ptr<PointInTetKernel> make_point_in_tet_cpu();

// The tets (#T×4 indices into vertices #V×3) whose signed volume is not positive (NaN
// included): det[b − a, c − a, d − a] ≤ 0, the differences and the determinant in double,
// one order of operations for every tet (four at a time in SIMD lanes, the rest alone;
// compiled without contraction), so the count does not depend on how they are grouped.
// The CPU backend's run_batch counts with it; the Vulkan backend's by the same operations in
// compute_shaders/tet_inverted.comp (doubles in the shader, where the device has them).
size_t count_inverted_tets(std::span<const uint32_t> tets, std::span<const float> vertices);

// Per-node boxes of the BVH over the deformed tets, #N×6 (min xyz, max xyz), for the CPU
// backend and for tests of the Vulkan refit.
std::vector<float> refit_tet_bvh(const TetBvh& bvh, std::span<const uint32_t> tets,
                                 std::span<const float> vertices, float margin);

}  // namespace kdsm::kernels
