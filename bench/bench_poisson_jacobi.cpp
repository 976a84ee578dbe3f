// bench_poisson_jacobi: the Hybrid method's Poisson morph (kernels/poisson_jacobi.h) on the
// sample shirt (7 293 vertices), CPU and Vulkan side by side. The stages that use it
// (Method 2, the Hybrid) are in bench_pipeline.
//   BM_poisson_jacobi/<backend>/sweeps:256  a fixed 256 sweeps (tolerance 0) of a synthetic
//                                    morph problem (20 free patches of 4 cm): time per sweep
//   BM_poisson_jacobi/<backend>/converge    the same to a change of 1e-8 m per sweep,
//                                    checked every 8
//   BM_poisson_jacobi/cpu/direct_ldlt       that problem by Eigen's sparse LDLT (factor +
//                                    solve, kernels::solve_direct), the accuracy reference
// Counters: sweeps, us/sweep, bytes a sweep must move at least (the floor).
#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <random>

#include "bench/ratio_reporter.h"
#include "kernels/kernels.h"
#include "sample/mannequin.h"
#include "sample/tshirt.h"
#include "embed/morph_laplacian.h"

namespace kdsm::bench {
namespace {

struct Problem {
  kernels::PoissonJacobiSystem system;
  std::vector<float> x;
};

const Problem& problem() {
  static const Problem p = [] {
    const sample::Tshirt shirt = sample::make_tshirt({}, sample::make_mannequin());
    Problem q;
    const size_t nv = shirt.vertices.size() / 3;
    q.system = embed::uniform_laplacian(shirt.triangles, nv);
    std::mt19937 rng(1);
    std::uniform_int_distribution<size_t> pick(0, nv - 1);
    std::vector<size_t> centres;
    for (int i = 0; i < 20; ++i) centres.push_back(pick(rng));
    q.x.assign(3 * nv, 0.0f);
    for (size_t v = 0; v < nv; ++v) {
      const float* a = &shirt.vertices[3 * v];
      bool free = false;
      for (size_t c : centres) {
        const float* o = &shirt.vertices[3 * c];
        free |= std::hypot(a[0] - o[0], a[1] - o[1], a[2] - o[2]) < 0.04f;
      }
      q.system.fixed[v] = !free;
      if (!free) {
        q.x[3 * v] = 0.03f * std::sin(7 * a[1]);
        q.x[3 * v + 1] = 0.02f * std::cos(5 * a[0]);
        q.x[3 * v + 2] = 0.01f * a[2];
      }
    }
    return q;
  }();
  return p;
}

void bm_jacobi(benchmark::State& state, const std::string& backend, bool converge) {
  const Problem& p = problem();
  kernels::KernelOptions options;
  options.backend = backend == "vk" ? kernels::Backend::kVulkan : kernels::Backend::kCpu;
  std::unique_ptr<kernels::PoissonJacobiKernel> kernel;
  try {
    kernel = std::move(kernels::make_kernels(options).jacobi);
  } catch (const std::exception& e) {
    state.SkipWithError((std::string("no Vulkan device: ") + e.what()).c_str());
    return;
  }
  kernel->set_system(p.system);
  kernels::PoissonJacobiParams params;
  if (converge) {
    params.tolerance = 1e-8f;
  } else {
    params.tolerance = 0;
    params.max_sweeps = 256;
  }
  size_t sweeps = 0;
  double device_ms = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (auto _ : state) {
    std::vector<float> x = p.x;
    sweeps += kernel->run(x, params).sweeps;
    device_ms += kernel->last_device_ms();
    benchmark::DoNotOptimize(x);
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const double runs = double(state.iterations());
  state.counters["sweeps"] = double(sweeps) / runs;
  state.counters["device_ms"] = device_ms / runs;
  state.counters["us/sweep"] = 1e6 * seconds / double(sweeps);
  // Per sweep at least (the CPU sweep visits free vertices only): x of each free vertex read
  // and written (24 B) and its CSR entries read (8 B each); neighbours' x stay in cache.
  double free = 0, entries = 0;
  for (size_t v = 0; v < p.system.num_vertices(); ++v) {
    if (p.system.fixed[v]) continue;
    free += 1;
    entries += double(p.system.offsets[v + 1] - p.system.offsets[v]);
  }
  state.counters["free"] = free;
  state.counters["floor_bytes"] = 24 * free + 8 * entries;
}

void bm_direct(benchmark::State& state) {
  const Problem& p = problem();
  for (auto _ : state) benchmark::DoNotOptimize(kernels::solve_direct(p.system, p.x));
}

void register_all() {
  for (const char* backend : {"cpu", "vk"}) {
    const std::string b = backend;
    benchmark::RegisterBenchmark(("BM_poisson_jacobi/" + b + "/sweeps:256").c_str(), bm_jacobi, b, false)
        ->Unit(benchmark::kMillisecond)->UseRealTime();
    benchmark::RegisterBenchmark(("BM_poisson_jacobi/" + b + "/converge").c_str(), bm_jacobi, b, true)
        ->Unit(benchmark::kMillisecond)->UseRealTime();
  }
  benchmark::RegisterBenchmark("BM_poisson_jacobi/cpu/direct_ldlt", bm_direct)
      ->Unit(benchmark::kMillisecond)->UseRealTime();
}

}  // namespace
}  // namespace kdsm::bench

int main(int argc, char** argv) {
  return kdsm::bench::run_with_ratios(argc, argv, kdsm::bench::register_all);
}
