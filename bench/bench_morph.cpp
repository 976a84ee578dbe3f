// bench_morph: Method 2, the Hybrid method and its Poisson morph on the sample shirt
// (7 293 vertices), CPU and Vulkan side by side.
//   BM_jacobi/<backend>/sweeps:256   a fixed 256 sweeps (tolerance 0) of a synthetic morph
//                                    problem (20 free patches of 4 cm): time per sweep
//   BM_jacobi/<backend>/converge     the same to a change of 1e-8 m per sweep, checked every 8
//   BM_direct/cpu/ldlt               that problem by Eigen's sparse LDLT (factor + solve),
//                                    the accuracy reference
//   BM_method2/cpu/pose              Method 2 on one sampled pose's GT (8 poses in turn)
//   BM_hybrid/<backend>/pose         the Hybrid method on that pose (its morph on <backend>),
//                                    given Method 1's pruned parents
//   BM_m2_hybrid/cpu/pose            Method 2 + Hybrid: the step the target is for
// Counters: sweeps, us/sweep, bytes a sweep must move at least (the floor), rounds.
#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <random>

#include "body/mannequin.h"
#include "cloth/tshirt.h"
#include "kernels.h"
#include "embed/embed.h"
#include "embed/hybrid.h"
#include "embed/method2.h"
#include "ratio_reporter.h"
#include "sample_world.h"

namespace kdsm::bench {
namespace {

struct Problem {
  kernels::JacobiSystem system;
  std::vector<float> x;
};

const Problem& problem() {
  static const Problem p = [] {
    const cloth::Tshirt shirt = cloth::make_tshirt({}, body::make_mannequin());
    Problem q;
    const size_t nv = shirt.vertices.size() / 3;
    q.system = kernels::uniform_laplacian(shirt.triangles, nv);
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
  std::unique_ptr<kernels::JacobiKernel> kernel;
  try {
    kernel = std::move(kernels::make_kernels(options).jacobi);
  } catch (const std::exception& e) {
    state.SkipWithError((std::string("no Vulkan device: ") + e.what()).c_str());
    return;
  }
  kernel->set_system(p.system);
  kernels::JacobiParams params;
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

// Per pose of the sample world: Method 1's parents (input to the hybrid) and Method 2.
struct MorphPoses {
  embed::SurfaceAnchors anchors;
  std::vector<kernels::TetCandidates> parents;
  std::vector<std::vector<float>> posed_body, um2;
  kernels::JacobiSystem laplacian;
};

const MorphPoses& morph_poses() {
  static const MorphPoses m = [] {
    const SampleWorld& w = sample_world("sample");
    MorphPoses r;
    r.anchors = embed::make_anchors(w.kdsm.body.mesh, w.shirt.vertices);
    r.laplacian = embed::morph_laplacian({}, w.shirt.vertices, w.shirt.triangles);
    auto kernel = kernels::make_point_in_tet_cpu();
    kernel->set_mesh(w.kdsm.tets.tets, uint32_t(w.kdsm.tets.num_vertices()), w.bvh);
    embed::BodyPoser pose_body(w.kdsm.body, kernels::make_kernels({kernels::Backend::kCpu}));
    for (size_t i = 0; i < w.poses.size(); ++i) {
      r.parents.push_back(embed::run_method1(*kernel, w.kdsm.tets.tets, w.kdsm.tets.vertices, w.deformed[i],
                                             w.gt[i], w.shirt.vertices, 1, i).parents);
      r.posed_body.push_back(pose_body(w.poses[i]));
      r.um2.push_back(embed::run_method2(w.kdsm.body.mesh, r.posed_body.back(), r.anchors, w.gt[i],
                                         w.shirt.vertices).um);
    }
    return r;
  }();
  return m;
}

// What: 1 = Method 2, 2 = Hybrid, 3 = both (Method 2's result feeding the Hybrid).
void bm_pose(benchmark::State& state, const std::string& backend, int what) {
  const SampleWorld& w = sample_world("sample");
  const MorphPoses& m = morph_poses();
  std::unique_ptr<kernels::JacobiKernel> jacobi;
  if (what & 2) {
    kernels::KernelOptions options;
    options.backend = backend == "vk" ? kernels::Backend::kVulkan : kernels::Backend::kCpu;
    try {
      jacobi = std::move(kernels::make_kernels(options).jacobi);
    } catch (const std::exception& e) {
      state.SkipWithError((std::string("no Vulkan device: ") + e.what()).c_str());
      return;
    }
  }
  embed::BodyPoser pose_body(w.kdsm.body, kernels::make_kernels({kernels::Backend::kCpu}));
  size_t i = 0, rounds = 0;
  for (auto _ : state) {
    const size_t pose = i++ % w.poses.size();
    std::vector<float> um2 = m.um2[pose];
    if (what & 1) {
      // The body is posed per pose here too: Method 2's whole cost.
      um2 = embed::run_method2(w.kdsm.body.mesh, pose_body(w.poses[pose]), m.anchors,
                               w.gt[pose], w.shirt.vertices).um;
    }
    if (what & 2) {
      const embed::HybridResult h =
          embed::run_hybrid({}, m.parents[pose], w.kdsm.tets.tets, w.kdsm.tets.vertices, w.deformed[pose],
                            w.gt[pose], um2, w.shirt.vertices, w.shirt.triangles, *jacobi, &m.laplacian);
      rounds += size_t(h.rounds);
    }
    benchmark::DoNotOptimize(um2);
  }
  if (what & 2) state.counters["rounds"] = double(rounds) / double(state.iterations());
}

void register_all() {
  for (const char* backend : {"cpu", "vk"}) {
    const std::string b = backend;
    benchmark::RegisterBenchmark(("BM_jacobi/" + b + "/sweeps:256").c_str(), bm_jacobi, b, false)
        ->Unit(benchmark::kMillisecond)->UseRealTime();
    benchmark::RegisterBenchmark(("BM_jacobi/" + b + "/converge").c_str(), bm_jacobi, b, true)
        ->Unit(benchmark::kMillisecond)->UseRealTime();
    benchmark::RegisterBenchmark(("BM_hybrid/" + b + "/pose").c_str(), bm_pose, b, 2)
        ->Unit(benchmark::kMillisecond)->UseRealTime();
  }
  benchmark::RegisterBenchmark("BM_direct/cpu/ldlt", bm_direct)->Unit(benchmark::kMillisecond)->UseRealTime();
  benchmark::RegisterBenchmark("BM_method2/cpu/pose", bm_pose, std::string("cpu"), 1)
      ->Unit(benchmark::kMillisecond)->UseRealTime();
  benchmark::RegisterBenchmark("BM_m2_hybrid/cpu/pose", bm_pose, std::string("cpu"), 3)
      ->Unit(benchmark::kMillisecond)->UseRealTime();
}

}  // namespace
}  // namespace kdsm::bench

int main(int argc, char** argv) {
  return kdsm::bench::run_with_ratios(argc, argv, kdsm::bench::register_all);
}
