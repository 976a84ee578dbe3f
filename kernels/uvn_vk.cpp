// Vulkan backend of Method 2's frames (uvn.h): uploads the rig once, binds the posed body
// where the body's LBS left it, one dispatch a batch, reads back u^m (and o when asked). The
// arithmetic lives in compute_shaders/uvn_frames.comp and mirrors embed/method2.cpp.
#include <algorithm>
#include <array>
#include <string>
#include <vector>

#include "base/error.h"
#include "kernels/uvn.h"
#include "kernels/vk/buffer.h"
#include "kernels/vk/command_stream.h"
#include "kernels/vk/context.h"
#include "kernels/vk/pipeline.h"
#include "uvn_frames_spv.h"

namespace kdsm::kernels {
namespace {

struct UvnParams {
  uint32_t num_vertices, num_anchors, num_poses, write_offsets;
};

class VkUvnKernel final : public UvnKernel {
 public:
  explicit VkUvnKernel(vk::Context& context)
      : context_(context),
        workgroup_size_(vk::default_workgroup_size(context)),
        pipeline_(context, vk::PipelineSpec{"uvn_frames", kUvnFramesSpv, 11, 0, sizeof(UvnParams), workgroup_size_, {}}),
        sets_(context, pipeline_),
        stream_(context),
        triangles_(context), face_start_(context), faces_(context), anchor_tri_(context), bary_(context),
        rule_(context), rest_(context), body_(context), points_(context), offsets_(context), um_(context) {
    if (!context.properties().shader_float64) {
      throw Error("embed", ErrorKind::kUnsupported, "Method 2's frames on Vulkan need doubles in shaders (shaderFloat64)");
    }
  }
  std::string_view backend_name() const override { return "vulkan"; }

 protected:
  void do_set_rig(const UvnRig& rig) override {
    // Each vertex's triangles, ascending: the CPU's order of summing the normals.
    std::vector<uint32_t> start(size_t(rig.num_vertices) + 1, 0), faces(rig.triangles.size());
    for (uint32_t v : rig.triangles) ++start[size_t(v) + 1];
    for (size_t v = 0; v < rig.num_vertices; ++v) start[v + 1] += start[v];
    std::vector<uint32_t> fill(start.begin(), start.end() - 1);
    for (size_t f = 0; f < rig.triangles.size() / 3; ++f) {
      for (int k = 0; k < 3; ++k) faces[fill[rig.triangles[3 * f + size_t(k)]]++] = uint32_t(f);
    }
    const uint64_t limit = context_.properties().max_storage_buffer_range;
    if (rig.rest_frames.size_bytes() > limit || rig.triangles.size_bytes() > limit) {
      throw Error("embed", ErrorKind::kUnsupported, "Method 2's anchors exceed the device's storage binding limit");
    }
    bytes_ = {rig.triangles.size_bytes(), start.size() * 4, faces.size() * 4, rig.anchor_triangle.size_bytes(),
              rig.anchor_bary.size_bytes(), rig.tangent_rule.size_bytes(), rig.rest_frames.size_bytes()};
    vk::StorageArray* arrays[] = {&triangles_, &face_start_, &faces_, &anchor_tri_, &bary_, &rule_, &rest_};
    const void* data[] = {rig.triangles.data(), start.data(), faces.data(), rig.anchor_triangle.data(),
                          rig.anchor_bary.data(), rig.tangent_rule.data(), rig.rest_frames.data()};
    stream_.begin();
    for (size_t i = 0; i < 7; ++i) {
      arrays[i]->reserve(std::max<uint64_t>(4, bytes_[i]));
      if (bytes_[i]) stream_.upload(*arrays[i], 0, data[i], bytes_[i]);
    }
    stream_.submit_and_wait();
    num_vertices_ = rig.num_vertices;
    num_anchors_ = uint32_t(rig.anchor_triangle.size());
  }

