// The ground-truth source of `generate` and `methods` (ground_truth_source.h).
#include "cli/ground_truth_source.h"

#include <cstdio>

#include "base/error.h"
#include "cloth/drape.h"

namespace kdsm::cli {

sim::GroundTruthConfig read_simulation_options(Args& args) {
  sim::GroundTruthConfig c;
  sim::PlausibilityLimits& l = c.limits;
  l.max_body_piercing = uint32_t(args.integer("--max-body-piercing", l.max_body_piercing, 0, UINT32_MAX));
  l.max_self_piercing = uint32_t(args.integer("--max-self-piercing", l.max_self_piercing, 0, UINT32_MAX));
  l.max_body_self_piercing = uint32_t(args.integer("--max-body-self-piercing", l.max_body_self_piercing, 0, UINT32_MAX));
  l.require_settled = args.flag("--require-settled");
  c.sim.self_collision = !args.flag("--no-self-collision");
  (void)args.flag("--self-collision");  // the default since issue 18's seventh part; still accepted
  c.body_smoothing = int(args.integer("--body-smoothing", uint64_t(c.body_smoothing), 0, 1000));
  return c;
}

GroundTruthOptions read_ground_truth_options(Args& args) {
  GroundTruthOptions o;
  const std::string source = args.text("--ground-truth", "sim");
  if (source != "sim" && source != "drape") throw Error("cli", ErrorKind::kUsage, "--ground-truth " + source + ": sim or drape");
  o.drape = source == "drape";
  o.config = read_simulation_options(args);
  return o;
}

}  // namespace kdsm::cli
