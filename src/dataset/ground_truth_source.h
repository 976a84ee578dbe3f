#pragma once
// Where `generate` and `methods` get ground truth when none is given: the simulator
// (src/sim/ground_truth.h, the default: independent of the KDSM) or the old quasi-static
// drape (src/cloth/drape.h: seconds faster per pose, but started from the shirt skinned
// through the KDSM, so not independent of what it judges — kept for smoke tests of the
// dataset path and quick looks, and named in the manifest when used). The command line's
// options for it: cli/ground_truth_source.h.
#include <functional>
#include <memory>
#include <span>
#include <string>

#include "kdsm/kdsm.h"
#include "kernels/kernels.h"
#include "sim/ground_truth.h"

namespace kdsm::cloth {
class DrapeRig;
}

namespace kdsm::dataset {

struct GroundTruthOptions {
  bool drape = false;               // --ground-truth drape (default sim)
  sim::GroundTruthConfig config;    // read_simulation_options
};
// Built once per KDSM and cloth; run() threads over poses like sim::run_ground_truth (the
// drape's results come back with empty stats and no rejection).
class GroundTruthSource {
 public:
  // Throws kdsm::Error (kInput) for a cloth the chosen source cannot take.
  GroundTruthSource(const GroundTruthOptions& options, const build::Kdsm& kdsm, std::span<const float> rest_cloth,
                    std::span<const uint32_t> triangles);
  ~GroundTruthSource();
  bool simulated() const { return sim_ != nullptr; }
  const sim::GroundTruthRig* simulator() const { return sim_.get(); }
  // For the manifest's inputs: which source, at which settings.
  std::string describe() const;
  // Says on stderr, unless `backend` is the CPU, that the ground truth runs on the CPU (it
  // has no Vulkan path yet).
  void note_backend(kernels::Backend backend) const;
  void run(std::span<const body::Pose> poses, int threads,
           const std::function<void(size_t, sim::GroundTruthResult&&)>& done) const;

 private:
  std::unique_ptr<sim::GroundTruthRig> sim_;
  std::unique_ptr<cloth::DrapeRig> drape_;
};

}  // namespace kdsm::dataset
