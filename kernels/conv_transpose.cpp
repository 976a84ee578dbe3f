// The forward pass's interface (conv_transpose.h): shape checks shared by both backends.
#include "kernels/conv_transpose.h"

#include <chrono>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "base/error.h"

namespace kdsm::kernels {
namespace {

[[noreturn]] void fail(const std::string& message) { throw Error("net", ErrorKind::kInput, message); }

}  // namespace

uint64_t ConvTransposeNet::macs() const {
  uint64_t n = 0;
  for (const ConvTransposeLayer& l : layers) n += l.in_values() * l.out_channels * l.kernel * l.kernel;
  return n;
}

void validate_conv_net(const ConvTransposeNet& net) {
  if (net.layers.empty()) fail("the network has no layers");
  for (size_t i = 0; i < net.layers.size(); ++i) {
    const ConvTransposeLayer& l = net.layers[i];
    const std::string name = "layer " + std::to_string(i);
    if (l.in_channels == 0 || l.out_channels == 0 || l.in_size == 0) fail(name + ": zero channels or size");
    if (l.kernel == 0 || l.stride == 0 || 2 * l.padding >= l.kernel + (l.in_size - 1) * l.stride) {
      fail(name + ": kernel " + std::to_string(l.kernel) + ", stride " + std::to_string(l.stride) + ", padding " +
           std::to_string(l.padding) + " give no output");
    }
    if (i > 0) {
      const ConvTransposeLayer& p = net.layers[i - 1];
      if (p.out_channels != l.in_channels || p.out_size() != l.in_size) {
        fail(name + ": takes " + std::to_string(l.in_channels) + "×" + std::to_string(l.in_size) + "² but layer " +
             std::to_string(i - 1) + " gives " + std::to_string(p.out_channels) + "×" + std::to_string(p.out_size()) + "²");
      }
    }
    const uint64_t nw = uint64_t(l.in_channels) * l.kernel * l.kernel * l.out_channels;
    if (l.weights.size() != nw || l.bias.size() != l.out_channels) {
      fail(name + ": " + std::to_string(l.weights.size()) + " weights and " + std::to_string(l.bias.size()) +
           " biases, expected " + std::to_string(nw) + " and " + std::to_string(l.out_channels));
    }
    const auto finite = [](float v) { return std::isfinite(v); };
    if (!std::all_of(l.weights.begin(), l.weights.end(), finite) || !std::all_of(l.bias.begin(), l.bias.end(), finite)) {
      fail(name + ": a weight or bias is not finite");
    }
  }
}

double conv_relative_error(std::span<const float> a, std::span<const float> b) {
  if (a.size() != b.size()) return INFINITY;
  double diff = 0, scale = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    if (!std::isfinite(a[i]) || !std::isfinite(b[i])) return INFINITY;
    diff = std::max(diff, std::abs(double(a[i]) - double(b[i])));
    scale = std::max(scale, std::abs(double(b[i])));
  }
  return scale > 0 ? diff / scale : diff;
}

ConvTransposeErrorReport conv_elementwise_error(std::span<const float> a, std::span<const float> b, size_t batch,
                                       size_t channels, size_t size, double floor) {
  ConvTransposeErrorReport r;
  const size_t plane = size * size;
  if (a.size() != b.size() || a.size() != batch * channels * plane) {
    r.worst = INFINITY;
    return r;
  }
  for (size_t e = 0; e < batch; ++e) {
    for (size_t c = 0; c < channels; ++c) {
      const size_t base = (e * channels + c) * plane;
      double m = 0;
      for (size_t p = 0; p < plane; ++p) m = std::max(m, std::abs(double(b[base + p])));
      for (size_t p = 0; p < plane; ++p) {
        const double x = a[base + p], y = b[base + p];
        const double err = std::isfinite(x) && std::isfinite(y)
                               ? std::abs(x - y) / std::max({std::abs(y), floor * m, 1e-30})
                               : INFINITY;
        if (err > r.worst || (std::isinf(err) && !std::isinf(r.worst))) {
          r = {err, e, c, p, a[base + p], b[base + p], m};
        }
      }
    }
  }
  return r;
}

std::string ConvTransposeErrorReport::describe() const {
  char line[200];
  std::snprintf(line, sizeof line, "element-wise error %.3g at example %zu, channel %zu, pixel %zu: %.9g against %.9g (channel's largest |value| %.3g)",
                worst, example, channel, pixel, double(got), double(want), channel_scale);
  return line;
}

void ConvTransposeKernel::set_network(const ConvTransposeNet& net) {
  validate_conv_net(net);
  net_ = net;
  do_set_network(net_);
}

void ConvTransposeKernel::run(std::span<const float> inputs, size_t batch, std::span<float> out) {
  if (net_.layers.empty()) throw Error("net", ErrorKind::kUsage, "forward pass before set_network");
  if (inputs.size() != batch * net_.input_size()) {
    fail("forward pass: " + std::to_string(inputs.size()) + " input values for a batch of " + std::to_string(batch) +
         " × " + std::to_string(net_.input_size()));
  }
  if (out.size() != batch * net_.output_size()) {
    fail("forward pass: room for " + std::to_string(out.size()) + " outputs, the batch gives " +
         std::to_string(batch * net_.output_size()));
  }
  last_device_ms_ = 0;
  if (batch == 0) return;
  const auto start = std::chrono::steady_clock::now();
  do_run(inputs, batch, out);
  tally_.add_run(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count(),
                 last_device_ms_);
}

}  // namespace kdsm::kernels
