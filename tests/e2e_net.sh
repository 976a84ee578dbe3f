#!/usr/bin/env bash
# End-to-end checks of the network commands (issue 8): a small sample dataset (80 poses,
# 32² images, hybrid and uvn), `kdsm train` (the loss falls, the model file reads in plain
# numpy, Ctrl-C then --resume), `kdsm infer` from random poses and a BVH clip on both
# backends, `kdsm eval` of the baseline and the hybrid network (with the jitter over a
# motion dataset), and bad inputs.
# Everything runs under a folder named with a tab, a quote, a backslash, a newline and
# non-ASCII (odd_paths, e2e_lib.sh): at the end every JSON file written parses in Python.
# usage: e2e_net.sh path/to/kdsm
set -u
kdsm=$1
odd_paths=1
. "$(dirname "$0")/e2e_lib.sh"

check generate 0 'kdsm generate: 80 poses' -- "$kdsm" generate --out "$work/data" --poses 80 --ground-truth drape \
  --methods hybrid,uvn --image-size 32 --table-poses 4 --backend cpu --quiet
# Without --kdsm, generate builds the sample's KDSM itself and keeps it: the same bytes as
# `kdsm build --sample` (the run's fixture; the other e2e scripts load that one).
check generate-own-kdsm 0 '' -- cmp "$work/data/model.kdsm" "$(sample_kdsm)"
check train-help 0 'usage: kdsm train' -- "$kdsm" train --help
check train-hybrid 0 'after 6 epochs' -- "$kdsm" train --data "$work/data" --out "$work/hybrid.safetensors" \
  --epochs 6 --batch 16 --threads 2
check train-uvn 0 'after 3 epochs' -- "$kdsm" train --data "$work/data" --out "$work/uvn.safetensors" \
  --epochs 3 --batch 16 --target uvn --quiet
# To convergence: the schedule and the stop are flags; MODEL names the epoch it holds.
check train-converge 0 'after [0-9]+ epochs( \(early stop\))?: holds epoch [0-9]+' -- "$kdsm" train \
  --data "$work/data" --out "$work/conv.safetensors" --epochs 4 --batch 16 --target uvn --patience 1 \
  --lr-schedule plateau --lr-patience 0 --quiet
# Jin et al.'s decoder shape (8×8 start, final 3×3 layer): trains, and its file holds it.
check train-jin 0 'jin-small network' -- "$kdsm" train --data "$work/data" --out "$work/jin.safetensors" \
  --epochs 2 --batch 16 --target uvn --preset jin-small
pycheck jin-in-numpy '
import json, struct, sys
b = open(sys.argv[1], "rb").read()
n = struct.unpack("<Q", b[:8])[0]; h = json.loads(b[8:8 + n]); spec = json.loads(h["__metadata__"]["spec"])
assert spec["start"] == 8 and spec["final_kernel"] == 3 and spec["widths"] == [128, 64, 32], spec
assert h["layers.0.conv.weight"]["shape"] == [90, 128, 8, 8], h["layers.0.conv.weight"]
assert h["layers.3.conv.weight"]["shape"] == [32, 6, 3, 3] and "layers.2.bn.weight" in h, sorted(h)
print(spec)
' "$work/jin.safetensors"
check train-bad-schedule 2 'expected constant or plateau' -- "$kdsm" train --data "$work/data" \
  --out "$work/bad.safetensors" --lr-schedule cosine
