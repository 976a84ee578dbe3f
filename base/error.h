#pragma once
// The project's one error type (STYLE.md "Names, comments, errors").
//
// Bad input and failed Vulkan calls throw kdsm::Error carrying the stage that failed and a
// kind; `main` maps the kind to an exit code and prints one line. Internal invariants are
// asserts, not Errors.

#include <stdexcept>
#include <string>

namespace kdsm {

enum class ErrorKind {
  kUsage,        // bad command line
  kInput,        // bad input data or file
  kUnsupported,  // valid input using a feature kdsm does not implement
  kIo,           // a file could not be read or written
  kDevice,       // no Vulkan device, a failed Vulkan call, a lost device, a validation message
  kInternal,     // a bug
};

// Exit code a command-line run returns for an error of this kind.
int exit_code(ErrorKind kind);
const char* to_string(ErrorKind kind);

class Error : public std::runtime_error {
 public:
  Error(std::string stage, ErrorKind kind, const std::string& message);

  const std::string& stage() const { return stage_; }
  ErrorKind kind() const { return kind_; }
  // The message without the "stage: " prefix that what() carries.
  const std::string& message() const { return message_; }

 private:
  std::string stage_;
  ErrorKind kind_;
  std::string message_;
};

}  // namespace kdsm
