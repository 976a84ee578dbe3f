#include "cli/args.h"

#include <cstdlib>
#include <sstream>

#include "base/error.h"

namespace kdsm::cli {
namespace {

[[noreturn]] void usage(const std::string& message) {
  throw Error("cli", ErrorKind::kUsage, message);
}

}  // namespace

bool Args::flag(std::string_view name) {
  bool found = false;
  for (size_t i = 0; i < args_.size(); ++i) {
    if (args_[i] == name) {
      used_[i] = true;
      found = true;
    }
  }
  return found;
}

std::optional<std::string> Args::value(std::string_view name) {
  std::optional<std::string> found;
  for (size_t i = 0; i < args_.size(); ++i) {
    const std::string& a = args_[i];
    if (a == name) {
      if (i + 1 >= args_.size()) usage(std::string(name) + " needs a value");
      used_[i] = used_[i + 1] = true;
      found = args_[++i];
    } else if (a.size() > name.size() && a.starts_with(name) && a[name.size()] == '=') {
      used_[i] = true;
      found = a.substr(name.size() + 1);
    }
  }
  return found;
}

std::string Args::text(std::string_view name, std::string fallback) {
  return value(name).value_or(std::move(fallback));
}

uint64_t Args::integer(std::string_view name, uint64_t fallback, uint64_t min, uint64_t max) {
  return optional_integer(name, min, max).value_or(fallback);
}

std::optional<uint64_t> Args::optional_integer(std::string_view name, uint64_t min,
                                               uint64_t max) {
  const std::optional<std::string> v = value(name);
  if (!v) return std::nullopt;
  size_t end = 0;
  uint64_t parsed = 0;
  try {
    if (v->empty() || (*v)[0] == '-') throw std::invalid_argument("negative");
    parsed = std::stoull(*v, &end);
  } catch (const std::exception&) {
    end = std::string::npos;
  }
  if (end != v->size() || parsed < min || parsed > max) {
    usage(std::string(name) + " " + *v + ": expected an integer from " + std::to_string(min) +
          " to " + std::to_string(max));
  }
  return parsed;
}

double Args::real(std::string_view name, double fallback, double min, double max) {
  const std::optional<std::string> v = value(name);
  if (!v) return fallback;
  char* end = nullptr;
  const double x = std::strtod(v->c_str(), &end);
  if (end == v->c_str() || *end || !(x > min && x < max)) {
    std::ostringstream range;
    range << "(" << min << ", " << max << ")";
    usage(std::string(name) + " " + *v + ": expected a number in " + range.str());
  }
  return x;
}

std::vector<std::string> Args::positional() {
  std::vector<std::string> out;
  for (size_t i = 0; i < args_.size(); ++i) {
    if (!used_[i] && !args_[i].starts_with("--")) {
      used_[i] = true;
      out.push_back(args_[i]);
    }
  }
  return out;
}

void Args::finish() const {
  for (size_t i = 0; i < args_.size(); ++i) {
    if (!used_[i]) usage("unknown argument " + args_[i] + " (see --help)");
  }
}

}  // namespace kdsm::cli
