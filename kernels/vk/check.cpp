#include "kernels/vk/check.h"

#include <atomic>
#include <cstdlib>
#include <cstring>
#include <string>

#include "base/error.h"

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

namespace {

std::atomic<uint64_t> g_alloc_calls{0}, g_submit_calls{0};
std::atomic<bool> g_injected{false};

}  // namespace

VkResult injected_fault(const char* what) {
  static const std::string spec = [] {
    const char* v = std::getenv("KDSM_VK_FAULT");
    return std::string(v ? v : "");
  }();
  if (spec.empty()) return VK_SUCCESS;
  const size_t colon = spec.find(':');
  const std::string kind = spec.substr(0, colon);
  const uint64_t from = colon == std::string::npos ? 1 : std::strtoull(spec.c_str() + colon + 1, nullptr, 10);
  const bool alloc = std::strcmp(what, "alloc") == 0;
  if (kind != what) return VK_SUCCESS;
  const uint64_t n = ++(alloc ? g_alloc_calls : g_submit_calls);
  if (n < from) return VK_SUCCESS;
  g_injected = true;
  return alloc ? VK_ERROR_OUT_OF_DEVICE_MEMORY : VK_ERROR_DEVICE_LOST;
}

void check(VkResult result, const char* call) {
  if (result == VK_SUCCESS) return;
  std::string message = std::string(call) + " failed: " + to_string(result);
  if (g_injected) message += " (injected by KDSM_VK_FAULT)";
  if (result == VK_ERROR_DEVICE_LOST) message += " (the device was lost; restart the run)";
  throw Error("vulkan", ErrorKind::kDevice, message);
}

}  // namespace kdsm::vk
