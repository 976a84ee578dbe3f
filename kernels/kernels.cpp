#include "kernels/kernels.h"

#include <omp.h>

#include "base/error.h"
#include "kernels/devices.h"

#ifdef KDSM_HAVE_VULKAN
#include "kernels/conv_transpose_vk.h"
#include "kernels/lbs_vk.h"
#include "kernels/point_in_tet_vk.h"
#include "kernels/poisson_jacobi_vk.h"
#include "kernels/vk/context.h"
#endif
#include "kernels/uvn.h"

namespace kdsm::kernels {

Backend parse_backend(std::string_view name) {
  if (name == "cpu") return Backend::kCpu;
  if (name == "vulkan") return Backend::kVulkan;
  if (name == "auto") return Backend::kAuto;
  throw Error("cli", ErrorKind::kUsage,
              "--backend " + std::string(name) + ": expected cpu, vulkan or auto");
}

const char* to_string(Backend backend) {
  switch (backend) {
    case Backend::kCpu: return "cpu";
    case Backend::kVulkan: return "vulkan";
    case Backend::kAuto: return "auto";
  }
  return "auto";
}

bool vulkan_built() {
#ifdef KDSM_HAVE_VULKAN
  return true;
#else
  return false;
#endif
}

namespace {

Kernels cpu_kernels(std::string notice) {
  Kernels k;
  k.backend = Backend::kCpu;
  k.device_name = "cpu (" + std::to_string(omp_get_max_threads()) + " threads)";
  k.notice = std::move(notice);
  k.lbs = make_lbs_cpu();
  k.make_lbs = [] { return make_lbs_cpu(); };
  k.point_in_tet = make_point_in_tet_cpu();
  k.jacobi = make_jacobi_cpu();
  k.conv = make_conv_transpose_cpu();
  return k;
}

}  // namespace

#ifdef KDSM_HAVE_VULKAN

namespace {

Kernels vulkan_kernels(vk::Context& context, const KernelOptions& options) {
  Kernels k;
  k.backend = Backend::kVulkan;
  k.device_name = context.properties().name;
  k.device_memory_bytes = context.properties().device_local_bytes;
  LbsVkOptions lbs;
  lbs.workgroup_size = options.workgroup_size;
  lbs.poses_per_invocation = options.lbs_poses_per_invocation;
  k.lbs = make_lbs_vk(lbs);
  k.make_lbs = [lbs] { return make_lbs_vk(lbs); };
  PointInTetVkOptions point_in_tet;
  point_in_tet.workgroup_size = options.workgroup_size;
  k.point_in_tet = make_point_in_tet_vk(point_in_tet);
  PoissonJacobiVkOptions jacobi;
  jacobi.workgroup_size = options.workgroup_size;
  k.jacobi = make_jacobi_vk(jacobi);
  ConvTransposeVkOptions conv;
  conv.workgroup_size = options.workgroup_size;
  k.conv = make_conv_transpose_vk(conv);
  if (context.properties().shader_float64) k.make_uvn = [] { return make_uvn_vk(); };
  return k;
}

}  // namespace

Kernels make_kernels(const KernelOptions& options) {
  if (options.backend == Backend::kCpu) return cpu_kernels("");
  if (options.device_index >= 0) {
    vk::ContextOptions vk_options = vk::options();
    vk_options.device_index = options.device_index;
    vk::set_options(vk_options);
  }
  if (options.backend == Backend::kVulkan) return vulkan_kernels(vk::Context::shared(), options);

  std::string reason;
  vk::Context* context = vk::Context::try_shared(&reason);
  if (!context) {
    return cpu_kernels("kdsm: no usable Vulkan device (" + reason + "); using the CPU backend");
  }
  if (context->is_cpu() && options.device_index < 0) {
    return cpu_kernels("");  // lavapipe: the native CPU path is faster
  }
  try {
    return vulkan_kernels(*context, options);
  } catch (const Error& e) {
    return cpu_kernels("kdsm: Vulkan device " + context->properties().name +
                       " failed (" + e.message() + "); using the CPU backend");
  }
}

std::vector<DeviceInfo> list_devices() {
  const std::vector<VkPhysicalDevice> devices = vk::Instance::shared().physical_devices();
  const int best = vk::best_device_index(devices);
  std::vector<DeviceInfo> out;
  for (size_t i = 0; i < devices.size(); ++i) {
    const vk::DeviceProperties p = vk::query_properties(devices[i]);
    out.push_back(DeviceInfo{int(i), p.name, p.type, p.driver, p.api_version, p.subgroup_size,
                             p.max_storage_buffer_range, int(i) == best});
  }
  return out;
}

#else  // no Vulkan in this build

Kernels make_kernels(const KernelOptions& options) {
  if (options.backend == Backend::kVulkan) {
    throw Error("vulkan", ErrorKind::kUnsupported, "this build has no Vulkan (KDSM_VULKAN=OFF)");
  }
  return cpu_kernels(options.backend == Backend::kAuto
                         ? "kdsm: built without Vulkan; using the CPU backend"
                         : "");
}

std::unique_ptr<LbsKernel> make_lbs_vk() {
  throw Error("vulkan", ErrorKind::kUnsupported, "this build has no Vulkan (KDSM_VULKAN=OFF)");
}

std::unique_ptr<ConvTransposeKernel> make_conv_transpose_vk() {
  throw Error("vulkan", ErrorKind::kUnsupported, "this build has no Vulkan (KDSM_VULKAN=OFF)");
}

std::vector<DeviceInfo> list_devices() {
  throw Error("vulkan", ErrorKind::kUnsupported, "this build has no Vulkan (KDSM_VULKAN=OFF)");
}

#endif

}  // namespace kdsm::kernels
