#pragma once
// Buffers (RAII). A Buffer is one VkBuffer with its own memory, mapped when host-visible.
// A StorageArray is what kernels bind: on unified-memory devices (lavapipe, integrated
// GPUs) it is one mapped buffer the host reads and writes directly; elsewhere it is
// device-local and CommandStream moves data through staging buffers.
#include <vulkan/vulkan.h>

#include <cstddef>

#include "kernels/device_array.h"

namespace kdsm::vk {

class Context;

class Buffer {
 public:
  Buffer() = default;
  // `required`/`preferred`: memory property flags (Context::memory_type).
  Buffer(Context& context, VkDeviceSize bytes, VkBufferUsageFlags usage,
         VkMemoryPropertyFlags required, VkMemoryPropertyFlags preferred = 0);
  ~Buffer();
  Buffer(Buffer&& other) noexcept;
  Buffer& operator=(Buffer&& other) noexcept;
  Buffer(const Buffer&) = delete;
  Buffer& operator=(const Buffer&) = delete;

  VkBuffer handle() const { return buffer_; }
  VkDeviceSize size() const { return size_; }
  // Host pointer to the whole buffer, or nullptr when its memory is not host-visible.
  void* mapped() const { return mapped_; }
  // True when host writes need vkFlushMappedMemoryRanges / reads need invalidate.
  bool non_coherent() const { return non_coherent_; }
  void invalidate(VkDeviceSize offset, VkDeviceSize bytes) const;

 private:
  void reset();
  VkDevice device_ = VK_NULL_HANDLE;
  VkBuffer buffer_ = VK_NULL_HANDLE;
  VkDeviceMemory memory_ = VK_NULL_HANDLE;
  VkDeviceSize size_ = 0;
  void* mapped_ = nullptr;
  bool non_coherent_ = false;
};

// A storage buffer that grows on demand; contents are not kept across growth.
class StorageArray {
 public:
  explicit StorageArray(Context& context) : context_(&context) {}
  // Makes room for at least `bytes` (≥ 4); reallocates only when it must grow.
  void reserve(VkDeviceSize bytes);
  VkBuffer handle() const { return buffer_.handle(); }
  VkDeviceSize capacity() const { return buffer_.size(); }
  // Host pointer when the array lives in unified memory, else nullptr (use staging).
  void* mapped() const { return unified_ ? buffer_.mapped() : nullptr; }

 private:
  Context* context_;
  Buffer buffer_;
  bool unified_ = false;
};

// What a Vulkan kernel left on the device for another to read (kernels::DeviceArray):
// [offset, offset + size) of `buffer`, valid until the kernel that wrote it runs again.
class DeviceRange final : public kernels::DeviceArray {
 public:
  DeviceRange() = default;
  DeviceRange(const Context& context, VkBuffer buffer, VkDeviceSize offset, VkDeviceSize size)
      : context_(&context), buffer_(buffer), offset_(offset), size_(size) {}
  std::string_view backend() const override { return "vulkan"; }
  uint64_t bytes() const override { return size_; }
  const Context* context() const { return context_; }
  VkBuffer buffer() const { return buffer_; }
  VkDeviceSize offset() const { return offset_; }

 private:
  const Context* context_ = nullptr;
  VkBuffer buffer_ = VK_NULL_HANDLE;
  VkDeviceSize offset_ = 0, size_ = 0;
};

// `device` as a range on `context`'s device, else null: a kernel then uploads the host copy.
inline const DeviceRange* on_device(const kernels::DeviceArray* device, const Context& context) {
  const auto* range = dynamic_cast<const DeviceRange*>(device);
  return range && range->context() == &context ? range : nullptr;
}

}  // namespace kdsm::vk
