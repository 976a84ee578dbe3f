// bench_point_in_tet: the per-pose embedding of the sample shirt's ground-truth vertices
// in the deformed KDSM (kernels/point_in_tet.h), CPU and Vulkan side by side.
//   BM_point_in_tet/bvh_build/<kdsm>          the BVH's topology from the rest tets (once per KDSM)
//   BM_point_in_tet/refit/<backend>/<kdsm>    the refit of its boxes to a pose (CPU only timing)
//   BM_point_in_tet/query/<backend>/<kdsm>    refit + candidate query, no pruning
//   BM_point_in_tet/pose/<backend>/<kdsm>     refit + query + prune: one whole pose
//   BM_point_in_tet/query_rebuilt/cpu/<kdsm>  the traversal against a tree rebuilt from the deformed
//                                      tets (what a refit costs in query time)
//   BM_point_in_tet/{query,pose}_traverse/cpu/<kdsm>  as query/pose, the CPU made to traverse
//                                      (query/cpu picks the sweep for a whole cloth)
//   BM_point_in_tet/points/<strategy>/<n>     n of the drape's points, traverse against sweep: the
//                                      break-even behind QueryStrategy::kAuto
//   BM_point_in_tet/brute/cpu/small           every point against every tet, on a small KDSM
//   BM_point_in_tet/bvh/cpu/small             the BVH pose on the same small case
// <kdsm>: "sample" (the default mannequin KDSM) or "300k" (δ = 8 cm, ~290k tets). Poses:
// 8 sampled poses in turn; points: their drapes (7 293 vertices). Counters: points/s, tets.
#include <benchmark/benchmark.h>

#include "bench/ratio_reporter.h"
#include "bench/sample_world.h"
#include "kernels/kernels.h"
#include "kernels/lbs.h"

