#include "kernels/vk/context.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <optional>
#include <utility>

#include "base/error.h"
#include "kernels/vk/check.h"

namespace kdsm::vk {
namespace {

constexpr const char* kValidationLayer = "VK_LAYER_KHRONOS_validation";
constexpr int kValidationExitCode = 86;

std::mutex g_options_mutex;
ContextOptions g_options = options_from_env();
bool g_options_frozen = false;

ContextOptions frozen_options() {
  std::lock_guard lock(g_options_mutex);
  g_options_frozen = true;
  return g_options;
}

[[noreturn]] void no_device(const std::string& message) {
  throw Error("vulkan", ErrorKind::kDevice, message);
}

VKAPI_ATTR VkBool32 VKAPI_CALL on_debug_message(
    VkDebugUtilsMessageSeverityFlagBitsEXT severity, VkDebugUtilsMessageTypeFlagsEXT,
    const VkDebugUtilsMessengerCallbackDataEXT* data, void* user) {
  const char* level =
      (severity & VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT) ? "error" : "warning";
  std::string message = std::string("validation ") + level + ": " +
                        (data && data->pMessage ? data->pMessage : "(no text)");
  std::fprintf(stderr, "kdsm: %s\n", message.c_str());
  static_cast<Instance*>(user)->add_message(std::move(message));
  return VK_FALSE;
}

bool has_layer(const char* name) {
  uint32_t count = 0;
  if (vkEnumerateInstanceLayerProperties(&count, nullptr) != VK_SUCCESS) return false;
  std::vector<VkLayerProperties> layers(count);
  if (vkEnumerateInstanceLayerProperties(&count, layers.data()) != VK_SUCCESS) return false;
  for (const auto& layer : layers) {
    if (std::strcmp(layer.layerName, name) == 0) return true;
  }
  return false;
}

int type_rank(VkPhysicalDeviceType type) {
  switch (type) {
    case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU: return 4;
    case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU: return 3;
    case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU: return 2;
    case VK_PHYSICAL_DEVICE_TYPE_CPU: return 1;
    default: return 0;
  }
}

const char* type_name(VkPhysicalDeviceType type) {
  switch (type) {
    case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU: return "discrete";
    case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU: return "integrated";
    case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU: return "virtual";
    case VK_PHYSICAL_DEVICE_TYPE_CPU: return "cpu";
    default: return "other";
  }
}

}  // namespace

ContextOptions options_from_env() {
  ContextOptions options;
  if (const char* device = std::getenv("KDSM_DEVICE"); device && *device) {
    char* end = nullptr;
    const long value = std::strtol(device, &end, 10);
    if (*end != '\0' || value < 0) {
      std::fprintf(stderr, "kdsm: ignoring KDSM_DEVICE=%s (not a device index)\n", device);
    } else {
      options.device_index = int(value);
    }
  }
  auto flag = [](const char* name) {
    const char* value = std::getenv(name);
    return value && *value != '\0' && std::strcmp(value, "0") != 0;
  };
  options.validation = flag("KDSM_VK_VALIDATION");
  options.force_staging = flag("KDSM_VK_FORCE_STAGING");
  return options;
}

void set_options(const ContextOptions& options) {
  std::lock_guard lock(g_options_mutex);
  if (g_options_frozen && (options.device_index != g_options.device_index ||
                           options.validation != g_options.validation ||
                           options.force_staging != g_options.force_staging)) {
    throw Error("vulkan", ErrorKind::kUsage,
                "device options changed after the Vulkan device was created");
  }
  g_options = options;
}

const ContextOptions& options() { return g_options; }

// ---------------------------------------------------------------------------------------
// Instance

namespace {

// The process's instance and device, destroyed device first at exit.
struct Runtime {
  std::once_flag instance_once, context_once;
  std::unique_ptr<Instance> instance;
  std::optional<Error> instance_failure;
  std::unique_ptr<Context> context;
  std::optional<Error> context_failure;
  ~Runtime() {
    context.reset();
    // Messages from tearing the device down (leaked objects) arrive only now; with
    // validation on they still fail the process, which has nothing left to throw to.
    if (instance && instance->validation()) {
      const std::vector<std::string> late = instance->take_messages();
      if (!late.empty()) {
        std::fprintf(stderr, "kdsm: %zu validation message(s) at exit; failing\n", late.size());
        std::fflush(stderr);
        std::_Exit(kValidationExitCode);
      }
    }
    instance.reset();
  }
};

Runtime& runtime() {
  static Runtime r;
  return r;
}

}  // namespace

Instance& Instance::shared() {
  Runtime& r = runtime();
  std::call_once(r.instance_once, [&r] {
    try {
      r.instance.reset(new Instance());
    } catch (const Error& e) {
      r.instance_failure = e;
    }
  });
  if (r.instance_failure) throw *r.instance_failure;
  return *r.instance;
}

Instance::Instance() {
  const ContextOptions options = frozen_options();
  VkApplicationInfo app{VK_STRUCTURE_TYPE_APPLICATION_INFO};
  app.pApplicationName = "kdsm";
  app.pEngineName = "kdsm";
  app.apiVersion = VK_API_VERSION_1_1;

  std::vector<const char*> layers;
  std::vector<const char*> extensions;
  if (options.validation) {
    if (!has_layer(kValidationLayer)) {
      no_device("KDSM_VK_VALIDATION=1 but the layer VK_LAYER_KHRONOS_validation is not "
                "installed (Debian package vulkan-validationlayers)");
    }
    layers.push_back(kValidationLayer);
    extensions.push_back(VK_EXT_DEBUG_UTILS_EXTENSION_NAME);
  }
  VkDebugUtilsMessengerCreateInfoEXT debug{VK_STRUCTURE_TYPE_DEBUG_UTILS_MESSENGER_CREATE_INFO_EXT};
  debug.messageSeverity = VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT |
                          VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT;
  debug.messageType = VK_DEBUG_UTILS_MESSAGE_TYPE_GENERAL_BIT_EXT |
                      VK_DEBUG_UTILS_MESSAGE_TYPE_VALIDATION_BIT_EXT |
                      VK_DEBUG_UTILS_MESSAGE_TYPE_PERFORMANCE_BIT_EXT;
  debug.pfnUserCallback = on_debug_message;
  debug.pUserData = this;

  VkInstanceCreateInfo info{VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO};
  info.pApplicationInfo = &app;
  info.enabledLayerCount = uint32_t(layers.size());
  info.ppEnabledLayerNames = layers.data();
  info.enabledExtensionCount = uint32_t(extensions.size());
  info.ppEnabledExtensionNames = extensions.data();
  // Synchronization validation as well: a missing or wrong barrier is a message too.
  const VkValidationFeatureEnableEXT enables[] = {
      VK_VALIDATION_FEATURE_ENABLE_SYNCHRONIZATION_VALIDATION_EXT};
  VkValidationFeaturesEXT features{VK_STRUCTURE_TYPE_VALIDATION_FEATURES_EXT};
  features.enabledValidationFeatureCount = 1;
  features.pEnabledValidationFeatures = enables;
  features.pNext = &debug;  // the messenger also covers vkCreateInstance itself
  if (options.validation) info.pNext = &features;

  const VkResult result = vkCreateInstance(&info, nullptr, &instance_);
  if (result == VK_ERROR_INCOMPATIBLE_DRIVER || result == VK_ERROR_INITIALIZATION_FAILED) {
    no_device(std::string("no Vulkan driver could be loaded (vkCreateInstance: ") +
              to_string(result) + "); install mesa-vulkan-drivers or check VK_DRIVER_FILES");
  }
  check(result, "vkCreateInstance");
  if (options.validation) {
    auto create = reinterpret_cast<PFN_vkCreateDebugUtilsMessengerEXT>(
        vkGetInstanceProcAddr(instance_, "vkCreateDebugUtilsMessengerEXT"));
    if (!create) {
      vkDestroyInstance(instance_, nullptr);
      no_device("VK_EXT_debug_utils is not available");
    }
    check(create(instance_, &debug, nullptr, &messenger_), "vkCreateDebugUtilsMessengerEXT");
  }
}

Instance::~Instance() {
  if (messenger_ != VK_NULL_HANDLE) {
    auto destroy = reinterpret_cast<PFN_vkDestroyDebugUtilsMessengerEXT>(
        vkGetInstanceProcAddr(instance_, "vkDestroyDebugUtilsMessengerEXT"));
    if (destroy) destroy(instance_, messenger_, nullptr);
  }
  if (instance_ != VK_NULL_HANDLE) vkDestroyInstance(instance_, nullptr);
}

std::vector<VkPhysicalDevice> Instance::physical_devices() const {
  uint32_t count = 0;
  check(vkEnumeratePhysicalDevices(instance_, &count, nullptr), "vkEnumeratePhysicalDevices");
  std::vector<VkPhysicalDevice> devices(count);
  if (count > 0) {
    VkResult result = vkEnumeratePhysicalDevices(instance_, &count, devices.data());
    if (result != VK_INCOMPLETE) check(result, "vkEnumeratePhysicalDevices");
    devices.resize(count);
  }
  return devices;
}

std::vector<std::string> Instance::take_messages() {
  std::lock_guard lock(mutex_);
  return std::exchange(messages_, {});
}

void Instance::add_message(std::string message) {
  std::lock_guard lock(mutex_);
  messages_.push_back(std::move(message));
}

// ---------------------------------------------------------------------------------------
// Devices

DeviceProperties query_properties(VkPhysicalDevice physical) {
  VkPhysicalDeviceSubgroupProperties subgroup{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_SUBGROUP_PROPERTIES};
  VkPhysicalDeviceDriverProperties driver{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_DRIVER_PROPERTIES};
  VkPhysicalDeviceProperties2 props2{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_PROPERTIES_2};
  VkPhysicalDeviceProperties basic{};
  vkGetPhysicalDeviceProperties(physical, &basic);
  props2.pNext = &subgroup;
  // VkPhysicalDeviceDriverProperties is core in 1.2; ask only devices that have it.
  if (basic.apiVersion >= VK_API_VERSION_1_2) subgroup.pNext = &driver;
  vkGetPhysicalDeviceProperties2(physical, &props2);
  const VkPhysicalDeviceProperties& p = props2.properties;

  DeviceProperties out;
  out.name = p.deviceName;
  out.vk_type = p.deviceType;
  out.type = type_name(p.deviceType);
  if (basic.apiVersion >= VK_API_VERSION_1_2) {
    out.driver = std::string(driver.driverName) + " (" + driver.driverInfo + ")";
  } else {
    out.driver = "driver version " + std::to_string(p.driverVersion);
  }
  out.api_version = std::to_string(VK_API_VERSION_MAJOR(p.apiVersion)) + "." +
                    std::to_string(VK_API_VERSION_MINOR(p.apiVersion)) + "." +
                    std::to_string(VK_API_VERSION_PATCH(p.apiVersion));
  out.subgroup_size = subgroup.subgroupSize;
  out.max_storage_buffer_range = p.limits.maxStorageBufferRange;
  out.min_storage_buffer_offset_alignment = p.limits.minStorageBufferOffsetAlignment;
  out.max_workgroup_size_x = p.limits.maxComputeWorkGroupSize[0];
  out.max_workgroup_count_x = p.limits.maxComputeWorkGroupCount[0];
  out.max_workgroup_count_y = p.limits.maxComputeWorkGroupCount[1];
  out.max_push_constants_size = p.limits.maxPushConstantsSize;
  out.timestamp_period_ns = p.limits.timestampPeriod;
  VkPhysicalDeviceFeatures features{};
  vkGetPhysicalDeviceFeatures(physical, &features);
  out.shader_float64 = features.shaderFloat64 == VK_TRUE;

  VkPhysicalDeviceMaintenance3Properties m3{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_MAINTENANCE_3_PROPERTIES};
  VkPhysicalDeviceProperties2 props_m3{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_PROPERTIES_2};
  props_m3.pNext = &m3;
  vkGetPhysicalDeviceProperties2(physical, &props_m3);
  out.max_memory_allocation_size = m3.maxMemoryAllocationSize;
  VkPhysicalDeviceMemoryProperties memory{};
  vkGetPhysicalDeviceMemoryProperties(physical, &memory);
  for (uint32_t h = 0; h < memory.memoryHeapCount; ++h) {
    if (memory.memoryHeaps[h].flags & VK_MEMORY_HEAP_DEVICE_LOCAL_BIT) {
      out.device_local_bytes = std::max<uint64_t>(out.device_local_bytes, memory.memoryHeaps[h].size);
    }
  }
  return out;
}

int best_device_index(const std::vector<VkPhysicalDevice>& devices) {
  int best = -1;
  int best_rank = -1;
  for (size_t i = 0; i < devices.size(); ++i) {
    VkPhysicalDeviceProperties p{};
    vkGetPhysicalDeviceProperties(devices[i], &p);
    if (p.apiVersion < VK_API_VERSION_1_1) continue;
    const int rank = type_rank(p.deviceType);
    if (rank > best_rank) {
      best = int(i);
      best_rank = rank;
    }
  }
  return best;
}

// ---------------------------------------------------------------------------------------
// Context

static Runtime& shared_context() {
  Runtime& r = runtime();
  std::call_once(r.context_once, [&r] {
    try {
      r.context = Context::create_for_shared();
    } catch (const Error& e) {
      r.context_failure = e;
    }
  });
  return r;
}

std::unique_ptr<Context> Context::create_for_shared() {
  Instance& instance = Instance::shared();
  return std::unique_ptr<Context>(new Context(instance));
}

Context& Context::shared() {
  Runtime& r = shared_context();
  if (r.context_failure) throw *r.context_failure;
  return *r.context;
}

Context* Context::try_shared(std::string* reason) {
  Runtime& r = shared_context();
  if (r.context_failure && reason) *reason = r.context_failure->message();
  return r.context.get();
}

Context::Context(Instance& instance) : instance_(instance) {
  const ContextOptions options = frozen_options();
  const std::vector<VkPhysicalDevice> devices = instance.physical_devices();
  if (devices.empty()) no_device("no Vulkan device found (vkEnumeratePhysicalDevices: 0)");
  if (options.device_index >= 0) {
    if (options.device_index >= int(devices.size())) {
      throw Error("vulkan", ErrorKind::kUsage,
                  "device " + std::to_string(options.device_index) + " does not exist; " +
                      std::to_string(devices.size()) +
                      " Vulkan device(s) found (see `kdsm devices`)");
    }
    index_ = options.device_index;
  } else {
    index_ = best_device_index(devices);
    if (index_ < 0) no_device("no Vulkan 1.1 device found");
  }
  physical_ = devices[size_t(index_)];
  properties_ = query_properties(physical_);

  uint32_t family_count = 0;
  vkGetPhysicalDeviceQueueFamilyProperties(physical_, &family_count, nullptr);
  std::vector<VkQueueFamilyProperties> families(family_count);
  vkGetPhysicalDeviceQueueFamilyProperties(physical_, &family_count, families.data());
  // Prefer a compute family with timestamps; any compute family otherwise.
  int chosen = -1;
  for (uint32_t i = 0; i < family_count; ++i) {
    if (!(families[i].queueFlags & VK_QUEUE_COMPUTE_BIT)) continue;
    if (chosen < 0 || (families[i].timestampValidBits > 0 &&
                       families[size_t(chosen)].timestampValidBits == 0)) {
      chosen = int(i);
    }
  }
  if (chosen < 0) no_device("device " + properties_.name + " has no compute queue");
  queue_family_ = uint32_t(chosen);
  timestamp_valid_bits_ = families[queue_family_].timestampValidBits;

  const float priority = 1.0f;
  VkDeviceQueueCreateInfo queue_info{VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO};
  queue_info.queueFamilyIndex = queue_family_;
  queue_info.queueCount = 1;
  queue_info.pQueuePriorities = &priority;
  VkDeviceCreateInfo device_info{VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO};
  device_info.queueCreateInfoCount = 1;
  device_info.pQueueCreateInfos = &queue_info;
  VkPhysicalDeviceFeatures enabled{};
  enabled.shaderFloat64 = properties_.shader_float64 ? VK_TRUE : VK_FALSE;  // tet_inverted.comp
  device_info.pEnabledFeatures = &enabled;
  check(vkCreateDevice(physical_, &device_info, nullptr, &device_), "vkCreateDevice");
  vkGetDeviceQueue(device_, queue_family_, 0, &queue_);

  vkGetPhysicalDeviceMemoryProperties(physical_, &memory_);
  constexpr VkMemoryPropertyFlags kShared = VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT |
                                            VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT |
                                            VK_MEMORY_PROPERTY_HOST_COHERENT_BIT;
  const bool shares_host = !options.force_staging &&
                           (properties_.vk_type == VK_PHYSICAL_DEVICE_TYPE_CPU ||
                            properties_.vk_type == VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU);
  for (uint32_t i = 0; i < memory_.memoryTypeCount && shares_host; ++i) {
    if ((memory_.memoryTypes[i].propertyFlags & kShared) == kShared) unified_memory_ = true;
  }
  check_validation("device creation");
}

Context::~Context() {
  if (device_ != VK_NULL_HANDLE) {
    vkDeviceWaitIdle(device_);
    vkDestroyDevice(device_, nullptr);
  }
}

uint32_t Context::memory_type(uint32_t type_bits, VkMemoryPropertyFlags required,
                              VkMemoryPropertyFlags preferred) const {
  int fallback = -1;
  for (uint32_t i = 0; i < memory_.memoryTypeCount; ++i) {
    if (!(type_bits & (1u << i))) continue;
    const VkMemoryPropertyFlags flags = memory_.memoryTypes[i].propertyFlags;
    if ((flags & required) != required) continue;
    if ((flags & preferred) == preferred) return i;
    if (fallback < 0) fallback = int(i);
  }
  if (fallback < 0) {
    no_device("device " + properties_.name + " has no memory type with flags " +
              std::to_string(required));
  }
  return uint32_t(fallback);
}

void Context::check_validation(const char* where) {
  std::vector<std::string> messages = instance_.take_messages();
  if (messages.empty()) return;
  std::string text = messages.front();
  if (messages.size() > 1) text += " (and " + std::to_string(messages.size() - 1) + " more)";
  throw Error("vulkan", ErrorKind::kDevice,
              std::string("validation message during ") + where + ": " + text);
}

void make_invalid_call_for_test(Context& context) {
  VkBufferCreateInfo info{VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
  info.size = 256;
  info.usage = 0;  // VUID-VkBufferCreateInfo-usage-requiredbitmask
  info.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
  VkBuffer buffer = VK_NULL_HANDLE;
  if (vkCreateBuffer(context.device(), &info, nullptr, &buffer) == VK_SUCCESS) {
    vkDestroyBuffer(context.device(), buffer, nullptr);
  }
}

}  // namespace kdsm::vk
