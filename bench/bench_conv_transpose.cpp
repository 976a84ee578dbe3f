// bench_conv_transpose: the network's forward pass (kernels/conv_transpose.h) for the small, paper
// and jin-small presets (128² images) at batch 1, 16 and 64 — Vulkan, the CPU kernel and
// libtorch's eval-mode forward on the same weights, in one run — and one training step of
// the small and jin-small presets (libtorch: forward, masked L2 loss, backward, Adam) at
// batch 32.
//   BM_conv_transpose/<backend>/<preset>/batch:B    counters: examples/s, GMAC/s
//                                        (multiply-adds done), device_ms (timestamps on Vulkan)
//   BM_conv_transpose_train/torch/<preset>/batch:32  counters: examples/s (an epoch of
//                                        8 000 rows takes 8 000 / that)
#include <benchmark/benchmark.h>

#include <random>

#include "kernels/conv_transpose.h"
#include "kernels/conv_transpose_vk.h"
#include "net/network.h"
#ifdef KDSM_HAVE_TORCH
#include "net/train.h"
#endif
#include "bench/ratio_reporter.h"

namespace kdsm::bench {
namespace {

std::vector<float> inputs(size_t n) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<float> u(-1, 1);
  std::vector<float> x(n * 90);
  for (float& v : x) v = u(rng);
  return x;
}

void BM_conv_transpose(benchmark::State& state, const char* backend, const char* preset) {
  const size_t batch = size_t(state.range(0));
  const net::Network n = net::random_network(net::NetSpec::preset(preset, 128), 1);
  const std::vector<float> x = inputs(batch);
  const kernels::ConvTransposeNet folded = net::fold_network(n);
  std::vector<float> y(batch * folded.output_size());
  std::unique_ptr<kernels::ConvTransposeKernel> k;
#ifdef KDSM_HAVE_TORCH
  std::unique_ptr<net::TorchForward> t;
#endif
  const bool torch = std::string(backend) == "torch";
  if (torch) {
#ifdef KDSM_HAVE_TORCH
    t = std::make_unique<net::TorchForward>(n);
#endif
  } else {
    try {
      k = std::string(backend) == "vk" ? kernels::make_conv_transpose_vk() : kernels::make_conv_transpose_cpu();
      k->set_network(folded);
    } catch (const std::exception& e) {
      state.SkipWithError(e.what());
      return;
    }
  }
  double device_ms = 0;
  for (auto _ : state) {
    if (torch) {
#ifdef KDSM_HAVE_TORCH
      y = t->run(x, batch);
#endif
    } else {
      k->run(x, batch, y);
      device_ms += k->last_device_ms();
    }
    benchmark::DoNotOptimize(y.data());
  }
  // GPU time between timestamps (Vulkan) or the kernel's wall time (CPU), per pass.
  if (!torch) state.counters["device_ms"] = device_ms / double(state.iterations());
  state.counters["examples/s"] = benchmark::Counter(double(batch), benchmark::Counter::kIsIterationInvariantRate);
  state.counters["GMAC/s"] =
      benchmark::Counter(double(batch * folded.macs()) * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
}

#ifdef KDSM_HAVE_TORCH
void BM_conv_transpose_train(benchmark::State& state, const char* preset) {
  const uint32_t batch = uint32_t(state.range(0));
  const net::NetSpec spec = net::NetSpec::preset(preset, 128);
  double seconds = 0;
  for (auto _ : state) {
    seconds = net::time_train_steps(spec, batch, 3);
    state.SetIterationTime(seconds);
  }
  state.counters["examples/s"] = double(batch) / seconds;
  state.counters["s/epoch(8000)"] = 8000.0 / (double(batch) / seconds);
}
#endif

void register_all() {
#ifdef KDSM_HAVE_TORCH
  for (const char* preset : {"small", "jin-small"}) {
    benchmark::RegisterBenchmark((std::string("BM_conv_transpose_train/torch/") + preset).c_str(), BM_conv_transpose_train, preset)
        ->ArgName("batch")
        ->Arg(32)
        ->Iterations(1)
        ->UseManualTime()
        ->Unit(benchmark::kMillisecond);
  }
  const char* backends[] = {"vk", "cpu", "torch"};
#else
  const char* backends[] = {"vk", "cpu"};  // a build without libtorch has no torch rows
#endif
  for (const char* preset : {"small", "paper", "jin-small"}) {
    for (const char* backend : backends) {
      benchmark::RegisterBenchmark((std::string("BM_conv_transpose/") + backend + "/" + preset).c_str(), BM_conv_transpose, backend, preset)
          ->ArgName("batch")
          ->Arg(1)
          ->Arg(16)
          ->Arg(64)
          ->Unit(benchmark::kMillisecond)
          ->UseRealTime()
          ->MinTime(0.5);
    }
  }
}

}  // namespace
}  // namespace kdsm::bench

int main(int argc, char** argv) { return kdsm::bench::run_with_ratios(argc, argv, kdsm::bench::register_all); }
