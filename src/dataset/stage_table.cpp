// The per-stage table (stage_table.h).
#include "dataset/stage_table.h"
#include "io/json_write.h"

#include <algorithm>
#include <cstdio>

#include <nlohmann/json.hpp>

namespace kdsm::dataset {
namespace {

double per(double total, size_t count) { return count ? total / double(count) : 0.0; }

}  // namespace

std::string stage_table_json(const std::vector<kernels::StageTally>& rows, size_t poses, size_t chunks) {
  nlohmann::json table = nlohmann::json::array();
  for (const kernels::StageTally& r : rows) {
    const kernels::KernelTally& t = r.tally;
    table.push_back({{"stage", r.stage},
                     {"backend", r.backend},
                     {"runs", t.runs},
                     {"host_ms", t.host_ms},
                     {"device_ms", t.device_ms},
                     {"host_ms_per_pose", per(t.host_ms, poses)},
                     {"device_ms_per_pose", per(t.device_ms, poses)},
                     {"bytes_up_per_pose", per(double(t.bytes_up), poses)},
                     {"bytes_down_per_pose", per(double(t.bytes_down), poses)},
                     {"submits", t.submits},
                     {"submits_per_chunk", per(double(t.submits), chunks)}});
  }
  return io::json_text(table);
}

std::string stage_table_text(const std::vector<kernels::StageTally>& rows, size_t poses, size_t chunks) {
  size_t width = 5;
  for (const kernels::StageTally& r : rows) width = std::max(width, r.stage.size());
  char line[512];
  std::snprintf(line, sizeof line, "  %-*s  %-7s %12s %12s %12s %12s %14s\n", int(width), "stage", "backend",
                "host ms/pose", "dev ms/pose", "up B/pose", "down B/pose", "submits/chunk");
  std::string text = line;
  for (const kernels::StageTally& r : rows) {
    const kernels::KernelTally& t = r.tally;
    std::snprintf(line, sizeof line, "  %-*s  %-7s %12.3f %12.3f %12.0f %12.0f %14.1f\n", int(width),
                  r.stage.c_str(), r.backend.c_str(), per(t.host_ms, poses), per(t.device_ms, poses),
                  per(double(t.bytes_up), poses), per(double(t.bytes_down), poses), per(double(t.submits), chunks));
    text += line;
  }
  return text;
}

std::string cpu_stages_note(const std::vector<kernels::StageTally>& rows) {
  const bool device = std::any_of(rows.begin(), rows.end(), [](const auto& r) { return r.backend == "vulkan"; });
  if (!device) return {};
  std::string names;
  for (const kernels::StageTally& r : rows) {
    if (r.backend != "cpu" || r.tally.runs == 0) continue;
    names += (names.empty() ? "" : ", ") + r.stage;
  }
  return names.empty() ? std::string() : "  on the CPU (no Vulkan twin): " + names + "\n";
}

}  // namespace kdsm::dataset
