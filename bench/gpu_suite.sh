#!/usr/bin/env bash
# The device-machine check (issue 19, item 6), run once per task that has a GPU (the device
# tool's `run`), in under 8 minutes on one H100 with 16 cores:
#   1. build Release with the tests and benchmarks (build-gpu/), unless --build names a
#      finished build;
#   2. list the Vulkan devices;
#   3. run every conformance test (CTest label `conformance`: CPU against Vulkan on fresh
#      seeded inputs) on the machine's driver, validation layers on where installed; the
#      commands come from CTest itself (ctest --show-only=json-v1), so this list cannot
#      drift from the suite's;
#   4. run bench_lbs, bench_point_in_tet, bench_poisson_jacobi, bench_conv_transpose and bench_pipeline, each with the
#      CPU and the Vulkan backend side by side, writing Google Benchmark JSON;
#   5. write summary.md: the conformance results, and every Vulkan benchmark beside its CPU
#      twin with the ratio, plus bench_pipeline's counters (poses/s, submits per chunk,
#      bytes per pose, device busy share).
# Everything lands in the output folder (--out, else $OUT, else out/gpu_suite): suite.log,
# conformance.json, bench_*.json, summary.md. Exit status: 0 when the build, every
# conformance test and every benchmark ran clean; 1 otherwise (summary.md still written).
#
# --quick: the same steps at sizes that take about a minute on this 2-core machine's
# lavapipe (the normal suite runs it, tests/CMakeLists.txt gpu_suite.quick, so the script
# cannot rot): the benchmarks filtered to their smallest case, bench_pipeline at 16 poses.
#
# usage: bench/gpu_suite.sh [--quick] [--build DIR] [--out DIR]   (from anywhere)
set -uo pipefail
cd "$(dirname "$0")/.."
quick=0 build="" out=${OUT:-out/gpu_suite}
while [ $# -gt 0 ]; do
  case "$1" in
    --quick) quick=1 ;;
    --build) build=$2; shift ;;
    --out) out=$2; shift ;;
    *) echo "gpu_suite: unknown argument $1 (usage: bench/gpu_suite.sh [--quick] [--build DIR] [--out DIR])" >&2; exit 2 ;;
  esac
  shift
done
mkdir -p "$out"
out=$(cd "$out" && pwd)
: >"$out/suite.log"
status=0
log() { echo "== $*" | tee -a "$out/suite.log"; }
start=$(date +%s)

log "machine"; { nproc; nvidia-smi -L 2>/dev/null || true; } | tee -a "$out/suite.log"
if [ -z "$build" ]; then
  log "build (Release, build-gpu/)"
  build=build-gpu
  torch=OFF  # libtorch only where Debian's package is installed (the forward pass needs none)
  [ -d /usr/lib/x86_64-linux-gnu/cmake/Torch ] && torch=ON
  cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DKDSM_BUILD_TESTS=ON \
    -DKDSM_BUILD_BENCH=ON -DKDSM_WITH_TORCH=$torch >>"$out/suite.log" 2>&1 && cmake --build "$build" >>"$out/suite.log" 2>&1 \
    || { log "build failed"; tail -30 "$out/suite.log"; exit 1; }
fi
build=$(cd "$build" && pwd)
[ -x "$build/src/kdsm" ] && [ -d "$build/bench" ] || { log "no kdsm and benchmarks in $build"; exit 1; }

# The GPU's own driver, unless the caller forced one (the suite forces lavapipe).
[ -n "${KDSM_GPU_SUITE_KEEP_DRIVER:-}" ] || unset VK_DRIVER_FILES VK_ICD_FILENAMES
log "devices"; "$build/src/kdsm" devices 2>&1 | tee -a "$out/suite.log"

if [ -f /usr/share/vulkan/explicit_layer.d/VkLayer_khronos_validation.json ]; then
  export KDSM_VK_VALIDATION=1
