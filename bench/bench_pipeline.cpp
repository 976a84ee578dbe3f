// bench_pipeline: `kdsm generate`'s engine (src/dataset/generate.h) end to end on the sample
// — skinning the KDSM, Method 1, Method 2, the Hybrid, pixel images, Table 1 terms on 1 pose
// in 16 (as the default does at N = 10 000: 500 poses), writing and syncing the arrays —
// with the ground truth precomputed (the 8 sample-world drapes, cycled over 64 poses), CPU
// and Vulkan side by side.
//   BM_pipeline/<backend>/sample/B:<b>   64 poses, --methods hybrid, chunks of b (1, 16, 64)
// Counters: poses/s; per-pose thread milliseconds of each stage; from the run's stage table
// (dataset/stage_table.h): the kernels' submits per chunk, host↔device bytes per pose (up,
// down) and the device's busy share of the wall time (the kernels' timestamped GPU time over
// the run's wall time; 0 on the CPU).
// KDSM_BENCH_QUICK=1 (bench/gpu_suite.sh --quick): 16 poses, B = 16 only, one iteration.
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>

#include "dataset/generate.h"
#include "ratio_reporter.h"
#include "sample_world.h"

namespace kdsm::bench {
namespace {

bool quick() {
  const char* q = std::getenv("KDSM_BENCH_QUICK");
  return q && std::string(q) == "1";
}

void bm_pipeline(benchmark::State& state, const std::string& backend) {
  const SampleWorld& w = sample_world("sample");
  dataset::GenerateJob job;
  job.kdsm = &w.kdsm;
  job.rest_cloth = w.shirt.vertices;
  job.triangles = w.shirt.triangles;
  const size_t n = quick() ? 16 : 64;
  for (size_t i = 0; i < n; ++i) job.poses.push_back(w.poses[i % w.poses.size()]);
  job.begin = 0;
  job.end = n;
  job.gt = [&](size_t first, size_t count, std::vector<std::vector<float>>& gt, std::vector<std::string>&,
                std::vector<std::string>&) {
    for (size_t k = 0; k < count; ++k) gt[k] = w.gt[(first + k) % w.gt.size()];
  };
  job.inputs_key = "bench";
  dataset::GenerateSettings settings;
  settings.chunk = size_t(state.range(0));
  settings.table_poses = n / 16;  // 1 pose in 16: poses 0, 16, 32, 48
  settings.previews = 0;
  settings.kernels.backend = backend == "vk" ? kernels::Backend::kVulkan : kernels::Backend::kCpu;
  const std::filesystem::path out = std::filesystem::temp_directory_path() / ("kdsm_bench_pipeline_" + backend);
  dataset::GenerateReport sum;
  size_t poses = 0, chunks = 0;
  kernels::KernelTally kernel;  // the stages that ran on Vulkan, together
  double wall_ms = 0;
  for (auto _ : state) {
    state.PauseTiming();
    std::filesystem::remove_all(out);
    state.ResumeTiming();
    dataset::GenerateReport r;
    try {
      r = dataset::run_generate(job, settings, out, false);
    } catch (const std::exception& e) {
      state.SkipWithError(e.what());
      return;
    }
    poses += r.poses;
    chunks += r.computed_chunks;
    wall_ms += 1e3 * r.seconds;
    for (const kernels::StageTally& row : r.stages) {
      if (row.backend == "vulkan") kernel += row.tally;
    }
    sum.ms_method1 += r.ms_method1;
    sum.ms_method2 += r.ms_method2;
    sum.ms_hybrid += r.ms_hybrid;
    sum.ms_table += r.ms_table;
    sum.ms_images += r.ms_images;
  }
  std::filesystem::remove_all(out);
  state.counters["poses/s"] = benchmark::Counter(double(poses), benchmark::Counter::kIsRate);
  const double p = double(poses);
  state.counters["m1_ms"] = sum.ms_method1 / p;
  state.counters["m2_ms"] = sum.ms_method2 / p;
  state.counters["hybrid_ms"] = sum.ms_hybrid / p;
  state.counters["table_ms"] = sum.ms_table / p;
  state.counters["images_ms"] = sum.ms_images / p;
  state.counters["submits/chunk"] = double(kernel.submits) / double(chunks);
  state.counters["up_B/pose"] = double(kernel.bytes_up) / p;
  state.counters["down_B/pose"] = double(kernel.bytes_down) / p;
  state.counters["device_busy"] = backend == "vk" ? kernel.device_ms / wall_ms : 0.0;
}

void register_all() {
  for (const char* backend : {"cpu", "vk"}) {
    auto* b = benchmark::RegisterBenchmark((std::string("BM_pipeline/") + backend + "/sample").c_str(), bm_pipeline,
                                           std::string(backend));
    b->ArgName("B")->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(quick() ? 1 : 3);
    if (quick()) b->Arg(16);
    else b->Arg(1)->Arg(16)->Arg(64);
  }
}

}  // namespace
}  // namespace kdsm::bench

int main(int argc, char** argv) {
  return kdsm::bench::run_with_ratios(argc, argv, kdsm::bench::register_all);
}
