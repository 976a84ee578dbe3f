#!/usr/bin/env bash
# The readers of outside data under AddressSanitizer, LeakSanitizer and
# UndefinedBehaviorSanitizer. Builds them (kdsm_io, and kdsm_kernels_cpu under it) into
# build-fuzz/ with clang and libFuzzer, runs the readers' and writers' unit tests in that
# build (test_io, test_bvh, test_gltf), then fuzzes every reader — glTF/glb, BVH, OBJ, PLY,
# npy, the .kdsm file, the model file, the dataset manifest — SECONDS each (default 30),
# two at a time, starting from the committed seed corpus (fuzz/corpus/READER) and the
# inputs that once failed (fuzz/regressions/READER). A finding (crash, sanitizer report, an
# exception other than kdsm::Error, a leak, a timeout) leaves its input in
# build-fuzz/findings/READER/ and fails the script: copy it into fuzz/regressions/READER
# once fixed.
# Usage: scripts/fuzz.sh [SECONDS] [READER...]
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-30}
shift || true
readers=("$@")
[ ${#readers[@]} -gt 0 ] || readers=(gltf bvh obj ply npy kdsm model manifest)

command -v clang++ >/dev/null || { echo "fuzz: clang++ missing (scripts/install_deps.sh installs clang)" >&2; exit 1; }
flags="-O1 -gline-tables-only -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined"
flags+=" -DFUZZING_BUILD_MODE_UNSAFE_FOR_PRODUCTION"  # readers skip their checksums
CC=clang CXX=clang++ cmake -S . -B build-fuzz -G Ninja -DCMAKE_BUILD_TYPE=Fuzz \
  -DCMAKE_CXX_FLAGS_FUZZ="$flags" -DCMAKE_C_FLAGS_FUZZ="$flags" \
  -DKDSM_BUILD_FUZZ=ON -DKDSM_BUILD_TESTS=OFF -DKDSM_BUILD_BENCH=OFF -DKDSM_WITH_TORCH=OFF \
  -DKDSM_VULKAN=OFF -DKDSM_WITH_TETGEN=OFF >/dev/null
tests=(sanitized_test_io sanitized_test_bvh sanitized_test_gltf)
cmake --build build-fuzz --target $(printf 'fuzz_%s ' "${readers[@]}") "${tests[@]}"

export ASAN_OPTIONS=detect_leaks=1:allocator_may_return_null=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
# The readers' and writers' unit tests in this instrumented build (run from the repository
# root, where they find ../shared/assets), beside the fuzzing: the fuzzers' time is fixed,
# so the tests cost them executions, not wall time.
sanitized_tests() {
  local t st=0
  for t in "${tests[@]}"; do
    if build-fuzz/fuzz/"$t" --gtest_brief=1 >"build-fuzz/$t.log" 2>&1; then
      echo "fuzz: $t under ASan+LSan+UBSan: $(grep -o '[0-9]* tests\? from [0-9]* test suites\? ran' "build-fuzz/$t.log" | head -1), passed"
    else
      echo "fuzz: $t under ASan+LSan+UBSan FAILED (build-fuzz/$t.log):"
      grep -E 'FAILED|ERROR|SUMMARY|runtime error|Failure' "build-fuzz/$t.log" | head -20
      st=1
    fi
  done
  return $st
}

# One reader: fuzz it, then print one line (or the report) and exit non-zero on a finding.
fuzz_one() {
  local r=$1 corpus=build-fuzz/corpus/$1 findings=build-fuzz/findings/$1 log=build-fuzz/fuzz_$1.log
  rm -rf "$corpus" "$findings"
  mkdir -p "$corpus" "$findings"
  cp fuzz/corpus/"$r"/* "$corpus"/
  find fuzz/regressions/"$r" -type f ! -name .keep -exec cp {} "$corpus"/ \;
  if build-fuzz/fuzz/fuzz_"$r" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -max_len=65536 \
      -print_final_stats=1 -artifact_prefix="$findings/" "$corpus" >"$log" 2>&1; then
    local execs cover
    execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo "?")
    cover=$(grep -o 'cov: [0-9]*' "$log" | tail -1 || true)
    echo "fuzz $r: ok, $execs executions in ${seconds} s ($cover)"
  else
    echo "fuzz $r: FINDING (input in $findings/); the report:"
    grep -E 'ERROR|SUMMARY|runtime error|uncaught|terminate|==[0-9]+==' "$log" | head -20
    return 1
  fi
}

status=0
sanitized_tests > build-fuzz/sanitized_tests.summary &
tests_pid=$!
# Two readers at a time (one per core; each libFuzzer run is single-threaded).
for ((i = 0; i < ${#readers[@]}; i += 2)); do
  pids=()
  for r in "${readers[@]:i:2}"; do
    fuzz_one "$r" > "build-fuzz/fuzz_$r.summary" &
    pids+=($!)
  done
  for pid in "${pids[@]}"; do wait "$pid" || status=1; done
  for r in "${readers[@]:i:2}"; do cat "build-fuzz/fuzz_$r.summary"; done
done
wait "$tests_pid" || status=1
cat build-fuzz/sanitized_tests.summary
exit $status
