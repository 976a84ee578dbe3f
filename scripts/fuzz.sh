#!/usr/bin/env bash
# Fuzzes every reader of outside data (glTF/glb, BVH, OBJ, PLY, npy, the .kdsm file, the
# model file, the dataset manifest) with libFuzzer under AddressSanitizer and
# UndefinedBehaviorSanitizer, SECONDS each (default 30), starting from the committed seed
# corpus (fuzz/corpus/READER) and the inputs that once failed (fuzz/regressions/READER).
# Builds the readers (kdsm_io, and kdsm_kernels_cpu under it) into build-fuzz/ with clang. A finding (crash, sanitizer report, an exception other
# than kdsm::Error, a leak, a timeout) leaves its input in build-fuzz/findings/READER/
# and fails the script: copy it into fuzz/regressions/READER once fixed.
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
cmake --build build-fuzz --target $(printf 'fuzz_%s ' "${readers[@]}")

export ASAN_OPTIONS=detect_leaks=1:allocator_may_return_null=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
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

# Two readers at a time (one per core; each libFuzzer run is single-threaded).
status=0
for ((i = 0; i < ${#readers[@]}; i += 2)); do
  pids=()
  for r in "${readers[@]:i:2}"; do
    fuzz_one "$r" > "build-fuzz/fuzz_$r.summary" &
    pids+=($!)
  done
  for pid in "${pids[@]}"; do wait "$pid" || status=1; done
  for r in "${readers[@]:i:2}"; do cat "build-fuzz/fuzz_$r.summary"; done
done
exit $status
