#pragma once
// Progress of long work on stderr: on a terminal one line redrawn in place (done/total,
// rate, ETA); otherwise a plain line about every tenth of the work or every 10 s, so logs
// of batch jobs stay short. Thread-safe.
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <mutex>
#include <string>

namespace kdsm::cli {

class Progress {
 public:
  Progress(std::string what, size_t total, bool quiet = false);
  // `done` items of `total` are finished (monotonic).
  void update(size_t done);
  // `count` more items, finished by an earlier run (a resumed one), bring the finished to
  // `done`: counted as done, left out of the rate and so of the ETA.
  void resumed(size_t count, size_t done);
  // The last line, with the total time.
  void finish();
  double elapsed_s() const;

 private:
  std::string line(size_t done) const;
  std::string what_;
  size_t total_;
  bool quiet_, terminal_;
  std::chrono::steady_clock::time_point start_, last_print_;
  size_t resumed_ = 0;  // items an earlier run finished
  size_t last_tenth_ = 0, printed_ = SIZE_MAX;
  std::mutex lock_;
};

}  // namespace kdsm::cli
