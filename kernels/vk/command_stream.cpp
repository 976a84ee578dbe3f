#include "kernels/vk/command_stream.h"

#include <cstring>

#include "base/error.h"
#include "kernels/vk/check.h"
#include "kernels/vk/context.h"
#include "kernels/vk/pipeline.h"

namespace kdsm::vk {
namespace {

// Long enough for the largest batch lavapipe runs in one submit; a hung device fails.
constexpr uint64_t kFenceTimeoutNs = 600ull * 1000 * 1000 * 1000;

}  // namespace

CommandStream::CommandStream(Context& context) : context_(context) {
  const VkDevice device = context_.device();
  VkCommandPoolCreateInfo pool_info{VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO};
  pool_info.flags = VK_COMMAND_POOL_CREATE_RESET_COMMAND_BUFFER_BIT;
  pool_info.queueFamilyIndex = context_.queue_family();
  check(vkCreateCommandPool(device, &pool_info, nullptr, &pool_), "vkCreateCommandPool");

  VkCommandBufferAllocateInfo alloc{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
  alloc.commandPool = pool_;
  alloc.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
  alloc.commandBufferCount = 1;
  check(vkAllocateCommandBuffers(device, &alloc, &commands_), "vkAllocateCommandBuffers");

  VkFenceCreateInfo fence_info{VK_STRUCTURE_TYPE_FENCE_CREATE_INFO};
  check(vkCreateFence(device, &fence_info, nullptr, &fence_), "vkCreateFence");

  if (context_.timestamps()) {
    VkQueryPoolCreateInfo query_info{VK_STRUCTURE_TYPE_QUERY_POOL_CREATE_INFO};
    query_info.queryType = VK_QUERY_TYPE_TIMESTAMP;
    query_info.queryCount = 2;
    check(vkCreateQueryPool(device, &query_info, nullptr, &queries_), "vkCreateQueryPool");
  }
}

CommandStream::~CommandStream() {
  const VkDevice device = context_.device();
  vkQueueWaitIdle(context_.queue());
  if (queries_) vkDestroyQueryPool(device, queries_, nullptr);
  if (fence_) vkDestroyFence(device, fence_, nullptr);
  if (pool_) vkDestroyCommandPool(device, pool_, nullptr);  // frees the command buffer
}

void CommandStream::begin() {
  check(vkResetCommandBuffer(commands_, 0), "vkResetCommandBuffer");
  VkCommandBufferBeginInfo info{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
  info.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
  check(vkBeginCommandBuffer(commands_, &info), "vkBeginCommandBuffer");
  if (queries_) {
    vkCmdResetQueryPool(commands_, queries_, 0, 2);
    vkCmdWriteTimestamp(commands_, VK_PIPELINE_STAGE_TOP_OF_PIPE_BIT, queries_, 0);
  }
  for (Staging& s : staging_) s.in_use = false;
  after_wait_.clear();
  recording_ = true;
  pending_transfer_writes_ = false;
  pending_shader_writes_ = false;
  dispatches_ = 0;
}

Buffer& CommandStream::staging(VkDeviceSize bytes, bool readback) {
  for (Staging& s : staging_) {
    if (!s.in_use && s.readback == readback && s.buffer.size() >= bytes) {
      s.in_use = true;
      return s.buffer;
    }
  }
  const VkBufferUsageFlags usage =
      readback ? VK_BUFFER_USAGE_TRANSFER_DST_BIT : VK_BUFFER_USAGE_TRANSFER_SRC_BIT;
  const VkMemoryPropertyFlags required =
      VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT;
  // Reads back from cached host memory; uploads prefer plain host memory (not BAR).
  const VkMemoryPropertyFlags preferred = readback ? VK_MEMORY_PROPERTY_HOST_CACHED_BIT : 0;
  staging_.push_back({Buffer(context_, bytes, usage, required, preferred), readback, true});
  return staging_.back().buffer;
}

void CommandStream::memory_barrier(VkPipelineStageFlags src_stage, VkAccessFlags src_access,
                                   VkPipelineStageFlags dst_stage, VkAccessFlags dst_access) {
  VkMemoryBarrier barrier{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
  barrier.srcAccessMask = src_access;
  barrier.dstAccessMask = dst_access;
  vkCmdPipelineBarrier(commands_, src_stage, dst_stage, 0, 1, &barrier, 0, nullptr, 0, nullptr);
}

void CommandStream::upload(StorageArray& dst, VkDeviceSize offset, const void* src,
                           VkDeviceSize bytes) {
  if (bytes == 0) return;
  counters_.bytes_up += bytes;
  if (void* mapped = dst.mapped()) {
    // Unified memory: the host write is visible to the device at submit.
    std::memcpy(static_cast<char*>(mapped) + offset, src, bytes);
    return;
  }
  Buffer& stage = staging(bytes, false);
  std::memcpy(stage.mapped(), src, bytes);
  VkBufferCopy region{0, offset, bytes};
  vkCmdCopyBuffer(commands_, stage.handle(), dst.handle(), 1, &region);
  pending_transfer_writes_ = true;
}

void CommandStream::copy(const DeviceRange& src, VkDeviceSize src_offset, StorageArray& dst,
                         VkDeviceSize offset, VkDeviceSize bytes) {
  if (bytes == 0) return;
  // The writer's shader or transfer writes (earlier in submission order) before this read.
  memory_barrier(VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT,
                 VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_WRITE_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT,
                 VK_ACCESS_TRANSFER_READ_BIT | VK_ACCESS_TRANSFER_WRITE_BIT);
  VkBufferCopy region{src.offset() + src_offset, offset, bytes};
  vkCmdCopyBuffer(commands_, src.buffer(), dst.handle(), 1, &region);
  pending_transfer_writes_ = true;
}

void CommandStream::bind(const ComputePipeline& pipeline, VkDescriptorSet set, const void* push) {
  if (pending_transfer_writes_) {
    memory_barrier(VK_PIPELINE_STAGE_TRANSFER_BIT, VK_ACCESS_TRANSFER_WRITE_BIT,
                   VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_DRAW_INDIRECT_BIT,
                   VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_INDIRECT_COMMAND_READ_BIT);
    pending_transfer_writes_ = false;
  }
  vkCmdBindPipeline(commands_, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline.handle());
  vkCmdBindDescriptorSets(commands_, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline.layout(), 0, 1,
                          &set, 0, nullptr);
  if (pipeline.push_constant_bytes() > 0) {
    vkCmdPushConstants(commands_, pipeline.layout(), VK_SHADER_STAGE_COMPUTE_BIT, 0,
                       pipeline.push_constant_bytes(), push);
  }
}

void CommandStream::dispatch(const ComputePipeline& pipeline, VkDescriptorSet set,
                             const void* push, uint32_t groups_x, uint32_t groups_y,
                             uint32_t groups_z) {
  const DeviceProperties& props = context_.properties();
  if (groups_x > props.max_workgroup_count_x || groups_y > props.max_workgroup_count_y) {
    throw Error("vulkan", ErrorKind::kInternal,
                std::string(pipeline.name()) + ": dispatch of " + std::to_string(groups_x) +
                    "×" + std::to_string(groups_y) + " workgroups exceeds the device limit");
  }
  bind(pipeline, set, push);
  vkCmdDispatch(commands_, groups_x, groups_y, groups_z);
  pending_shader_writes_ = true;
  ++dispatches_;
}

void CommandStream::dispatch_indirect(const ComputePipeline& pipeline, VkDescriptorSet set, const void* push,
                                      const StorageArray& args, VkDeviceSize offset) {
  bind(pipeline, set, push);
  vkCmdDispatchIndirect(commands_, args.handle(), offset);
  pending_shader_writes_ = true;
  ++dispatches_;
}

void CommandStream::barrier() {
  memory_barrier(VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT,
                 VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_WRITE_BIT,
                 VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_DRAW_INDIRECT_BIT,
                 VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_INDIRECT_COMMAND_READ_BIT);
  pending_transfer_writes_ = false;
}

void CommandStream::download(StorageArray& src, VkDeviceSize offset, void* dst,
                             VkDeviceSize bytes) {
  if (bytes == 0) return;
  counters_.bytes_down += bytes;
  if (const void* mapped = src.mapped()) {
    after_wait_.push_back([mapped, offset, dst, bytes] {
      std::memcpy(dst, static_cast<const char*>(mapped) + offset, bytes);
    });
    return;
  }
  if (pending_shader_writes_ || pending_transfer_writes_) {
    memory_barrier(VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT,
                   VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_WRITE_BIT,
                   VK_PIPELINE_STAGE_TRANSFER_BIT, VK_ACCESS_TRANSFER_READ_BIT);
    pending_shader_writes_ = false;
    pending_transfer_writes_ = false;
  }
  Buffer& stage = staging(bytes, true);
  VkBufferCopy region{offset, 0, bytes};
  vkCmdCopyBuffer(commands_, src.handle(), stage.handle(), 1, &region);
  // The copy's write to the staging buffer is made visible to the host at submit.
  const Buffer* staged = &stage;
  after_wait_.push_back([staged, dst, bytes] {
    staged->invalidate(0, bytes);
    std::memcpy(dst, staged->mapped(), bytes);
  });
}

double CommandStream::submit_and_wait() {
  // Everything the device wrote becomes visible to host reads after the fence.
  memory_barrier(VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT,
                 VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_WRITE_BIT,
                 VK_PIPELINE_STAGE_HOST_BIT, VK_ACCESS_HOST_READ_BIT);
  if (queries_) {
    vkCmdWriteTimestamp(commands_, VK_PIPELINE_STAGE_BOTTOM_OF_PIPE_BIT, queries_, 1);
  }
  check(vkEndCommandBuffer(commands_), "vkEndCommandBuffer");
  recording_ = false;
  const VkDevice device = context_.device();
  check(vkResetFences(device, 1, &fence_), "vkResetFences");
  VkSubmitInfo submit{VK_STRUCTURE_TYPE_SUBMIT_INFO};
  submit.commandBufferCount = 1;
  submit.pCommandBuffers = &commands_;
  ++counters_.submits;
  VkResult submitted = injected_fault("submit");
  if (submitted == VK_SUCCESS) submitted = vkQueueSubmit(context_.queue(), 1, &submit, fence_);
  check(submitted, "vkQueueSubmit");
  const VkResult waited = vkWaitForFences(device, 1, &fence_, VK_TRUE, kFenceTimeoutNs);
  if (waited == VK_TIMEOUT) {
    throw Error("vulkan", ErrorKind::kDevice,
                "the device did not finish a submit within 600 s (hung device?)");
  }
  check(waited, "vkWaitForFences");

  double gpu_ms = -1.0;
  if (queries_) {
    uint64_t stamps[2] = {};
    check(vkGetQueryPoolResults(device, queries_, 0, 2, sizeof(stamps), stamps,
                                sizeof(uint64_t),
                                VK_QUERY_RESULT_64_BIT | VK_QUERY_RESULT_WAIT_BIT),
          "vkGetQueryPoolResults");
    const uint32_t bits = context_.timestamp_valid_bits();
    const uint64_t mask = bits >= 64 ? ~0ull : ((1ull << bits) - 1);
    const uint64_t ticks = (stamps[1] - stamps[0]) & mask;
    gpu_ms = double(ticks) * context_.properties().timestamp_period_ns * 1e-6;
  }
  for (auto& copy : after_wait_) copy();
  after_wait_.clear();
  context_.check_validation("submit");
  return gpu_ms;
}

}  // namespace kdsm::vk
