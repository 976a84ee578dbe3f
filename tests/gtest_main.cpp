// The test binaries' main: GoogleTest's, plus the rule of tests/test_policy.h for a binary
// whose tests all skipped (or
// whose filter selected none). Outside CI it exits 77, which CTest reports as "Skipped"
// (SKIP_RETURN_CODE in tests/CMakeLists.txt), not "Passed"; under CI (or
// KDSM_REQUIRE_DEVICE=1) it exits 1: a binary that tested nothing has not passed.
#include <gtest/gtest.h>

#include <cstdio>

#include "tests/test_policy.h"

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  const int rc = RUN_ALL_TESTS();
  const ::testing::UnitTest& u = *::testing::UnitTest::GetInstance();
  const int ran = u.test_to_run_count(), skipped = u.skipped_test_count();
  if (rc != 0 || ::testing::GTEST_FLAG(list_tests) || skipped != ran) return rc;  // ran == 0: a filter matching nothing
  if (kdsm::test::skips_fail()) {
    std::fprintf(stderr, "FAILED: %d tests run, all skipped, and %s: a binary that tested nothing has not passed\n",
                 ran, kdsm::test::skips_fail_reason());
    return 1;
  }
  std::fprintf(stderr, "%d tests run, all skipped (exit 77: CTest reports the binary as skipped)\n", ran);
  return 77;
}
