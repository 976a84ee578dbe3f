// The network's forward pass (kernels/conv_transpose.h, net/network.h): the CPU kernel
// against a plain double-precision evaluation of the unfused network (batch norm and the
// output normalisation applied as separate steps), and the Vulkan kernel against the CPU
// one, on fresh seeded random weights and inputs, outputs poisoned with NaN first.
//
// Tolerance: 1e-4 norm-wise relative error (kernels::conv_relative_error) against the double
// evaluation and 1e-5 between the backends, and 1e-5 element-wise (kElementwiseTolerance). A layer sums Cin·4 products (≤ 2 048 in these cases) in float in two
// different orders; the rounding error grows like √n·2⁻²⁴ ≈ 3e-6 per layer and six layers
// compound to well under 1e-4, while a wrong tap, channel or folding gives O(1).
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "kernels/conv_transpose.h"
#include "kernels/conv_transpose_vk.h"
#include "net/network.h"
#include "tests/vk_test_env.h"

namespace kdsm {
namespace {

// Element-wise (kernels::conv_elementwise_error): each example's image channel judged on its
// own scale, elements below 1 % of the channel's largest |value| against that 1 %. fp32,
// relative 1e-5 (DESIGN.md §11): the two sums' orders differ by a few ulps a layer, measured
// here ≤ 1.2e-6 over every case; a wrong tap or channel gives O(1).
constexpr double kElementwiseTolerance = 1e-5;

using net::LayerWeights;
using net::Network;
using net::NetSpec;

// The unfused network in double: conv, + bias, batch norm (running statistics), ReLU; the
// last layer's output de-normalised. inputs batch × 90 → batch × 6×R×R channel-major.
std::vector<double> reference_forward(const Network& n, const std::vector<float>& inputs, size_t batch) {
  std::vector<double> out;
  for (size_t b = 0; b < batch; ++b) {
    std::vector<double> x(inputs.begin() + std::ptrdiff_t(b * n.spec.inputs),
                          inputs.begin() + std::ptrdiff_t((b + 1) * n.spec.inputs));  // C × 1 × 1
    size_t s = 1;
    for (size_t li = 0; li < n.layers.size(); ++li) {
      const LayerWeights& l = n.layers[li];
      const size_t k = l.kernel, o = (s - 1) * l.stride + k - 2 * l.padding;
      std::vector<double> y(size_t(l.out_channels) * o * o, 0.0);  // channel-major
      for (size_t ci = 0; ci < l.in_channels; ++ci) {
        for (size_t iy = 0; iy < s; ++iy) {
          for (size_t ix = 0; ix < s; ++ix) {
            const double v = x[(ci * s + iy) * s + ix];
            for (size_t co = 0; co < l.out_channels; ++co) {
              for (size_t ky = 0; ky < k; ++ky) {
                for (size_t kx = 0; kx < k; ++kx) {
                  const long oy = long(iy * l.stride + ky) - long(l.padding), ox = long(ix * l.stride + kx) - long(l.padding);
                  if (oy < 0 || ox < 0 || oy >= long(o) || ox >= long(o)) continue;
                  y[(co * o + size_t(oy)) * o + size_t(ox)] += v * l.weight[((ci * l.out_channels + co) * k + ky) * k + kx];
                }
              }
            }
          }
        }
      }
      for (size_t co = 0; co < l.out_channels; ++co) {
        for (size_t p = 0; p < o * o; ++p) {
          double& v = y[co * o * o + p];
          v += l.bias[co];
          if (l.has_batch_norm()) {
            v = (v - l.bn_mean[co]) / std::sqrt(double(l.bn_var[co]) + n.spec.bn_eps) * l.bn_weight[co] + l.bn_bias[co];
            v = std::max(v, 0.0);
          } else {
            v = v * n.norm_std[co] + n.norm_mean[co];
          }
        }
      }
      x = std::move(y);
      s = o;
    }
    out.insert(out.end(), x.begin(), x.end());
  }
  return out;
}

std::vector<float> random_inputs(size_t n, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);  // rotation-matrix entries
  std::vector<float> x(n);
  for (float& v : x) v = u(rng);
  return x;
}

NetSpec spec_of(uint32_t resolution, std::vector<uint32_t> widths) {
  NetSpec s;
  s.resolution = resolution;
  s.widths = std::move(widths);
  return s;
}

// Jin et al.'s shape (network.h): an 8×8 start and a final 3×3 stride-1 layer, so one more
// hidden width than spec_of for the same resolution.
NetSpec jin_spec_of(uint32_t resolution, std::vector<uint32_t> widths) {
  NetSpec s = spec_of(resolution, std::move(widths));
  s.start = 8;
  s.final_kernel = 3;
  return s;
}

std::vector<float> run(kernels::ConvTransposeKernel& k, const std::vector<float>& x, size_t batch) {
  std::vector<float> out(batch * k.network().output_size(), std::numeric_limits<float>::quiet_NaN());
  k.run(x, batch, out);
  return out;
}

double error_against(const std::vector<float>& a, const std::vector<double>& ref) {
  std::vector<float> r(ref.begin(), ref.end());
  return kernels::conv_relative_error(a, r);
}

// Element-wise, each image channel on its own scale (kernels::conv_elementwise_error).
kernels::ConvTransposeErrorReport elementwise(const kernels::ConvTransposeKernel& k, const std::vector<float>& a,
                                     const std::vector<float>& b, size_t batch) {
  const kernels::ConvTransposeLayer& last = k.network().layers.back();
  return kernels::conv_elementwise_error(a, b, batch, last.out_channels, last.out_size());
}

TEST(ConvTranspose, FoldedCpuMatchesTheUnfusedNetworkInDouble) {
  struct Case {
    uint32_t resolution;
    std::vector<uint32_t> widths;
    size_t batch;
  };
  const Case cases[] = {{8, {7}, 1}, {16, {32, 5}, 3}, {32, {24, 12, 6}, 2}, {64, {16, 9, 8, 3}, 5}};
  const Case jin_cases[] = {{16, {20, 9}, 2}, {32, {12, 7, 5}, 3}};
  uint64_t seed = 11;
  std::vector<NetSpec> specs;
  for (const Case& c : cases) specs.push_back(spec_of(c.resolution, c.widths));
  for (const Case& c : jin_cases) specs.push_back(jin_spec_of(c.resolution, c.widths));
  for (size_t i = 0; i < specs.size(); ++i) {
    const Case& c = i < std::size(cases) ? cases[i] : jin_cases[i - std::size(cases)];
    const Network n = net::random_network(specs[i], seed++);
    const std::vector<float> x = random_inputs(c.batch * 90, seed++);
    auto cpu = kernels::make_conv_transpose_cpu();
    cpu->set_network(net::fold_network(n));
    const std::vector<float> y = run(*cpu, x, c.batch);
    const std::vector<double> ref = reference_forward(n, x, c.batch);
    const double e = error_against(y, ref);
    EXPECT_LT(e, 1e-4) << "R " << c.resolution << ", batch " << c.batch << ", start " << specs[i].start;
    const kernels::ConvTransposeErrorReport w = elementwise(*cpu, y, std::vector<float>(ref.begin(), ref.end()), c.batch);
    std::printf("R %u: norm-wise %.3g, %s\n", c.resolution, e, w.describe().c_str());
    EXPECT_LT(w.worst, kElementwiseTolerance) << w.describe();
  }
}

TEST(ConvTranspose, AWrongFoldIsCaught) {
  // The comparison can fail: a 1 % error in one batch norm scale is outside the tolerance,
  // and the kernel taps read transposed (ky ↔ kx) are far outside.
  const Network n = net::random_network(spec_of(16, {32, 5}), 3);
  const std::vector<float> x = random_inputs(2 * 90, 4);
  const std::vector<double> ref = reference_forward(n, x, 2);
  auto cpu = kernels::make_conv_transpose_cpu();
  Network scaled = n;
  for (float& g : scaled.layers[1].bn_weight) g *= 1.01f;
  cpu->set_network(net::fold_network(scaled));
  EXPECT_GT(error_against(run(*cpu, x, 2), ref), 1e-4);
  Network transposed = n;
  for (LayerWeights& l : transposed.layers) {
    for (size_t m = 0; m < l.weight.size(); m += 16) {
      for (size_t ky = 0; ky < 4; ++ky) {
        for (size_t kx = ky + 1; kx < 4; ++kx) std::swap(l.weight[m + ky * 4 + kx], l.weight[m + kx * 4 + ky]);
      }
    }
  }
  cpu->set_network(net::fold_network(transposed));
  EXPECT_GT(error_against(run(*cpu, x, 2), ref), 1e-2);
}

// Element-wise with a per-channel scale finds what the norm-wise measure hides: one output
// channel 1000× smaller than the others, off by 1 %, is a norm-wise error of ~1e-5 (inside
// 1e-4) and an element-wise one of ~1e-2.
TEST(ConvTranspose, ASmallChannelsErrorDoesNotHide) {
  kernels::ConvTransposeNet folded = net::fold_network(net::random_network(spec_of(16, {8, 6}), 5));
  kernels::ConvTransposeLayer& last = folded.layers.back();
  auto scale_channel = [&](kernels::ConvTransposeNet& n, size_t co, float f) {
    kernels::ConvTransposeLayer& l = n.layers.back();
    for (size_t i = co; i < l.weights.size(); i += l.out_channels) l.weights[i] *= f;
    l.bias[co] *= f;
  };
  scale_channel(folded, 3, 1e-3f);
  kernels::ConvTransposeNet wrong = folded;
  scale_channel(wrong, 3, 1.01f);
  const std::vector<float> x = random_inputs(2 * 90, 6);
  auto a = kernels::make_conv_transpose_cpu(), b = kernels::make_conv_transpose_cpu();
  a->set_network(folded);
  b->set_network(wrong);
  const std::vector<float> want = run(*a, x, 2), got = run(*b, x, 2);
  const double norm_wise = kernels::conv_relative_error(got, want);
  const kernels::ConvTransposeErrorReport w = kernels::conv_elementwise_error(got, want, 2, last.out_channels, last.out_size());
  std::printf("norm-wise %.3g, %s\n", norm_wise, w.describe().c_str());
  EXPECT_LT(norm_wise, 1e-4);
  EXPECT_GT(w.worst, 5e-3);
  EXPECT_EQ(w.channel, 3u);
  // A NaN anywhere is infinitely wrong.
  std::vector<float> nan = want;
  nan[17] = NAN;
  EXPECT_TRUE(std::isinf(kernels::conv_elementwise_error(nan, want, 2, last.out_channels, last.out_size()).worst));
}

// The Jin-style final layer is a 3×3 convolution (PyTorch Conv2d, padding 1: a correlation,
// weight Cout × Cin × 3 × 3) kept as a stride-1 transpose convolution with the taps flipped
// and the channels swapped (network.h). Evaluated here as the convolution itself, in
// double, from the network's own weights read back that way, it matches the forward pass;
// reading them unflipped does not.
TEST(ConvTranspose, TheFinal3x3LayerIsAConvolutionWithFlippedTaps) {
  const Network n = net::random_network(jin_spec_of(16, {10, 7}), 21);
  const LayerWeights& last = n.layers.back();
  ASSERT_EQ(last.kernel, 3u);
  ASSERT_EQ(last.stride, 1u);
  ASSERT_EQ(last.in_size, 16u);
  const size_t batch = 2, r = 16, cin = last.in_channels, cout = last.out_channels;
  const std::vector<float> x = random_inputs(batch * 90, 22);
  // The hidden activations entering the last layer: the network without it, batch norm and
  // ReLU of its last hidden layer applied (reference_forward of the truncated network).
  Network hidden = n;
  hidden.layers.pop_back();
  hidden.spec.out_channels = cin;
  LayerWeights& h = hidden.layers.back();
  // reference_forward de-normalises a last layer that has no batch norm; this one has it.
  ASSERT_TRUE(h.has_batch_norm());
  const std::vector<double> a = reference_forward(hidden, x, batch);  // batch × cin × r × r
  auto conv2d = [&](bool flip) {
    std::vector<double> y(batch * cout * r * r, 0.0);
    for (size_t b = 0; b < batch; ++b) {
      for (size_t co = 0; co < cout; ++co) {
        for (size_t oy = 0; oy < r; ++oy) {
          for (size_t ox = 0; ox < r; ++ox) {
            double acc = last.bias[co];
            for (size_t ci = 0; ci < cin; ++ci) {
              for (size_t ky = 0; ky < 3; ++ky) {
                for (size_t kx = 0; kx < 3; ++kx) {
                  const long iy = long(oy + ky) - 1, ix = long(ox + kx) - 1;
                  if (iy < 0 || ix < 0 || iy >= long(r) || ix >= long(r)) continue;
                  // Conv2d's weight[co][ci][ky][kx] is the transpose layer's W[ci, co, 2−ky, 2−kx].
                  const size_t tap = flip ? (2 - ky) * 3 + (2 - kx) : ky * 3 + kx;
                  acc += a[((b * cin + ci) * r + size_t(iy)) * r + size_t(ix)] * last.weight[(ci * cout + co) * 9 + tap];
                }
              }
            }
            y[((b * cout + co) * r + oy) * r + ox] = acc * n.norm_std[co] + n.norm_mean[co];
          }
        }
      }
    }
    return y;
  };
  const std::vector<double> want = reference_forward(n, x, batch);
  double flipped = 0, unflipped = 0, scale = 0;
  const std::vector<double> y = conv2d(true), z = conv2d(false);
  for (size_t i = 0; i < want.size(); ++i) {
    flipped = std::max(flipped, std::abs(y[i] - want[i]));
    unflipped = std::max(unflipped, std::abs(z[i] - want[i]));
    scale = std::max(scale, std::abs(want[i]));
  }
  std::printf("3×3 convolution against the transpose layer: %.3g flipped, %.3g unflipped (scale %.3g)\n", flipped,
              unflipped, scale);
  EXPECT_LT(flipped, 1e-12 * scale);
  EXPECT_GT(unflipped, 1e-2 * scale);
}

TEST(ConvTranspose, PresetsHaveTheirShapes) {
  const Network paper = net::make_network(NetSpec::preset("paper", 128));
  EXPECT_EQ(paper.layers.size(), 6u);
  EXPECT_NEAR(double(net::num_parameters(paper)), 3.5e6, 0.1e6);
  const kernels::ConvTransposeNet folded = net::fold_network(paper);
  EXPECT_EQ(folded.output_size(), 6u * 128 * 128);
  EXPECT_EQ(net::NetSpec::preset("small", 64).widths.size(), 4u);
  EXPECT_THROW(net::NetSpec::preset("small", 100), Error);
  EXPECT_THROW(net::NetSpec::preset("huge", 128), Error);
  // Jin-style: 1×1 → 8×8 (kernel 8), four doublings to 128², a 3×3 layer to the image.
  const Network jin = net::make_network(NetSpec::preset("jin-small", 128));
  ASSERT_EQ(jin.layers.size(), 6u);
  EXPECT_EQ(jin.layers[0].kernel, 8u);
  EXPECT_EQ(jin.layers[0].weight.size(), size_t(90) * 128 * 64);
  EXPECT_EQ(jin.layers[4].in_size, 64u);
  EXPECT_TRUE(jin.layers[4].has_batch_norm());
  EXPECT_EQ(jin.layers[5].kernel, 3u);
  EXPECT_EQ(jin.layers[5].padding, 1u);
  EXPECT_FALSE(jin.layers[5].has_batch_norm());
  const kernels::ConvTransposeNet jf = net::fold_network(jin);
  EXPECT_EQ(jf.layers[0].out_size(), 8u);
  EXPECT_EQ(jf.output_size(), 6u * 128 * 128);
  EXPECT_EQ(net::NetSpec::preset("jin", 64).widths.size(), 4u);
  EXPECT_THROW(net::NetSpec::preset("jin", 8), Error);  // 8·2^n needs n ≥ 1
  // The spec's JSON carries the shape; a default spec's JSON has neither key.
  const NetSpec back = NetSpec::parse(jin.spec.json(), "test");
  EXPECT_EQ(back.start, 8u);
  EXPECT_EQ(back.final_kernel, 3u);
  EXPECT_EQ(NetSpec::preset("small", 128).json().find("start"), std::string::npos);
}

TEST(ConvTranspose, RejectsBadShapes) {
  kernels::ConvTransposeNet bad = net::fold_network(net::random_network(spec_of(16, {8, 4}), 1));
  bad.layers[1].in_channels = 9;
  auto cpu = kernels::make_conv_transpose_cpu();
  EXPECT_THROW(cpu->set_network(bad), Error);
  cpu->set_network(net::fold_network(net::random_network(spec_of(16, {8, 4}), 1)));
  std::vector<float> x(90 * 2), y(6 * 16 * 16);
  EXPECT_THROW(cpu->run(x, 2, y), Error);  // room for one output, a batch of two
}

class ConvConformance : public ::testing::TestWithParam<std::tuple<uint32_t, size_t>> {};

// Vulkan against the CPU oracle on one network and fresh inputs, outputs poisoned.
void expect_vulkan_matches_cpu(const Network& n, size_t batch, uint64_t seed, const std::string& what) {
  const std::vector<float> x = random_inputs(batch * 90, seed);
  const kernels::ConvTransposeNet folded = net::fold_network(n);
  auto cpu = kernels::make_conv_transpose_cpu();
  auto vk = kernels::make_conv_transpose_vk();
  cpu->set_network(folded);
  vk->set_network(folded);
  const std::vector<float> a = run(*cpu, x, batch), b = run(*vk, x, batch);
  EXPECT_LT(kernels::conv_relative_error(b, a), 1e-5) << what;
  const kernels::ConvTransposeErrorReport w = elementwise(*cpu, b, a, batch);
  std::printf("%s: %s\n", what.c_str(), w.describe().c_str());
  EXPECT_LT(w.worst, kElementwiseTolerance) << what << ": " << w.describe();
  kdsm::test::expect_no_validation_messages();
}

TEST_P(ConvConformance, VulkanMatchesTheCpuOracle) {
  KDSM_REQUIRE_VULKAN();
  const auto [resolution, batch] = GetParam();
  // Widths that are not multiples of 4 exercise the padded channel groups.
  std::vector<uint32_t> widths;
  for (uint32_t r = 8, w = 37; r <= resolution; r *= 2, w = std::max(3u, w / 2)) widths.push_back(w);
  const Network n = net::random_network(spec_of(resolution, widths), 100 + resolution + batch);
  expect_vulkan_matches_cpu(n, batch, 200 + batch, "R " + std::to_string(resolution) + ", batch " + std::to_string(batch));
}

INSTANTIATE_TEST_SUITE_P(Grid, ConvConformance,
                         ::testing::Combine(::testing::Values(8u, 32u, 128u), ::testing::Values(size_t(1), size_t(3), size_t(17))),
                         [](const auto& info) {
                           return "R" + std::to_string(std::get<0>(info.param)) + "_B" +
                                  std::to_string(std::get<1>(info.param));
                         });

// The Jin-style shape on Vulkan: the 8×8 kernel of the first layer and the final 3×3
// stride-1 layer, widths not multiples of 4.
TEST(ConvConformance, JinStyleVulkanMatchesTheCpuOracle) {
  KDSM_REQUIRE_VULKAN();
  for (const size_t batch : {size_t(1), size_t(5)}) {
    const Network n = net::random_network(jin_spec_of(64, {37, 18, 9, 5}), 300 + batch);
    expect_vulkan_matches_cpu(n, batch, 400 + batch, "Jin-style R 64, batch " + std::to_string(batch));
  }
}

TEST(ConvChunking, BatchesLargerThanOneBindingRunInChunks) {
  KDSM_REQUIRE_VULKAN();
  const Network n = net::random_network(spec_of(32, {4, 4, 4}), 7);
  const kernels::ConvTransposeNet folded = net::fold_network(n);
  const size_t batch = 23;
  const std::vector<float> x = random_inputs(batch * 90, 8);
  auto cpu = kernels::make_conv_transpose_cpu();
  cpu->set_network(folded);
  kernels::ConvTransposeVkOptions o;
  // The largest activation of one example is the output, 6 × 32² floats = 24 KiB: 5 fit
  // (every layer's weights, ≤ 90 × 16 × 4 floats, fit too).
  o.max_binding_bytes = 5 * 6 * 32 * 32 * 4 + 100;
  auto vk = kernels::make_conv_transpose_vk(o);
  vk->set_network(folded);
  const std::vector<float> a = run(*cpu, x, batch), b = run(*vk, x, batch);
  const kernels::ConvTransposeVkStats s = kernels::conv_vk_stats(*vk);
  EXPECT_EQ(s.examples_per_chunk, 5u);
  EXPECT_EQ(s.submits, 5u);  // ⌈23 / 5⌉
  EXPECT_LT(kernels::conv_relative_error(b, a), 1e-5);
  EXPECT_LT(elementwise(*cpu, b, a, batch).worst, kElementwiseTolerance) << elementwise(*cpu, b, a, batch).describe();
  kdsm::test::expect_no_validation_messages();
}

}  // namespace
}  // namespace kdsm
