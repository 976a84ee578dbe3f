#pragma once
// Where `generate` and `methods` get ground truth when none is given: the simulator
// (src/sim/ground_truth.h, the default: independent of the KDSM) or the old quasi-static
// drape (src/cloth/drape.h: seconds faster per pose, but started from the shirt skinned
// through the KDSM, so not independent of what it judges — kept for smoke tests of the
// dataset path and quick looks, and named in the manifest when used).
#include <functional>
#include <memory>
#include <span>
#include <string>

#include "cli/args.h"
#include "kernels.h"
#include "kdsm/kdsm.h"
#include "sim/ground_truth.h"

namespace kdsm::cloth {
class DrapeRig;
}

namespace kdsm::cli {

// The options' help lines, for the commands' --help texts (a literal, so they can be
// concatenated into them).
#define KDSM_SIMULATION_OPTIONS_HELP                                                                \
  "  --max-body-piercing N, --max-self-piercing N   reject a simulated pose with more cloth\n"    \
  "                    edges through the body / the cloth (defaults 35, 300); --require-settled\n" \
  "                    also rejects a pose that did not settle within the frame cap\n"      \
  "  --max-body-self-piercing N   reject a pose, before simulating it, whose body crosses\n"  \
  "                    itself under the cloth in more than N edges (an arm in the torso;\n"    \
  "                    default: no limit, the count is recorded as gt_body_self_piercing)\n"  \
  "  --no-self-collision  no cloth–cloth contact in the simulation (it is on by default:\n"  \
  "                    about a third of a pose's time; src/sim/self_collision.h)\n"            \
  "  --body-smoothing N  delta-mush passes over the skinned collision body (default 8: the\n"   \
  "                    pleats skinning folds into the skin smoothed; 0: skinning as it is;\n"    \
  "                    src/sim/delta_mush.h)\n"
#define KDSM_GROUND_TRUTH_OPTIONS_HELP                                                              \
  "  --ground-truth sim|drape   without --gt: simulate each pose from the rest pose (default;\n"  \
  "                    src/sim/ground_truth.h), or the old quasi-static drape started from the\n"  \
  "                    shirt skinned through the KDSM (fast, not independent of the KDSM)\n"      \
  KDSM_SIMULATION_OPTIONS_HELP

// The simulator's settings from the command line (KDSM_SIMULATION_OPTIONS_HELP): its
// defaults with --max-body-piercing N, --max-self-piercing N, --max-body-self-piercing N,
// --require-settled, --no-self-collision, --body-smoothing N.
sim::GroundTruthConfig read_simulation_options(Args& args);

struct GroundTruthOptions {
  bool drape = false;               // --ground-truth drape (default sim)
  sim::GroundTruthConfig config;    // read_simulation_options
};
GroundTruthOptions read_ground_truth_options(Args& args);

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

}  // namespace kdsm::cli