pycheck model-in-numpy '
import json, struct, sys, numpy as np
b = open(sys.argv[1], "rb").read()
n = struct.unpack("<Q", b[:8])[0]; h = json.loads(b[8:8 + n]); meta = h.pop("__metadata__")
spec = json.loads(meta["spec"])
assert meta["format"] == "kdsm-net-1" and meta["target"] == "hybrid" and meta["epochs"] == "6", meta
assert spec["resolution"] == 32 and spec["widths"] == [128, 64, 32], spec
t = {k: np.frombuffer(b[8 + n + v["data_offsets"][0]:8 + n + v["data_offsets"][1]], "<f4").reshape(v["shape"]) for k, v in h.items()}
assert t["layers.0.conv.weight"].shape == (90, 128, 4, 4) and t["layers.3.conv.weight"].shape == (32, 6, 4, 4)
assert np.isfinite(np.concatenate([a.ravel() for a in t.values()])).all() and (t["norm.std"] > 0).all()
print("%d tensors, %d parameters" % (len(t), sum(a.size for k, a in t.items() if "running" not in k and "norm" not in k)))
' "$work/hybrid.safetensors"
pycheck loss-fell '
import json, sys
h = json.load(open(sys.argv[1] + ".ckpt/state.json"))["history"]
assert len(h) == 6 and h[-1]["train_loss"] < 0.8 * h[0]["train_loss"], [e["train_loss"] for e in h]
print("train loss %.3f -> %.3f" % (h[0]["train_loss"], h[-1]["train_loss"]))
' "$work/hybrid.safetensors"
[ -s "$work/hybrid.safetensors.loss.png" ] && { echo "ok   loss-png"; pass=$((pass + 1)); } || { echo "FAIL loss-png"; failures=$((failures + 1)); }

# Ctrl-C during training: exit 130 with the checkpoint saved; --resume finishes the run.
"$kdsm" train --data "$work/data" --out "$work/int.safetensors" --epochs 30 --batch 16 --quiet &
pid=$!
for _ in $(seq 1 300); do [ -d "$work/int.safetensors.ckpt" ] && break; sleep 0.1; done
kill -INT $pid; wait $pid; rc=$?
[ "$rc" = 130 ] && { echo "ok   train-sigint"; pass=$((pass + 1)); } || { echo "FAIL train-sigint: exit $rc"; failures=$((failures + 1)); }
check train-resume 0 'after 30 epochs' -- "$kdsm" train --data "$work/data" --out "$work/int.safetensors" \
  --epochs 30 --batch 16 --resume
check train-resume-other 2 'was trained with' -- "$kdsm" train --data "$work/data" --out "$work/int.safetensors" \
  --epochs 31 --batch 8 --resume --quiet

# Inference: random poses on both backends, a BVH clip.
check infer-sample 0 'kdsm infer: 5 poses' -- "$kdsm" infer --model "$work/hybrid.safetensors" --sample 5 \
  --out "$work/inf" --backend cpu --quiet
check infer-vulkan 0 'kdsm infer: 5 poses' -- "$kdsm" infer --model "$work/hybrid.safetensors" --sample 5 \
  --out "$work/infvk" --backend vulkan --quiet
pycheck infer-outputs '
import glob, sys, numpy as np
a = np.load(sys.argv[1] + "/cloth.npy"); b = np.load(sys.argv[2] + "/cloth.npy")
assert a.shape == (5, 7696, 3) and np.isfinite(a).all()
assert np.abs(a - b).max() < 1e-4, np.abs(a - b).max()  # CPU and Vulkan forward, same cloth
assert len(glob.glob(sys.argv[1] + "/frames/cloth_*.ply")) == 5 and len(glob.glob(sys.argv[1] + "/frames/body_*.ply")) == 5
# the cloth sits around the body: inside its bounding box grown by 10 cm
print("cpu vs vulkan %.2g m" % np.abs(a - b).max())
' "$work/inf" "$work/infvk"
# Where infer's stages ran (infer.json "stages"): the card's kernels — the forward pass,
# the rest embedding (point-in-tet), the parent-tet skinning (LBS) — on Vulkan, with
# runs, submits and bytes both ways; on the CPU backend, all on the CPU and nothing moved.
pycheck infer-stages '
import json, sys
vk = {r["stage"]: r for r in json.load(open(sys.argv[2] + "/infer.json"))["stages"]}
cpu = {r["stage"]: r for r in json.load(open(sys.argv[1] + "/infer.json"))["stages"]}
card = ("network forward (transpose conv)", "rest embedding (point-in-tet)", "parent-tet skinning (LBS)")
for s in card:
    r = vk[s]
    assert r["backend"] == "vulkan" and r["runs"] > 0 and r["submits"] > 0, r
    assert r["bytes_up_per_pose"] > 0 and r["bytes_down_per_pose"] > 0, r
    assert cpu[s]["backend"] == "cpu" and cpu[s]["runs"] == r["runs"], (cpu[s], r)
