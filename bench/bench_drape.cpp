// BM_drape: the ground-truth drape (src/cloth/drape.h) of the sample shirt on the
// mannequin's KDSM at default settings.
//   BM_drape/pose        one pose on one thread: the latency a core spends per pose
//   BM_drape/batch/T     a batch of 16 poses threaded over T workers: throughput
// Counters: ms/pose (per pose of the batch), poses/s. CPU only: the solve has no Vulkan twin.
#include <benchmark/benchmark.h>

#include <chrono>

#include "body/mannequin.h"
#include "cloth/drape.h"
#include "cloth/tshirt.h"
#include "dataset/pose_sampler.h"
#include "kdsm/build.h"

namespace kdsm::bench {
namespace {

struct World {
  build::Kdsm kdsm;
  cloth::Tshirt shirt;
  std::unique_ptr<cloth::DrapeRig> rig;
  std::vector<body::Pose> poses;
};

const World& world() {
  static const World w = [] {
    World x;
    x.kdsm = build::run_build(build::BuildConfig::defaults(), body::make_mannequin(), nullptr);
    x.shirt = cloth::make_tshirt({}, x.kdsm.body);
    x.rig = std::make_unique<cloth::DrapeRig>(x.kdsm, x.shirt.vertices, x.shirt.triangles);
    dataset::PoseSampler sampler(x.kdsm.body.skeleton, 99);
    for (int i = 0; i < 16; ++i) x.poses.push_back(sampler.next().pose);
    return x;
  }();
  return w;
}

void bm_pose(benchmark::State& state) {
  const World& w = world();
  size_t i = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (auto _ : state) {
    benchmark::DoNotOptimize(cloth::drape_pose(*w.rig, {}, w.poses[i++ % w.poses.size()]));
  }
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  state.counters["vertices"] = double(w.rig->num_vertices());
  state.counters["stretch"] = double(w.rig->num_edges());
  state.counters["bending"] = double(w.rig->num_bending());
  state.counters["body_tris"] = double(w.rig->num_body_triangles());
  state.counters["ms/pose"] = 1e3 * s / double(state.iterations());
  state.counters["poses/s"] = double(state.iterations()) / s;
}

void bm_batch(benchmark::State& state) {
  const World& w = world();
  const int threads = int(state.range(0));
  const auto t0 = std::chrono::steady_clock::now();
  for (auto _ : state) {
    cloth::run_drape(*w.rig, {}, w.poses, threads,
                     [](size_t, cloth::DrapeResult&& r) { benchmark::DoNotOptimize(r); });
  }
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const double n = double(w.poses.size()) * double(state.iterations());
  state.counters["ms/pose"] = 1e3 * s / n;
  state.counters["poses/s"] = n / s;
}

BENCHMARK(bm_pose)->Name("BM_drape/pose")->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(3.0);
BENCHMARK(bm_batch)->Name("BM_drape/batch")->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(2);

}  // namespace
}  // namespace kdsm::bench

BENCHMARK_MAIN();
