#pragma once
// Numbers read from JSON a user (or a fuzzer) wrote, checked before they are converted:
// nlohmann's get<uint32_t>() on 1e105 or get<float>() on 1e300 is undefined behaviour, and
// on −1 it wraps. Each returns nullopt for a value of another type or out of range.
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <vector>

namespace kdsm::io {

// A non-negative integer no larger than `max`.
inline std::optional<uint64_t> json_unsigned(const nlohmann::json& j, uint64_t max) {
  if (!j.is_number_unsigned()) return std::nullopt;
  const uint64_t v = j.get<uint64_t>();
  if (v > max) return std::nullopt;
  return v;
}

// An array of such integers.
inline std::optional<std::vector<uint64_t>> json_unsigned_array(const nlohmann::json& j, uint64_t max) {
  if (!j.is_array()) return std::nullopt;
  std::vector<uint64_t> out;
  out.reserve(j.size());
  for (const nlohmann::json& e : j) {
    const std::optional<uint64_t> v = json_unsigned(e, max);
    if (!v) return std::nullopt;
    out.push_back(*v);
  }
  return out;
}

// A finite number a float holds.
inline std::optional<float> json_float(const nlohmann::json& j) {
  if (!j.is_number()) return std::nullopt;
  const double v = j.get<double>();
  if (!std::isfinite(v) || std::abs(v) > double(std::numeric_limits<float>::max())) return std::nullopt;
  return float(v);
}

}  // namespace kdsm::io
