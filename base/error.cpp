#include "base/error.h"

#include <utility>

namespace kdsm {

int exit_code(ErrorKind kind) {
  switch (kind) {
    case ErrorKind::kUsage: return 2;
    case ErrorKind::kInput: return 3;
    case ErrorKind::kUnsupported: return 4;
    case ErrorKind::kIo: return 5;
    case ErrorKind::kDevice: return 6;
    case ErrorKind::kInternal: return 70;
  }
  return 70;
}

const char* to_string(ErrorKind kind) {
  switch (kind) {
    case ErrorKind::kUsage: return "usage";
    case ErrorKind::kInput: return "input";
    case ErrorKind::kUnsupported: return "unsupported";
    case ErrorKind::kIo: return "io";
    case ErrorKind::kDevice: return "device";
    case ErrorKind::kInternal: return "internal";
  }
  return "internal";
}

Error::Error(std::string stage, ErrorKind kind, const std::string& message)
    : std::runtime_error(stage + ": " + message),
      stage_(std::move(stage)),
      kind_(kind),
      message_(message) {}

}  // namespace kdsm
