// Vulkan backend of the batched LBS: uploads, binds, dispatches, reads back. The
// arithmetic lives in compute_shaders/lbs.comp and mirrors lbs_cpu.cpp.
//
// Chunking: a descriptor may bind at most maxStorageBufferRange bytes (128 MiB on
// lavapipe), so a batch's output (B×I×3 floats) and transforms (B×J×12) are bound chunk by
// chunk: whole poses per chunk when one pose's output fits, else vertex ranges of a single
// pose. Chunk bindings start at the device's offset alignment below the chunk's first
// element and the shader adds the remainder (out_offset, transform_offset). All chunks of a
// slab (one output buffer, at most max_slab_bytes) go in one command buffer and one submit.
#include "kernels/lbs_vk.h"

#include <algorithm>
#include <array>
#include <string>

#include "base/error.h"
#include "kernels/vk/buffer.h"
#include "kernels/vk/command_stream.h"
#include "kernels/vk/context.h"
#include "kernels/vk/pipeline.h"
#include "lbs_gather_spv.h"
#include "lbs_spv.h"

namespace kdsm::kernels {
namespace {

uint64_t div_up(uint64_t a, uint64_t b) { return (a + b - 1) / b; }

// Transforms are read through a uniform buffer: lavapipe gathers from uniform buffers with
// unrolled vector code but from storage buffers lane by lane in a loop, which made the
// transform loads 3/4 of the kernel's time. 64 KiB is the minimum every device allows
// (maxUniformBufferRange ≥ 16 KiB by spec, 64 KiB on lavapipe and desktop GPUs; checked).
constexpr uint64_t kUniformRange = 65536;
constexpr uint32_t kUniformBindings = 1u << 4;  // binding 4: transforms

class VkLbsKernel final : public LbsKernel {
 public:
  VkLbsKernel(vk::Context& context, const LbsVkOptions& options)
      : context_(context),
        workgroup_size_(options.workgroup_size ? options.workgroup_size
                                               : vk::default_workgroup_size(context)),
        stream_(context),
        rest_(context),
        joints_(context),
        weights_(context),
        indices_(context),
        transforms_(context),
        out_(context),
        rows_(context),
        gathered_(context) {
    const vk::DeviceProperties& props = context.properties();
    alignment_ = std::max<uint64_t>(props.min_storage_buffer_offset_alignment, 4);
    const uint64_t device_range = props.max_storage_buffer_range;
    max_binding_ = options.max_binding_bytes ? std::min(options.max_binding_bytes, device_range)
                                             : device_range;
    // The slack below a chunk's first element must fit in the binding too.
    if (max_binding_ <= alignment_ + 64) {
      throw Error("lbs", ErrorKind::kUsage, "max_binding_bytes is too small");
    }
    max_slab_ = options.max_slab_bytes
                    ? options.max_slab_bytes
                    : std::min<uint64_t>(1ull << 30, props.max_memory_allocation_size);
    poses_per_invocation_ = options.poses_per_invocation
                                ? options.poses_per_invocation
                                : (context.is_cpu() ? 8u : 2u);
  }

  std::string_view backend_name() const override { return "vulkan"; }
  LbsVkStats stats() const { return stats_; }
  const DeviceArray* device_output() const override { return output_.bytes() ? &output_ : nullptr; }
  // The batch's output in one slab, and in one binding for the gather.
  bool keeps(size_t num_poses) const override {
    const uint64_t bytes = uint64_t(num_poses) * num_vertices() * 12;
    return bytes > 0 && bytes <= max_slab_ && bytes <= max_binding_;
  }

 protected:
  void do_set_rig(const LbsRig& rig) override {
    const uint64_t rest_bytes = rig.rest.size_bytes();
    const uint64_t influence_bytes = rig.weights.size_bytes();
    // The rig is bound whole (never chunked): the device's own limit applies.
    const uint64_t device_range = context_.properties().max_storage_buffer_range;
    if (std::max(rest_bytes, influence_bytes) > device_range) {
      throw Error("lbs", ErrorKind::kUnsupported,
                  "the rig's influence arrays (" + std::to_string(influence_bytes) +
                      " bytes) exceed the device's storage binding limit of " +
                      std::to_string(device_range) + " bytes");
    }
    // One pipeline per K (a specialization constant), created on first use and kept.
    std::unique_ptr<Variant>& variant = variants_[rig.influences - 1];
    if (!variant) variant = std::make_unique<Variant>(context_, rig.influences, workgroup_size_);
    current_ = variant.get();
    rest_bytes_ = rest_bytes;
    influence_bytes_ = influence_bytes;
    rest_.reserve(rest_bytes);
    joints_.reserve(influence_bytes);
    weights_.reserve(influence_bytes);
    stream_.begin();
    stream_.upload(rest_, 0, rig.rest.data(), rest_bytes);
    stream_.upload(joints_, 0, rig.joints.data(), influence_bytes);
    stream_.upload(weights_, 0, rig.weights.data(), influence_bytes);
    stream_.submit_and_wait();
  }

