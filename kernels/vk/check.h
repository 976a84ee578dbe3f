#pragma once
// Every VkResult goes through check(): anything but VK_SUCCESS throws kdsm::Error
// (stage "vulkan", kind kDevice) naming the call and the result.
#include <vulkan/vulkan.h>

namespace kdsm::vk {

const char* to_string(VkResult result);
void check(VkResult result, const char* call);

}  // namespace kdsm::vk