fi
log "conformance (KDSM_VK_VALIDATION=${KDSM_VK_VALIDATION:-0})"
# Each conformance test's command, environment and folder from CTest, run here in order
# (the fixture that writes the sample KDSM first, as CTest orders it).
(cd "$build" && ctest -L conformance --show-only=json-v1) >"$out/ctest_conformance.json" 2>>"$out/suite.log"
python3 - "$out" <<'PY' || status=1
import json, os, subprocess, sys, time
out = sys.argv[1]
tests = json.load(open(out + "/ctest_conformance.json"))["tests"]
results, log = [], open(out + "/suite.log", "a")
for t in tests:
    if "command" not in t:
        continue
    env, cwd = dict(os.environ), None
    for p in t.get("properties", []):
        if p["name"] == "ENVIRONMENT":
            env.update(v.split("=", 1) for v in p["value"])
        elif p["name"] == "WORKING_DIRECTORY":
            cwd = p["value"]
    skip = next((int(p["value"]) for p in t.get("properties", []) if p["name"] == "SKIP_RETURN_CODE"), None)
    t0 = time.time()
    r = subprocess.run(t["command"], env=env, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    seconds = time.time() - t0
    state = "passed" if r.returncode == 0 else ("skipped" if r.returncode == skip else "failed")
    log.write("-- %s: %s (%.1f s)\n%s\n" % (t["name"], state, seconds, r.stdout[-4000:]))
    print("%-44s %-8s %6.1f s" % (t["name"], state, seconds))
    results.append({"name": t["name"], "state": state, "seconds": round(seconds, 2), "exit": r.returncode})
json.dump(results, open(out + "/conformance.json", "w"), indent=1)
bad = [r["name"] for r in results if r["state"] != "passed"]
# A skip is a failure here: this script exists to run them on a device.
if bad or not results:
    print("conformance: not passed: " + (", ".join(bad) or "no tests"))
    sys.exit(1)
PY
unset KDSM_VK_VALIDATION

log "benchmarks"
bench() {  # bench NAME FILTER [ARGS...]
  local name=$1 filter=$2
  shift 2
  "$build/bench/$name" --benchmark_filter="$filter" --benchmark_out="$out/$name.json" \
    --benchmark_out_format=json "$@" 2>&1 | tee -a "$out/suite.log"
  [ "${PIPESTATUS[0]}" -eq 0 ] || { log "$name failed"; status=1; }
}
if [ $quick = 1 ]; then
  export KDSM_BENCH_QUICK=1
  bench bench_lbs 'BM_lbs/(cpu|vk)/sample/B:1/'
  bench bench_point_in_tet '/(query|pose)/(cpu|vk)/sample'
  bench bench_poisson_jacobi 'BM_poisson_jacobi/(cpu|vk)/converge'
  bench bench_conv_transpose 'BM_conv_transpose/(cpu|vk)/small/batch:1/'
  bench bench_pipeline 'BM_pipeline'
  unset KDSM_BENCH_QUICK
else
  reps=(--benchmark_repetitions=3 --benchmark_report_aggregates_only=true)
  bench bench_lbs '.' "${reps[@]}"
  bench bench_point_in_tet 'sample|small' "${reps[@]}"
  bench bench_poisson_jacobi '.' "${reps[@]}"
  bench bench_conv_transpose 'BM_conv_transpose/'
  bench bench_pipeline 'BM_pipeline|BM_hybrid'
fi

log "summary"
python3 - "$out" "$quick" "$(( $(date +%s) - start ))" <<'PY' || status=1
import json, os, sys
out, quick, seconds = sys.argv[1], sys.argv[2] == "1", int(sys.argv[3])
lines = ["# gpu_suite%s: %d s" % (" --quick" if quick else "", seconds), ""]
conf = json.load(open(out + "/conformance.json")) if os.path.exists(out + "/conformance.json") else []
passed = sum(r["state"] == "passed" for r in conf)
lines += ["## Conformance: %d of %d passed" % (passed, len(conf)), "", "| test | state | s |", "|---|---|---|"]
lines += ["| %s | %s | %.1f |" % (r["name"], r["state"], r["seconds"]) for r in conf]
lines += ["", "## Vulkan against CPU (median where repeated)", "", "| benchmark | cpu ms | vk ms | vk/cpu |", "|---|---|---|---|"]
missing, counters = [], []
for name in ("bench_lbs", "bench_point_in_tet", "bench_poisson_jacobi", "bench_conv_transpose", "bench_pipeline"):
    path = out + "/" + name + ".json"
    if not os.path.exists(path):
        missing.append(name)
        continue
    runs = {}
    for b in json.load(open(path))["benchmarks"]:
        if b.get("error_occurred"):
            missing.append(b["name"])
            continue
        if b.get("run_type") == "aggregate" and b.get("aggregate_name") != "median":
            continue
        scale = {"ns": 1e-6, "us": 1e-3, "ms": 1.0, "s": 1e3}[b.get("time_unit", "ns")]
        key = b.get("run_name", b["name"])
        runs[key] = (b["real_time"] * scale, b)
    for key, (vk, b) in sorted(runs.items()):
        if "/vk/" not in key:
            continue
        cpu = runs.get(key.replace("/vk/", "/cpu/"))
        if cpu:
            lines.append("| %s | %.3f | %.3f | %.2f |" % (key.replace("/vk/", "/*/"), cpu[0], vk, vk / cpu[0]))
    for key, (_, b) in sorted(runs.items()):
        if key.startswith("BM_pipeline"):
            c = {k: b[k] for k in ("poses/s", "submits/chunk", "up_B/pose", "down_B/pose", "device_busy") if k in b}
            counters.append("| %s | " % key + " | ".join("%.4g" % c.get(k, 0) for k in
                            ("poses/s", "submits/chunk", "up_B/pose", "down_B/pose", "device_busy")) + " |")
lines += ["", "## bench_pipeline", "", "| run | poses/s | submits/chunk | up B/pose | down B/pose | device busy |",
          "|---|---|---|---|---|---|"] + counters
if missing:
    lines += ["", "Missing or failed: " + ", ".join(missing)]
open(out + "/summary.md", "w").write("\n".join(lines) + "\n")
print("\n".join(lines))
sys.exit(1 if missing or passed != len(conf) or not conf else 0)
PY
log "done in $(( $(date +%s) - start )) s, status $status"
exit $status
