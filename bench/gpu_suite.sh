#!/usr/bin/env bash
# The device-machine check, run once per task that has a GPU (device tool `run`):
# build Release, list devices, run the conformance tests on the real GPU's Vulkan driver
# (validation on when the layer exists), then the benchmarks. Everything it prints and the
# JSON results land in $OUT (or out/gpu_suite when run by hand).
# usage: bench/gpu_suite.sh          (from the repository root)
set -uo pipefail
cd "$(dirname "$0")/.."
out=${OUT:-out/gpu_suite}
mkdir -p "$out"
log() { echo "== $*" | tee -a "$out/suite.log"; }

log "machine"; { nproc; nvidia-smi -L 2>/dev/null || true; } | tee -a "$out/suite.log"
log "build"
torch=OFF  # libtorch only where Debian's package is installed (the forward pass needs none)
[ -d /usr/lib/x86_64-linux-gnu/cmake/Torch ] && torch=ON
cmake -S . -B build-gpu -G Ninja -DCMAKE_BUILD_TYPE=Release -DKDSM_BUILD_TESTS=ON \
  -DKDSM_BUILD_BENCH=ON -DKDSM_WITH_TORCH=$torch >>"$out/suite.log" 2>&1 && cmake --build build-gpu >>"$out/suite.log" 2>&1 \
  || { log "build failed"; tail -30 "$out/suite.log"; exit 1; }

unset VK_DRIVER_FILES VK_ICD_FILENAMES
log "devices"; build-gpu/src/kdsm devices 2>&1 | tee -a "$out/suite.log"
if [ -f /usr/share/vulkan/explicit_layer.d/VkLayer_khronos_validation.json ]; then
  export KDSM_VK_VALIDATION=1
fi
log "conformance on the GPU (KDSM_VK_VALIDATION=${KDSM_VK_VALIDATION:-0})"
(cd build-gpu && ctest -L conformance --output-on-failure -j4 2>&1 | tail -25) | tee -a "$out/suite.log"
unset KDSM_VK_VALIDATION
log "benchmarks"
build-gpu/bench/bench_lbs --benchmark_repetitions=3 --benchmark_report_aggregates_only=true \
  --benchmark_out="$out/bench_lbs.json" --benchmark_out_format=json 2>&1 | tee -a "$out/suite.log"
build-gpu/bench/bench_embed --benchmark_filter='sample|small' --benchmark_repetitions=3 \
  --benchmark_report_aggregates_only=true --benchmark_out="$out/bench_embed.json" \
  --benchmark_out_format=json 2>&1 | tee -a "$out/suite.log"
build-gpu/bench/bench_morph --benchmark_repetitions=3 --benchmark_report_aggregates_only=true \
  --benchmark_out="$out/bench_morph.json" --benchmark_out_format=json 2>&1 | tee -a "$out/suite.log"
build-gpu/bench/bench_pipeline --benchmark_out="$out/bench_pipeline.json" \
  --benchmark_out_format=json 2>&1 | tee -a "$out/suite.log"
build-gpu/bench/bench_conv --benchmark_filter='conv' --benchmark_out="$out/bench_conv.json" \
  --benchmark_out_format=json 2>&1 | tee -a "$out/suite.log"
log "done"
