#!/usr/bin/env bash
# The bad-input catalogue (issue 9): one table of wrong inputs across the CLI. Each case
# must end with its exact exit code, a message naming the file and what is wrong, and no
# output left that looks complete (the files a finished run would write). The inputs are
# written by tests/bad_inputs.py; the cases needing a real KDSM or dataset use one made
# here (the sample's, 3 poses). Exit codes: README "Exit codes".
# Usage: e2e_bad_input.sh KDSM_BINARY
set -u
here="$(cd "$(dirname "$0")" && pwd)"
source "$here/e2e_lib.sh"
kdsm=$1
b=$work/bad

# A real KDSM (the sample's) and a finished 3-pose dataset, then the bad files.
m=$(sample_kdsm)
check setup-dataset 0 '3 poses' -- "$kdsm" generate --kdsm "$m" --poses 3 --ground-truth drape --previews 0 --quiet --out "$work/ds"
joints=$("$py" -c 'import sys, numpy as np; print(np.load(sys.argv[1]).shape[1])' "$work/ds/rotations.npy")
check setup-files 0 '' -- "$py" "$here/bad_inputs.py" "$b" "$joints"
head -c 100000 "$m" > "$b/truncated.kdsm"
cp "$m" "$b/flipped.kdsm"
printf '\x55' | dd of="$b/flipped.kdsm" bs=1 seek=5000 conv=notrunc status=none
cp -r "$work/ds" "$b/ds_cut_manifest"
head -c 60 "$work/ds/dataset.txt" > "$b/ds_cut_manifest/dataset.txt"
head -c 5000 "$work/ds/gt.npy" > "$b/gt_truncated.npy"

cases=0
# bad NAME EXIT PATTERN 'LEFTOVERS' -- command... : LEFTOVERS are paths that must not exist
# afterwards (a finished run's files).
bad() {
  local name=$1 want=$2 pattern=$3 leftovers=$4
  shift 5
  cases=$((cases + 1))
  check "$name" "$want" "$pattern" -- "$@"
  for f in $leftovers; do
    if [ -e "$f" ]; then echo "FAIL $name: left $f behind"; failures=$((failures + 1)); fi
  done
}
# Memory-limited run (virtual memory, KiB): a claimed size must be refused before allocating.
# Not under AddressSanitizer (KDSM_SANITIZE), whose shadow memory alone exceeds any limit.
limited() {
  local kib=$1; shift
  if [ -n "${KDSM_SANITIZE:-}" ]; then "$@"; else bash -c 'ulimit -v "$0"; exec "$@"' "$kib" "$@"; fi
}
o=$work/out  # each case's output folder: $o/NAME
dataset_files() { echo "$o/$1/manifest.json $o/$1/dataset.txt $o/$1/gt.npy $o/$1/d_hybrid.npy"; }

# --- glTF bodies (kdsm body / build --body) ---
bad glb-truncated 3 'input error: gltf: .*truncated\.glb: not a valid glTF 2\.0 file' "$o/b1/body.ply" -- \
  "$kdsm" body "$b/truncated.glb" --out "$o/b1"
bad glb-without-skin 3 'noskin\.glb: no skin: kdsm needs a skinned character' "$o/b2/model.kdsm" -- \
  "$kdsm" build --body "$b/noskin.glb" --out "$o/b2"
bad glb-over-influence-limit 4 'joints2\.glb: .*more than 8 joint influences per vertex' "$o/b3/body.ply" -- \
  "$kdsm" body "$b/joints2.glb" --out "$o/b3"
bad glb-nan-position 3 'nan\.glb: .*POSITION of vertex 0 is not finite' "$o/b4/body.ply" -- \
  "$kdsm" body "$b/nan.glb" --out "$o/b4"
bad glb-inf-position 3 'inf\.glb: .*POSITION of vertex 1 is not finite' "$o/b5/body.ply" -- \
  "$kdsm" body "$b/inf.glb" --out "$o/b5"
