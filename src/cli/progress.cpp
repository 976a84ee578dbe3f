#include "cli/progress.h"

#include <cstdio>
#include <unistd.h>

namespace kdsm::cli {
namespace {

std::string clock_text(double seconds) {
  const long s = long(seconds + 0.5);
  char text[32];
  if (s >= 3600) {
    std::snprintf(text, sizeof(text), "%ld:%02ld:%02ld", s / 3600, s / 60 % 60, s % 60);
  } else {
    std::snprintf(text, sizeof(text), "%ld:%02ld", s / 60, s % 60);
  }
  return text;
}

}  // namespace

Progress::Progress(std::string what, size_t total, bool quiet)
    : what_(std::move(what)), total_(total), quiet_(quiet), terminal_(isatty(STDERR_FILENO) != 0),
      start_(std::chrono::steady_clock::now()), last_print_(start_) {}

double Progress::elapsed_s() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

std::string Progress::line(size_t done) const {
  const double t = elapsed_s();
  const double rate = t > 0 && done > resumed_ ? double(done - resumed_) / t : 0.0;
  char text[160];
  std::snprintf(text, sizeof(text), "%s: %zu/%zu (%.0f%%), %.2f/s, %s elapsed", what_.c_str(), done,
                total_, total_ ? 100.0 * double(done) / double(total_) : 100.0, rate,
                clock_text(t).c_str());
  std::string out = text;
  if (done < total_ && rate > 0) out += ", ETA " + clock_text(double(total_ - done) / rate);
  return out;
}

void Progress::resumed(size_t count, size_t done) {
  {
    std::lock_guard<std::mutex> guard(lock_);
    resumed_ += count;
  }
  update(done);
}

void Progress::update(size_t done) {
  if (quiet_) return;
  std::lock_guard<std::mutex> guard(lock_);
  // Counts from threads may arrive out of order: never step back.
  if (printed_ != SIZE_MAX && done < printed_) return;
  const auto now = std::chrono::steady_clock::now();
  if (terminal_) {
    if (now - last_print_ < std::chrono::milliseconds(200) && done < total_) return;
    std::fprintf(stderr, "\r%s\033[K", line(done).c_str());
  } else {
    const size_t tenth = total_ ? done * 10 / total_ : 10;
    if (tenth == last_tenth_ && now - last_print_ < std::chrono::seconds(10)) return;
    last_tenth_ = tenth;
    std::fprintf(stderr, "%s\n", line(done).c_str());
  }
  last_print_ = now;
  printed_ = done;
}

void Progress::finish() {
  if (quiet_) return;
  std::lock_guard<std::mutex> guard(lock_);
  if (terminal_) {
    std::fprintf(stderr, "\r%s\033[K\n", line(total_).c_str());
  } else if (printed_ != total_) {
    std::fprintf(stderr, "%s\n", line(total_).c_str());
  }
}

}  // namespace kdsm::cli
