#pragma once
// A small command-line reader: `--name value`, `--name=value` and `--flag`. Every option a
// command does not read is an error (finish()), so a typo never passes silently.
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace kdsm::cli {

class Args {
 public:
  explicit Args(std::vector<std::string> args) : args_(std::move(args)), used_(args_.size()) {}

  bool flag(std::string_view name);
  std::optional<std::string> value(std::string_view name);
  std::string text(std::string_view name, std::string fallback);
  // An integer in [min, max]; throws kUsage naming the option otherwise.
  uint64_t integer(std::string_view name, uint64_t fallback, uint64_t min, uint64_t max);
  std::optional<uint64_t> optional_integer(std::string_view name, uint64_t min, uint64_t max);
  // A number in the open interval (min, max); throws kUsage naming the option otherwise.
  double real(std::string_view name, double fallback, double min, double max);
  // Arguments not starting with "--" that no option consumed, in order; marks them read.
  std::vector<std::string> positional();
  // Throws kUsage for anything not read.
  void finish() const;
  // Every argument as given, read or not (to hand a command to another executable).
  const std::vector<std::string>& all() const { return args_; }

 private:
  std::vector<std::string> args_;
  std::vector<bool> used_;
};

}  // namespace kdsm::cli
