#!/usr/bin/env bash
# The whole test suite (the README's second command; .ci/run calls it). Installs what is
# missing, then runs, in this order, and fails on the first part that fails:
#   1. the suite: builds with assertions on (optimised, NDEBUG off, libstdc++ assertions,
#      line tables for backtraces) into build-test/, with the TetGen mesher so its tests
#      run (these test binaries are AGPL-3 through TetGen and are not distributed), and runs
#      every CTest test with the Vulkan validation layers on and Mesa lavapipe forced, so a
#      validation message fails;
#   2. the readers of outside data under AddressSanitizer, LeakSanitizer and
#      UndefinedBehaviorSanitizer: scripts/fuzz.sh builds them (kdsm_io) with clang and
#      libFuzzer into build-fuzz/ and runs each from its seed corpus and the inputs that once
#      failed, KDSM_FUZZ_SECONDS each (default 30). Any finding fails the run.
#   3. the CPU suite under ASan, LSan and UBSan (clang: it builds this tree ~4× faster than
#      gcc with the same sanitizers) in build-asan/: the unit and e2e tests (not the Vulkan
#      conformance ones, nor those needing libtorch, which is not instrumented and is left
#      out of this build), without the Vulkan validation layer (its own leaks); any report
#      fails its test. Suppressions: scripts/sanitize.supp, each with its reason (none
#      needed so far); what is not instrumented, and why: scripts/sanitize_ignore.txt.
# Times of each part on this 2-core machine: README, "Two commands"; bench/RESULTS.md.
#
# No test passes by skipping (tests/test_policy.h): under CI (CI=true) or with
# KDSM_REQUIRE_DEVICE=1, a test that needs a Vulkan device and finds none fails, and so does
# a test binary whose tests all skipped. Outside CI such a skip is reported as a skip.
#
# Both suites run one CTest test per test binary (KDSM_TEST_PER=binary in tests/CMakeLists):
# a binary's tests share one process, so the mannequin's KDSM and the drapes they use are
# made once per binary, not once per test (the suite's unit tests: 520 → 180 s of CPU).
#
#   scripts/test.sh                      1, 2 and 3
#   scripts/test.sh CTEST_ARGS...        1 only, with those ctest arguments (-R, -L, ...)
#   scripts/test.sh --sanitize [CTEST_ARGS...]  3 only
#   scripts/test.sh --fuzz [SECONDS]     2 only (scripts/fuzz.sh: every reader under libFuzzer)
set -euo pipefail
cd "$(dirname "$0")/.."

mode=all
case "${1:-}" in
  --sanitize) mode=sanitize; shift ;;
  --fuzz) shift; scripts/install_deps.sh; exec scripts/fuzz.sh "$@" ;;
  ?*) mode=suite ;;
esac

scripts/install_deps.sh
lvp=/usr/share/vulkan/icd.d/lvp_icd.x86_64.json
if [ -f "$lvp" ]; then
  export VK_DRIVER_FILES=$lvp VK_ICD_FILENAMES=$lvp
else
  # Not forced: the tests see whatever driver the loader finds, and with none the Vulkan
  # tests skip (outside CI) or fail (CI, KDSM_REQUIRE_DEVICE=1).
  echo "test: lavapipe ICD $lvp missing (mesa-vulkan-drivers); the Vulkan tests use the loader's drivers" >&2
fi

suite() {  # 1, with ctest arguments
  # -g1: line tables (backtraces with file and line) cost a quarter less to compile than -g.
  cmake -S . -B build-test -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O2 -g1 -D_GLIBCXX_ASSERTIONS" \
    -DKDSM_BUILD_TESTS=ON -DKDSM_BUILD_BENCH=ON -DKDSM_WITH_TETGEN=ON -DKDSM_TEST_PER=binary
  cmake --build build-test
  (cd build-test && KDSM_VK_VALIDATION=1 ctest --output-on-failure -j2 --timeout 600 "$@")
  e2e_totals build-test
}

e2e_totals() {  # each e2e script's closing time line, so its margin to the limit shows
  grep -h "s in all" "$1/Testing/Temporary/LastTest.log" 2>/dev/null | sed 's/^/test: /' || true
}

sanitized_suite() {  # 3, with ctest arguments
  # UBSan without object-size: AddressSanitizer finds the same out-of-bounds accesses,
  # exactly, and that check's code in every small accessor stopped the inliner (10× on the
  # closest-point loop). Eigen's own code is not UBSan-instrumented, for the reason in
  # scripts/sanitize_ignore.txt. -g1: line tables are all a report's stack needs.
  local san="-fsanitize=address,undefined -fno-sanitize=object-size -fno-sanitize-recover=undefined"
  local cflags="-O1 -g1 -fno-omit-frame-pointer $san -fsanitize-ignorelist=$PWD/scripts/sanitize_ignore.txt"
  CC=clang CXX=clang++ cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=Sanitize \
    -DCMAKE_CXX_FLAGS_SANITIZE="$cflags" -DCMAKE_C_FLAGS_SANITIZE="$cflags" \
    -DCMAKE_EXE_LINKER_FLAGS_SANITIZE="$san" -DCMAKE_SHARED_LINKER_FLAGS_SANITIZE="$san" \
    -DKDSM_BUILD_TESTS=ON -DKDSM_BUILD_BENCH=OFF -DKDSM_WITH_TORCH=OFF -DKDSM_WITH_TETGEN=ON \
    -DKDSM_TEST_TIMEOUT_SCALE=5 -DKDSM_TEST_PER=binary
  cmake --build build-asan
  local supp=$PWD/scripts/sanitize.supp
  # The Khronos validation layer leaks ~14 KB per instance, and the loader unloads it before
  # LeakSanitizer looks, so the report cannot even name it: this suite runs without the
  # layer (the normal suite runs every Vulkan test with it).
  # KDSM_SANITIZE: the e2e scripts skip their address-space limits (ASan maps terabytes of
  # shadow). KDSM_E2E_POSES: e2e.generate's checks on a 16-pose dataset, not 64: the same
  # code, a quarter of the poses (each costs ~2 s here). e2e.slurm is left out: the shards
  # and their merge run under the sanitizers in e2e.generate; Slurm adds only the scheduling.
  (cd build-asan &&
    ASAN_OPTIONS=detect_leaks=1:abort_on_error=0:strict_string_checks=1:detect_stack_use_after_return=1 \
    LSAN_OPTIONS=suppressions=$supp:print_suppressions=0 \
    UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 \
    KDSM_SANITIZE=1 KDSM_E2E_POSES=16 KDSM_VK_VALIDATION=0 \
    ctest --output-on-failure -j2 --timeout 1200 -L 'unit|e2e' -E '^e2e\.(net|slurm)$' "$@")
  e2e_totals build-asan
}

case "$mode" in
  suite) suite "$@" ;;
  sanitize) sanitized_suite "$@" ;;
  all)
    timed() {  # timed NAME COMMAND...: runs it, then prints its wall time
      local t0=$SECONDS
      "$@"
      echo "test: $1 passed in $(( (SECONDS - t0) / 60 )) min $(( (SECONDS - t0) % 60 )) s"
    }
    t_all=$SECONDS
    timed suite
    echo "test: now the readers under the sanitizers (scripts/fuzz.sh)"
    timed scripts/fuzz.sh "${KDSM_FUZZ_SECONDS:-30}"
    echo "test: now the CPU suite under the sanitizers (build-asan/)"
    timed sanitized_suite
    echo "test: all three parts passed in $(( (SECONDS - t_all) / 60 )) min $(( (SECONDS - t_all) % 60 )) s"
    ;;
esac
