// BM_lbs/cpu and BM_lbs/vk: batched LBS of a real KDSM's tet vertices — the built-in
// sample's at default settings ("sample") and at δ = 8 cm ("300k", ~60k vertices, ~290k
// tets) — in B sampled poses, B in {1, 64}, both backends in one run.
//
// Counters: V (vertices), vp/s = vertex·poses per second; GB/s (shown as "GB") = effective
// traffic (output written once, transforms and rig read once) per second of wall time;
// device_ms = the backend's own time per batch (Vulkan timestamps; the compute loop on the
// CPU). Wall time includes the transform upload and output read-back on Vulkan.
#include <benchmark/benchmark.h>

#include <map>
#include <string>

#include "bench/ratio_reporter.h"
#include "body/skeleton.h"
#include "dataset/pose_sampler.h"
#include "kdsm/build.h"
#include "kernels/kernels.h"
#include "kernels/lbs.h"
#include "kernels/vk/context.h"
#include "sample/mannequin.h"

namespace kdsm::bench {
namespace {

const build::Kdsm& kdsm_of(const std::string& which) {
  static std::map<std::string, build::Kdsm> cache;
  auto it = cache.find(which);
  if (it == cache.end()) {
    build::BuildConfig config = build::BuildConfig::defaults();
    if (which == "300k") config.level_set.thickness = 0.08;
    it = cache.emplace(which, build::run_build(config, sample::make_mannequin(), nullptr)).first;
  }
  return it->second;
}

void bm_lbs(benchmark::State& state, kernels::Backend backend, const std::string& which) {
  const auto poses = uint32_t(state.range(0));
  std::unique_ptr<kernels::LbsKernel> kernel;
  if (backend == kernels::Backend::kCpu) {
    kernel = kernels::make_lbs_cpu();
  } else {
    std::string reason;
    if (!vk::Context::try_shared(&reason)) {
      state.SkipWithError(("no Vulkan device: " + reason).c_str());
      return;
    }
    kernel = kernels::make_lbs_vk();
  }
  const build::Kdsm& kdsm = kdsm_of(which);
  const size_t vertices = kdsm.tets.num_vertices();
  const uint32_t joints = uint32_t(kdsm.body.skeleton.size()), k = kdsm.influences;
  std::vector<float> transforms;
  dataset::PoseSampler sampler(kdsm.body.skeleton, 7);
  for (uint32_t b = 0; b < poses; ++b) body::append_skinning_transforms(kdsm.body.skeleton, sampler.next().pose, transforms);
  kernel->set_rig({kdsm.tets.vertices, kdsm.joints, kdsm.weights, k, joints});
  std::vector<float> out(vertices * poses * 3);
  double device_ms = 0.0;
  for (auto _ : state) {
    kernel->run(transforms, {}, out);
    benchmark::DoNotOptimize(out.data());
    device_ms += kernel->last_device_ms();
  }
  const double vp = double(vertices) * poses;
  const double bytes = vp * 12 + double(poses) * joints * 48 + double(vertices) * (12 + 8 * k);
  state.counters["V"] = double(vertices);
  state.counters["vp/s"] = benchmark::Counter(vp, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["GB"] = benchmark::Counter(bytes * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["device_ms"] = benchmark::Counter(device_ms / double(state.iterations()));
}

void register_all() {
  for (const std::string which : {"sample", "300k"}) {
    for (const auto& [name, backend] : {std::pair{"BM_lbs/cpu/", kernels::Backend::kCpu},
                                        std::pair{"BM_lbs/vk/", kernels::Backend::kVulkan}}) {
      benchmark::RegisterBenchmark((name + which).c_str(), bm_lbs, backend, which)
          ->ArgName("B")
          ->Arg(1)
          ->Arg(64)
          ->Unit(benchmark::kMillisecond)
          ->UseRealTime()
          ->MinTime(0.5);
    }
  }
}

}  // namespace
}  // namespace kdsm::bench

int main(int argc, char** argv) {
  return kdsm::bench::run_with_ratios(argc, argv, kdsm::bench::register_all);
}
