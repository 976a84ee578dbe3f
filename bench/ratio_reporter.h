#pragma once
// A console reporter that, after the usual table, prints the Vulkan/CPU time ratio of
// every pair of benchmarks named BM_x/cpu/... and BM_x/vk/... with the same arguments,
// so the comparison reads off one run.
#include <benchmark/benchmark.h>

#include <cstdio>
#include <map>
#include <string>

namespace kdsm::bench {

class RatioReporter : public benchmark::ConsoleReporter {
 public:
  void ReportRuns(const std::vector<Run>& runs) override {
    ConsoleReporter::ReportRuns(runs);
    // With --benchmark_repetitions the median is compared; otherwise the single run.
    for (const Run& run : runs) {
      if (run.error_occurred) continue;
      const std::string name = run.run_name.str();
      if (run.run_type == Run::RT_Aggregate && run.aggregate_name == "median") {
        times_[name] = run.GetAdjustedRealTime();
        medians_[name] = true;
      } else if (run.run_type == Run::RT_Iteration && !medians_[name]) {
        times_[name] = run.GetAdjustedRealTime();
      }
    }
  }

  void Finalize() override {
    ConsoleReporter::Finalize();
    bool header = false;
    for (const auto& [name, cpu_time] : times_) {
      const size_t at = name.find("/cpu/");
      if (at == std::string::npos) continue;
      std::string vk_name = name;
      vk_name.replace(at, 5, "/vk/");
      const auto vk = times_.find(vk_name);
      if (vk == times_.end()) continue;
      if (!header) {
        std::printf("\n%-48s %12s\n", "vk / cpu wall-time ratio", "ratio");
        header = true;
      }
      std::printf("%-48s %12.2f\n", vk_name.c_str(), vk->second / cpu_time);
    }
  }

 private:
  std::map<std::string, double> times_;
  std::map<std::string, bool> medians_;
};

// A benchmark binary's main: registers its benchmarks, runs them with the RatioReporter.
inline int run_with_ratios(int argc, char** argv, void (*register_all)()) {
  benchmark::Initialize(&argc, argv);
  register_all();
  RatioReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  benchmark::Shutdown();
  return 0;
}

}  // namespace kdsm::bench
