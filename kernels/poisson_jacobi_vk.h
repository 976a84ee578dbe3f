#pragma once
// Vulkan backend of the Poisson morph's Jacobi solve (poisson_jacobi.h,
// compute_shaders/poisson_jacobi.comp), with the knobs and hooks the tests turn. Everything
// else reaches it through make_jacobi_vk().
//
// set_system uploads the CSR system once. A run uploads x into one of two iterate buffers
// and records the sweeps up to the next check sweep (check_every of them, fewer for the
// last batch before max_sweeps) into one submit, a barrier between sweeps, each sweep one
// invocation per vertex reading one buffer and writing the other; the check sweep also
// reduces its largest change (subgroup max, then one atomicMax on the float's bits) into a
// one-word buffer the host reads back and compares with the tolerance, as jacobi_cpu does.
// The final iterate is downloaded once, at the end.
#include <cstdint>
#include <memory>

#include "kernels/poisson_jacobi.h"

namespace kdsm::kernels {

// Push-constant block of poisson_jacobi.comp, locked to its size.
struct PoissonJacobiSweepParams {
  uint32_t vertex_begin;  // first vertex of this dispatch
  uint32_t vertex_count;
  float omega;     // ω
  float keep;      // 1 − ω, rounded on the host as jacobi_cpu rounds it
  uint32_t check;  // 1: reduce the sweep's largest change into the change buffer (the
                   // scatter pass: the needed list's length)
  uint32_t pass;   // 0 a sweep; 1 the scatter (the needed values into the iterate written);
                   // 2 the gather (the free vertices' values, packed)
};
static_assert(sizeof(PoissonJacobiSweepParams) == 24, "must match poisson_jacobi.comp");

// Push constants of compute_shaders/poisson_jacobi_decide.comp.
struct PoissonJacobiDecideParams {
  uint32_t sweeps;  // sweeps done at this check
  float tolerance;
};
static_assert(sizeof(PoissonJacobiDecideParams) == 8, "must match poisson_jacobi_decide.comp");

struct PoissonJacobiVkOptions {
  uint32_t workgroup_size = 0;  // 0: vk::default_workgroup_size
  // The most convergence checks recorded into one submit (≥ 1); a run's submits hold 1, 2,
  // 4, … of them up to this. The stop rule runs on the device, so sweeps past the converged
  // check are skipped there, not run: the CPU's sweep count whatever this is. More checks
  // per submit: fewer waits, more (empty) dispatches recorded after convergence.
  uint32_t checks_per_submit = 8;
};

// Throws kdsm::Error (kDevice) when no Vulkan device is usable, kUnsupported when it lacks
// subgroup arithmetic in compute shaders.
std::unique_ptr<PoissonJacobiKernel> make_jacobi_vk(const PoissonJacobiVkOptions& options);
std::unique_ptr<PoissonJacobiKernel> make_jacobi_vk();

// Submits and dispatches of the last run() of a kernel made by make_jacobi_vk.
struct PoissonJacobiVkStats {
  uint32_t submits = 0;
  uint32_t dispatches = 0;
};
PoissonJacobiVkStats jacobi_vk_stats(const PoissonJacobiKernel& kernel);

// Test hook: fills both device iterate buffers with `value` (NaN: poison), so a run that
// leaves an entry unwritten shows it. `kernel` must come from make_jacobi_vk, after
// set_system.
void jacobi_vk_fill_iterates(PoissonJacobiKernel& kernel, float value);

}  // namespace kdsm::kernels
