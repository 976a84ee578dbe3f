// Vulkan backend of the forward pass (conv_transpose_vk.h): uploads, binds, dispatches,
// reads back. The arithmetic lives in compute_shaders/conv_transpose.comp.
//
// The weights go up once per network, each layer's input and output channels padded to a
// multiple of 4 (vec4 loads; activations are stored padded too, so an input pixel is read
// 4 channels a load). A run takes the batch in chunks of examples small enough that no
// activation exceeds the binding limit; each chunk is one command buffer — its input, every
// layer (a barrier between layers, activations ping-ponging between two buffers), the
// output's download — and one submit.
#include "kernels/conv_transpose_vk.h"

#include <algorithm>
#include <array>
#include <string>

#include "base/error.h"
#include "conv_transpose_spv.h"
#include "kernels/vk/buffer.h"
#include "kernels/vk/command_stream.h"
#include "kernels/vk/context.h"
#include "kernels/vk/pipeline.h"

namespace kdsm::kernels {
namespace {

uint64_t div_up(uint64_t a, uint64_t b) { return (a + b - 1) / b; }

class VkConvKernel final : public ConvTransposeKernel {
 public:
  VkConvKernel(vk::Context& context, const ConvTransposeVkOptions& options)
      : context_(context),
        workgroup_size_(options.workgroup_size ? options.workgroup_size : vk::default_workgroup_size(context)),
        pipeline_(context, vk::PipelineSpec{"conv_transpose", kConvTransposeSpv, 5, 0, sizeof(ConvTransposeParams),
                                            workgroup_size_, {}}),
        sets_(context, pipeline_),
        stream_(context),
        input_(context),
        output_(context),
        act_{vk::StorageArray(context), vk::StorageArray(context)} {
    const uint64_t device_range = context.properties().max_storage_buffer_range;
    max_binding_ = options.max_binding_bytes ? std::min(options.max_binding_bytes, device_range) : device_range;
  }

  std::string_view backend_name() const override { return "vulkan"; }
  ConvTransposeVkStats stats() const { return stats_; }

 private:
  void do_set_network(const ConvTransposeNet& net) override {
    weights_.clear();
    bias_.clear();
    weight_bytes_.clear();
    stream_.begin();
    for (size_t i = 0; i < net.layers.size(); ++i) {
      const ConvTransposeLayer& l = net.layers[i];
      const uint64_t groups = div_up(l.out_channels, 4), taps = uint64_t(l.kernel) * l.kernel;
      const uint64_t rows_in = l.in_channels * taps, rows_padded = div_up(l.in_channels, 4) * 4 * taps;
      std::vector<float> w(rows_padded * groups * 4, 0.0f), b(groups * 4, 0.0f);
      for (uint64_t r = 0; r < rows_in; ++r) {
        std::copy_n(&l.weights[r * l.out_channels], l.out_channels, &w[r * groups * 4]);
      }
      std::copy(l.bias.begin(), l.bias.end(), b.begin());
      if (w.size() * 4 > max_binding_) {
        throw Error("net", ErrorKind::kUnsupported,
                    "layer " + std::to_string(i) + "'s weights (" + std::to_string(w.size() * 4) +
                        " bytes) exceed the device's storage binding limit of " + std::to_string(max_binding_) +
                        " bytes");
      }
      weights_.emplace_back(context_);
      bias_.emplace_back(context_);
      weights_.back().reserve(w.size() * 4);
      bias_.back().reserve(b.size() * 4);
      stream_.upload(weights_.back(), 0, w.data(), w.size() * 4);
      stream_.upload(bias_.back(), 0, b.data(), b.size() * 4);
      weight_bytes_.push_back(w.size() * 4);
    }
    stream_.submit_and_wait();
  }

