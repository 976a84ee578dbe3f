#!/usr/bin/env bash
# The paper's comparison on our sample (issue 8; paper §7–8, Tables 2–3): generates a
# dataset of the built-in sample (mannequin, its KDSM, the sample T-shirt, POSES random
# poses draped here, the four targets), trains the four networks — the body-surface
# baseline (Jin et al., target uvn), Method 1, Method 2 and Hybrid — with the same preset
# and epochs, and evaluates them on the test split: Tables 2 and 3 in OUT/eval/eval.md.
#
# usage: scripts/reproduce.sh [OUT]        (default out/reproduce)
# Settings by environment: POSES (default 400: the simulator's ~0.08 poses/s on this
# machine's two cores makes that ~85 minutes, and the four trainings fit the rest of about
# 2 hours), GROUND_TRUTH (sim; drape is the fast old relaxation), EPOCHS (100, the most:
# training stops once the validation loss has not improved for PATIENCE epochs, default 10,
# with the rate halved after LR_PATIENCE (3) epochs without improvement; the model holds
# the best epoch), PRESET (small; jin-small is Jin et al.'s decoder shape), BATCH (32),
# IMAGE_SIZE (128), BACKEND (auto), CHUNK (16: poses per chunk of the dataset, the unit a
# resumed run keeps; at ~0.08 simulated poses/s a chunk is ~3 minutes of work). Re-running
# resumes: a finished dataset or model is kept, and an unfinished dataset's finished chunks
# and an unfinished model's checkpoint. Needs the Release build (scripts/demo.sh makes it)
# or KDSM=path/to/kdsm.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-out/reproduce}
poses=${POSES:-400}
ground_truth=${GROUND_TRUTH:-sim}
epochs=${EPOCHS:-100}
patience=${PATIENCE:-10}
lr_patience=${LR_PATIENCE:-3}
preset=${PRESET:-small}
batch=${BATCH:-32}
size=${IMAGE_SIZE:-128}
backend=${BACKEND:-auto}
chunk=${CHUNK:-16}
kdsm=${KDSM:-build/src/kdsm}
[ -x "$kdsm" ] || { echo "reproduce: $kdsm not built (run scripts/demo.sh, or set KDSM)" >&2; exit 1; }
mkdir -p "$out"
start=$(date +%s)

if [ ! -f "$out/data/manifest.json" ]; then
  resume=""
  [ -d "$out/data" ] && resume="--resume"
  "$kdsm" generate --out "$out/data" --poses "$poses" --methods hybrid,method1,method2,uvn \
    --ground-truth "$ground_truth" --image-size "$size" --table-poses 200 --backend "$backend" \
    --batch "$chunk" $resume
fi

models=""
for target in uvn method1 method2 hybrid; do
  model="$out/$target.safetensors"
  # Finished: every epoch ran, or the early stop came.
  if [ ! -f "$model" ] || ! grep -aqE "\"epochs\":\"$epochs\"|\"stopped_early\":\"1\"" "$model"; then
    resume=""
    [ -d "$model.ckpt" ] && resume="--resume"
    "$kdsm" train --data "$out/data" --out "$model" --target "$target" --preset "$preset" \
      --epochs "$epochs" --batch "$batch" --patience "$patience" --lr-schedule plateau \
      --lr-patience "$lr_patience" $resume
  fi
  models="$models${models:+,}$model"
done

"$kdsm" eval --model "$models" --data "$out/data" --out "$out/eval" --backend "$backend" --renders 4
{
  echo
  echo "Dataset: $poses sampled poses of the built-in sample (ground truth: $ground_truth), ${size}² images;"
  echo "networks: preset $preset, at most $epochs epochs at batch $batch (Adam 1e-3, halved after $lr_patience"
  echo "epochs without improvement, stopped after $patience; the best epoch kept);"
  echo "$("$kdsm" --version 2>&1 | head -1); $(($(date +%s) - start)) s on $(nproc) cores (this run; a resumed run counts its last part)."
} | tee -a "$out/eval/eval.md"
