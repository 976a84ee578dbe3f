#include "check.h"

#include <string>

#include "../error.h"

namespace kdsm::vk {

const char* to_string(VkResult result) {
  switch (result) {
#define KDSM_VK_CASE(name) \
  case name: return #name;
    KDSM_VK_CASE(VK_SUCCESS)
    KDSM_VK_CASE(VK_NOT_READY)
    KDSM_VK_CASE(VK_TIMEOUT)
    KDSM_VK_CASE(VK_INCOMPLETE)
    KDSM_VK_CASE(VK_ERROR_OUT_OF_HOST_MEMORY)
    KDSM_VK_CASE(VK_ERROR_OUT_OF_DEVICE_MEMORY)
    KDSM_VK_CASE(VK_ERROR_INITIALIZATION_FAILED)
    KDSM_VK_CASE(VK_ERROR_DEVICE_LOST)
    KDSM_VK_CASE(VK_ERROR_MEMORY_MAP_FAILED)
    KDSM_VK_CASE(VK_ERROR_LAYER_NOT_PRESENT)
    KDSM_VK_CASE(VK_ERROR_EXTENSION_NOT_PRESENT)
    KDSM_VK_CASE(VK_ERROR_FEATURE_NOT_PRESENT)
    KDSM_VK_CASE(VK_ERROR_INCOMPATIBLE_DRIVER)
    KDSM_VK_CASE(VK_ERROR_TOO_MANY_OBJECTS)
    KDSM_VK_CASE(VK_ERROR_FORMAT_NOT_SUPPORTED)
    KDSM_VK_CASE(VK_ERROR_FRAGMENTED_POOL)
    KDSM_VK_CASE(VK_ERROR_OUT_OF_POOL_MEMORY)
    KDSM_VK_CASE(VK_ERROR_UNKNOWN)
#undef KDSM_VK_CASE
    default: return "VkResult(unknown)";
  }
}

void check(VkResult result, const char* call) {
  if (result == VK_SUCCESS) return;
  std::string message = std::string(call) + " failed: " + to_string(result);
  if (result == VK_ERROR_DEVICE_LOST) message += " (the device was lost; restart the run)";
  throw Error("vulkan", ErrorKind::kDevice, message);
}

}  // namespace kdsm::vk
