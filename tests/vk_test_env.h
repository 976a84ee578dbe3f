#pragma once
// Shared by tests that need the Vulkan device: skip with the reason when none is usable
// (fail instead under CI or KDSM_REQUIRE_DEVICE=1: tests/test_policy.h), and fail when
// validation messages arrived during the test.
#include <gtest/gtest.h>

#include <string>

#include "base/error.h"
#include "kernels/vk/context.h"
#include "tests/test_policy.h"

namespace kdsm::test {

// The process's device, or nullptr with `reason` set.
inline vk::Context* vulkan_or_reason(std::string* reason) {
  return vk::Context::try_shared(reason);
}

// In a test body: skip (or fail, under the policy) when there is no device.
#define KDSM_REQUIRE_VULKAN()                                                           \
  do {                                                                                  \
    std::string kdsm_reason;                                                            \
    if (!::kdsm::test::vulkan_or_reason(&kdsm_reason)) {                                \
      if (::kdsm::test::skips_fail()) {                                                 \
        FAIL() << "no Vulkan device: " << kdsm_reason << " (required: "                 \
               << ::kdsm::test::skips_fail_reason() << ")";                             \
      }                                                                                 \
      GTEST_SKIP() << "no Vulkan device: " << kdsm_reason;                              \
    }                                                                                   \
  } while (0)

// Fails the current test if validation messages arrived since the last check.
inline void expect_no_validation_messages() {
  if (vk::Context* context = vk::Context::try_shared(nullptr)) {
    try {
      context->check_validation("test");
    } catch (const Error& e) {
      ADD_FAILURE() << e.what();
    }
  }
}

}  // namespace kdsm::test