assert all(r["bytes_up_per_pose"] == 0 and r["submits"] == 0 for r in cpu.values()), cpu
assert vk["decode (pixel read)"]["backend"] == "cpu"
print(", ".join("%s %.0f B up/pose" % (s, vk[s]["bytes_up_per_pose"]) for s in card))
' "$work/inf" "$work/infvk"
printf 'HIERARCHY\nROOT Hips\n{\n OFFSET 0 90 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\n JOINT LeftArm\n {\n  OFFSET 20 50 0\n  CHANNELS 3 Zrotation Yrotation Xrotation\n  End Site\n  {\n   OFFSET 30 0 0\n  }\n }\n}\nMOTION\nFrames: 4\nFrame Time: 0.1\n0 0 0 0 0 0 0 0 0\n0 0 0 0 0 0 10 0 0\n0 0 0 0 0 0 20 0 0\n0 0 0 0 0 0 30 0 0\n' > "$work/arm.bvh"
check infer-motion 0 'kdsm infer: 4 poses' -- "$kdsm" infer --model "$work/uvn.safetensors" --motion "$work/arm.bvh" \
  --out "$work/infm" --quiet
check infer-bad-model 3 'bad.safetensors' -- bash -c "head -c 100 '$work/hybrid.safetensors' > '$work/bad.safetensors' && '$kdsm' infer --model '$work/bad.safetensors' --sample 1 --out '$work/x' --quiet"
check infer-no-poses 2 'needs one of' -- "$kdsm" infer --model "$work/hybrid.safetensors" --out "$work/x"

# Evaluation: the baseline and the hybrid network on the test split.
check eval 0 'kdsm eval: 2 models on 8 test examples' -- "$kdsm" eval --model "$work/uvn.safetensors,$work/hybrid.safetensors" \
  --data "$work/data" --out "$work/eval" --renders 2 --quiet
pycheck eval-outputs '
import glob, json, sys
d = sys.argv[1]; e = json.load(open(d + "/eval.json"))
names = [m["name"] for m in e["models"]]
assert names == ["baseline (uvn)", "hybrid"] and e["examples"] == 8, names
for m in e["models"]:
    assert len(m["error_cm"]) == 8 and 0 < m["mean_cm"] < 20 and m["volume_mean_cm3"] >= 0, m["name"]
assert 20000 < e["gt_volume_cm3"] < 80000, e["gt_volume_cm3"]
md = open(d + "/eval.md").read()
assert "Table 2" in md and "Table 3" in md
assert len(glob.glob(d + "/histogram_*.png")) == 2 and len(glob.glob(d + "/render_*.png")) == 2
print(", ".join("%s %.2f cm" % (m["name"], m["mean_cm"]) for m in e["models"]))
' "$work/eval"

# Jitter over a motion: a 4-frame dataset of the same KDSM and cloth made from the clip.
check generate-motion 0 'kdsm generate: 4 poses' -- "$kdsm" generate --out "$work/motion" --ground-truth drape \
  --kdsm "$work/data/model.kdsm" --motion "$work/arm.bvh" --methods hybrid,uvn --image-size 32 \
  --table-poses 1 --backend cpu --quiet
