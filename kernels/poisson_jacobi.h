#pragma once
// The Poisson morph's linear solve (paper §6 "Hybrid Method"; DESIGN.md §6): a Laplace
// equation on the cloth mesh for a 3-vector field δ, with Dirichlet values at the vertices
// whose value is known,
//
//   Σ_j w_ij (δ_j − δ_i) = 0   at every free vertex i,   δ_i given at every fixed vertex,
//
// by weighted Jacobi sweeps: δ_i ← (1 − ω) δ_i + ω Σ_j w_ij δ_j / Σ_j w_ij (free vertices
// only; fixed ones never change). Weights are any non-negative symmetric w_ij (uniform or
// clamped cotangent).
//
// One interface, two backends (PoissonJacobiKernel): poisson_jacobi_cpu.cpp (the oracle,
// jacobi_cpu, OpenMP over vertices) and poisson_jacobi_vk.cpp +
// compute_shaders/poisson_jacobi.comp. Both sweep with two buffers (every free vertex reads
// the old iterate), add the neighbours in CSR order and round every operation alike, so their
// iterates agree bit for bit where the device divides correctly rounded.
#include <cstdint>
#include <memory>
#include <span>
#include <string_view>
#include <vector>

#include "kernels/kernel_tally.h"

namespace kdsm::kernels {

struct PoissonJacobiSystem {
  std::vector<uint32_t> offsets;  // #V+1: vertex i's neighbours are [offsets[i], offsets[i+1])
  std::vector<uint32_t> neighbours;
  std::vector<float> weights;     // w_ij ≥ 0, one per neighbour entry
  std::vector<uint8_t> fixed;     // #V: 1 = Dirichlet
  size_t num_vertices() const { return fixed.size(); }
};

// The systems are built by the Hybrid stage: embed/morph_laplacian.h.

struct PoissonJacobiParams {
  float omega = 0.9f;        // damping of each sweep
  float tolerance = 1e-6f;   // stop when the largest change of a sweep is below this
  uint32_t check_every = 8;  // sweeps between convergence checks
  uint32_t max_sweeps = 20000;
};

struct PoissonJacobiReport {
  uint32_t sweeps = 0;
  float last_change = 0;  // largest |δ change| of the last checked sweep
  bool converged = false;
};

// Sweeps x (#V×3, in place: fixed entries hold their values, free ones the initial guess).
// Sweep s (1-based) is a check sweep when s % check_every == 0: its largest change is
// compared with the tolerance. Stops after the first check sweep below it, or after
// max_sweeps. Unchecked: use PoissonJacobiKernel for checked shapes and parameters.
PoissonJacobiReport jacobi_cpu(const PoissonJacobiSystem& system, std::span<float> x, const PoissonJacobiParams& params);

// The accuracy reference: the same Dirichlet problem (x's fixed entries) solved in double by
// a sparse LDLT (Eigen) over the free vertices; the fixed entries are copied. Throws
// kdsm::Error (stage "morph") on a size mismatch or a singular system.
std::vector<double> solve_direct(const PoissonJacobiSystem& system, std::span<const float> x);

// A Jacobi solver that keeps one system (the Vulkan backend uploads it once) and sweeps many
// fields on it, with jacobi_cpu's iterates, stopping rule and report.
class PoissonJacobiKernel {
 public:
  virtual ~PoissonJacobiKernel();

  // Checks and keeps the system. Throws kdsm::Error (stage "morph", kInput) unless
  // offsets has #V+1 non-decreasing entries from 0 to #neighbours, weights one per
  // neighbour entry, every neighbour index < #V, and every weight finite and ≥ 0.
  // A system whose offsets, neighbours and weights equal the kept one's (the hybrid's:
  // the same Laplacian every round, other fixed vertices) sends only its fixed mask.
  void set_system(const PoissonJacobiSystem& system);

  // Sweeps x (#V×3, metres, in place) as jacobi_cpu does. Throws kdsm::Error (stage
  // "morph", kInput) before set_system, for x.size() ≠ 3·#V, check_every = 0, ω outside
  // (0, 2) or a negative or NaN tolerance.
  PoissonJacobiReport run(std::span<float> x, const PoissonJacobiParams& params);

  // B fields at once on the kept system's offsets, neighbours and weights, field b with its
  // own fixed mask masks[b] (#V entries): per field the iterates, stop and report that
  // set_system with that mask and run() would give. On Vulkan the fields sweep side by side
  // (every field's sweep, then one barrier), each stopping on the device by its own rule,
  // with one wait per submit for the whole batch. The kept mask (what run() uses) is left
  // as it was. Throws as run() does, and for a mask of the wrong size.
  std::vector<PoissonJacobiReport> run_batch(std::span<const std::span<const uint8_t>> masks,
                                      std::span<const std::span<float>> xs, const PoissonJacobiParams& params);

  virtual std::string_view backend_name() const = 0;
  // Milliseconds of the last run: GPU time (timestamps, summed over its submits) for the
  // Vulkan backend, wall time for the CPU.
  double last_device_ms() const { return last_device_ms_; }
  // kernel_tally.h: its runs so far, and (unlike the other kernels) its set_system calls'
  // time and bytes, which the hybrid pays per solve.
  const KernelTally& tally() const { return tally_; }
  size_t num_vertices() const { return num_vertices_; }

 protected:
  virtual void do_set_system(const PoissonJacobiSystem& system) = 0;
  // The kept system with another fixed mask (#V entries).
  virtual void do_set_fixed(std::span<const uint8_t> fixed) = 0;
  virtual PoissonJacobiReport do_run(std::span<float> x, const PoissonJacobiParams& params) = 0;
  virtual std::vector<PoissonJacobiReport> do_run_batch(std::span<const std::span<const uint8_t>> masks,
                                                 std::span<const std::span<float>> xs,
                                                 const PoissonJacobiParams& params) = 0;
  double last_device_ms_ = 0.0;
  KernelTally tally_;

 private:
  void check_run(std::span<const float> x, const PoissonJacobiParams& params) const;
  size_t num_vertices_ = 0;
  bool has_system_ = false;
  PoissonJacobiSystem kept_;  // the kept system's offsets, neighbours and weights (not its mask)
};

std::unique_ptr<PoissonJacobiKernel> make_jacobi_cpu();

}  // namespace kdsm::kernels
