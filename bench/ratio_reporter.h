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
    for (const Run& run : runs) {
      if (run.run_type != Run::RT_Iteration || run.error_occurred) continue;
      times_[run.benchmark_name()] = run.GetAdjustedRealTime();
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
};

}  // namespace kdsm::bench
