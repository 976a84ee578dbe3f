// guarded_main (entry.h).
#include "cli/entry.h"

#include <csignal>
#include <cstdio>
#include <exception>

#include "base/error.h"

namespace kdsm::cli {

int guarded_main(const std::function<int()>& run) {
  std::signal(SIGXFSZ, SIG_IGN);
  try {
    return run();
  } catch (const Error& e) {
    std::fprintf(stderr, "kdsm: %s error: %s\n", to_string(e.kind()), e.what());
    return exit_code(e.kind());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kdsm: internal error: %s\n", e.what());
    return 70;
  }
}

}  // namespace kdsm::cli
