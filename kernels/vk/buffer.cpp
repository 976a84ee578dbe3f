#include "kernels/vk/buffer.h"

#include <utility>

#include "kernels/vk/check.h"
#include "kernels/vk/context.h"

namespace kdsm::vk {

Buffer::Buffer(Context& context, VkDeviceSize bytes, VkBufferUsageFlags usage,
               VkMemoryPropertyFlags required, VkMemoryPropertyFlags preferred)
    : device_(context.device()), size_(bytes) {
  VkBufferCreateInfo info{VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
  info.size = bytes;
  info.usage = usage;
  info.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
  check(vkCreateBuffer(device_, &info, nullptr, &buffer_), "vkCreateBuffer");

  VkMemoryRequirements needs{};
  vkGetBufferMemoryRequirements(device_, buffer_, &needs);
  VkMemoryAllocateInfo alloc{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
  alloc.allocationSize = needs.size;
  alloc.memoryTypeIndex = context.memory_type(needs.memoryTypeBits, required, preferred);
  VkResult result = injected_fault("alloc");
  if (result == VK_SUCCESS) result = vkAllocateMemory(device_, &alloc, nullptr, &memory_);
  if (result != VK_SUCCESS) {
    reset();
    check(result, ("vkAllocateMemory of " + std::to_string(bytes) + " bytes").c_str());
  }
  check(vkBindBufferMemory(device_, buffer_, memory_, 0), "vkBindBufferMemory");

  VkPhysicalDeviceMemoryProperties memory{};
  vkGetPhysicalDeviceMemoryProperties(context.physical(), &memory);
  const VkMemoryPropertyFlags flags = memory.memoryTypes[alloc.memoryTypeIndex].propertyFlags;
  if (flags & VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT) {
    check(vkMapMemory(device_, memory_, 0, VK_WHOLE_SIZE, 0, &mapped_), "vkMapMemory");
    non_coherent_ = !(flags & VK_MEMORY_PROPERTY_HOST_COHERENT_BIT);
  }
}

Buffer::~Buffer() { reset(); }

void Buffer::reset() {
  if (device_ == VK_NULL_HANDLE) return;
  if (buffer_ != VK_NULL_HANDLE) vkDestroyBuffer(device_, buffer_, nullptr);
  if (memory_ != VK_NULL_HANDLE) vkFreeMemory(device_, memory_, nullptr);  // also unmaps
  buffer_ = VK_NULL_HANDLE;
  memory_ = VK_NULL_HANDLE;
  mapped_ = nullptr;
  size_ = 0;
}

Buffer::Buffer(Buffer&& other) noexcept { *this = std::move(other); }

Buffer& Buffer::operator=(Buffer&& other) noexcept {
  if (this != &other) {
    reset();
    device_ = std::exchange(other.device_, VK_NULL_HANDLE);
    buffer_ = std::exchange(other.buffer_, VK_NULL_HANDLE);
    memory_ = std::exchange(other.memory_, VK_NULL_HANDLE);
    size_ = std::exchange(other.size_, 0);
    mapped_ = std::exchange(other.mapped_, nullptr);
    non_coherent_ = std::exchange(other.non_coherent_, false);
  }
  return *this;
}

void Buffer::invalidate(VkDeviceSize offset, VkDeviceSize bytes) const {
  if (!non_coherent_) return;
  // Non-coherent ranges must be aligned to nonCoherentAtomSize; the whole buffer always is.
  VkMappedMemoryRange range{VK_STRUCTURE_TYPE_MAPPED_MEMORY_RANGE};
  range.memory = memory_;
  range.offset = 0;
  range.size = VK_WHOLE_SIZE;
  check(vkInvalidateMappedMemoryRanges(device_, 1, &range), "vkInvalidateMappedMemoryRanges");
}

void StorageArray::reserve(VkDeviceSize bytes) {
  if (bytes < 4) bytes = 4;
  if (buffer_.handle() != VK_NULL_HANDLE && buffer_.size() >= bytes) return;
  buffer_ = Buffer();  // free first: peak memory stays one buffer
  constexpr VkBufferUsageFlags kUsage = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT |
                                        VK_BUFFER_USAGE_INDIRECT_BUFFER_BIT |
                                        VK_BUFFER_USAGE_UNIFORM_BUFFER_BIT |
                                        VK_BUFFER_USAGE_TRANSFER_SRC_BIT |
                                        VK_BUFFER_USAGE_TRANSFER_DST_BIT;
  unified_ = context_->unified_memory();
  if (unified_) {
    buffer_ = Buffer(*context_, bytes, kUsage,
                     VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT,
                     VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT | VK_MEMORY_PROPERTY_HOST_CACHED_BIT);
  } else {
    buffer_ = Buffer(*context_, bytes, kUsage, VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT);
  }
}

}  // namespace kdsm::vk
