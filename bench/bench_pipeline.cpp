// bench_pipeline: `kdsm generate`'s engine (src/dataset/generate.h) end to end on the sample
// — skinning the KDSM, Method 1, Method 2, the Hybrid, pixel images, Table 1 terms on 1 pose
// in 16 (as the default does at N = 10 000: 500 poses), writing and syncing the arrays —
// with the ground truth precomputed (the 8 sample-world drapes, cycled over 64 poses), CPU
// and Vulkan side by side.
//   BM_pipeline/<backend>/sample   64 poses, --methods hybrid, chunks of 16
// Counters: poses/s, and per-pose thread milliseconds of each stage.
#include <benchmark/benchmark.h>

#include <filesystem>

#include "dataset/generate.h"
#include "ratio_reporter.h"
#include "sample_world.h"

namespace kdsm::bench {
namespace {

void bm_pipeline(benchmark::State& state, const std::string& backend) {
  const SampleWorld& w = sample_world("sample");
  dataset::GenerateJob job;
  job.kdsm = &w.kdsm;
  job.rest_cloth = w.shirt.vertices;
  job.triangles = w.shirt.triangles;
  const size_t n = 64;
  for (size_t i = 0; i < n; ++i) job.poses.push_back(w.poses[i % w.poses.size()]);
  job.begin = 0;
  job.end = n;
  job.gt = [&](size_t first, size_t count, std::vector<std::vector<float>>& gt, std::vector<std::string>&,
                std::vector<std::string>&) {
    for (size_t k = 0; k < count; ++k) gt[k] = w.gt[(first + k) % w.gt.size()];
  };
  job.inputs_key = "bench";
  dataset::GenerateSettings settings;
  settings.chunk = 16;
  settings.table_poses = 4;  // poses 0, 16, 32, 48
  settings.previews = 0;
  settings.kernels.backend = backend == "vk" ? kernels::Backend::kVulkan : kernels::Backend::kCpu;
  const std::filesystem::path out = std::filesystem::temp_directory_path() / ("kdsm_bench_pipeline_" + backend);
  dataset::GenerateReport sum;
  size_t poses = 0;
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
}

void register_all() {
  for (const char* backend : {"cpu", "vk"}) {
    benchmark::RegisterBenchmark((std::string("BM_pipeline/") + backend + "/sample").c_str(), bm_pipeline,
                                 std::string(backend))
        ->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(3);
  }
}

}  // namespace
}  // namespace kdsm::bench

int main(int argc, char** argv) {
  return kdsm::bench::run_with_ratios(argc, argv, kdsm::bench::register_all);
}
