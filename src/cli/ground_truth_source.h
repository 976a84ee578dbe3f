#pragma once
// The command-line options of the ground-truth source of `generate` and `methods`
// (dataset/ground_truth_source.h).
#include <functional>
#include <memory>
#include <span>
#include <string>

#include "cli/args.h"
#include "dataset/ground_truth_source.h"
#include "sim/ground_truth.h"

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

using dataset::GroundTruthOptions;
using dataset::GroundTruthSource;
GroundTruthOptions read_ground_truth_options(Args& args);

}  // namespace kdsm::cli
