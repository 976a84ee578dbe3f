#!/usr/bin/env bash
# Faults (issue 9): a full disk during `kdsm generate` (a small tmpfs where this runs as
# root and may mount, else a file-size limit) ends with exit 5 naming the file, and
# --resume completes the run to the same bytes as an undisturbed one; a forced Vulkan
# failure (KDSM_VK_FAULT) under --backend auto is reported and the run finishes on the
# CPU, under --backend vulkan it ends with exit 6 and --resume completes it; a run whose
# output is far beyond what its address-space limit leaves free succeeds (bounded memory). SIGINT and SIGKILL:
# tests/e2e_generate.sh.
# Usage: e2e_faults.sh KDSM_BINARY
set -u
here="$(cd "$(dirname "$0")" && pwd)"
source "$here/e2e_lib.sh"
kdsm=$1

m=$(sample_kdsm)
gen() { local out=$1; shift; "$kdsm" generate --kdsm "$m" --ground-truth drape --previews 0 --quiet --out "$out" "$@"; }
same_arrays() {  # same_arrays A B: the finished datasets' arrays byte for byte
  for f in d_hybrid.npy gt.npy images_hybrid.npy inputs.npy rotations.npy; do
    cmp "$1/$f" "$2/$f" || return 1
  done
}

# --- a full disk mid-run, then --resume ---
# The disk (or the file-size limit) holds the model the run copies in (~20 MB) and fills
# on the arrays: the images (12 × 6 × 384² floats, 42 MB) do not fit.
small="--poses 12 --batch 2 --image-size 384 --backend cpu"
check reference 0 '12 poses' -- gen "$work/ref" $small
full=$work/full
mkdir -p "$full"
kb=$(( $(stat -c %s "$m") / 1024 ))
if mount -t tmpfs -o size=$((kb + 12000))k tmpfs "$full" 2>/dev/null; then
  trap 'umount "$full" 2>/dev/null; rm -rf "$work"' EXIT
  check disk-full 5 'io error: .*full/d/[a-z_]+\.npy\.part: No space left on device' -- gen "$full/d" $small
  mount -o remount,size=$((kb + 96000))k "$full"
  how="tmpfs of the model + 12 MB, remounted at the model + 96 MB"
else  # no mount here: a file-size limit, which the run reports like a full disk
  check disk-full 5 'io error: .*full/d/[a-z_]+\.npy\.part: File too large' -- \
    bash -c 'ulimit -f '$((kb + 2000))'; exec "$@"' _ "$kdsm" generate --kdsm "$m" --ground-truth drape --previews 0 --quiet --out "$full/d" $small
  how="ulimit -f of the model + 2 MB"
fi
echo "     (disk full by $how)"
[ ! -e "$full/d/manifest.json" ] && [ ! -e "$full/d/d_hybrid.npy" ] && { echo "ok   disk-full-left-no-dataset"; pass=$((pass + 1)); } ||
  { echo "FAIL disk-full-left-no-dataset"; failures=$((failures + 1)); }
check disk-full-resume 0 '12 poses' -- gen "$full/d" $small --resume
check disk-full-same-bytes 0 '' -- same_arrays "$work/ref" "$full/d"

# --- Vulkan failures ---
# --backend auto with --device 0: the device is used even when it is lavapipe. Setting up
# takes 3 submits (the KDSM's rig, the tet mesh, the body's rig); the 8th is a pose's.
check vk-fault-auto-continues 0 'Vulkan device failed at pose [0-9]+ .*injected by KDSM_VK_FAULT.*going on with the CPU backend' -- \
  env KDSM_VK_FAULT=submit:8 "$kdsm" generate --kdsm "$m" --ground-truth drape --previews 0 --out "$work/vk_auto" \
  --poses 6 --batch 2 --backend auto --device 0
pycheck vk-fault-auto-manifest "
import json, sys, numpy as np
m = json.load(open(sys.argv[1] + '/manifest.json'))
assert m['timings']['device_fallbacks'] == 1 and m['backend'].startswith('cpu (after a Vulkan failure'), m['backend']
assert m['failures'] == [], m['failures']
d = np.load(sys.argv[1] + '/d_hybrid.npy')
assert np.isfinite(d).all(), 'rows not finite'
" "$work/vk_auto"
check vk-fault-auto-setup 0 'Vulkan device failed while setting up .*injected by KDSM_VK_FAULT.*going on with the CPU backend' -- \
  env KDSM_VK_FAULT=submit:2 "$kdsm" generate --kdsm "$m" --ground-truth drape --previews 0 --out "$work/vk_setup" \
  --poses 6 --batch 2 --backend auto --device 0
pycheck vk-fault-auto-setup-manifest "
import json, sys
m = json.load(open(sys.argv[1] + '/manifest.json'))
assert m['timings']['device_fallbacks'] == 1 and m['backend'].startswith('cpu (after a Vulkan failure'), m['backend']
assert m['failures'] == [], m['failures']
" "$work/vk_setup"
check vk-fault-alloc-vulkan-exits-6 6 'device error: vulkan: vkAllocateMemory of [0-9]+ bytes failed: VK_ERROR_OUT_OF_DEVICE_MEMORY \(injected by KDSM_VK_FAULT\)' -- \
  env KDSM_VK_FAULT=alloc:4 "$kdsm" generate --kdsm "$m" --ground-truth drape --previews 0 --quiet --out "$work/vk_only" \
  --poses 6 --batch 2 --backend vulkan
check vk-fault-submit-vulkan-exits-6 6 'vkQueueSubmit failed: VK_ERROR_DEVICE_LOST .*injected' -- \
  env KDSM_VK_FAULT=submit:2 "$kdsm" generate --kdsm "$m" --ground-truth drape --previews 0 --quiet --out "$work/vk_only2" \
  --poses 6 --batch 2 --backend vulkan
check vk-fault-resume 0 '6 poses' -- "$kdsm" generate --kdsm "$m" --ground-truth drape --previews 0 --quiet --out "$work/vk_only2" \
  --poses 6 --batch 2 --backend vulkan --resume

# --- bounded memory: 80 poses of 512² images (6.3 MB a pose, ~500 MB of images) under a
# 1.2 GB address-space limit; the process alone maps ~1 GB (libraries, threads, the KDSM),
# so the arrays cannot all be in memory at once (measured: 1.1 GB is enough for any count).
if [ -n "${KDSM_SANITIZE:-}" ]; then
  echo "skip bounded-memory: AddressSanitizer's shadow memory exceeds any address-space limit (the normal suite runs it)"
else
  check bounded-memory 0 '80 poses' -- bash -c 'ulimit -v 1200000; exec "$@"' _ "$kdsm" generate --kdsm "$m" --ground-truth drape \
    --previews 0 --quiet --out "$work/big" --poses 80 --batch 4 --image-size 512 --backend cpu
  pycheck bounded-memory-output "
import os, sys
size = os.path.getsize(sys.argv[1] + '/images_hybrid.npy')
assert size > 500e6, size
print(f'{size / 1e6:.0f} MB of images under a 1 200 MB address-space limit')
" "$work/big"

fi

finish