  void do_run(const BatchVertices& body, std::span<const std::span<const float>> points, std::span<float> offsets,
              std::span<float> um, std::span<const DeviceArray* const> device_points) override {
    const vk::StreamTally tallied(stream_, tally_);
    const uint64_t b = points.size(), pose_points = uint64_t(num_anchors_) * 12;
    const uint64_t body_bytes = b * num_vertices_ * 12, out_bytes = b * pose_points;
    const uint64_t limit = context_.properties().max_storage_buffer_range;
    if (body_bytes > limit || out_bytes > limit || b > context_.properties().max_workgroup_count_y) {
      throw Error("embed", ErrorKind::kUnsupported,
                  "Method 2's frames: a batch of " + std::to_string(b) + " poses exceeds the device's storage binding limit");
    }
    const vk::DeviceRange* resident = vk::on_device(body.device, context_);
    if (!resident && body.host.empty()) {
      throw Error("embed", ErrorKind::kInternal, "Method 2's frames: the posed body is on another device and not on the host");
    }
    points_.reserve(out_bytes);
    um_.reserve(out_bytes);
    offsets_.reserve(offsets.empty() ? 4 : out_bytes);
    stream_.begin();
    sets_.reset();
    vk::BufferRange body_range{VK_NULL_HANDLE, 0, body_bytes};
    if (resident) {
      body_range = {resident->buffer(), resident->offset(), body_bytes};
    } else {
      body_.reserve(body_bytes);
      stream_.upload(body_, 0, body.host.data(), body_bytes);
      body_range.buffer = body_.handle();
    }
    for (uint64_t k = 0; k < b; ++k) {
      const vk::DeviceRange* there = device_points.empty() ? nullptr : vk::on_device(device_points[k], context_);
      if (there) {
        stream_.copy(*there, 0, points_, k * pose_points, pose_points);
      } else {
        stream_.upload(points_, k * pose_points, points[k].data(), pose_points);
      }
    }
    const std::array<vk::BufferRange, 11> bindings = {
        body_range,
        vk::BufferRange{triangles_.handle(), 0, std::max<uint64_t>(4, bytes_[0])},
        vk::BufferRange{face_start_.handle(), 0, std::max<uint64_t>(4, bytes_[1])},
        vk::BufferRange{faces_.handle(), 0, std::max<uint64_t>(4, bytes_[2])},
        vk::BufferRange{anchor_tri_.handle(), 0, std::max<uint64_t>(4, bytes_[3])},
        vk::BufferRange{bary_.handle(), 0, std::max<uint64_t>(4, bytes_[4])},
        vk::BufferRange{rule_.handle(), 0, std::max<uint64_t>(8, bytes_[5])},
        vk::BufferRange{rest_.handle(), 0, std::max<uint64_t>(8, bytes_[6])},
        vk::BufferRange{points_.handle(), 0, out_bytes},
        vk::BufferRange{offsets_.handle(), 0, offsets.empty() ? 4 : out_bytes},
        vk::BufferRange{um_.handle(), 0, out_bytes},
    };
    const VkDescriptorSet set = sets_.allocate(bindings);
    const UvnParams params{num_vertices_, num_anchors_, uint32_t(b), offsets.empty() ? 0u : 1u};
    stream_.dispatch(pipeline_, set, &params, uint32_t((num_anchors_ + workgroup_size_ - 1) / workgroup_size_),
                     uint32_t(b));
    stream_.download(um_, 0, um.data(), out_bytes);
    if (!offsets.empty()) stream_.download(offsets_, 0, offsets.data(), out_bytes);
    last_device_ms_ = std::max(stream_.submit_and_wait(), 0.0);
  }

 private:
  vk::Context& context_;
  uint32_t workgroup_size_;
  vk::ComputePipeline pipeline_;
  vk::DescriptorSets sets_;
  vk::CommandStream stream_;
  vk::StorageArray triangles_, face_start_, faces_, anchor_tri_, bary_, rule_, rest_, body_, points_, offsets_, um_;
  std::array<uint64_t, 7> bytes_{};
  uint32_t num_vertices_ = 0, num_anchors_ = 0;
};

}  // namespace

std::unique_ptr<UvnKernel> make_uvn_vk() { return std::make_unique<VkUvnKernel>(vk::Context::shared()); }

}  // namespace kdsm::kernels
