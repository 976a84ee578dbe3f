#pragma once
// What a kernel did over its runs, for the per-stage tables of `generate`, `infer` and `eval`
// (issue 19, item 3; DESIGN.md §11: the manifest says which stage ran where, with device
// time and bytes moved per pose). Every kernel interface keeps one (`tally()`); the base
// class's run() counts the call and its times, a Vulkan backend adds what its command
// stream moved during the run. What a set-up call (a rig, a mesh, a system, a network)
// uploads is not counted: it is paid once, not per pose.
#include <cstdint>
#include <string>
#include <vector>

namespace kdsm::kernels {

struct KernelTally {
  uint64_t runs = 0;        // run() calls
  double host_ms = 0;       // their wall time, everything included (uploads, waits, host work)
  double device_ms = 0;     // GPU time from timestamps (Vulkan); the compute loop's wall time (CPU)
  uint64_t bytes_up = 0;    // host → device during the runs (0 on the CPU)
  uint64_t bytes_down = 0;  // device → host during the runs (0 on the CPU)
  uint64_t submits = 0;     // queue submissions during the runs (0 on the CPU)

  void add_run(double run_host_ms, double run_device_ms) {
    ++runs;
    host_ms += run_host_ms;
    device_ms += run_device_ms;
  }
  KernelTally& operator+=(const KernelTally& o) {
    runs += o.runs;
    host_ms += o.host_ms;
    device_ms += o.device_ms;
    bytes_up += o.bytes_up;
    bytes_down += o.bytes_down;
    submits += o.submits;
    return *this;
  }
  // What happened between two snapshots of one tally (later − earlier).
  KernelTally operator-(const KernelTally& o) const {
    return {runs - o.runs, host_ms - o.host_ms, device_ms - o.device_ms,
            bytes_up - o.bytes_up, bytes_down - o.bytes_down, submits - o.submits};
  }
};

// One row of a per-stage table: a stage of the pipeline, the backend it ran on ("vulkan" or
// "cpu") and what it did. A stage with no kernel (host code: Method 2's frames, the pixel
// rasteriser, the simulator) has backend "cpu", runs = its poses and host_ms only.
struct StageTally {
  std::string stage;
  std::string backend;
  KernelTally tally;
};

// Adds `row` to `table`: to the row of the same stage and backend, else as a new row (the
// table keeps the order rows first came in).
inline void add_stage(std::vector<StageTally>& table, const StageTally& row) {
  for (StageTally& r : table) {
    if (r.stage == row.stage && r.backend == row.backend) {
      r.tally += row.tally;
      return;
    }
  }
  table.push_back(row);
}

}  // namespace kdsm::kernels