  void do_run(std::span<const float> transforms, std::span<const uint32_t> indices,
              uint32_t num_poses, std::span<float> out) override {
    const vk::StreamTally tallied(stream_, tally_);
    output_ = {};
    const uint64_t i_count = indices.empty() ? num_vertices() : indices.size();
    const uint64_t pose_out_bytes = i_count * 12;
    const uint64_t pose_t_bytes = uint64_t(num_joints()) * 48;
    const uint64_t usable = max_binding_ - alignment_;
    const vk::DeviceProperties& props = context_.properties();
    const uint64_t wg = workgroup_size_;
    if (pose_t_bytes > usable || pose_out_bytes > max_slab_) {
      throw Error("lbs", ErrorKind::kUnsupported,
                  "one pose of " + std::to_string(i_count) + " vertices and " +
                      std::to_string(num_joints()) + " joints exceeds the device's buffers");
    }

    // Chunk shape: vertex range [v0, v0+chunk_vertices) × up to chunk_poses poses.
    uint64_t chunk_vertices = i_count;
    uint64_t chunk_poses = 1;
    const uint64_t max_vertices_x = uint64_t(props.max_workgroup_count_x) * wg;
    if (pose_out_bytes <= usable && i_count <= max_vertices_x) {
      chunk_poses = std::min({uint64_t(num_poses), usable / pose_out_bytes,
                              (kUniformRange - alignment_) / pose_t_bytes,
                              uint64_t(props.max_workgroup_count_y) * poses_per_invocation_});
    } else {
      chunk_vertices = std::min(usable / 12, max_vertices_x) / wg * wg;
    }
    const uint64_t slab_poses = std::max<uint64_t>(1, std::min<uint64_t>(num_poses,
                                                   max_slab_ / pose_out_bytes));

    indices_.reserve(std::max<uint64_t>(4, indices.size_bytes()));
    transforms_.reserve(slab_poses * pose_t_bytes + kUniformRange);
    out_.reserve(slab_poses * pose_out_bytes);
    stats_ = {};
    last_device_ms_ = 0.0;

    for (uint64_t s0 = 0; s0 < num_poses; s0 += slab_poses) {
      const uint64_t s1 = std::min<uint64_t>(num_poses, s0 + slab_poses);
      stream_.begin();
      current_->sets.reset();
      if (s0 == 0 && !indices.empty()) {
        stream_.upload(indices_, 0, indices.data(), indices.size_bytes());
      }
      stream_.upload(transforms_, 0, transforms.data() + s0 * num_joints() * 12,
                     (s1 - s0) * pose_t_bytes);
      for (uint64_t c0 = s0; c0 < s1; c0 += chunk_poses) {
        const uint64_t c1 = std::min(s1, c0 + chunk_poses);
        for (uint64_t v0 = 0; v0 < i_count; v0 += chunk_vertices) {
          const uint64_t v1 = std::min(i_count, v0 + chunk_vertices);
          record_chunk(c0 - s0, c1 - c0, v0, v1 - v0, i_count, !indices.empty());
        }
      }
      if (!out.empty()) stream_.download(out_, 0, out.data() + s0 * i_count * 3, (s1 - s0) * pose_out_bytes);
      const double gpu_ms = stream_.submit_and_wait();
      last_device_ms_ += std::max(gpu_ms, 0.0);
      stats_.dispatches += stream_.dispatches();
      ++stats_.submits;
    }
    // One slab holds the whole batch: it stays on the device for the next kernel.
    if (slab_poses >= num_poses) output_ = vk::DeviceRange(context_, out_.handle(), 0, num_poses * pose_out_bytes);
  }

  void do_read_rows(std::span<const uint32_t> rows, std::span<float> out) override {
    if (!output_.bytes()) {
      throw Error("lbs", ErrorKind::kInternal, "read_rows(): the last run's output is not on the device");
    }
    const vk::StreamTally tallied(stream_, read_tally_);
    if (!gather_) {
      gather_ = std::make_unique<Gather>(context_, workgroup_size_);
    }
    rows_.reserve(rows.size_bytes());
    gathered_.reserve(out.size_bytes());
    stream_.begin();
    gather_->sets.reset();
    stream_.upload(rows_, 0, rows.data(), rows.size_bytes());
    const std::array<vk::BufferRange, 3> bindings = {vk::BufferRange{out_.handle(), 0, output_.bytes()},
                                                     vk::BufferRange{rows_.handle(), 0, rows.size_bytes()},
                                                     vk::BufferRange{gathered_.handle(), 0, out.size_bytes()}};
    const VkDescriptorSet set = gather_->sets.allocate(bindings);
    const uint64_t per_dispatch = uint64_t(context_.properties().max_workgroup_count_x) * workgroup_size_;
    for (uint64_t b = 0; b < rows.size(); b += per_dispatch) {
      const uint32_t params[2] = {uint32_t(b), uint32_t(std::min<uint64_t>(per_dispatch, rows.size() - b))};
      stream_.dispatch(gather_->pipeline, set, params, uint32_t(div_up(params[1], workgroup_size_)));
    }
    stream_.download(gathered_, 0, out.data(), out.size_bytes());
    last_device_ms_ = std::max(stream_.submit_and_wait(), 0.0);
    ++stats_.submits;
  }

