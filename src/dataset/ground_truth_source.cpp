// The ground-truth source of `generate` and `methods` (ground_truth_source.h).
#include "dataset/ground_truth_source.h"

#include <cstdio>

#include "base/error.h"
#include "cloth/drape.h"

namespace kdsm::dataset {

GroundTruthSource::GroundTruthSource(const GroundTruthOptions& options, const build::Kdsm& kdsm,
                                     std::span<const float> rest_cloth, std::span<const uint32_t> triangles) {
  if (options.drape) {
    drape_ = std::make_unique<cloth::DrapeRig>(kdsm, rest_cloth, triangles);
  } else {
    sim_ = std::make_unique<sim::GroundTruthRig>(kdsm.body, rest_cloth, triangles, options.config);
  }
}

GroundTruthSource::~GroundTruthSource() = default;

std::string GroundTruthSource::describe() const {
  if (!sim_) return "the quasi-static drape on the CPU (src/cloth/drape.h, started from the KDSM; --ground-truth drape)";
  const sim::PlausibilityLimits& l = sim_->config().limits;
  return "simulated here on the CPU (src/sim/ground_truth.h, revision " + std::to_string(sim::kSimulatorRevision) +
         "; rejected beyond " + std::to_string(l.max_body_piercing) +
         " body-piercing or " + std::to_string(l.max_self_piercing) + " self-piercing edges" +
         (l.max_body_self_piercing == UINT32_MAX ? std::string()
                                                 : ", or unsimulated beyond " + std::to_string(l.max_body_self_piercing) +
                                                       " body edges through the body under the cloth") +
         (l.require_settled ? ", or unsettled)" : ")") +
         (sim_->config().sim.self_collision ? ", with self-collision" : ", without self-collision") +
         ", body smoothing " + std::to_string(sim_->config().body_smoothing);
}

void GroundTruthSource::note_backend(kernels::Backend backend) const {
  if (backend == kernels::Backend::kCpu) return;
  std::fprintf(stderr, "kdsm: the ground truth is %s on the CPU (it has no Vulkan path yet); the other stages use the %s backend\n",
               sim_ ? "simulated" : "draped", kernels::to_string(backend));
}

void GroundTruthSource::run(std::span<const body::Pose> poses, int threads,
                            const std::function<void(size_t, sim::GroundTruthResult&&)>& done) const {
  if (sim_) {
    sim::run_ground_truth(*sim_, poses, threads, done);
    return;
  }
  cloth::run_drape(*drape_, cloth::DrapeConfig::defaults(), poses, threads, [&](size_t i, cloth::DrapeResult&& d) {
    sim::GroundTruthResult r;
    r.positions = std::move(d.positions);
    r.error = std::move(d.error);
    r.stats.seconds = d.stats.seconds;
    done(i, std::move(r));
  });
}

}  // namespace kdsm::dataset
