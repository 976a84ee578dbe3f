#!/usr/bin/env bash
# The main job on the built-in sample: installs what is missing, builds Release into
# build/, and runs the most complete pipeline that exists today — the Vulkan device list,
# a batched LBS of a generated 100k-vertex KDSM stand-in in 64 poses on the CPU and on
# Vulkan (checked against the CPU), the KDSM build of the built-in mannequin with a pose
# report, its T-shirt, the sample world with simulated ground truth for 8 poses (PNG
# previews), and a 64-pose dataset simulated, trained on and evaluated, writing what it
# made to out/demo/. The simulation is most of the time: ~7 s a pose on each core here.
set -euo pipefail
cd "$(dirname "$0")/.."

scripts/install_deps.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DKDSM_BUILD_TESTS=OFF -DKDSM_BUILD_BENCH=ON
cmake --build build

kdsm=build/src/kdsm
echo
echo "== kdsm devices"
$kdsm devices || echo "(no Vulkan device: the CPU path still runs)"
echo
echo "== build the KDSM of the built-in mannequin, with a report of inverted tets in 8 poses"
$kdsm build --sample --out out/demo/kdsm --report-poses 8
echo
echo "== batched LBS of that KDSM in 64 sampled poses, CPU backend"
$kdsm lbs --kdsm out/demo/kdsm/model.kdsm --backend cpu --poses 64 --out out/demo
echo
echo "== the same on the Vulkan backend, checked against the CPU oracle"
if ! $kdsm lbs --kdsm out/demo/kdsm/model.kdsm --backend vulkan --poses 64 --check; then
  echo "(Vulkan run unavailable or failed; see the line above)"
fi
echo
echo "== the sample T-shirt on the mannequin"
$kdsm shirt --sample --out out/demo/shirt
echo
echo "== the sample world: body, KDSM, shirt, 8 random poses and their simulated ground truth"
$kdsm sample --gt --poses 8 --previews 4 --out out/demo/sample
walk="$(dirname "$0")/../../shared/assets/cmu_02_01_walk.bvh"
if [ -f "$walk" ]; then
  echo
  echo "== the shirt simulated through 60 frames (0.5 s) of a CMU walk"
  $kdsm simulate --motion "$walk" --frames 60 --every 5 --out out/demo/simulate
fi
echo
echo "== a small sample dataset: 64 poses, their simulated ground truth, d(θ) and pixel images"
rm -rf out/demo/dataset
$kdsm generate --poses 64 --methods hybrid,method1,method2,uvn --out out/demo/dataset
echo
echo "== the network: the hybrid and the body-surface baseline, 5 epochs each (small preset),"
echo "   an inference of 4 random poses, and Tables 2 and 3 on the test split"
rm -rf out/demo/net
mkdir -p out/demo/net
$kdsm train --data out/demo/dataset --out out/demo/net/hybrid.safetensors --epochs 5
$kdsm train --data out/demo/dataset --out out/demo/net/uvn.safetensors --target uvn --epochs 5 --quiet
$kdsm infer --model out/demo/net/hybrid.safetensors --sample 4 --out out/demo/net/infer
$kdsm eval --model out/demo/net/uvn.safetensors,out/demo/net/hybrid.safetensors --data out/demo/dataset \
  --out out/demo/net/eval --renders 2
echo
echo "Outputs in out/demo/: rest.ply and pose0.ply (open in ParaView), positions.npy (numpy);"
echo "out/demo/kdsm/: model.kdsm, kdsm.vtu (ParaView), body.ply, kdsm.node/.ele, build.json;"
echo "out/demo/shirt/tshirt.obj (with front|back pixel coordinates as texture coordinates);"
echo "out/demo/sample/: body.glb, tshirt.obj, rotations.npy, inputs.npy, gt.npy (numpy) and"
echo "the ground-truth previews gt_0000.png … gt_0003.png (front | left) and gt_0000_settle.png;"
echo "out/demo/simulate/ (with the CMU clip): frames/*.ply (ParaView), cloth.npy, frames.csv,"
echo "preview.png;"
echo "out/demo/dataset/: the dataset (inputs.npy, d_*.npy, images_*.npy, gt.npy, split.json,"
echo "manifest.json, previews/*.png); out/demo/net/: the models (safetensors), their loss"
echo "curves (*.loss.png), infer/cloth.npy and infer/frames/*.ply (ParaView), eval/eval.md,"
echo "eval/histogram_*.png and eval/render_*.png. The dataset's Table 1:"
cat out/demo/dataset/table1.md
