#pragma once
// Vulkan backend of the forward pass (conv_transpose.h, compute_shaders/conv_transpose.comp),
// with the knobs the tests and benchmarks turn. Everything else reaches it through
// make_conv_transpose_vk().
#include <cstdint>
#include <memory>

#include "kernels/conv_transpose.h"

namespace kdsm::kernels {

// Push-constant block of compute_shaders/conv_transpose.comp (one dispatch of one layer).
struct ConvTransposeParams {
  uint32_t in_groups;  // ⌈in_channels / 4⌉: the input's vec4 groups per pixel
  uint32_t out_channels, in_size, out_size;
  uint32_t kernel, stride, padding, relu;
  uint32_t channel_groups;    // ⌈out_channels / 4⌉
  uint32_t channel_major;     // 1: the output is written (b, c, row, column)
  uint32_t invocation_begin;  // first invocation of this dispatch in the layer's grid
  uint32_t invocation_count;  // invocations in this dispatch
};
static_assert(sizeof(ConvTransposeParams) == 48, "must match the push-constant block of conv_transpose.comp");
// Output pixels one invocation computes (kPixels in the shader): a row's pixels `stride`
// apart, which share every weight load.
inline constexpr uint32_t kConvPixels = 4;

struct ConvTransposeVkOptions {
  // Largest byte range bound to one descriptor; 0: the device's maxStorageBufferRange. A
  // batch whose activations exceed it runs in chunks of examples, one submit each. Tests
  // lower it to exercise chunking.
  uint64_t max_binding_bytes = 0;
  uint32_t workgroup_size = 0;  // 0: vk::default_workgroup_size
};

std::unique_ptr<ConvTransposeKernel> make_conv_transpose_vk(const ConvTransposeVkOptions& options);

// Chunks and dispatches of the last run() of a kernel made by make_conv_transpose_vk.
struct ConvTransposeVkStats {
  uint32_t submits = 0;
  uint32_t dispatches = 0;
  uint32_t examples_per_chunk = 0;
};
ConvTransposeVkStats conv_vk_stats(const ConvTransposeKernel& kernel);

}  // namespace kdsm::kernels
