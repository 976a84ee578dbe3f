#include <cstdio>

#include "cli/commands.h"
#include "kernels/devices.h"

namespace kdsm::cli {

const char* const kDevicesHelp =
    "usage: kdsm devices\n"
    "\n"
    "Lists the Vulkan devices this process sees: index (for --device N or KDSM_DEVICE),\n"
    "name, type, driver, subgroup size and the largest storage buffer range one binding\n"
    "may have. '*' marks the device chosen when none is named (discrete > integrated >\n"
    "virtual > cpu). With --backend auto a CPU device (lavapipe) is not used: the native\n"
    "CPU path is faster.\n";

int run_devices(Args& args) {
  args.finish();
  const std::vector<kernels::DeviceInfo> devices = kernels::list_devices();
  if (devices.empty()) {
    std::printf("no Vulkan devices\n");
    return 0;
  }
  std::printf("  %-3s %-36s %-10s %-8s %-12s %s\n", "#", "name", "type", "subgroup",
              "max binding", "driver");
  for (const auto& d : devices) {
    std::printf("%c %-3d %-36s %-10s %-8u %-12s %s, Vulkan %s\n", d.best ? '*' : ' ', d.index,
                d.name.c_str(), d.type.c_str(), d.subgroup_size,
                (std::to_string(d.max_storage_buffer_range >> 20) + " MiB").c_str(),
                d.driver.c_str(), d.api_version.c_str());
  }
  return 0;
}

}  // namespace kdsm::cli
