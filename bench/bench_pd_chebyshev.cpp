// bench_pd_chebyshev: the cloth simulator's global solve (kernels/pd_chebyshev.h) on the
// sample shirt's matrix (the mannequin's shirt, ~7.3k vertices, default settings), one
// thread and two. The simulator's whole substep is BM_sim_substep in bench_drape.
//   BM_pd_chebyshev/T     one global solve (16 Chebyshev steps + 2 translation
//                         corrections)
// Counters: vertices, off-diagonal entries, bytes and flops, against which RESULTS.md
// quotes the floor. CPU only so far (issue 18 item 7: the Vulkan twin comes with the
// batched pipeline).
#include <benchmark/benchmark.h>
#include <omp.h>

#include <chrono>
#include <random>

#include "kernels/pd_chebyshev.h"
#include "sample/mannequin.h"
#include "sample/tshirt.h"
#include "sim/cloth_sim.h"

namespace kdsm::bench {
namespace {

const sample::Tshirt& shirt() {
  static const sample::Tshirt s = sample::make_tshirt({}, sample::make_mannequin());
  return s;
}

void bm_chebyshev(benchmark::State& state) {
  omp_set_num_threads(int(state.range(0)));
  const sample::Tshirt& s = shirt();
  const sim::ClothSim cloth(s.vertices, s.triangles);
  const kernels::PdChebyshevSystem& sys = cloth.system();
  const size_t n = sys.num_vertices();
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> u(-1, 1);
  std::vector<float> b(3 * n), x(3 * n, 0.0f);
  for (float& v : b) v = u(rng);
  for (auto _ : state) {
    kernels::pd_chebyshev_cpu(sys, {}, b, x, 16);
    benchmark::DoNotOptimize(x.data());
  }
  // Per Chebyshev step: the matrix (a float and an index per entry, a float diagonal) and
  // four #V×3 double vectors read or written; 2 flops per entry and coordinate.
  const double entries = double(sys.neighbours.size());
  state.counters["vertices"] = double(n);
  state.counters["entries"] = entries;
  state.counters["MB_per_step"] = (8 * entries + 4 * double(n) + 4 * 24 * double(n)) / 1e6;
  state.counters["Mflop_per_step"] = 6 * (entries + double(n)) / 1e6;
}

BENCHMARK(bm_chebyshev)->Name("BM_pd_chebyshev")->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace kdsm::bench

BENCHMARK_MAIN();
