#pragma once
// A console reporter that, after the usual table, prints the Vulkan/CPU time ratio of
// every pair of benchmarks named BM_x/cpu/... and BM_x/vk/... with the same arguments
// (and vk/torch, cpu/torch where a libtorch twin BM_x/torch/... ran, and peer/cpu where the
// NumPy/SciPy peer BM_x/peer/... ran: how many times faster kdsm is), so the comparison
// reads off one run.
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
    // Each BM_x/<a>/... against BM_x/<b>/... with the same rest: vk against cpu, and where a
    // third implementation (libtorch) ran, vk and cpu against it.
    const std::pair<const char*, const char*> pairs[] = {{"/vk/", "/cpu/"}, {"/vk/", "/torch/"}, {"/cpu/", "/torch/"}, {"/peer/", "/cpu/"}};
    for (const auto& [a, b] : pairs) {
      bool header = false;
      for (const auto& [name, b_time] : times_) {
        const size_t at = name.find(b);
        if (at == std::string::npos) continue;
        std::string a_name = name;
        a_name.replace(at, std::string(b).size(), a);
        const auto other = times_.find(a_name);
        if (other == times_.end()) continue;
        if (!header) {
          const std::string title = std::string(a).substr(1, std::string(a).size() - 2) + " / " +
                                    std::string(b).substr(1, std::string(b).size() - 2) + " wall-time ratio";
          std::printf("\n%-48s %12s\n", title.c_str(), "ratio");
          header = true;
        }
        std::printf("%-48s %12.2f\n", a_name.c_str(), other->second / b_time);
      }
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
