#pragma once
// The process's one Vulkan instance and device (RAII; destroyed at exit in reverse order).
//
// Device choice: discrete > integrated > virtual > CPU, first of the best kind, unless
// ContextOptions::device_index (the CLI's --device N, or KDSM_DEVICE) names one. With
// validation on (KDSM_VK_VALIDATION=1) the Khronos validation layer is enabled and every
// message of warning severity or above is kept; check_validation() turns kept messages
// into a kdsm::Error, and every submit calls it, so a validation message fails the run.
#include <vulkan/vulkan.h>

#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

namespace kdsm::vk {

struct ContextOptions {
  int device_index = -1;  // -1: best device by type
  bool validation = false;
  // Treat the device as having no host-visible device memory, so every transfer goes
  // through staging buffers and copy commands (the discrete-GPU path), even on lavapipe.
  // For tests: KDSM_VK_FORCE_STAGING=1.
  bool force_staging = false;
};

// KDSM_DEVICE (index), KDSM_VK_VALIDATION (1/0) and KDSM_VK_FORCE_STAGING (1/0) from the
// environment.
ContextOptions options_from_env();

// Sets the options the process's instance and device are created with. Must be called
// before the first Instance::shared()/Context::shared(); throws kUsage after that if the
// options differ from those in force.
void set_options(const ContextOptions& options);
const ContextOptions& options();

class Instance {
 public:
  // Creates the instance on first use. Throws kdsm::Error (kDevice) if Vulkan is absent.
  static Instance& shared();
  ~Instance();
  Instance(const Instance&) = delete;
  Instance& operator=(const Instance&) = delete;

  VkInstance handle() const { return instance_; }
  bool validation() const { return messenger_ != VK_NULL_HANDLE; }
  std::vector<VkPhysicalDevice> physical_devices() const;

  // Validation messages received and not yet taken.
  std::vector<std::string> take_messages();
  void add_message(std::string message);

 private:
  Instance();
  VkInstance instance_ = VK_NULL_HANDLE;
  VkDebugUtilsMessengerEXT messenger_ = VK_NULL_HANDLE;
  std::mutex mutex_;
  std::vector<std::string> messages_;
};

struct DeviceProperties {
  std::string name;
  std::string type;    // discrete, integrated, virtual, cpu, other
  std::string driver;  // driver name and info (VkPhysicalDeviceDriverProperties)
  std::string api_version;
  VkPhysicalDeviceType vk_type = VK_PHYSICAL_DEVICE_TYPE_OTHER;
  uint32_t subgroup_size = 1;
  uint64_t max_storage_buffer_range = 0;
  uint64_t min_storage_buffer_offset_alignment = 1;
  uint64_t max_memory_allocation_size = 0;
  uint64_t device_local_bytes = 0;  // the largest device-local memory heap
  uint32_t max_workgroup_size_x = 0;
  uint32_t max_workgroup_count_x = 0;
  uint32_t max_workgroup_count_y = 0;
  uint32_t max_push_constants_size = 0;
  double timestamp_period_ns = 0.0;
  bool shader_float64 = false;  // doubles in shaders (enabled on the device when there)
};

DeviceProperties query_properties(VkPhysicalDevice physical);
// Index of the device chosen by type (discrete > integrated > virtual > cpu), or -1.
int best_device_index(const std::vector<VkPhysicalDevice>& devices);

class Context {
 public:
  // Creates the device on first use; throws kdsm::Error (kDevice) if none is usable and
  // keeps throwing the same error on later calls.
  static Context& shared();
  // As shared(), but returns nullptr with the reason instead of throwing.
  static Context* try_shared(std::string* reason);
  ~Context();
  Context(const Context&) = delete;
  static std::unique_ptr<Context> create_for_shared();  // used by shared() only
  Context& operator=(const Context&) = delete;

  VkDevice device() const { return device_; }
  VkPhysicalDevice physical() const { return physical_; }
  VkQueue queue() const { return queue_; }
  uint32_t queue_family() const { return queue_family_; }
  int index() const { return index_; }
  const DeviceProperties& properties() const { return properties_; }
  bool is_cpu() const { return properties_.vk_type == VK_PHYSICAL_DEVICE_TYPE_CPU; }
  // Host and device share memory (CPU or integrated device with a host-visible,
  // device-local, coherent memory type): buffers are mapped, no staging copies.
  bool unified_memory() const { return unified_memory_; }
  // Timestamps are usable on the compute queue.
  bool timestamps() const { return timestamp_valid_bits_ > 0; }
  uint32_t timestamp_valid_bits() const { return timestamp_valid_bits_; }

  // A memory type index allowed by type_bits with all `required` flags, preferring one that
  // also has `preferred`. Throws kDevice if none.
  uint32_t memory_type(uint32_t type_bits, VkMemoryPropertyFlags required,
                       VkMemoryPropertyFlags preferred = 0) const;

  // Throws kdsm::Error (kDevice) if validation messages arrived since the last check.
  void check_validation(const char* where);

 private:
  explicit Context(Instance& instance);
  Instance& instance_;
  VkPhysicalDevice physical_ = VK_NULL_HANDLE;
  VkDevice device_ = VK_NULL_HANDLE;
  VkQueue queue_ = VK_NULL_HANDLE;
  uint32_t queue_family_ = 0;
  int index_ = -1;
  DeviceProperties properties_;
  VkPhysicalDeviceMemoryProperties memory_{};
  bool unified_memory_ = false;
  uint32_t timestamp_valid_bits_ = 0;
};

// Makes one deliberately invalid Vulkan call (a buffer with no usage flags), so tests can
// prove that validation messages are caught. Only for tests.
void make_invalid_call_for_test(Context& context);

}  // namespace kdsm::vk