 private:
  // Binds [byte_offset, byte_offset+bytes) of `array` from an aligned start; returns the
  // binding and the remainder in elements of `element_bytes`.
  std::pair<vk::BufferRange, uint32_t> aligned_range(const vk::StorageArray& array,
                                                     uint64_t byte_offset, uint64_t bytes,
                                                     uint64_t element_bytes) const {
    const uint64_t start = byte_offset / alignment_ * alignment_;
    const uint64_t slack = byte_offset - start;
    return {vk::BufferRange{array.handle(), start, slack + bytes},
            uint32_t(slack / element_bytes)};
  }

  void record_chunk(uint64_t pose_begin, uint64_t pose_count, uint64_t vertex_begin,
                    uint64_t vertex_count, uint64_t i_count, bool use_indices) {
    const uint64_t j_count = num_joints();
    auto [t_range, t_offset] =
        aligned_range(transforms_, pose_begin * j_count * 48, pose_count * j_count * 48, 16);
    t_range.range = kUniformRange;  // the shader declares the full 64 KiB block
    const uint64_t out_first = (pose_begin * i_count + vertex_begin) * 12;
    const uint64_t out_bytes = ((pose_count - 1) * i_count + vertex_count) * 12;
    const auto [o_range, o_offset] = aligned_range(out_, out_first, out_bytes, 4);

    const std::array<vk::BufferRange, 6> bindings = {
        vk::BufferRange{rest_.handle(), 0, rest_bytes_},
        vk::BufferRange{joints_.handle(), 0, influence_bytes_},
        vk::BufferRange{weights_.handle(), 0, influence_bytes_},
        vk::BufferRange{indices_.handle(), 0, indices_.capacity()},
        t_range,
        o_range,
    };
    const VkDescriptorSet set = current_->sets.allocate(bindings);
    const LbsParams params{
        .num_out_vertices = uint32_t(i_count),
        .influences = influences(),
        .num_joints = uint32_t(j_count),
        .use_indices = use_indices ? 1u : 0u,
        .vertex_begin = uint32_t(vertex_begin),
        .vertex_count = uint32_t(vertex_count),
        .pose_count = uint32_t(pose_count),
        .poses_per_invocation = poses_per_invocation_,
        .transform_offset = t_offset,
        .out_offset = o_offset,
    };
    stream_.dispatch(current_->pipeline, set, &params,
                     uint32_t(div_up(vertex_count, workgroup_size_)),
                     uint32_t(div_up(pose_count, poses_per_invocation_)));
  }

  struct Variant {
    Variant(vk::Context& context, uint32_t influences, uint32_t workgroup_size)
        : constants{influences},
          pipeline(context, vk::PipelineSpec{"lbs", kLbsSpv, 6, kUniformBindings,
                                             sizeof(LbsParams), workgroup_size, constants}),
          sets(context, pipeline) {}
    uint32_t constants[1];
    vk::ComputePipeline pipeline;
    vk::DescriptorSets sets;
  };

  // compute_shaders/lbs_gather.comp, made on the first read_rows().
  struct Gather {
    Gather(vk::Context& context, uint32_t workgroup_size)
        : pipeline(context, vk::PipelineSpec{"lbs_gather", kLbsGatherSpv, 3, 0, 8, workgroup_size, {}}),
          sets(context, pipeline) {}
    vk::ComputePipeline pipeline;
    vk::DescriptorSets sets;
  };

  vk::Context& context_;
  uint32_t workgroup_size_;
  std::unique_ptr<Gather> gather_;
  std::array<std::unique_ptr<Variant>, kLbsMaxInfluences> variants_;
  Variant* current_ = nullptr;
  vk::CommandStream stream_;
  vk::StorageArray rest_, joints_, weights_, indices_, transforms_, out_, rows_, gathered_;
  uint64_t rest_bytes_ = 0;
  uint64_t influence_bytes_ = 0;
  uint64_t alignment_ = 4;
  uint64_t max_binding_ = 0;
  uint64_t max_slab_ = 0;
  uint32_t poses_per_invocation_ = 1;
  LbsVkStats stats_;
  vk::DeviceRange output_;  // the last run's output, when one slab held it
};

}  // namespace

std::unique_ptr<LbsKernel> make_lbs_vk(const LbsVkOptions& options) {
  return std::make_unique<VkLbsKernel>(vk::Context::shared(), options);
}

std::unique_ptr<LbsKernel> make_lbs_vk() { return make_lbs_vk(LbsVkOptions{}); }

LbsVkStats lbs_vk_stats(const LbsKernel& kernel) {
  const auto* vk_kernel = dynamic_cast<const VkLbsKernel*>(&kernel);
  return vk_kernel ? vk_kernel->stats() : LbsVkStats{};
}

}  // namespace kdsm::kernels
