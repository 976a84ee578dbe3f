#pragma once
// The set of kernels a run uses, on the backend chosen at start-up (--backend). Stages
// call these interfaces, never Vulkan. No Vulkan types here.
#include <functional>
#include <memory>
#include <string>
#include <string_view>

#include "kernels/conv_transpose.h"
#include "kernels/lbs.h"
#include "kernels/point_in_tet.h"
#include "kernels/poisson_jacobi.h"
#include "kernels/uvn.h"

namespace kdsm::kernels {

enum class Backend { kCpu, kVulkan, kAuto };

// "cpu", "vulkan" or "auto"; throws kdsm::Error (kUsage) otherwise.
Backend parse_backend(std::string_view name);
const char* to_string(Backend backend);

struct KernelOptions {
  Backend backend = Backend::kAuto;
  int device_index = -1;  // --device N; -1: KDSM_DEVICE or the best device by type
  // Vulkan tuning; 0: the backend's default for the device.
  uint32_t workgroup_size = 0;
  uint32_t lbs_poses_per_invocation = 0;
};

struct Kernels {
  Backend backend = Backend::kCpu;  // what `auto` resolved to
  std::string device_name;          // "cpu (N threads)" or the Vulkan device's name
  uint64_t device_memory_bytes = 0;  // the device's largest device-local heap (0 on the CPU)
  // One line for the user when `auto` did not pick Vulkan, else empty.
  std::string notice;
  std::unique_ptr<LbsKernel> lbs;  // the KDSM's rig (the stage that skins the KDSM sets it)
  // Another LBS kernel on the same backend and device, for a second rig beside `lbs`'s (the
  // body mesh's own skinning: Method 2's frames, the baseline's decoding).
  std::function<std::unique_ptr<LbsKernel>()> make_lbs;
  std::unique_ptr<PointInTetKernel> point_in_tet;
  std::unique_ptr<PoissonJacobiKernel> jacobi;
  std::unique_ptr<ConvTransposeKernel> conv;
  // Method 2's frames on the device (uvn.h), where the backend has them: empty on the CPU
  // (Method 2 is the host stage itself) and on a device without doubles in shaders.
  std::function<std::unique_ptr<UvnKernel>()> make_uvn;
};

// kVulkan: the Vulkan device or a kdsm::Error (kDevice). kAuto: Vulkan on a GPU; the CPU
// path when the only Vulkan device is a CPU implementation (lavapipe is slower than the
// native CPU code) or when no device is usable (with a one-line notice).
Kernels make_kernels(const KernelOptions& options);

// True when this build has the Vulkan backend (KDSM_VULKAN).
bool vulkan_built();

}  // namespace kdsm::kernels
