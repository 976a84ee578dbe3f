#pragma once
// What both executables (kdsm and kdsm-train) do around a command: a file-size limit
// (ulimit -f) fails a write with EFBIG, reported like a full disk, instead of killing the
// process; a kdsm::Error becomes one line, `kdsm: <kind> error: <message>`, and its exit
// code (kernels/error.h); any other exception is an internal error (70).
#include <functional>

namespace kdsm::cli {

int guarded_main(const std::function<int()>& run);

}  // namespace kdsm::cli
