// BM_lbs/cpu and BM_lbs/vk: batched LBS of the generated KDSM stand-in, V in {10k, 100k},
// B in {1, 64}, K = 4, both backends in one run.
//
// Counters: vp/s = vertex·poses per second; GB/s (shown as "GB") = effective traffic (output written once,
// transforms and rig read once) per second of wall time; device_ms = the backend's own
// time per batch (Vulkan timestamps; the compute loop on the CPU). Wall time includes the
// transform upload and output read-back on Vulkan.
#include <benchmark/benchmark.h>

#include <string>

#include "bench/ratio_reporter.h"
#include "kernels/kernels.h"
#include "kernels/lbs.h"
#include "kernels/vk/context.h"
#include "sample/lbs_sample.h"

namespace kdsm::bench {
namespace {

void bm_lbs(benchmark::State& state, kernels::Backend backend) {
  const auto vertices = uint32_t(state.range(0));
  const auto poses = uint32_t(state.range(1));
  const uint32_t k = 4;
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
  const sample::LbsSample s = sample::make_lbs_sample({vertices, k, poses, 7});
  const uint32_t joints = uint32_t(s.skeleton.size());
  kernel->set_rig({s.rest, s.joints, s.weights, k, joints});
  std::vector<float> out(size_t(vertices) * poses * 3);
  double device_ms = 0.0;
  for (auto _ : state) {
    kernel->run(s.transforms, {}, out);
    benchmark::DoNotOptimize(out.data());
    device_ms += kernel->last_device_ms();
  }
  const double vp = double(vertices) * poses;
  const double bytes = vp * 12 + double(poses) * joints * 48 + double(vertices) * (12 + 8 * k);
  state.counters["vp/s"] = benchmark::Counter(vp, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["GB"] =
      benchmark::Counter(bytes * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["device_ms"] =
      benchmark::Counter(device_ms / double(state.iterations()));
}

void register_all() {
  for (const auto& [name, backend] : {std::pair{"BM_lbs/cpu", kernels::Backend::kCpu},
                                      std::pair{"BM_lbs/vk", kernels::Backend::kVulkan}}) {
    benchmark::RegisterBenchmark(name, bm_lbs, backend)
        ->ArgNames({"V", "B"})
        ->ArgsProduct({{10000, 100000}, {1, 64}})
        ->Unit(benchmark::kMillisecond)
        ->UseRealTime()
        ->MinTime(0.5);
  }
}

}  // namespace
}  // namespace kdsm::bench

int main(int argc, char** argv) {
  return kdsm::bench::run_with_ratios(argc, argv, kdsm::bench::register_all);
}
