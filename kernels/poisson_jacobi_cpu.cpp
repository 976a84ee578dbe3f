// CPU oracle of the Poisson morph's Jacobi sweeps (poisson_jacobi.h): two buffers, every
// free vertex read from the old and written to the new, OpenMP over vertices — the order a
// GPU kernel follows, so the iterates match. Compiled with -ffp-contract=off
// (kernels/CMakeLists.txt): no multiply-add is fused, each operation rounds as the shader's
// `precise` expressions do (compute_shaders/poisson_jacobi.comp).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <utility>

#include "kernels/poisson_jacobi.h"

namespace kdsm::kernels {

PoissonJacobiReport jacobi_cpu(const PoissonJacobiSystem& s, std::span<float> x, const PoissonJacobiParams& params) {
  const size_t nv = s.num_vertices();
  // Only free vertices change: both iterates start as x, so a sweep visits the free list
  // and the fixed entries stay equal in both without being copied.
  std::vector<uint32_t> free;
  for (size_t v = 0; v < nv; ++v) {
    if (!s.fixed[v]) free.push_back(uint32_t(v));
  }
  std::vector<float> next(x.begin(), x.end());
  PoissonJacobiReport report;
  float* cur = x.data();
  float* out = next.data();
  const auto nf = int64_t(free.size());
  while (report.sweeps < params.max_sweeps) {
    const bool check = (report.sweeps + 1) % params.check_every == 0;
    float change = 0;
    // Threads only where a sweep outweighs a parallel region's cost.
#pragma omp parallel for schedule(static) reduction(max : change) if (nf >= 4096)
    for (int64_t i = 0; i < nf; ++i) {
      const size_t v = free[size_t(i)];
      float sum[3] = {0, 0, 0}, w = 0;
      for (uint32_t k = s.offsets[v]; k < s.offsets[v + 1]; ++k) {
        const float wk = s.weights[k];
        const float* n = &cur[3 * size_t(s.neighbours[k])];
        for (int c = 0; c < 3; ++c) sum[c] += wk * n[c];
        w += wk;
      }
      for (int c = 0; c < 3; ++c) {
        const float old = cur[3 * v + size_t(c)];
        const float value = w > 0 ? (1 - params.omega) * old + params.omega * (sum[c] / w) : old;
        out[3 * v + size_t(c)] = value;
        change = std::max(change, std::abs(value - old));
      }
    }
    std::swap(cur, out);
    ++report.sweeps;
    if (check) {
      report.last_change = change;
      if (change < params.tolerance) {
        report.converged = true;
        break;
      }
    }
  }
  if (cur != x.data()) std::copy(cur, cur + x.size(), x.data());
  return report;
}

namespace {

class CpuPoissonJacobiKernel final : public PoissonJacobiKernel {
 public:
  std::string_view backend_name() const override { return "cpu"; }

 protected:
  void do_set_system(const PoissonJacobiSystem& system) override { system_ = system; }
  void do_set_fixed(std::span<const uint8_t> fixed) override { system_.fixed.assign(fixed.begin(), fixed.end()); }

  PoissonJacobiReport do_run(std::span<float> x, const PoissonJacobiParams& params) override {
    const auto t0 = std::chrono::steady_clock::now();
    const PoissonJacobiReport report = jacobi_cpu(system_, x, params);
    last_device_ms_ =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return report;
  }

  // The fields in turn, each on its own mask (the kept one put back after).
  std::vector<PoissonJacobiReport> do_run_batch(std::span<const std::span<const uint8_t>> masks,
                                         std::span<const std::span<float>> xs, const PoissonJacobiParams& params) override {
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<uint8_t> kept = system_.fixed;
    std::vector<PoissonJacobiReport> reports;
    for (size_t b = 0; b < xs.size(); ++b) {
      system_.fixed.assign(masks[b].begin(), masks[b].end());
      reports.push_back(jacobi_cpu(system_, xs[b], params));
    }
    system_.fixed = std::move(kept);
    last_device_ms_ =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return reports;
  }

 private:
  PoissonJacobiSystem system_;
};

}  // namespace

std::unique_ptr<PoissonJacobiKernel> make_jacobi_cpu() { return std::make_unique<CpuPoissonJacobiKernel>(); }

}  // namespace kdsm::kernels
