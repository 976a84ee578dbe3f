#pragma once
// Every VkResult goes through check(): anything but VK_SUCCESS throws kdsm::Error
// (stage "vulkan", kind kDevice) naming the call and the result.
#include <vulkan/vulkan.h>

namespace kdsm::vk {

const char* to_string(VkResult result);
void check(VkResult result, const char* call);

// Fault injection, for the fault tests (issue 9): with KDSM_VK_FAULT=alloc[:N] the N-th
// (default the first) and every later device memory allocation fails with
// VK_ERROR_OUT_OF_DEVICE_MEMORY; with KDSM_VK_FAULT=submit[:N], queue submissions fail
// with VK_ERROR_DEVICE_LOST. `what` is "alloc" or "submit"; returns VK_SUCCESS when no
// fault is due. The message of the failure says it was injected.
VkResult injected_fault(const char* what);

}  // namespace kdsm::vk
