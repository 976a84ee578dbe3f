#pragma once
// Vulkan backend of the batched LBS (lbs.h, compute_shaders/lbs.comp), with the knobs the
// tests and benchmarks turn. Everything else reaches it through make_lbs_vk().
#include <cstdint>
#include <memory>

#include "kernels/lbs.h"

namespace kdsm::kernels {

struct LbsVkOptions {
  // Largest byte range bound to one descriptor; 0: the device's maxStorageBufferRange.
  // Batches whose output or transforms exceed it are split into chunks. Tests lower it to
  // exercise chunking on small batches.
  uint64_t max_binding_bytes = 0;
  // Largest output buffer one submit fills (a slab); 0: min(1 GiB, maxMemoryAllocationSize).
  uint64_t max_slab_bytes = 0;
  uint32_t workgroup_size = 0;        // 0: vk::default_workgroup_size
  uint32_t poses_per_invocation = 0;  // 0: 8 on CPU devices, 2 on GPUs
};

std::unique_ptr<LbsKernel> make_lbs_vk(const LbsVkOptions& options);

// Chunks and submits of the last run() of a kernel made by make_lbs_vk (for tests).
struct LbsVkStats {
  uint32_t dispatches = 0;
  uint32_t submits = 0;
};
LbsVkStats lbs_vk_stats(const LbsKernel& kernel);

}  // namespace kdsm::kernels
