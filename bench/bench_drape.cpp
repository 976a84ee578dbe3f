// BM_drape: the ground-truth drape (src/cloth/drape.h) of the sample shirt on the
// mannequin's KDSM at default settings.
//   BM_drape/pose        one pose on one thread: the latency a core spends per pose
//   BM_drape/batch/T     a batch of 16 poses threaded over T workers: throughput
//   BM_ground_truth/pose/self:1|0 the simulated ground truth (src/sim/ground_truth.h) of one
//                        pose on one thread, with self-collision (the default) and without,
//                        split by phase (local, solve, contact, self, body, judge: ms a pose)
//   BM_ground_truth/batch/T  4 poses threaded over T workers: throughput
//   BM_sim_substep/T     one substep of the simulator (src/sim/cloth_sim.h: 2 local/global
//                        rounds, 16 Chebyshev steps each) on the shirt pinned at its neck
//                        loop, falling under gravity, on T threads; counters: vertices,
//                        off-diagonal entries (its global solve alone: bench_pd_chebyshev)
// Counters: ms/pose (per pose of the batch), poses/s. CPU only: neither has a Vulkan twin yet.
#include <benchmark/benchmark.h>

#include <omp.h>

#include <chrono>
#include <memory>

#include "cloth/drape.h"
#include "dataset/pose_sampler.h"
#include "kdsm/build.h"
#include "sample/mannequin.h"
#include "sample/tshirt.h"
#include "sim/cloth_sim.h"
#include "sim/ground_truth.h"

namespace kdsm::bench {
namespace {

struct World {
  build::Kdsm kdsm;
  sample::Tshirt shirt;
  std::unique_ptr<cloth::DrapeRig> rig;
  std::vector<body::Pose> poses;
};

const World& world() {
  static const World w = [] {
    World x;
    x.kdsm = build::run_build(build::BuildConfig::defaults(), sample::make_mannequin(), nullptr);
    x.shirt = sample::make_tshirt({}, x.kdsm.body);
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

// The simulator that replaced it as the ground truth (src/sim/ground_truth.h), on poses
// of seed 7 (none rejected on its body alone): the drive from rest and the hold, one
// thread; the split by phase per pose (ms), and per substep.
// self: with self-collision (the default) or without, side by side.
const sim::GroundTruthRig& sim_rig(bool self = true) {
  // Both rigs collide with one decimated body (made once: ~3 s).
  static const sim::CollisionBody proxy = sim::make_collision_body(world().kdsm.body, sim::GroundTruthConfig{}.collision);
  auto make = [](bool on) {
    sim::GroundTruthConfig c;
    c.sim.self_collision = on;
    return std::make_unique<sim::GroundTruthRig>(world().kdsm.body, world().shirt.vertices, world().shirt.triangles, c, &proxy);
  };
  static const std::unique_ptr<sim::GroundTruthRig> with = make(true), without = make(false);
  return self ? *with : *without;
}

std::vector<body::Pose> sim_poses() {
  dataset::PoseSampler sampler(world().kdsm.body.skeleton, 7);
  std::vector<body::Pose> p;
  for (int i = 0; i < 4; ++i) p.push_back(sampler.next().pose);
  return p;
}

void bm_sim_pose(benchmark::State& state) {
  omp_set_num_threads(1);
  const sim::GroundTruthRig& rig = sim_rig(state.range(0) != 0);
  const std::vector<body::Pose> poses = sim_poses();
  size_t i = 0;
  sim::GroundTruthStats sum;
  double frames = 0;
  for (auto _ : state) {
    const sim::GroundTruthResult r = rig.simulate(poses[i++ % poses.size()]);
    const sim::GroundTruthStats& s = r.stats;
    frames += s.frames;
    sum.seconds += s.seconds;
    sum.body_seconds += s.body_seconds;
    sum.judge_seconds += s.judge_seconds;
    sum.substep_times.local += s.substep_times.local;
    sum.substep_times.solve += s.substep_times.solve;
    sum.substep_times.limit += s.substep_times.limit;
    sum.substep_times.contact += s.substep_times.contact;
    sum.substep_times.self += s.substep_times.self;
    sum.substep_times.total += s.substep_times.total;
    sum.substep_times.substeps += s.substep_times.substeps;
  }
  const double n = double(state.iterations());
  const sim::SubstepTimes& t = sum.substep_times;
  state.counters["vertices"] = double(rig.num_vertices());
  state.counters["body_tris"] = double(rig.body_triangles().size() / 3);
  state.counters["frames"] = frames / n;
  state.counters["ms/pose"] = 1e3 * sum.seconds / n;
  state.counters["poses/s"] = n / sum.seconds;
  state.counters["ms/substep"] = 1e3 * t.total / double(t.substeps);
  state.counters["local_ms"] = 1e3 * t.local / n;
  state.counters["solve_ms"] = 1e3 * t.solve / n;
  state.counters["limit_ms"] = 1e3 * t.limit / n;
  state.counters["contact_ms"] = 1e3 * t.contact / n;
  state.counters["self_ms"] = 1e3 * t.self / n;
  state.counters["body_ms"] = 1e3 * sum.body_seconds / n;
  state.counters["judge_ms"] = 1e3 * sum.judge_seconds / n;
}

void bm_sim_batch(benchmark::State& state) {
  omp_set_num_threads(1);
  const sim::GroundTruthRig& rig = sim_rig();
  const std::vector<body::Pose> poses = sim_poses();
  const int threads = int(state.range(0));
  const auto t0 = std::chrono::steady_clock::now();
  for (auto _ : state) {
    sim::run_ground_truth(rig, poses, threads, [](size_t, sim::GroundTruthResult&& r) { benchmark::DoNotOptimize(r); });
  }
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const double n = double(poses.size()) * double(state.iterations());
  state.counters["ms/pose"] = 1e3 * s / n;
  state.counters["poses/s"] = n / s;
}

// One substep of the simulator alone (no KDSM: the shirt on the mannequin, pinned at its
// neck loop, falling under gravity), on T threads.
void bm_substep(benchmark::State& state) {
  omp_set_num_threads(int(state.range(0)));
  const sample::Tshirt s = sample::make_tshirt({}, sample::make_mannequin());
  sim::ClothSim cloth(s.vertices, s.triangles);
  for (uint32_t v : s.boundary_loops.front()) {
    cloth.pin(v, {s.vertices[3 * v], s.vertices[3 * v + 1], s.vertices[3 * v + 2]});
  }
  for (auto _ : state) cloth.substep();
  state.counters["vertices"] = double(cloth.num_vertices());
  state.counters["entries"] = double(cloth.system().neighbours.size());
}

BENCHMARK(bm_pose)->Name("BM_drape/pose")->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(3.0);
BENCHMARK(bm_batch)->Name("BM_drape/batch")->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(2);
BENCHMARK(bm_sim_pose)->Name("BM_ground_truth/pose")->ArgName("self")->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(4);
BENCHMARK(bm_sim_batch)->Name("BM_ground_truth/batch")->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);
BENCHMARK(bm_substep)->Name("BM_sim_substep")->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace kdsm::bench

BENCHMARK_MAIN();