namespace kdsm::bench {
namespace {

using World = SampleWorld;
const World& world(const std::string& which) { return sample_world(which); }

std::unique_ptr<kernels::PointInTetKernel> make(const std::string& backend, std::string* why) {
  kernels::KernelOptions options;
  options.backend = backend == "vk" ? kernels::Backend::kVulkan : kernels::Backend::kCpu;
  try {
    return std::move(kernels::make_kernels(options).point_in_tet);
  } catch (const std::exception& e) {
    *why = e.what();
    return nullptr;
  }
}

void bm_build(benchmark::State& state, const std::string& which) {
  const World& w = world(which);
  for (auto _ : state) {
    benchmark::DoNotOptimize(kernels::build_tet_bvh(w.kdsm.tets.vertices, w.kdsm.tets.tets));
  }
  state.counters["tets"] = double(w.kdsm.tets.num_tets());
  state.counters["nodes"] = double(w.bvh.num_nodes());
}

void bm_refit(benchmark::State& state, const std::string& which) {
  const World& w = world(which);
  size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(kernels::refit_tet_bvh(w.bvh, w.kdsm.tets.tets, w.deformed[i++ % 8], 1e-3f));
  }
  state.counters["tets"] = double(w.kdsm.tets.num_tets());
}

// Refit + query (+ prune): `rebuilt` queries a tree built from the deformed positions.
void bm_query(benchmark::State& state, const std::string& backend, const std::string& which,
              bool prune, bool rebuilt, kernels::QueryStrategy strategy, size_t max_points,
              bool one_pose) {
  const World& w = world(which);
  std::string why;
  auto kernel = make(backend, &why);
  if (!kernel) {
    state.SkipWithError(("no Vulkan device: " + why).c_str());
    return;
  }
  std::vector<kernels::TetBvh> trees;
  if (rebuilt) {
    for (const auto& d : w.deformed) trees.push_back(kernels::build_tet_bvh(d, w.kdsm.tets.tets));
  } else {
    kernel->set_mesh(w.kdsm.tets.tets, uint32_t(w.kdsm.tets.num_vertices()), w.bvh);
  }
  kernels::TetCandidates cand, parents;
  kernels::PointInTetParams params;
  params.strategy = strategy;
  // max_points: every k-th drape vertex, so the subset spans the whole cloth.
  std::vector<std::vector<float>> subsets;
  for (const auto& gt : w.gt) {
    const size_t n = gt.size() / 3, keep = max_points ? std::min(max_points, n) : n;
    subsets.emplace_back();
    for (size_t j = 0; j < keep; ++j) {
      const size_t v = j * n / keep;
      subsets.back().insert(subsets.back().end(), &gt[3 * v], &gt[3 * v] + 3);
    }
  }
  size_t i = 0, points = 0, pairs = 0;
  double device_ms = 0;
  for (auto _ : state) {
    const size_t pose = one_pose ? 0 : i++ % 8;
    if (rebuilt) {
      state.PauseTiming();
      kernel->set_mesh(w.kdsm.tets.tets, uint32_t(w.kdsm.tets.num_vertices()), trees[pose]);
      state.ResumeTiming();
    }
    kernel->run(w.deformed[pose], subsets[pose], params, &cand, prune ? &parents : nullptr);
    points += subsets[pose].size() / 3;
    pairs += cand.tets.size();
    device_ms += kernel->last_device_ms();
  }
  state.counters["points/s"] = benchmark::Counter(double(points), benchmark::Counter::kIsRate);
  state.counters["candidates/pt"] = double(pairs) / double(points);
  state.counters["device_ms"] = device_ms / double(state.iterations());
  state.counters["tets"] = double(w.kdsm.tets.num_tets());
}

// A small KDSM (the mannequin's left forearm region) and the brute force against the BVH.
void bm_small(benchmark::State& state, bool brute) {
  const World& w = world("sample");
  static const std::pair<std::vector<uint32_t>, std::vector<float>> small = [&] {
    std::vector<uint32_t> tets;
    for (size_t t = 0; t < w.kdsm.tets.num_tets() && tets.size() < 4 * 5000; ++t) {
      const float x = w.kdsm.tets.vertices[3 * w.kdsm.tets.tets[4 * t]];
      if (x > 0.15f) tets.insert(tets.end(), &w.kdsm.tets.tets[4 * t], &w.kdsm.tets.tets[4 * t] + 4);
    }
    std::vector<float> pts;
    for (size_t v = 0; v < w.gt[0].size() / 3 && pts.size() < 3 * 2000; ++v) {
      if (w.gt[0][3 * v] > 0.15f) pts.insert(pts.end(), &w.gt[0][3 * v], &w.gt[0][3 * v] + 3);
    }
    return std::make_pair(tets, pts);
  }();
  const auto& [tets, pts] = small;
  const auto& v = w.deformed[0];
  size_t points = 0;
  if (brute) {
    for (auto _ : state) {
      size_t hits = 0;
      for (size_t p = 0; p < pts.size() / 3; ++p) {
        for (size_t t = 0; t < tets.size() / 4; ++t) {
          float l[4];
          if (kernels::point_in_tet_bary(&pts[3 * p], &v[3 * tets[4 * t]], &v[3 * tets[4 * t + 1]],
                                         &v[3 * tets[4 * t + 2]], &v[3 * tets[4 * t + 3]], l)) {
            hits += std::min(std::min(l[0], l[1]), std::min(l[2], l[3])) >= -1e-4f;
          }
        }
      }
      benchmark::DoNotOptimize(hits);
      points += pts.size() / 3;
    }
  } else {
    auto kernel = kernels::make_point_in_tet_cpu();
    kernel->set_mesh(tets, uint32_t(v.size() / 3), kernels::build_tet_bvh(w.kdsm.tets.vertices, tets));
    kernels::TetCandidates cand;
    for (auto _ : state) {
      kernel->run(v, pts, {}, &cand, nullptr);
      points += pts.size() / 3;
    }
  }
  state.counters["points/s"] = benchmark::Counter(double(points), benchmark::Counter::kIsRate);
  state.counters["tets"] = double(tets.size() / 4);
}

void register_all() {
  using benchmark::RegisterBenchmark;
  for (const char* which : {"sample", "300k"}) {
    const std::string k = which;
    RegisterBenchmark(("BM_point_in_tet/bvh_build/" + k).c_str(), bm_build, k)->Unit(benchmark::kMillisecond);
    RegisterBenchmark(("BM_point_in_tet/refit/cpu/" + k).c_str(), bm_refit, k)->Unit(benchmark::kMillisecond);
    for (const char* backend : {"cpu", "vk"}) {
      const std::string b = backend;
      RegisterBenchmark(("BM_point_in_tet/query/" + b + "/" + k).c_str(), bm_query, b, k, false, false,
                        kernels::QueryStrategy::kAuto, size_t(0), false)
          ->Unit(benchmark::kMillisecond)->UseRealTime();
      RegisterBenchmark(("BM_point_in_tet/pose/" + b + "/" + k).c_str(), bm_query, b, k, true, false,
                        kernels::QueryStrategy::kAuto, size_t(0), false)
          ->Unit(benchmark::kMillisecond)->UseRealTime();
    }
    RegisterBenchmark(("BM_point_in_tet/query_rebuilt/cpu/" + k).c_str(), bm_query, std::string("cpu"), k, false, true,
                      kernels::QueryStrategy::kTraverse, size_t(0), false)
        ->Unit(benchmark::kMillisecond)->UseRealTime();
    RegisterBenchmark(("BM_point_in_tet/query_traverse/cpu/" + k).c_str(), bm_query, std::string("cpu"), k, false, false,
                      kernels::QueryStrategy::kTraverse, size_t(0), false)
        ->Unit(benchmark::kMillisecond)->UseRealTime();
    RegisterBenchmark(("BM_point_in_tet/pose_traverse/cpu/" + k).c_str(), bm_query, std::string("cpu"), k, true, false,
                      kernels::QueryStrategy::kTraverse, size_t(0), false)
        ->Unit(benchmark::kMillisecond)->UseRealTime();
  }
  // The strategies' break-even (kSweepTetsPerPoint): fewer of the drape's points, a new
  // pose each time ("points") or the same pose, whose refit the traversal keeps ("same_pose").
  for (bool same : {false, true}) {
    for (size_t n : {250, 1000, 2000, 4000}) {
      for (auto [name, strategy] : {std::pair{"traverse", kernels::QueryStrategy::kTraverse},
                                    std::pair{"sweep", kernels::QueryStrategy::kSweep}}) {
        RegisterBenchmark(("BM_point_in_tet/" + std::string(same ? "same_pose/" : "points/") + name + "/" +
                           std::to_string(n)).c_str(),
                          bm_query, std::string("cpu"), std::string("sample"), false, false, strategy, n, same)
            ->Unit(benchmark::kMillisecond)->UseRealTime();
      }
    }
  }
  RegisterBenchmark("BM_point_in_tet/brute/cpu/small", bm_small, true)->Unit(benchmark::kMillisecond)->UseRealTime();
  RegisterBenchmark("BM_point_in_tet/bvh/cpu/small", bm_small, false)->Unit(benchmark::kMillisecond)->UseRealTime();
}

}  // namespace
}  // namespace kdsm::bench

int main(int argc, char** argv) {
  return kdsm::bench::run_with_ratios(argc, argv, kdsm::bench::register_all);
}
