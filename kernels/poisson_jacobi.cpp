// The checks of the Jacobi kernel interface (poisson_jacobi.h), shared by both backends.
#include "kernels/poisson_jacobi.h"

#include <chrono>
#include <cmath>
#include <string>

#include "base/error.h"

namespace kdsm::kernels {
namespace {

[[noreturn]] void bad_input(const std::string& message) {
  throw Error("morph", ErrorKind::kInput, "Jacobi: " + message);
}

}  // namespace

PoissonJacobiKernel::~PoissonJacobiKernel() = default;

void PoissonJacobiKernel::set_system(const PoissonJacobiSystem& s) {
  const size_t nv = s.num_vertices();
  if (s.offsets.size() != nv + 1) {
    bad_input(std::to_string(s.offsets.size()) + " offsets for " + std::to_string(nv) +
              " vertices (want #V+1)");
  }
  if (s.offsets[0] != 0 || s.offsets[nv] != s.neighbours.size()) {
    bad_input("offsets run from " + std::to_string(s.offsets[0]) + " to " +
              std::to_string(s.offsets[nv]) + ", not 0 to " + std::to_string(s.neighbours.size()));
  }
  for (size_t v = 0; v < nv; ++v) {
    if (s.offsets[v + 1] < s.offsets[v])
      bad_input("offsets decrease at vertex " + std::to_string(v));
  }
  if (s.weights.size() != s.neighbours.size()) {
    bad_input(std::to_string(s.weights.size()) + " weights for " +
              std::to_string(s.neighbours.size()) + " neighbour entries");
  }
  for (size_t k = 0; k < s.neighbours.size(); ++k) {
    if (s.neighbours[k] >= nv) {
      bad_input("neighbour entry " + std::to_string(k) + " is vertex " +
                std::to_string(s.neighbours[k]) + " of " + std::to_string(nv));
    }
    if (!(std::isfinite(s.weights[k]) && s.weights[k] >= 0)) {
      bad_input("weight " + std::to_string(k) + " is " + std::to_string(s.weights[k]) +
                " (want finite and ≥ 0)");
    }
  }
  const bool same = has_system_ && s.offsets == kept_.offsets && s.neighbours == kept_.neighbours &&
                    s.weights == kept_.weights;
  has_system_ = false;  // a failed upload leaves no system
  // The hybrid sets its system before every solve (the fixed vertices change), so unlike the
  // other kernels' set-up this is per-pose work: its time and bytes go in the tally (not as
  // a run).
  const auto start = std::chrono::steady_clock::now();
  if (same) {
    do_set_fixed(s.fixed);
  } else {
    do_set_system(s);
    kept_.offsets = s.offsets;
    kept_.neighbours = s.neighbours;
    kept_.weights = s.weights;
  }
  tally_.host_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  num_vertices_ = nv;
  has_system_ = true;
}

void PoissonJacobiKernel::check_run(std::span<const float> x, const PoissonJacobiParams& params) const {
  if (!has_system_) bad_input("run before set_system");
  if (x.size() != 3 * num_vertices_) {
    bad_input(std::to_string(x.size()) + " floats for " + std::to_string(num_vertices_) +
              " vertices (want 3·#V)");
  }
  if (params.check_every == 0) bad_input("check_every is 0");
  if (!(params.omega > 0 && params.omega < 2)) {
    bad_input("omega " + std::to_string(params.omega) + " outside (0, 2)");
  }
  if (!(params.tolerance >= 0)) bad_input("negative or NaN tolerance");
}

std::vector<PoissonJacobiReport> PoissonJacobiKernel::run_batch(std::span<const std::span<const uint8_t>> masks,
                                                  std::span<const std::span<float>> xs, const PoissonJacobiParams& params) {
  if (masks.size() != xs.size()) {
    bad_input(std::to_string(masks.size()) + " masks for " + std::to_string(xs.size()) + " fields");
  }
  for (size_t b = 0; b < xs.size(); ++b) {
    check_run(xs[b], params);
    if (masks[b].size() != num_vertices_) {
      bad_input("field " + std::to_string(b) + "'s mask has " + std::to_string(masks[b].size()) + " entries for " +
                std::to_string(num_vertices_) + " vertices");
    }
  }
  if (xs.empty()) return {};
  last_device_ms_ = 0.0;
  const auto start = std::chrono::steady_clock::now();
  std::vector<PoissonJacobiReport> reports = do_run_batch(masks, xs, params);
  tally_.add_run(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count(),
                 last_device_ms_);
  return reports;
}

PoissonJacobiReport PoissonJacobiKernel::run(std::span<float> x, const PoissonJacobiParams& params) {
  check_run(x, params);
  last_device_ms_ = 0.0;
  const auto start = std::chrono::steady_clock::now();
  const PoissonJacobiReport report = do_run(x, params);
  tally_.add_run(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count(),
                 last_device_ms_);
  return report;
}

}  // namespace kdsm::kernels
