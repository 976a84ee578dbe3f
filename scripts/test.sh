#!/usr/bin/env bash
# The whole test suite (the README's second command; .ci/run calls it). Installs what is
# missing, then:
#   1. the suite: builds with assertions on (optimised, NDEBUG off, libstdc++ assertions,
#      line tables for backtraces) into build-test/, with the TetGen mesher so its tests
#      run (these test binaries are AGPL-3 through TetGen and are not distributed), and runs
#      every CTest test with the Vulkan validation layers on and Mesa lavapipe forced, so a
#      validation message fails;
#   2. the readers of outside data under AddressSanitizer, LeakSanitizer and
#      UndefinedBehaviorSanitizer: scripts/fuzz.sh builds them (kdsm_io) with clang and
#      libFuzzer into build-fuzz/ and runs each from its seed corpus and the inputs that once
#      failed, KDSM_FUZZ_SECONDS each (default 30). Any finding fails the run.
#
#   scripts/test.sh                      1 and 2
#   scripts/test.sh CTEST_ARGS...        1 only, with those ctest arguments (-R, -L, ...)
#   scripts/test.sh --sanitize [CTEST_ARGS...]  the whole CPU suite under ASan, LSan and
#       UBSan (clang: it builds this tree ~4× faster than gcc with the same sanitizers) in
#       build-asan/: the unit and e2e tests (not the Vulkan conformance ones, nor those
#       needing libtorch, which is not instrumented and is left out of this build), without
#       the Vulkan validation layer (its own leaks); any report fails its test.
#       Suppressions: scripts/sanitize.supp, each with its reason (none needed so far). Not
#       part of 1–2: its build and run take about an hour of this 2-core machine's time
#       (bench/RESULTS.md, issue 9), past CI's budget.
#   scripts/test.sh --fuzz [SECONDS]     scripts/fuzz.sh: every reader under libFuzzer
set -euo pipefail
cd "$(dirname "$0")/.."

mode=normal
case "${1:-}" in
  --sanitize) mode=sanitize; shift ;;
  --fuzz) shift; scripts/install_deps.sh; exec scripts/fuzz.sh "$@" ;;
esac

scripts/install_deps.sh
lvp=/usr/share/vulkan/icd.d/lvp_icd.x86_64.json
[ -f "$lvp" ] || { echo "test: lavapipe ICD $lvp missing (mesa-vulkan-drivers)" >&2; exit 1; }
export VK_DRIVER_FILES=$lvp VK_ICD_FILENAMES=$lvp
export KDSM_VK_VALIDATION=1

if [ "$mode" = normal ]; then
  # -g1: line tables (backtraces with file and line) cost a quarter less to compile than -g.
  cmake -S . -B build-test -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O2 -g1 -D_GLIBCXX_ASSERTIONS" \
    -DKDSM_BUILD_TESTS=ON -DKDSM_BUILD_BENCH=ON -DKDSM_WITH_TETGEN=ON
  cmake --build build-test
  if [ $# -gt 0 ]; then
    cd build-test
    exec ctest --output-on-failure -j2 --timeout 600 "$@"
  fi
  (cd build-test && ctest --output-on-failure -j2 --timeout 600)
  echo "test: the suite passed; now the readers under the sanitizers (scripts/fuzz.sh)"
  exec scripts/fuzz.sh "${KDSM_FUZZ_SECONDS:-30}"
fi

san="-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer"
CC=clang CXX=clang++ cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=Sanitize \
  -DCMAKE_CXX_FLAGS_SANITIZE="-O1 -g $san" -DCMAKE_C_FLAGS_SANITIZE="-O1 -g $san" \
  -DCMAKE_EXE_LINKER_FLAGS_SANITIZE="$san" -DCMAKE_SHARED_LINKER_FLAGS_SANITIZE="$san" \
  -DKDSM_BUILD_TESTS=ON -DKDSM_BUILD_BENCH=OFF -DKDSM_WITH_TORCH=OFF -DKDSM_WITH_TETGEN=ON \
  -DKDSM_TEST_TIMEOUT_SCALE=5
cmake --build build-asan
supp=$PWD/scripts/sanitize.supp
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=0:strict_string_checks=1:detect_stack_use_after_return=1
export LSAN_OPTIONS=suppressions=$supp:print_suppressions=0
export UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1
export KDSM_SANITIZE=1  # the e2e scripts skip their address-space limits (ASan maps terabytes of shadow)
# The Khronos validation layer leaks ~14 KB per instance, and the loader unloads it before
# LeakSanitizer looks, so the report cannot even name it: the sanitizer suite runs without
# the layer (the normal suite runs every Vulkan test with it).
export KDSM_VK_VALIDATION=0
cd build-asan
exec ctest --output-on-failure -j2 --timeout 1200 -L 'unit|e2e' -E '^e2e\.net$|^Training\.|^TorchForward\.' "$@"
