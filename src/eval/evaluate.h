#pragma once
// Evaluation of trained networks against the ground truth (paper §7–8, Tables 2–3,
// Figures 8–9; DESIGN.md §10), over one part of a dataset's split:
//   per example   the mean vertex error ‖û(θ) − u^GT(θ)‖ (cm) and the enclosed-volume error
//                 |V(û) − V(u^GT)| (cm³) with the boundary loops capped (eval/volume.h)
//   per model     mean ± std of both over the examples (Tables 2 and 3), the histogram of
//                 the per-example errors (Figure 8, a PNG per model)
//   renders       a few examples: the ground truth and each model's prediction, front and
//                 back, coloured by per-vertex error (Figure 9)
//   motion        optionally, a second dataset made from a motion clip (rows in frame order):
//                 the mean frame-to-frame jitter ‖x_{t+1} − 2x_t + x_{t−1}‖ of each model's
//                 sequence against the ground truth's
// Written as eval.md (Markdown tables) and eval.json.
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "kernels/kernels.h"

namespace kdsm::eval {

struct EvalConfig {
  std::string split = "test";
  size_t renders = 4;        // examples rendered (spread over the split)
  float render_range_cm = 3; // per-vertex error at the top of the colour scale
  std::filesystem::path motion_data;  // optional: a motion dataset for the jitter
  size_t max_examples = 0;   // 0: the whole split
};

struct ModelResult {
  std::string name, target, path;
  std::vector<double> error_cm;    // per example: mean vertex error
  std::vector<double> volume_cm3;  // per example: |V(û) − V(GT)|
  double mean_cm = 0, std_cm = 0, volume_mean = 0, volume_std = 0;
  double jitter_cm = -1;           // mean ‖second difference‖ over the motion (−1: none)
  double seconds = 0;
  // Where its inference stages ran (net::ClothPredictor::stages) over its examples and
  // motion frames: `poses` of them in `batches` forward batches.
  std::vector<kernels::StageTally> stages;
  size_t poses = 0, batches = 0;
};

struct EvalReport {
  std::string split;
  size_t examples = 0;
  double gt_volume_cm3 = 0;        // mean enclosed volume of the ground truth
  double gt_jitter_cm = -1;
  std::vector<ModelResult> models;
  std::string markdown() const;
  std::string json() const;
};

// models: model files (net/model_file.h) trained on `data` or on a dataset of the same
// world. Writes into `out`. Throws kdsm::Error (stage "eval").
EvalReport run_eval(const EvalConfig& config, const std::filesystem::path& data,
                    const std::vector<std::filesystem::path>& models, const std::filesystem::path& out,
                    kernels::Kernels& kernels, const std::function<void(const std::string&)>& say);

}  // namespace kdsm::eval
