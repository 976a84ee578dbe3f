#pragma once
// The network's forward pass: a stack of transpose convolutions (Jin et al., as the paper
// adapts them, §7; DESIGN.md §9), batch norm already folded into each layer's weights and
// bias (net/network.h), ReLU fused.
//
//   y[b, co, oy, ox] = bias[co] + Σ_ci Σ_ky,kx x[b, ci, iy, ix] · W[ci, co, ky, kx]
//       over oy = iy·stride − padding + ky, ox = ix·stride − padding + kx   (PyTorch's
//       ConvTranspose2d), then max(y, 0) when the layer has ReLU.
//
// Activations between layers are channels-last (b, row, column, channel); the network's
// input is B × C₀ (a 1×1 image) and its output B × C × R × R channel-major, the layout of
// the dataset's images. One interface, two backends: conv_transpose_cpu.cpp (the oracle:
// per layer one GEMM of the inputs by every tap's weights, Eigen, then a gather of each
// output pixel's taps in a fixed order) and conv_transpose_vk.cpp +
// compute_shaders/conv_transpose.comp (one invocation per output pixel and 4 channels,
// every layer of a chunk of the batch in one command buffer, the batch chunked so no
// binding exceeds the device's limit).
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "kernels/kernel_tally.h"

namespace kdsm::kernels {

struct ConvTransposeLayer {
  uint32_t in_channels = 0, out_channels = 0;
  uint32_t in_size = 1;  // square input images of in_size × in_size
  uint32_t kernel = 4, stride = 2, padding = 1;
  bool relu = true;
  // Cin × k × k × Cout: weights[((ci·k + ky)·k + kx)·Cout + co] = W[ci, co, ky, kx].
  std::vector<float> weights;
  std::vector<float> bias;  // Cout
  uint32_t out_size() const { return (in_size - 1) * stride + kernel - 2 * padding; }
  uint64_t in_values() const { return uint64_t(in_channels) * in_size * in_size; }
  uint64_t out_values() const { return uint64_t(out_channels) * out_size() * out_size(); }
};

struct ConvTransposeNet {
  std::vector<ConvTransposeLayer> layers;
  uint64_t input_size() const { return layers.empty() ? 0 : layers.front().in_values(); }
  uint64_t output_size() const { return layers.empty() ? 0 : layers.back().out_values(); }
  // Multiply-adds of one example's forward pass.
  uint64_t macs() const;
};

// Checks a network: at least one layer, each layer's input the previous one's output
// (channels and size), kernel ≥ 1, stride ≥ 1, 2·padding < kernel, weights and bias of
// their sizes and finite. Throws kdsm::Error (stage "net", kInput) naming the layer.
void validate_conv_net(const ConvTransposeNet& net);

// Relative error of a forward pass against a reference: max |a − b| / max |b| (norm-wise,
// so an output near zero is judged on the output's scale); NaN anywhere gives +inf.
double conv_relative_error(std::span<const float> a, std::span<const float> b);

// Element-wise relative error of images a against a reference b, both batch × channels ×
// size × size, channel-major: the largest |a − b| / max(|b|, floor · m) over every element,
// where m is the largest |b| of that element's image channel (one example, one channel).
// Each channel is judged on its own scale, so a small channel's error cannot hide behind a
// large one; the floor keeps elements that cancel to ~0 from dividing by nothing. NaN or
// Inf anywhere, or sizes that disagree, give worst = +inf.
struct ConvTransposeErrorReport {
  double worst = 0;             // the largest element-wise error
  size_t example = 0, channel = 0, pixel = 0;  // where (pixel = row · size + column)
  float got = 0, want = 0;      // a and b there
  double channel_scale = 0;     // m there
  std::string describe() const;  // one line: the error, where, the values
};
ConvTransposeErrorReport conv_elementwise_error(std::span<const float> a, std::span<const float> b, size_t batch,
                                       size_t channels, size_t size, double floor = 1e-2);

class ConvTransposeKernel {
 public:
  virtual ~ConvTransposeKernel() = default;

  // Validates and keeps the network (the Vulkan backend uploads its weights once).
  void set_network(const ConvTransposeNet& net);

  // inputs: batch × input_size() floats; out: batch × output_size() floats, channel-major
  // images. Any batch size (0 does nothing). Throws kdsm::Error on bad shapes.
  void run(std::span<const float> inputs, size_t batch, std::span<float> out);

  virtual std::string_view backend_name() const = 0;
  // Milliseconds of the last run: GPU time (timestamps) on Vulkan, wall time on the CPU.
  double last_device_ms() const { return last_device_ms_; }
  const KernelTally& tally() const { return tally_; }  // kernel_tally.h: its runs so far
  const ConvTransposeNet& network() const { return net_; }

 protected:
  virtual void do_set_network(const ConvTransposeNet& net) = 0;
  virtual void do_run(std::span<const float> inputs, size_t batch, std::span<float> out) = 0;
  double last_device_ms_ = 0.0;
  KernelTally tally_;
  ConvTransposeNet net_;
};

std::unique_ptr<ConvTransposeKernel> make_conv_transpose_cpu();
// The Vulkan backend on the process's device (only in builds with KDSM_VULKAN); throws
// kdsm::Error (kDevice) when no device is usable.
std::unique_ptr<ConvTransposeKernel> make_conv_transpose_vk();

}  // namespace kdsm::kernels
