#pragma once
// When a skip is allowed (issue 17: no test passes by skipping). Outside CI a test that
// cannot run (no Vulkan device, a missing asset) skips and says why. When CI is set (CI
// sets CI=true) or KDSM_REQUIRE_DEVICE=1, a test needing a Vulkan device that finds none
// fails, and a test binary whose tests all skipped exits non-zero (tests/gtest_main.cpp).
// KDSM_EXPECT_NO_DEVICE=1 marks the tests that hide the driver on purpose
// (tests/CMakeLists.txt, no_device.*): there a skip is the expected outcome.
#include <cstdlib>
#include <string_view>

namespace kdsm::test {

inline bool env_true(const char* name) {
  const char* v = std::getenv(name);
  if (!v) return false;
  const std::string_view s(v);
  return !s.empty() && s != "0" && s != "false" && s != "no";
}

// True when a test that cannot run must fail instead of skipping.
inline bool skips_fail() {
  if (env_true("KDSM_EXPECT_NO_DEVICE")) return false;
  return env_true("CI") || env_true("KDSM_REQUIRE_DEVICE");
}

// Why skips fail here, for the failure message.
inline const char* skips_fail_reason() {
  return env_true("KDSM_REQUIRE_DEVICE") ? "KDSM_REQUIRE_DEVICE=1" : "CI is set";
}

}  // namespace kdsm::test