bad glb-accessor-claims-1e12 3 'huge_accessor\.glb: POSITION claims 1000000000000 elements' "$o/b6/body.ply" -- \
  limited 3000000 "$kdsm" body "$b/huge_accessor.glb" --out "$o/b6"

# --- BVH motions (read before the KDSM is built: nothing is left) ---
bad bvh-unknown-channel 3 'unknown_channel\.bvh:10: unknown channel Wrotation' "$o/v1/model.kdsm" -- \
  "$kdsm" build --sample --report-bvh "$b/unknown_channel.bvh" --out "$o/v1"
bad bvh-wrong-frame-width 3 'wide_frame\.bvh:[0-9]+: frame 1 has 10 values, the hierarchy has 9 channels' \
  "$o/v2/model.kdsm" -- "$kdsm" build --sample --report-bvh "$b/wide_frame.bvh" --out "$o/v2"
bad bvh-claims-1e9-frames 3 'billion_frames\.bvh:[0-9]+: Frames: 1000000000 claims 9000000000 values' \
  "$o/v3/model.kdsm" -- limited 3000000 "$kdsm" build --sample --report-bvh "$b/billion_frames.bvh" --out "$o/v3"

# --- cloth and ground truth (kdsm import) ---
imp() { "$kdsm" import --cloth "$1" --gt "$2" --poses "$b/poses3.npy" --out "$3"; }
bad cloth-zero-area-triangle 3 'zero_area\.obj: triangle 8 \(0, 1, 2\) has zero area' "$o/c1/gt.npy" -- \
  imp "$b/zero_area.obj" "$b/gt_frames" "$o/c1"
bad cloth-non-manifold 3 'non_manifold\.obj: edge \(0, 4\) is shared by 3 triangles' "$o/c2/gt.npy" -- \
  imp "$b/non_manifold.obj" "$b/gt_frames" "$o/c2"
bad cloth-inconsistent-orientation 3 \
  'flipped\.obj: triangle 1 \(0, 3, 4\) runs edge \(4, 0\) the same way as triangle 0.*not consistently oriented' \
  "$o/c7/gt.npy" -- imp "$b/flipped.obj" "$b/gt_frames" "$o/c7"
bad cloth-nan-vertex 3 'nan_vertex\.obj: 1 of 9 rest vertices have non-finite coordinates' "$o/c3/gt.npy" -- \
  imp "$b/nan_vertex.obj" "$b/gt_frames" "$o/c3"
bad cloth-index-out-of-range 3 'index_out_of_range\.obj: line 18: face vertex index 41 out of range' \
  "$o/c4/gt.npy" -- imp "$b/index_out_of_range.obj" "$b/gt_frames" "$o/c4"
bad gt-folder-missing-pose 3 'pose 1: no file in .*gt_frames' "$o/c5/gt.npy $o/c5/import.json" -- \
  imp "$b/cloth.obj" "$b/gt_frames" "$o/c5"
bad gt-other-vertex-count 3 'gt_wrong_count/frame_0000\.obj: 10 vertices, the rest mesh has 9' "$o/c6/gt.npy" -- \
  imp "$b/cloth.obj" "$b/gt_wrong_count" "$o/c6"
bad gt-npy-truncated 3 'gt_truncated\.npy: truncated' "$(dataset_files g0)" -- \
  "$kdsm" generate --kdsm "$m" --poses "$b/poses3.npy" --gt "$b/gt_truncated.npy" --quiet --out "$o/g0"

# --- KDSM files, poses, the drape (kdsm generate) ---
gen() { local name=$1; shift; "$kdsm" generate --ground-truth drape --quiet --previews 0 --out "$o/$name" "$@"; }
bad kdsm-empty 3 'empty\.kdsm: not a \.kdsm file' "$(dataset_files g1)" -- gen g1 --kdsm "$b/empty.kdsm" --poses 3
bad kdsm-truncated 3 'truncated\.kdsm: truncated or padded' "$(dataset_files g2)" -- \
  gen g2 --kdsm "$b/truncated.kdsm" --poses 3
