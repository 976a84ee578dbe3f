// JSON output helpers (json_write.h).
#include "io/json_write.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>

namespace kdsm::io {

std::string json_text(const Json& value, int indent) {
  return value.dump(indent, ' ', false, Json::error_handler_t::replace);
}

std::string json_text(const nlohmann::json& value, int indent) {
  return value.dump(indent, ' ', false, nlohmann::json::error_handler_t::replace);
}

Json json_round(double v, int digits) {
  if (!std::isfinite(v)) return nullptr;
  char b[40];
  std::snprintf(b, sizeof b, "%.*g", digits, v);
  return std::strtod(b, nullptr);
}

Json json_object_of(const std::string& text) {
  if (text.empty()) return Json::object();
  return Json::parse(text);
}

}  // namespace kdsm::io
