#pragma once
// The per-stage table of `generate`, `infer` and `eval` (issue 19, item 3): for each stage
// of the pipeline, the backend it ran on and what it cost per pose — host and device time,
// bytes up and down, submits per chunk — from the kernels' tallies and the host stages'
// times (kernels/kernel_tally.h). Written into manifest.json / infer.json and printed after
// the run's summary line.
#include <cstddef>
#include <string>
#include <vector>

#include "kernels/kernel_tally.h"

namespace kdsm::dataset {

// A JSON array, one object per row: stage, backend, runs, host_ms, device_ms (totals),
// host_ms_per_pose, device_ms_per_pose, bytes_up_per_pose, bytes_down_per_pose, submits,
// submits_per_chunk. poses, chunks: what the rows' work covered (0 gives per-pose 0).
std::string stage_table_json(const std::vector<kernels::StageTally>& rows, size_t poses, size_t chunks);

// The same as aligned text lines ("  stage  backend  host ms/pose ..."), a header first.
std::string stage_table_text(const std::vector<kernels::StageTally>& rows, size_t poses, size_t chunks);

// When some row ran on Vulkan, one line naming the stages that ran on the CPU beside it
// ("  on the CPU (no Vulkan twin): Method 1 choice, ...\n"), so a device run says what it
// did not do on the device; else empty.
std::string cpu_stages_note(const std::vector<kernels::StageTally>& rows);

}  // namespace kdsm::dataset
