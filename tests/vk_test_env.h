#pragma once
// Shared by tests that need the Vulkan device: skip with the reason when none is usable,
// and fail when validation messages arrived during the test.
#include <gtest/gtest.h>

#include <string>

#include "error.h"
#include "vk/context.h"

namespace kdsm::test {

// The process's device, or nullptr with `reason` set.
inline vk::Context* vulkan_or_reason(std::string* reason) {
  return vk::Context::try_shared(reason);
}

#define KDSM_REQUIRE_VULKAN()                                               \
  do {                                                                      \
    std::string kdsm_reason;                                                \
    if (!::kdsm::test::vulkan_or_reason(&kdsm_reason)) {                    \
      GTEST_SKIP() << "no Vulkan device: " << kdsm_reason;                  \
    }                                                                       \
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
