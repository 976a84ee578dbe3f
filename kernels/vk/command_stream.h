#pragma once
// Records uploads, many dispatches and downloads into one command buffer, submits once,
// waits on a reused fence, and reports the GPU time between two timestamp queries.
//
//   stream.begin();
//   stream.upload(array, 0, host_data, bytes);          // memcpy, or staging + copy
//   stream.dispatch(pipeline, set, &params, gx, gy);    // barriers inserted as needed
//   stream.download(array, 0, host_out, bytes);         // copy + host read after the wait
//   double gpu_ms = stream.submit_and_wait();
//
// Barriers: a transfer write is made visible to shaders before the next dispatch, shader
// and transfer writes to transfers before a download's copy, everything to the host
// before the fence. Checked by the validation layer's synchronization validation. Dispatches in a row are not ordered
// against each other (independent chunks); call barrier() between dependent ones.
#include <vulkan/vulkan.h>

#include <cstdint>
#include <functional>
#include <deque>
#include <vector>

#include "kernels/kernel_tally.h"
#include "kernels/vk/buffer.h"

namespace kdsm::vk {

class ComputePipeline;
class Context;

class CommandStream {
 public:
  explicit CommandStream(Context& context);
  ~CommandStream();
  CommandStream(const CommandStream&) = delete;
  CommandStream& operator=(const CommandStream&) = delete;

  void begin();
  void upload(StorageArray& dst, VkDeviceSize offset, const void* src, VkDeviceSize bytes);
  void dispatch(const ComputePipeline& pipeline, VkDescriptorSet set, const void* push,
                uint32_t groups_x, uint32_t groups_y = 1, uint32_t groups_z = 1);
  // A dispatch whose workgroup counts (3 uints) are read from `args` at `offset` when it
  // runs: a count a shader wrote before (after a barrier()), 0 for none.
  void dispatch_indirect(const ComputePipeline& pipeline, VkDescriptorSet set, const void* push,
                         const StorageArray& args, VkDeviceSize offset);
  // A copy on the device from what another stream left there (an earlier submit on this
  // queue) into `dst` at `offset`: no host memory on either side, so not counted as bytes
  // up or down.
  void copy(const DeviceRange& src, VkDeviceSize src_offset, StorageArray& dst, VkDeviceSize offset,
            VkDeviceSize bytes);
  // Orders everything recorded so far before everything recorded after (shader to shader,
  // and shader writes to the counts of a dispatch_indirect).
  void barrier();
  void download(StorageArray& src, VkDeviceSize offset, void* dst, VkDeviceSize bytes);
  // Submits, waits, performs the host side of downloads. Returns the GPU time of the
  // command buffer in milliseconds, or a negative value when timestamps are unsupported.
  // Throws kdsm::Error on a failed submit, a lost device, a timeout or a validation message.
  double submit_and_wait();

  uint32_t dispatches() const { return dispatches_; }

  // Everything this stream moved and submitted since it was made (kernels' tallies take the
  // difference over a run).
  struct Counters {
    uint64_t bytes_up = 0, bytes_down = 0, submits = 0;
  };
  Counters counters() const { return counters_; }

 private:
  void bind(const ComputePipeline& pipeline, VkDescriptorSet set, const void* push);
  Buffer& staging(VkDeviceSize bytes, bool readback);
  void memory_barrier(VkPipelineStageFlags src_stage, VkAccessFlags src_access,
                      VkPipelineStageFlags dst_stage, VkAccessFlags dst_access);

  Context& context_;
  VkCommandPool pool_ = VK_NULL_HANDLE;
  VkCommandBuffer commands_ = VK_NULL_HANDLE;
  VkFence fence_ = VK_NULL_HANDLE;
  VkQueryPool queries_ = VK_NULL_HANDLE;
  bool recording_ = false;
  bool pending_transfer_writes_ = false;
  bool pending_shader_writes_ = false;
  uint32_t dispatches_ = 0;
  Counters counters_;

  struct Staging {
    Buffer buffer;
    bool readback = false;
    bool in_use = false;
  };
  std::deque<Staging> staging_;  // deque: recorded copies keep pointers into it
  std::vector<std::function<void()>> after_wait_;
};

// Adds to a kernel's tally, when it goes out of scope, what `stream` moved and submitted
// while it lived: the first line of a Vulkan kernel's do_run().
class StreamTally {
 public:
  StreamTally(const CommandStream& stream, kernels::KernelTally& tally)
      : stream_(stream), tally_(tally), before_(stream.counters()) {}
  ~StreamTally() {
    const CommandStream::Counters now = stream_.counters();
    tally_.bytes_up += now.bytes_up - before_.bytes_up;
    tally_.bytes_down += now.bytes_down - before_.bytes_down;
    tally_.submits += now.submits - before_.submits;
  }
  StreamTally(const StreamTally&) = delete;
  StreamTally& operator=(const StreamTally&) = delete;

 private:
  const CommandStream& stream_;
  kernels::KernelTally& tally_;
  CommandStream::Counters before_;
};

}  // namespace kdsm::vk
