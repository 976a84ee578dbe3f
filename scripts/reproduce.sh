#!/usr/bin/env bash
# The paper's comparison on our sample (issue 8; paper §7–8, Tables 2–3): generates a
# dataset of the built-in sample (mannequin, its KDSM, the sample T-shirt, POSES random
# poses draped here, the four targets), trains the four networks — the body-surface
# baseline (Jin et al., target uvn), Method 1, Method 2 and Hybrid — with the same preset
# and epochs, and evaluates them on the test split: Tables 2 and 3 in OUT/eval/eval.md.
#
# usage: scripts/reproduce.sh [OUT]        (default out/reproduce)
# Settings by environment: POSES (default 1000), EPOCHS (15), PRESET (small), BATCH (32),
# IMAGE_SIZE (128), BACKEND (auto), CHUNK (32: poses per chunk of the dataset, the unit a
# resumed run keeps; at ~0.1 simulated poses/s a chunk is ~5 minutes of work). Re-running
# resumes: a finished dataset or model is kept, and an unfinished dataset's finished chunks.
# Needs the Release build (scripts/demo.sh makes it) or KDSM=path/to/kdsm.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-out/reproduce}
poses=${POSES:-1000}
epochs=${EPOCHS:-15}
preset=${PRESET:-small}
batch=${BATCH:-32}
size=${IMAGE_SIZE:-128}
backend=${BACKEND:-auto}
chunk=${CHUNK:-32}
kdsm=${KDSM:-build/src/kdsm}
[ -x "$kdsm" ] || { echo "reproduce: $kdsm not built (run scripts/demo.sh, or set KDSM)" >&2; exit 1; }
mkdir -p "$out"
start=$(date +%s)

if [ ! -f "$out/data/manifest.json" ]; then
  resume=""
  [ -d "$out/data" ] && resume="--resume"
  "$kdsm" generate --out "$out/data" --poses "$poses" --methods hybrid,method1,method2,uvn \
    --image-size "$size" --table-poses 200 --backend "$backend" --batch "$chunk" $resume
fi

models=""
for target in uvn method1 method2 hybrid; do
  model="$out/$target.safetensors"
  if [ ! -f "$model" ] || ! grep -aq "\"epochs\":\"$epochs\"" "$model"; then
    resume=""
    [ -d "$model.ckpt" ] && resume="--resume"
    "$kdsm" train --data "$out/data" --out "$model" --target "$target" --preset "$preset" \
      --epochs "$epochs" --batch "$batch" $resume
  fi
  models="$models${models:+,}$model"
done

"$kdsm" eval --model "$models" --data "$out/data" --out "$out/eval" --backend "$backend" --renders 4
{
  echo
  echo "Dataset: $poses sampled poses of the built-in sample, ${size}² images; networks: preset $preset,"
  echo "$epochs epochs at batch $batch (Adam 1e-3); $("$kdsm" --version 2>&1 | head -1); $(($(date +%s) - start)) s on $(nproc) cores."
} | tee -a "$out/eval/eval.md"