bad kdsm-corrupted 3 'flipped\.kdsm: checksum mismatch' "$(dataset_files g3)" -- gen g3 --kdsm "$b/flipped.kdsm" --poses 3
bad poses-nan 3 'poses_nan\.npy: pose 1 joint Hips is not finite' "$(dataset_files g4)" -- \
  gen g4 --kdsm "$m" --poses "$b/poses_nan.npy" --on-error stop
bad poses-wrong-shape 3 'poses_wrong_shape\.npy: poses of shape 3×[0-9]+×3' "$(dataset_files g5)" -- \
  gen g5 --kdsm "$m" --poses "$b/poses_wrong_shape.npy"
bad poses-other-skeleton 3 'poses_wrong_joints\.npy: poses of shape 3×[0-9]+×4; expected N×[0-9]+×4' \
  "$(dataset_files g6)" -- gen g6 --kdsm "$m" --poses "$b/poses_wrong_joints.npy"
bad poses-truncated 3 'poses_truncated\.npy: truncated data' "$(dataset_files g7)" -- \
  gen g7 --kdsm "$m" --poses "$b/poses_truncated.npy"
bad cloth-outside-kdsm-at-rest 3 'far_away\.obj in .*model\.kdsm: .*9 of 9 rest cloth vertices lie outside the KDSM' \
  "$(dataset_files g8)" -- gen g8 --kdsm "$m" --cloth "$b/far_away.obj" --poses 3
bad region-unknown-joints 3 'none of the region joints is in the skeleton \(first: Foo\)' "$o/r1/model.kdsm" -- \
  "$kdsm" build --sample --region Foo,Bar --out "$o/r1"
bad output-not-a-folder 5 'cannot create .*a_file/sub: Not a directory' "$b/a_file/sub" -- \
  gen ../bad/a_file/sub --kdsm "$m" --poses 3
bad shard-5-of-4 2 '--shard 5/4: needs 0 ≤ I < N' "$(dataset_files g9)" -- gen g9 --kdsm "$m" --poses 3 --shard 5/4

# --- models and datasets (kdsm infer / merge) ---
bad model-not-safetensors 3 'not_a_model\.safetensors: header length [0-9]+ does not fit the file' \
  "$o/i1/cloth.npy $o/i1/infer.json" -- "$kdsm" infer --model "$b/not_a_model.safetensors" --sample 2 --out "$o/i1"
bad model-header-past-end 3 'model_header_past_end\.safetensors: header length 1099511627776 does not fit' \
  "$o/i2/cloth.npy" -- "$kdsm" infer --model "$b/model_header_past_end.safetensors" --sample 2 --out "$o/i2"
bad model-architecture-not-weights 3 \
  'arch_mismatch\.safetensors: layers\.0\.conv\.weight has shape \[90, 3, 4, 4\], the architecture in the header needs \[90, 16, 4, 4\]' \
  "$o/i3/cloth.npy" -- "$kdsm" infer --model "$b/arch_mismatch.safetensors" --sample 2 --out "$o/i3"
bad model-bad-start 3 "bad_start\.safetensors: .*the first layer's size 6 is not 4 or 8" \
  "$o/i4/cloth.npy" -- "$kdsm" infer --model "$b/bad_start.safetensors" --sample 2 --out "$o/i4"
bad model-bad-final-kernel 3 "bad_final_kernel\.safetensors: .*the final layer's kernel 4 is not 0 or odd up to 7" \
  "$o/i5/cloth.npy" -- "$kdsm" infer --model "$b/bad_final_kernel.safetensors" --sample 2 --out "$o/i5"
bad dataset-manifest-cut-short 3 'ds_cut_manifest/dataset\.txt: bad pose range' "$o/m1/dataset.txt" -- \
  "$kdsm" merge --out "$o/m1" "$b/ds_cut_manifest"

echo "$cases catalogue cases"
[ "$cases" -ge 20 ] || { echo "FAIL: the catalogue needs at least 20 cases"; failures=$((failures + 1)); }
finish
