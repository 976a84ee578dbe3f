#pragma once
// The Vulkan devices this process can see, for `kdsm devices`. No Vulkan types here.
#include <cstdint>
#include <string>
#include <vector>

namespace kdsm::kernels {

struct DeviceInfo {
  int index = 0;
  std::string name;
  std::string type;  // discrete, integrated, virtual, cpu, other
  std::string driver;
  std::string api_version;
  uint32_t subgroup_size = 0;
  uint64_t max_storage_buffer_range = 0;
  bool best = false;  // the device chosen when none is named
};

// Throws kdsm::Error (kDevice) when Vulkan is not available or not built.
std::vector<DeviceInfo> list_devices();

}  // namespace kdsm::kernels
