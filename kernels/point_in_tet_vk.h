#pragma once
// Vulkan backend of the point-in-tet query and pruning (point_in_tet.h,
// compute_shaders/point_in_tet_{refit,query,scan,prune}.comp), with the knobs and hooks the
// tests turn. Everything else reaches it through make_point_in_tet_vk().
//
// One run, normally one submit: upload vertices and points; refit the BVH level by level
// (deepest first, a barrier between levels); count the candidates per point; exclusive
// prefix sum of the counts on the device (point_in_tet_scan.comp); fill each point's CSR
// range in ascending tet index; prune each point's range (only when parents are asked for);
// download. The candidate arrays are sized before the counts are known (the last run's
// total with a margin); a run whose total does not fit grows them and runs fill and prune
// again in a second submit. The host only compacts the pruned ranges into a CSR.
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "kernels/point_in_tet.h"

namespace kdsm::kernels {

// Push-constant blocks of the shaders, locked to their sizes.
struct PointInTetRefitParams {  // point_in_tet_refit.comp: nodes of one level
  uint32_t node_begin;
  uint32_t node_count;
  float margin;  // metres
  uint32_t slot;  // the inverted-tet counter (point_in_tet_refit_count)
};
static_assert(sizeof(PointInTetRefitParams) == 16, "must match point_in_tet_refit.comp");

struct PointInTetQueryParams {  // point_in_tet_query.comp: count and fill
  uint32_t point_begin;
  uint32_t point_count;
  float lowest;       // −ε
  uint32_t capacity;  // entries of out_tets / out_bary
};
static_assert(sizeof(PointInTetQueryParams) == 16, "must match point_in_tet_query.comp");

struct PointInTetScanParams {  // point_in_tet_scan.comp
  uint32_t phase;              // 0 block sums, 1 scan of block sums, 2 offsets
  uint32_t n;                  // number of counts (#P)
  uint32_t num_blocks;
  uint32_t pad;
};
static_assert(sizeof(PointInTetScanParams) == 16, "must match point_in_tet_scan.comp");

struct PointInTetPruneParams {  // point_in_tet_prune.comp
  uint32_t point_begin;
  uint32_t point_count;
  uint32_t capacity;  // entries of the candidate and parent arrays
  uint32_t pad;
};
static_assert(sizeof(PointInTetPruneParams) == 16, "must match point_in_tet_prune.comp");

struct PointInTetVkOptions {
  uint32_t workgroup_size = 0;  // 0: vk::default_workgroup_size
  // Candidate entries a run makes room for and reads back (a run that finds more grows them
  // in a second submit); 0: 4 per point. Tests set 1 to force the second submit.
  uint32_t initial_capacity = 0;
  // Largest byte range bound to one descriptor; 0: the device's maxStorageBufferRange.
  // Arrays are not chunked: a run needing a larger binding throws kUnsupported.
  uint64_t max_binding_bytes = 0;
};

// Throws kdsm::Error (kDevice) when no Vulkan device is usable.
std::unique_ptr<PointInTetKernel> make_point_in_tet_vk(const PointInTetVkOptions& options);
std::unique_ptr<PointInTetKernel> make_point_in_tet_vk();

// Submits and dispatches of the last run() of a kernel made by make_point_in_tet_vk.
struct PointInTetVkStats {
  uint32_t submits = 0;
  uint32_t dispatches = 0;
};
PointInTetVkStats point_in_tet_vk_stats(const PointInTetKernel& kernel);

// Test hook: the device refit alone on `vertices` (#V×3), downloaded as #N×6 boxes in
// refit_tet_bvh's layout. `kernel` must come from make_point_in_tet_vk, after set_mesh.
std::vector<float> point_in_tet_vk_refit(PointInTetKernel& kernel, std::span<const float> vertices,
                                         float margin);

}  // namespace kdsm::kernels
