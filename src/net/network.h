#pragma once
// The network that learns d(θ) from the pose (paper §7 "Network Training", after Jin et
// al.; DESIGN.md §9): 90 inputs as a 90×1×1 image, a transpose convolution to S×S (S = 4,
// kernel 4), then stride-2 transpose convolutions (kernel 4, padding 1) doubling the size
// up to R×R, each hidden layer followed by batch norm and ReLU, the last one giving the 6
// image channels (d of the front, 0–2, and back, 3–5) with neither.
//
// The Jin-style presets ("jin", "jin-small") follow Jin et al.'s decoder as issue 20 names
// it: an 8×8 start (kernel 8) and, after the last doubling (now a hidden layer too), a
// final 3×3 stride-1 layer giving the image. That layer is kept as a transpose convolution
// (kernel 3, padding 1): a stride-1 convolution and a stride-1 transpose convolution are the
// same map with the taps flipped and Cin, Cout swapped, so the model file stays one layer
// type and the kernels need nothing new (tests/test_conv_transpose.cpp checks the identity).
//
// The network predicts normalised images, (image − mean_c) / std_c per channel c over the
// covered pixels of the training set; the normalisation travels with the weights and is
// folded, with batch norm, into the forward pass's last layer (fold_network), so the
// kernels' output is the image itself.
//
// Weights are kept in PyTorch's layout (ConvTranspose2d weight Cin × Cout × k × k) under
// PyTorch-style names, so the model file (model_file.h) reads the same in Python.
#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "kernels/conv_transpose.h"

namespace kdsm::net {

// One layer's shape: a transpose convolution of in_channels × in_size² to out_channels.
struct LayerShape {
  uint32_t in_channels = 0, out_channels = 0, in_size = 1, kernel = 4, stride = 1, padding = 0;
  bool batch_norm = false;  // hidden layers: batch norm and ReLU follow
  uint32_t out_size() const { return (in_size - 1) * stride + kernel - 2 * padding; }
};

struct NetSpec {
  uint32_t inputs = 90;
  uint32_t resolution = 128;  // R: start·2^n, n ≥ 1
  uint32_t out_channels = 6;
  uint32_t start = 4;         // S, the first layer's output size (and kernel): 4, or 8 (Jin)
  uint32_t final_kernel = 0;  // 0: the last doubling gives the image; k (odd): a final k×k
                              // stride-1 layer does (Jin: 3)
  // Channels of the hidden layers: layer 0 (1→S) and each doubling, the last doubling only
  // when a final layer follows: n, or n + 1 with final_kernel.
  std::vector<uint32_t> widths;
  float bn_eps = 1e-5f;

  // "small" (trains on two CPU cores in minutes: 128 channels halving per layer, at least
  // 8), "paper" (512 halving, at least 16: 3.5 M parameters at R = 128), and their
  // Jin-style twins "jin-small" and "jin" (the same widths, 8×8 start, final 3×3 layer).
  // Throws kdsm::Error (kUsage) for another name or a resolution that is not S·2^n, n ≥ 1.
  static NetSpec preset(std::string_view name, uint32_t resolution = 128);
  // Layers: widths.size() + 1. Throws kdsm::Error (stage "net", kInput) when the widths do
  // not fit the resolution.
  size_t num_layers() const;
  // Layer i's shape (i < num_layers()), from the spec alone: nothing is allocated, so a
  // model file's header can be checked against it first.
  LayerShape layer(size_t i) const;
  void validate() const;
  // One line of JSON: {"inputs": 90, "resolution": 128, "out_channels": 6, "widths": [...],
  // "kernel": 4, "bn_eps": 1e-05}, with "start" and "final_kernel" after "kernel" when not
  // the defaults (so a default network's file is what it was); parse reads it back (throws
  // kdsm::Error kInput).
  std::string json() const;
  static NetSpec parse(const std::string& json, const std::string& where);
};

// A layer's shape (NetSpec::layer) and its weights.
struct LayerWeights : LayerShape {
  std::vector<float> weight;  // Cin × Cout × k × k (PyTorch ConvTranspose2d)
  std::vector<float> bias;    // Cout
  // Batch norm of a hidden layer (γ, β, running mean and variance); empty on the last layer.
  std::vector<float> bn_weight, bn_bias, bn_mean, bn_var;
  bool has_batch_norm() const { return !bn_weight.empty(); }
};

struct Network {
  NetSpec spec;
  std::vector<LayerWeights> layers;
  std::vector<float> norm_mean, norm_std;    // out_channels each: image = output·std + mean
  std::map<std::string, std::string> info;   // target, dataset, epochs, … (model file metadata)
};

// The layers of a spec with zeroed weights, unit batch norm and identity normalisation.
Network make_network(const NetSpec& spec);
// Weights drawn uniformly in ±1/√(Cin·k²) (PyTorch's default scale), batch norm statistics
// and normalisation drawn near identity; seeded. For tests and benchmarks.
Network random_network(const NetSpec& spec, uint64_t seed);
size_t num_parameters(const Network& network);

// The forward pass's layers: batch norm and the output normalisation folded into the
// weights and biases, ReLU on every hidden layer, weights in the kernels' layout.
kernels::ConvTransposeNet fold_network(const Network& network);

}  // namespace kdsm::net