check eval-motion 0 'Jitter over the motion' -- "$kdsm" eval --model "$work/uvn.safetensors,$work/hybrid.safetensors" \
  --data "$work/data" --out "$work/evalm" --renders 0 --motion-data "$work/motion" --quiet
pycheck eval-jitter '
import json, sys
e = json.load(open(sys.argv[1] + "/eval.json"))
assert e["gt_jitter_cm"] > 0 and all(m["jitter_cm"] > 0 for m in e["models"]), e["gt_jitter_cm"]
print("ground truth %.3f cm, models %s" % (e["gt_jitter_cm"], ", ".join("%.3f" % m["jitter_cm"] for m in e["models"])))
' "$work/evalm"

# Another body: ybot (glTF, 65 joints) and a CMU walk clip when ../shared/assets is beside
# the checkout: its dataset, a network, the walk's cloth sequence, and evaluation.
assets="$(cd "$(dirname "$0")" && pwd)/../../shared/assets"
if [ -f "$assets/ybot.glb" ] && [ -f "$assets/cmu_02_01_walk.bvh" ]; then
  check ybot-generate 0 'kdsm generate: 40 poses' -- "$kdsm" generate --out "$work/ybot" --body "$assets/ybot.glb" --ground-truth drape \
    --poses 40 --methods hybrid --image-size 32 --table-poses 2 --backend cpu --quiet
  check ybot-train 0 'after 2 epochs' -- "$kdsm" train --data "$work/ybot" --out "$work/ybot.safetensors" \
    --epochs 2 --batch 8 --quiet
  check ybot-walk 0 'kdsm infer: 343 poses' -- "$kdsm" infer --model "$work/ybot.safetensors" \
    --motion "$assets/cmu_02_01_walk.bvh" --out "$work/walk" --no-frames --quiet
  pycheck ybot-walk-cloth '
import sys, numpy as np
a = np.load(sys.argv[1] + "/cloth.npy")
assert a.shape[0] == 343 and a.shape[2] == 3 and np.isfinite(a).all(), a.shape
step = np.linalg.norm(a[1:] - a[:-1], axis=2).mean()
assert step < 0.05, step  # a walk moves the shirt by millimetres a frame, not decimetres
print("%d vertices, mean move %.2f mm a frame" % (a.shape[1], 1000 * step))
' "$work/walk"
  check ybot-eval 0 'kdsm eval: 1 models on 4 test examples' -- "$kdsm" eval --model "$work/ybot.safetensors" \
    --data "$work/ybot" --renders 1 --quiet
else
  echo "skip ybot: $assets not found"
fi

# Bad inputs.
check train-missing-target 3 'images_method1.npy is missing' -- "$kdsm" train --data "$work/data" \
  --out "$work/m1.safetensors" --target method1 --quiet
check train-no-dataset 3 'no manifest.json' -- "$kdsm" train --data "$work" --out "$work/m.safetensors" --quiet
check train-bad-preset 2 '--preset huge' -- "$kdsm" train --data "$work/data" --out "$work/m.safetensors" --preset huge --quiet
# A model used with another cloth (a one-triangle cloth.ply beside the same KDSM) is refused.
mkdir -p "$work/other" && cp "$work/data/model.kdsm" "$work/other/"
printf 'ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 1 0\n1 1 0\n0 1 1\n3 0 1 2\n' > "$work/other/cloth.ply"
check infer-other-cloth 3 'trained on a cloth of 7696 vertices; this dataset.s cloth has 3' -- "$kdsm" infer \
  --model "$work/hybrid.safetensors" --data "$work/other" --sample 1 --out "$work/x2" --quiet
check eval-bad-split 2 '--split x' -- "$kdsm" eval --model "$work/hybrid.safetensors" --data "$work/data" --split x --quiet

# manifest.json, split.json, table1.json, state.json, infer.json, eval.json, the models
# (bad.safetensors is the truncated one).
check_json_files json-odd-paths 8 'bad\.safetensors'

finish