  void do_run(std::span<const float> inputs, size_t batch, std::span<float> out) override {
    const vk::StreamTally tallied(stream_, tally_);
    stats_ = {};
    const std::vector<ConvTransposeLayer>& layers = net_.layers;
    // Examples per chunk: every activation of the chunk within the binding limit. Bytes of
    // one example: the padded input, each hidden layer's padded output, the images.
    auto padded = [](const ConvTransposeLayer& l) { return uint64_t(l.out_size()) * l.out_size() * div_up(l.out_channels, 4) * 16; };
    const uint64_t in_bytes = div_up(layers.front().in_channels, 4) * 16 * layers.front().in_size * layers.front().in_size;
    uint64_t per_example = std::max(in_bytes, net_.output_size() * 4);
    for (size_t i = 0; i + 1 < layers.size(); ++i) per_example = std::max(per_example, padded(layers[i]));
    const uint64_t chunk = std::min<uint64_t>(batch, max_binding_ / per_example);
    if (chunk == 0) {
      throw Error("net", ErrorKind::kUnsupported,
                  "one example's activations (" + std::to_string(per_example) +
                      " bytes) exceed the device's storage binding limit of " + std::to_string(max_binding_) + " bytes");
    }
    stats_.examples_per_chunk = uint32_t(chunk);
    uint64_t act_bytes = 16;
    for (size_t i = 0; i + 1 < layers.size(); ++i) act_bytes = std::max(act_bytes, chunk * padded(layers[i]));
    input_.reserve(chunk * in_bytes);
    output_.reserve(chunk * net_.output_size() * 4);
    for (vk::StorageArray& a : act_) a.reserve(act_bytes);
    const uint64_t in_n = net_.input_size(), in_padded = in_bytes / 4;
    std::vector<float> staged;

    const uint64_t per_dispatch = uint64_t(context_.properties().max_workgroup_count_x) * workgroup_size_;
    for (uint64_t first = 0; first < batch; first += chunk) {
      const uint64_t m = std::min<uint64_t>(chunk, batch - first);
      sets_.reset();
      stream_.begin();
      // The input with its channels padded to whole vec4 groups.
      staged.assign(m * in_padded, 0.0f);
      for (uint64_t e = 0; e < m; ++e) {
        std::copy_n(&inputs[(first + e) * in_n], in_n, &staged[e * in_padded]);
      }
      stream_.upload(input_, 0, staged.data(), staged.size() * 4);
      for (size_t i = 0; i < layers.size(); ++i) {
        const ConvTransposeLayer& l = layers[i];
        const bool last = i + 1 == layers.size();
        const vk::StorageArray& from = i == 0 ? input_ : act_[(i - 1) % 2];
        const vk::StorageArray& to = last ? output_ : act_[i % 2];
        const uint64_t in_range = i == 0 ? m * in_bytes : m * padded(layers[i - 1]);
        const uint64_t out_range = last ? m * l.out_values() * 4 : m * padded(l);
        const std::array<vk::BufferRange, 5> bindings = {
            vk::BufferRange{from.handle(), 0, in_range},
            vk::BufferRange{weights_[i].handle(), 0, weight_bytes_[i]},
            vk::BufferRange{bias_[i].handle(), 0, div_up(l.out_channels, 4) * 16},
            vk::BufferRange{to.handle(), 0, out_range},   // y (channel-major output)
            vk::BufferRange{to.handle(), 0, out_range}};  // y4 (padded channels-last)
        const VkDescriptorSet set = sets_.allocate(bindings);
        if (i > 0) stream_.barrier();
        ConvTransposeParams p{uint32_t(div_up(l.in_channels, 4)), l.out_channels, l.in_size, l.out_size(), l.kernel, l.stride, l.padding,
                     l.relu ? 1u : 0u, uint32_t(div_up(l.out_channels, 4)), last ? 1u : 0u, 0, 0};
        const uint64_t slots = div_up(l.out_size(), uint64_t(kConvPixels) * l.stride) * l.stride;
        const uint64_t grid = m * uint64_t(l.out_size()) * slots * p.channel_groups;
        for (uint64_t b = 0; b < grid; b += per_dispatch) {
          p.invocation_begin = uint32_t(b);
          p.invocation_count = uint32_t(std::min(per_dispatch, grid - b));
          stream_.dispatch(pipeline_, set, &p, uint32_t(div_up(p.invocation_count, workgroup_size_)));
        }
      }
      stream_.download(output_, 0, &out[first * net_.output_size()], m * net_.output_size() * 4);
      stats_.dispatches += stream_.dispatches();
      last_device_ms_ += std::max(stream_.submit_and_wait(), 0.0);
      ++stats_.submits;
    }
  }

  vk::Context& context_;
  uint32_t workgroup_size_;
  uint64_t max_binding_ = 0;
  vk::ComputePipeline pipeline_;
  vk::DescriptorSets sets_;
  vk::CommandStream stream_;
  std::vector<vk::StorageArray> weights_, bias_;
  std::vector<uint64_t> weight_bytes_;
  vk::StorageArray input_, output_;
  std::array<vk::StorageArray, 2> act_;
  ConvTransposeVkStats stats_;
};

}  // namespace

std::unique_ptr<ConvTransposeKernel> make_conv_transpose_vk(const ConvTransposeVkOptions& options) {
  return std::make_unique<VkConvKernel>(vk::Context::shared(), options);
}

std::unique_ptr<ConvTransposeKernel> make_conv_transpose_vk() { return make_conv_transpose_vk(ConvTransposeVkOptions{}); }

ConvTransposeVkStats conv_vk_stats(const ConvTransposeKernel& kernel) {
  const auto* k = dynamic_cast<const VkConvKernel*>(&kernel);
  return k ? k->stats() : ConvTransposeVkStats{};
}

}  // namespace kdsm::kernels
