#pragma once
// An array a kernel left in its backend's device memory, for another kernel of the same
// backend to read there instead of taking it from the host (DESIGN.md §11: a chunk stays
// on the device between stages). No Vulkan types here: the Vulkan backend's concrete type
// is vk::DeviceRange (vk/buffer.h); the CPU backend has none (its arrays are the host's).
#include <cstdint>
#include <string_view>

namespace kdsm::kernels {

class DeviceArray {
 public:
  virtual ~DeviceArray() = default;
  virtual std::string_view backend() const = 0;
  virtual uint64_t bytes() const = 0;
};

}  // namespace kdsm::kernels
