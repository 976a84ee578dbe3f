#!/usr/bin/env bash
# End-to-end checks of `kdsm generate` and `kdsm merge` (issue 7): a 64-pose sample
# dataset loaded in numpy with the documented shapes and dtypes, its hybrid statistics
# against `kdsm methods` on the same poses, determinism over thread counts, CPU against
# Vulkan, 4 shards merged against the unsharded run, a run killed by SIGKILL and resumed
# (with a chunk corrupted on disk in between), float16 images, and bad inputs.
# usage: e2e_generate.sh path/to/kdsm
# KDSM_E2E_POSES (default 64, a multiple of 16) sets the dataset's size: the sanitizer suite
# (scripts/test.sh --sanitize) runs the same checks on 16 poses, where each costs ~2 s.
set -u
kdsm=$1
. "$(dirname "$0")/e2e_lib.sh"
n=${KDSM_E2E_POSES:-64}
if [ $((n % 16)) != 0 ] || [ "$n" -lt 16 ]; then
  echo "e2e_generate: KDSM_E2E_POSES=$n: needs a multiple of 16" >&2
  exit 2
fi
kb=$((n / 8))  # the batch of the killed and interrupted runs: 8 chunks

same_arrays() {  # same_arrays NAME DIR_A DIR_B FILE... : byte-identical arrays
  local name=$1 a=$2 b=$3 f bad=""
  shift 3
  for f in "$@"; do cmp -s "$a/$f" "$b/$f" || bad="$bad $f"; done
  if [ -z "$bad" ]; then echo "ok   $name"; pass=$((pass + 1)); else echo "FAIL $name: differ:$bad"; failures=$((failures + 1)); fi
}

arrays="inputs.npy rotations.npy d_hybrid.npy d_method1.npy images_hybrid.npy images_method1.npy"

# The sample, n poses, draped here; Table 1's vertex errors on every pose.
check help 0 'usage: kdsm generate' -- "$kdsm" generate --help
check generate-$n 0 "kdsm generate: $n poses" -- "$kdsm" generate --out "$work/full" --kdsm "$(sample_kdsm)" --poses $n \
  --ground-truth drape \
  --methods hybrid,method1 --table-poses all --batch 16 --previews 2 --backend cpu --quiet
pycheck numpy-shapes '
import json, sys, numpy as np
d, n = sys.argv[1], int(sys.argv[2])
m = json.load(open(d + "/manifest.json"))
want = {"inputs.npy": ((n, 90), "float32"), "rotations.npy": ((n, 20, 4), "float32"),
        "d_hybrid.npy": ((n, 7696, 3), "float32"), "d_method1.npy": ((n, 7696, 3), "float32"),
        "images_hybrid.npy": ((n, 6, 128, 128), "float32"), "gt.npy": ((n, 7696, 3), "float32")}
for f, (shape, dtype) in want.items():
    a = np.load(d + "/" + f, mmap_mode="r")
    assert a.shape == shape and a.dtype == dtype, (f, a.shape, a.dtype)
    assert tuple(m["files"][f]["shape"]) == shape, f
    assert np.isfinite(a).all(), f + " has non-finite values"
mask = np.load(d + "/mask.npy")
img = np.load(d + "/images_hybrid.npy", mmap_mode="r")
assert (img[:, :3][:, :, mask[0] == 0] == 0).all() and mask.mean() > 0.2
split = json.load(open(d + "/split.json"))
rows = sorted(split["train"] + split["val"] + split["test"])
# 80 % train, 10 % validation (both rounded down), the rest test: 51/6/7 of 64.
assert rows == list(range(n)) and len(split["train"]) == n * 8 // 10 and len(split["val"]) == n // 10, split
assert m["failures"] == [] and m["table1"]["evaluated_poses"] == n
# The solves of the hybrid morph: at least one a pose, every one converged.
morph = m["table1"]["hybrid_morph"]
assert morph["solves"] >= n and morph["unconverged"] == 0 and morph["most_sweeps"] > 0, morph
# d is the hybrid displacement: rest + d lies in material space near the rest shirt.
d_h = np.load(d + "/d_hybrid.npy")
assert 0.001 < np.abs(d_h).mean() < 0.1, np.abs(d_h).mean()
import glob
assert len(glob.glob(d + "/previews/*.png")) == 4
assert not glob.glob(d + "/*.part") and not glob.glob(d + "/chunks")
print("6 arrays, split %d/%d/%d" % tuple(len(split[k]) for k in ("train", "val", "test")))
' "$work/full" $n

# The hybrid's statistics equal those of the methods stage run directly on the same poses.
check methods-$n 0 "kdsm methods: $n poses" -- "$kdsm" methods --kdsm "$work/full/model.kdsm" --ground-truth drape \
  --poses $n --out "$work/methods" --backend cpu --quiet
pycheck table-matches-methods '
import json, sys
g = json.load(open(sys.argv[1] + "/table1.json"))
m = json.load(open(sys.argv[2] + "/table1.json"))
for method in ("method1", "method2", "hybrid"):
    for key in ("max_error_cm", "mean_error_cm", "max_dd_cm", "mean_dd_cm", "vertices", "edges"):
        a, b = g[method][key], m[method][key]
        assert abs(a - b) <= 1e-9 * max(1.0, abs(b)), (method, key, a, b)
assert g["hybrid_states"] == m["hybrid_states"], (g["hybrid_states"], m["hybrid_states"])
assert g["hybrid_morph"] == m["hybrid_morph"], (g["hybrid_morph"], m["hybrid_morph"])
print("hybrid mean error %.4g cm, max |dd| %.4g cm in both" % (g["hybrid"]["mean_error_cm"], g["hybrid"]["max_dd_cm"]))
' "$work/full" "$work/methods"

# Coverage (issue 20): ground truth moved out of the KDSM is counted per pose in stats.csv
# (candidates_0, coverage) and named in manifest.json "coverage". Eight of the run's poses;
# in two the run found fully covered, 5 vertices and 1 vertex are carried 3 m away (the
# drape itself can leave a few vertices outside: those poses must keep their counts).
pycheck coverage-input '
import csv, json, numpy as np, sys
d, w = sys.argv[1], sys.argv[2]
base = {int(r["pose"]): int(r["candidates_0"]) for r in csv.DictReader(open(d + "/stats.csv")) if int(r["pose"]) < 8}
clean = [p for p in range(8) if base[p] == 0]
assert len(clean) >= 2, base
gt = np.load(d + "/gt.npy")[:8].copy()
gt[clean[0], [0, 100, 2000, 4000, 7000]] += 3.0
gt[clean[1], 123] -= 3.0
base[clean[0]], base[clean[1]] = 5, 1
np.save(w + "/gt_moved.npy", gt)
np.save(w + "/rot8.npy", np.load(d + "/rotations.npy")[:8])
json.dump(base, open(w + "/cover_want.json", "w"))
' "$work/full" "$work"
check coverage-generate 0 "coverage: [0-9] of 8 poses have cloth vertices in no KDSM tet" -- "$kdsm" generate \
  --out "$work/cover" --kdsm "$work/full/model.kdsm" --gt "$work/gt_moved.npy" --poses "$work/rot8.npy" \
  --methods method1 --batch 8 --backend cpu
pycheck coverage-named '
import csv, json, sys
d = sys.argv[1]
want = {int(p): n for p, n in json.load(open(sys.argv[2])).items()}
m = json.load(open(d + "/manifest.json"))["coverage"]
named = [{"pose": p, "vertices": n} for p, n in sorted(want.items()) if n > 0]
assert m["uncovered"] == named, (m, want)
total = sum(want.values())
assert m["poses"] == 8 and m["poses_with_uncovered"] == len(named) and m["uncovered_vertex_poses"] == total, m
assert abs(m["covered_fraction"] - (1 - total / (8 * 7696))) < 1e-9, m
rows = list(csv.DictReader(open(d + "/stats.csv")))
assert len(rows) == 8
for r in rows:
    n = want[int(r["pose"])]
    assert int(r["candidates_0"]) == n, r
    assert abs(float(r["coverage"]) - (1 - n / 7696)) < 1e-6, r
print("%d poses named, %d vertex-poses, %d rows agree" % (len(named), total, len(rows)))
' "$work/cover" "$work/cover_want.json"

# The KDSM's thickness from the ground truth (kdsm build --fit-gt): δ is the cloth's reach
# plus the margin, rounded up to 0.5 cm, and build.json says so; 16 of the run's poses,
# evenly spread. A coarse build keeps it quick; the reach itself is checked against brute
# force in tests/test_build.cpp.
check fit-build 0 "kdsm build: mannequin" -- "$kdsm" build --sample --out "$work/fit" --fit-gt "$work/full" \
  --fit-margin 2 --fit-poses 16 --spacing 2 --tet-size 4 --levels 2 --backend cpu
pycheck fit-thickness '
import json, math, sys
b = json.load(open(sys.argv[1] + "/build.json"))
f = b["fit"]
n = int(sys.argv[2])
assert f["poses"] == 16 and f["of"] == n and f["left_out"] == n - 16 and f["margin_cm"] == 2, f
assert 0.5 < f["reach_median_cm"] <= f["reach_p99_cm"] <= f["reach_max_cm"] < 20, f
want = math.ceil((f["reach_max_cm"] + 2) * 2 - 1e-7) / 2
assert abs(f["thickness_cm"] - want) < 1e-6 and abs(b["settings"]["thickness_cm"] - want) < 1e-6, (f, want)
print("reach %.2f cm, delta %.1f cm" % (f["reach_max_cm"], want))
' "$work/fit" $n
check fit-not-both 2 "--thickness or --fit-gt, not both" -- "$kdsm" build --sample --out "$work/fit2" \
  --fit-gt "$work/full" --thickness 10
check fit-missing 3 "gt.npy: missing" -- "$kdsm" build --sample --out "$work/fit2" --fit-gt "$work/previews_none"
pycheck fit-nan-input '
import numpy as np, os, sys
w = sys.argv[1]
os.makedirs(w + "/nanfit", exist_ok=True)
g = np.load(w + "/full/gt.npy")[:8].copy()
g[3, 10, 1] = np.nan
np.save(w + "/nanfit/gt.npy", g)
np.save(w + "/nanfit/rotations.npy", np.load(w + "/full/rotations.npy")[:8])
' "$work"
check fit-nan 3 "nanfit/gt.npy: pose 3 vertex 10 is not finite" -- "$kdsm" build --sample --out "$work/fit3" \
  --fit-gt "$work/nanfit"

# Determinism: the same inputs on one thread (GT and KDSM from the first run).
data="--kdsm $work/full/model.kdsm --gt $work/full/gt.npy --poses $work/full/rotations.npy"
check one-thread 0 "kdsm generate: $n poses" -- "$kdsm" generate --out "$work/again" $data \
  --methods hybrid,method1 --table-poses all --batch 16 --threads 1 --backend cpu --quiet
same_arrays threads-byte-identical "$work/full" "$work/again" $arrays

# CPU against Vulkan (lavapipe here): the kernels round alike (the KDSM's and the body's
# skinning, the point-in-tet query, Method 2's frames, the morph's sweeps), so every array is byte-identical,
# and so is every pose's count of tets, candidates, parents and hybrid states.
check vulkan 0 "kdsm generate: $n poses" -- "$kdsm" generate --out "$work/vk" $data \
  --methods hybrid,method1 --table-poses 8 --batch 16 --backend vulkan --quiet
same_arrays vulkan-byte-identical "$work/again" "$work/vk" $arrays split.json
pycheck vulkan-same-counts '
import csv, sys
def counts(d):
    rows = list(csv.DictReader(open(d + "/stats.csv")))
    names = list(rows[0])
    keep = names[names.index("inverted_tets"):names.index("hybrid_rounds") + 1]
    return [[r[k] for k in keep] for r in rows], keep
a, keep = counts(sys.argv[1]); b, _ = counts(sys.argv[2])
assert len(a) == len(b) and a == b, next((x, y) for x, y in zip(a, b) if x != y)
print(len(a), "poses,", len(keep), "columns equal")
' "$work/again" "$work/vk"
# Where each stage ran (manifest.json "stages"): under --backend vulkan the card's kernels
# — the KDSM's and the body's LBS, the point-in-tet refit + query + pruning, the morph's
# Jacobi — ran on Vulkan, moving bytes both ways; the host stages say cpu. The same run on
# the CPU backend lists the same stages, all on the CPU, with the same kernel runs.
pycheck vulkan-stages '
import json, sys
n = int(sys.argv[3])
def stages(d):
    return {r["stage"]: r for r in json.load(open(d + "/manifest.json"))["stages"]}
cpu, vk = stages(sys.argv[1]), stages(sys.argv[2])
frames = "Method 2 frames on the device (offsets, u^m)"
card = ("KDSM skinning (LBS)", "body skinning (LBS)", "Method 1 point-in-tet (refit, query, pruning)",
        frames, "Hybrid morph (Jacobi)", "Table 1 embedding (point-in-tet)")
for s in card:
    r = vk[s]
    assert r["backend"] == "vulkan" and r["submits"] > 0 and r["device_ms"] > 0, r
    assert (r["bytes_up_per_pose"] > 0) == (s != frames), r
    # The skinned KDSM and body stay on the device: nothing of their runs comes back.
    assert (r["bytes_down_per_pose"] == 0) == (s in ("KDSM skinning (LBS)", "body skinning (LBS)")), r
for s in card:
    if s == frames:
        continue
    assert cpu[s]["backend"] == "cpu" and cpu[s]["submits"] == 0 and cpu[s]["bytes_up_per_pose"] == 0, cpu[s]
for s in ("KDSM skinning (LBS)", "body skinning (LBS)", "Method 1 point-in-tet (refit, query, pruning)"):
    assert cpu[s]["runs"] == n, (s, cpu[s]["runs"])
# On the device a chunk (--batch 16) skins the KDSM and the body in one LBS run and one
# submit each, and queries its poses in one point-in-tet batch (a submit, one more to copy
# the lists back, another only when arrays grow) that reads the skinned KDSM on the device:
# only the ground truth goes up.
chunks = n // 16
m1, kdsm_lbs = vk["Method 1 point-in-tet (refit, query, pruning)"], vk["KDSM skinning (LBS)"]
assert kdsm_lbs["runs"] == chunks and kdsm_lbs["submits_per_chunk"] == 1, kdsm_lbs
assert m1["runs"] == chunks and m1["submits_per_chunk"] <= 3, m1  # and one to copy the lists back
# Only the corners the host stages read come back (one read a chunk for the parents, one
# for the guard, one per pose Table 1 evaluates): on the sample less than twice the ground
# truth that went up, where the whole skinned KDSM is 11 times it.
import csv
evaluated = sum(int(r["evaluated"]) for r in csv.DictReader(open(sys.argv[2] + "/stats.csv")))
corners = vk["KDSM corners read for the host stages (LBS gather)"]
assert corners["backend"] == "vulkan" and chunks <= corners["runs"] <= 2 * chunks + evaluated, (corners, evaluated)
assert corners["submits"] == corners["runs"], corners
assert 0 < corners["bytes_down_per_pose"] < 2 * m1["bytes_up_per_pose"], (corners, m1)
assert cpu["KDSM corners read for the host stages (LBS gather)"]["runs"] == 0
body = vk["body skinning (LBS)"]  # the body for the Method 2 frames: one run a chunk too
assert body["runs"] == chunks and body["submits_per_chunk"] == 1, body
# Method 2 frames on the device from the body where its LBS left it and the ground truth
# where the query sent it, one run and submit a chunk: nothing up, u^m down (these runs
# write no offsets: the size of the ground truth); on the CPU, none.
m2 = vk[frames]
assert m2["runs"] == chunks and m2["submits_per_chunk"] == 1, m2
assert m2["bytes_up_per_pose"] == 0 and 0 < m2["bytes_down_per_pose"] <= m1["bytes_up_per_pose"] < m2["bytes_down_per_pose"] + 64, (m2, m1)
assert vk["Method 2 frames"]["runs"] == 0 and cpu[frames]["runs"] == 0 and cpu["Method 2 frames"]["runs"] == n
# The morph: on the CPU one Jacobi run a pose and round; on the device one a device batch
# and round, every pose still going in it: fewer runs, and fewer submits a chunk than the
# per-pose solves would take on the device (at least two each: the sweeps, the read-back).
jv, jc = vk["Hybrid morph (Jacobi)"], cpu["Hybrid morph (Jacobi)"]
assert jv["runs"] < jc["runs"], (jv, jc)
assert jv["submits_per_chunk"] < 2 * jc["runs"] / chunks, (jv, jc)
for s in ("Method 1 choice", "Hybrid validation", "pixel images (rasteriser)"):
    assert vk[s]["backend"] == "cpu" and vk[s]["runs"] == n, vk[s]
print("; ".join("%s %.1f submits/chunk %.0f B up/pose" % (s, vk[s]["submits_per_chunk"], vk[s]["bytes_up_per_pose"]) for s in card))
' "$work/again" "$work/vk" $n

# Device batches smaller than the chunk (--device-batch 5 in chunks of 16: 5, 5, 5, 1),
# their host stages on 3 threads: the same arrays, the skinning one run a device batch.
check vulkan-device-batch 0 "kdsm generate: $n poses" -- "$kdsm" generate --out "$work/vk5" $data \
  --methods hybrid,method1 --table-poses 8 --batch 16 --device-batch 5 --threads 3 --backend vulkan --quiet
same_arrays vulkan-device-batches-byte-identical "$work/again" "$work/vk5" $arrays split.json
pycheck vulkan-device-batch-stages '
import json, sys
m = json.load(open(sys.argv[1] + "/manifest.json"))
n = int(sys.argv[2])
assert m["timings"]["device_batch"] == 5 and m["timings"]["threads"] == 3, m["timings"]
lbs = {r["stage"]: r for r in m["stages"]}["KDSM skinning (LBS)"]
assert lbs["runs"] == 4 * (n // 16), lbs
' "$work/vk5" $n

# Four shards merged equal the unsharded run.
for i in 0 1 2 3; do
  check shard-$i 0 "kdsm generate: $((n / 4)) poses" -- "$kdsm" generate --out "$work/shard$i" $data \
    --methods hybrid,method1 --table-poses all --batch 16 --shard $i/4 --backend cpu --quiet
done
check merge 0 "kdsm merge: 4 shards, $n poses" -- "$kdsm" merge --out "$work/merged" \
  "$work/shard2" "$work/shard0" "$work/shard3" "$work/shard1"
same_arrays shards-merged-byte-identical "$work/again" "$work/merged" $arrays
same_arrays merged-world "$work/again" "$work/merged" cloth.ply model.kdsm
pycheck merged-table '
import json, sys
a = json.load(open(sys.argv[1] + "/table1.json")); b = json.load(open(sys.argv[2] + "/table1.json"))
for method in ("method1", "method2", "hybrid"):
    for key in ("max_error_cm", "mean_error_cm", "max_dd_cm", "mean_dd_cm"):
        assert abs(a[method][key] - b[method][key]) <= 1e-9 * max(1.0, abs(b[method][key])), (method, key)
assert open(sys.argv[1] + "/split.json").read() == open(sys.argv[2] + "/split.json").read()
# The merge counts coverage again from its merged stats.csv: as the unsharded run, every pose.
ca = json.load(open(sys.argv[1] + "/manifest.json"))["coverage"]
cb = json.load(open(sys.argv[2] + "/manifest.json"))["coverage"]
assert ca == cb and cb["poses"] == int(sys.argv[3]), (ca, cb)
' "$work/again" "$work/merged" $n
check merge-gap 3 "poses $((n / 4))..$((n / 2)) are in no shard" -- "$kdsm" merge --out "$work/gap" "$work/shard0" \
  "$work/shard2" "$work/shard3"
check merge-mismatch 3 'settings differ' -- "$kdsm" merge --out "$work/mix" "$work/shard0" "$work/vk"

# Resume: SIGKILL mid-run, a finished chunk corrupted on disk, then --resume.
"$kdsm" generate --out "$work/killed" $data --methods hybrid,method1 --table-poses all --batch $kb \
  --threads 1 --backend cpu --quiet >/dev/null 2>&1 &
pid=$!
for _ in $(seq 600); do [ -f "$work/killed/chunks/chunk_000002.txt" ] && break; sleep 0.1; done
kill -9 $pid 2>/dev/null
wait $pid 2>/dev/null
pycheck killed-looks-unfinished '
import glob, os, sys
d, kb = sys.argv[1], int(sys.argv[2])
assert not os.path.exists(d + "/manifest.json") and not os.path.exists(d + "/d_hybrid.npy")
assert os.path.exists(d + "/d_hybrid.npy.part") and len(glob.glob(d + "/chunks/chunk_*.txt")) >= 3
# Corrupt chunk 1 (rows kb..2kb-1) of d_hybrid: one float flipped.
f = d + "/d_hybrid.npy.part"
with open(f, "r+b") as h:
    head = h.read(10); n = head[8] | head[9] << 8
    h.seek(10 + n + (kb * 7696 * 3 + 100) * 4); x = h.read(4); h.seek(-4, 1); h.write(bytes(b ^ 0xff for b in x))
print(len(glob.glob(d + "/chunks/chunk_*.txt")), "chunks done when killed")
' "$work/killed" $kb
check unfinished-needs-resume 2 'holds an unfinished run: pass --resume' -- "$kdsm" generate \
  --out "$work/killed" $data --methods hybrid,method1 --table-poses all --batch $kb --backend cpu --quiet
# Its progress counts the chunk kept from the killed run as done, and leaves it out of the
# rate: the first line, at chunk 0, shows no rate yet.
check resume 0 "^generate: $kb/$n \([0-9]+%\), 0\.00/s" -- "$kdsm" generate --out "$work/killed" $data \
  --methods hybrid,method1 --table-poses all --batch $kb --backend cpu --resume
same_arrays resumed-byte-identical "$work/again" "$work/killed" $arrays
pycheck corrupted-chunk-redone '
import json, sys
t = json.load(open(sys.argv[1] + "/manifest.json"))["timings"]
assert t["redone_chunks"] == 1 and t["resumed_poses"] >= 2 * int(sys.argv[2]), t
print("redone 1 chunk, kept %d poses" % t["resumed_poses"])
' "$work/killed" $kb
# SIGINT: the current chunk is finished, the run exits with 130, --resume completes it.
"$kdsm" generate --out "$work/sigint" $data --methods hybrid,method1 --table-poses all --batch $kb \
  --threads 1 --backend cpu --quiet >"$work/sigint.log" 2>&1 &
pid=$!
for _ in $(seq 600); do [ -f "$work/sigint/chunks/chunk_000000.txt" ] && break; sleep 0.1; done
kill -INT $pid
wait $pid
rc=$?
if [ "$rc" = 130 ] && grep -q 'interrupted after .* run again with --resume' "$work/sigint.log" &&
   [ ! -e "$work/sigint/manifest.json" ]; then
  echo "ok   sigint-stops-cleanly"; pass=$((pass + 1))
else
  echo "FAIL sigint-stops-cleanly: exit $rc"; tail -3 "$work/sigint.log"; failures=$((failures + 1))
fi
check sigint-resume 0 'resumed' -- "$kdsm" generate --out "$work/sigint" $data --methods hybrid,method1 \
  --table-poses all --batch $kb --backend cpu --resume --quiet
same_arrays sigint-resumed-byte-identical "$work/again" "$work/sigint" $arrays
check resume-other-settings 2 'other settings or inputs' -- bash -c "mkdir -p '$work/k2' && echo 'settings x' > '$work/k2/run.txt' && '$kdsm' generate --out '$work/k2' $data --resume --quiet"
check finished-dataset 2 'already holds a finished dataset' -- "$kdsm" generate --out "$work/full" \
  --poses $n --quiet

# Small inputs for the rest: the first 8 poses, their GT, a NaN pose, a wrong vertex count.
"$py" -c '
import sys, numpy as np
d = sys.argv[1]
r = np.load(d + "/full/rotations.npy")[:8].copy(); g = np.load(d + "/full/gt.npy")[:8]
np.save(d + "/r8.npy", r); np.save(d + "/g8.npy", g)
r[3, 5, 1] = np.nan; np.save(d + "/r8nan.npy", r)
np.save(d + "/g8short.npy", g[:, :-1]); np.save(d + "/g7.npy", g[:7])
' "$work"
small="--kdsm $work/full/model.kdsm --gt $work/g8.npy --poses $work/r8.npy --table-poses 2 --backend cpu --quiet"
check float32-8 0 '8 poses' -- "$kdsm" generate --out "$work/f32" $small
check float16-8 0 '8 poses' -- "$kdsm" generate --out "$work/f16" $small --dtype float16
pycheck float16-is-numpys-cast '
import sys, numpy as np
a = np.load(sys.argv[1] + "/images_hybrid.npy"); b = np.load(sys.argv[2] + "/images_hybrid.npy")
assert b.dtype == np.float16 and np.array_equal(a.astype(np.float16), b)
' "$work/f32" "$work/f16"
check nan-pose 0 '1 failed poses .* pose 3: .*r8nan.npy: pose 3 joint .* not finite' -- "$kdsm" generate \
  --out "$work/nan" --kdsm "$work/full/model.kdsm" --gt "$work/g8.npy" --poses "$work/r8nan.npy" \
  --table-poses 2 --backend cpu
pycheck nan-pose-manifest '
import json, sys, numpy as np
m = json.load(open(sys.argv[1] + "/manifest.json"))
assert [f["pose"] for f in m["failures"]] == [3] and "not finite" in m["failures"][0]["reason"], m["failures"]
d = np.load(sys.argv[1] + "/d_hybrid.npy")
assert np.isnan(d[3]).all() and np.isfinite(np.delete(d, 3, axis=0)).all()
s = __import__("json").load(open(sys.argv[1] + "/split.json"))
assert 3 not in s["train"] + s["val"] + s["test"]
' "$work/nan"
check nan-pose-stop 3 'input error: generate: pose 3: .*not finite' -- "$kdsm" generate --out "$work/nanstop" \
  --kdsm "$work/full/model.kdsm" --gt "$work/g8.npy" --poses "$work/r8nan.npy" --backend cpu \
  --on-error stop --quiet
check gt-vertex-count 3 'g8short.npy: ground truth of shape 8×7695×3; the cloth has 7696 vertices' -- \
  "$kdsm" generate --out "$work/short" --kdsm "$work/full/model.kdsm" --gt "$work/g8short.npy" \
  --poses "$work/r8.npy" --quiet
check gt-pose-count 3 'g7.npy: 7 poses of ground truth for 8 poses' -- "$kdsm" generate \
  --out "$work/seven" --kdsm "$work/full/model.kdsm" --gt "$work/g7.npy" --poses "$work/r8.npy" --quiet
check missing-gt 5 'cannot open .*absent.npy' -- "$kdsm" generate --out "$work/absent" \
  --kdsm "$work/full/model.kdsm" --gt "$work/absent.npy" --poses "$work/r8.npy" --quiet
check missing-kdsm 5 'absent.kdsm' -- "$kdsm" generate --out "$work/absent2" --kdsm "$work/absent.kdsm" --quiet
check bad-shard 2 '--shard 5/4: needs 0 ≤ I < N' -- "$kdsm" generate --out "$work/s" --shard 5/4 $small
check bad-shard-form 2 '--shard x: expected I/N' -- "$kdsm" generate --out "$work/s" --shard x $small
check bad-method 2 "unknown method 'method3'" -- "$kdsm" generate --out "$work/s" --methods hybrid,method3 $small
check bad-dtype 2 'float32 or float16' -- "$kdsm" generate --out "$work/s" --dtype int8 $small
# Poses from a BVH motion (3 frames raising the left arm), ground truth draped here.
printf 'HIERARCHY\nROOT Hips\n{\n OFFSET 0 90 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\n JOINT LeftArm\n {\n  OFFSET 20 50 0\n  CHANNELS 3 Zrotation Yrotation Xrotation\n  End Site\n  {\n   OFFSET 30 0 0\n  }\n }\n}\nMOTION\nFrames: 3\nFrame Time: 0.1\n0 0 0 0 0 0 0 0 0\n0 0 0 0 0 0 20 0 0\n0 0 0 0 0 0 40 0 0\n' > "$work/arm.bvh"
check motion 0 'kdsm generate: 3 poses' -- "$kdsm" generate --out "$work/motion" --kdsm "$work/full/model.kdsm" \
  --motion "$work/arm.bvh" --ground-truth drape --table-poses all --backend cpu --quiet
pycheck motion-poses '
import sys, numpy as np
r = np.load(sys.argv[1] + "/rotations.npy"); g = np.load(sys.argv[1] + "/gt.npy")
assert r.shape == (3, 20, 4) and g.shape == (3, 7696, 3) and np.isfinite(g).all()
moved = np.abs(r[2] - r[0]).max(axis=1)
assert (moved > 0.1).sum() >= 1 and np.abs(r[0] - [1, 0, 0, 0]).max() < 1e-6, moved
' "$work/motion"
check missing-motion 5 'absent.bvh' -- "$kdsm" generate --out "$work/m2" --kdsm "$work/full/model.kdsm" \
  --motion "$work/absent.bvh" --quiet
# The same clip with its arm named otherwise, and a name map onto the body's: the same poses.
sed 's/LeftArm/L_Arm/' "$work/arm.bvh" > "$work/arm_renamed.bvh"
printf '# bvh body\nL_Arm LeftArm\n' > "$work/arm.map"
check motion-name-map 0 'kdsm generate: 3 poses' -- "$kdsm" generate --out "$work/motion-map" \
  --kdsm "$work/full/model.kdsm" --motion "$work/arm_renamed.bvh" --name-map "$work/arm.map" \
  --ground-truth drape --table-poses 1 --backend cpu --quiet
pycheck motion-name-map-poses '
import sys, numpy as np
a = np.load(sys.argv[1] + "/motion/rotations.npy"); b = np.load(sys.argv[1] + "/motion-map/rotations.npy")
assert a.shape == b.shape and np.array_equal(a, b)
' "$work"
check name-map-alone 2 '--name-map goes with --motion' -- "$kdsm" generate --out "$work/m3" \
  --kdsm "$work/full/model.kdsm" --name-map "$work/arm.map" --quiet

# A user's cloth file and a folder of OBJ frames (pose 5's frame missing): the same arrays
# as from the sample shirt and gt.npy (OBJ keeps 9 digits: floats round-trip exactly).
"$kdsm" shirt --sample --out "$work/shirt" >/dev/null 2>&1
"$py" -c '
import sys, os, numpy as np
d = sys.argv[1]; g = np.load(d + "/g8.npy"); os.makedirs(d + "/frames")
faces = [l for l in open(d + "/shirt/tshirt.obj") if l.startswith("f ")]
faces = ["f " + " ".join(w.split("/")[0] for w in l.split()[1:]) + "\n" for l in faces]
for p in range(8):
    if p == 5: continue
    with open(d + "/frames/frame_%04d.obj" % p, "w") as f:
        f.writelines("v %.9g %.9g %.9g\n" % tuple(v) for v in g[p]); f.writelines(faces)
' "$work"
check gt-folder 0 '1 failed poses .* pose 5: .*no frame for pose 5' -- "$kdsm" generate --out "$work/folder" \
  --kdsm "$work/full/model.kdsm" --cloth "$work/shirt/tshirt.obj" --gt "$work/frames" --poses "$work/r8.npy" \
  --table-poses 2 --backend cpu
pycheck gt-folder-equals-npy '
import sys, numpy as np
a = np.load(sys.argv[1] + "/d_hybrid.npy"); b = np.load(sys.argv[2] + "/d_hybrid.npy")
keep = [p for p in range(8) if p != 5]
assert np.array_equal(a[keep], b[keep]) and np.isnan(a[5]).all()
' "$work/folder" "$work/f32"

# Another body: ybot (glTF, 65 joints) when ../shared/assets is beside the checkout: its
# KDSM is built, its T-shirt made, four poses simulated and generated.
ybot="$(cd "$(dirname "$0")" && pwd)/../../shared/assets/ybot.glb"
if [ -n "${KDSM_SANITIZE:-}" ]; then
  # Not under the sanitizers: the code is the mannequin's above, ybot's KDSM is built there
  # by e2e_cli.sh (build-ybot) and its shirt made by test_tshirt; the normal suite runs this.
  echo "skip ybot under the sanitizers (the normal suite runs it)"
elif [ -f "$ybot" ]; then
  check ybot 0 'kdsm generate: 4 poses' -- "$kdsm" generate --out "$work/ybot" --body "$ybot" --poses 4 \
    --table-poses all --backend cpu --quiet
  pycheck ybot-dataset '
import json, sys, numpy as np
d = sys.argv[1]; m = json.load(open(d + "/manifest.json"))
r = np.load(d + "/rotations.npy"); dh = np.load(d + "/d_hybrid.npy")
assert r.shape == (4, 65, 4) and dh.shape[0] == 4 and dh.shape[2] == 3
# Simulated on ybot: a pose is either rejected (named, no d) or kept (finite d); some are kept.
rejected = [f["pose"] for f in m["failures"] if "implausible ground truth: " in f["reason"]]
assert len(rejected) == len(m["failures"]) == m["rejected"] and len(rejected) < 4, m["failures"]
kept = [p for p in range(4) if p not in rejected]
assert np.isfinite(dh[kept]).all() and np.isnan(dh[rejected]).all()
assert m["table1"]["evaluated_poses"] == len(kept), m["table1"]
assert m["table1"]["hybrid"]["mean_error_cm"] < 0.2 * m["table1"]["method2"]["mean_error_cm"]
print("%d cloth vertices, %d of 4 poses kept, hybrid %.3g cm vs method 2 %.3g cm" % (dh.shape[1], len(kept), m["table1"]["hybrid"]["mean_error_cm"], m["table1"]["method2"]["mean_error_cm"]))
' "$work/ybot"
else
  echo "skip ybot: $ybot not found"
fi

# Ground truth simulated here (issue 18; the runs above use the drape to test the dataset's
# plumbing fast): the plausibility figures in stats.csv and the manifest, each pose beyond
# the limits (0 here, so that most are) rejected and out of the split, the others kept, the
# cloth of every pose in gt.npy; and
# the simulator does not read the KDSM: a thicker, coarser KDSM gives byte-identical gt.npy.
# Under the sanitizers (~10× slower) one pose of a coarser shirt, simulated once: the same
# code, a quarter of the simulations, ~3× fewer vertices.
sim_n=2 sim_cloth=() sim_v=7696
if [ -n "${KDSM_SANITIZE:-}" ]; then
  sim_n=1
  "$kdsm" shirt --sample --spacing 3.5 --out "$work/coarse" >/dev/null 2>&1
  sim_cloth=(--cloth "$work/coarse/tshirt.obj")
  sim_v=$(grep -c '^v ' "$work/coarse/tshirt.obj")
fi
"$py" -c 'import sys, numpy as np; np.save(sys.argv[2], np.load(sys.argv[1])[[3, 9][:int(sys.argv[3])]])' \
  "$work/full/rotations.npy" "$work/r_sim.npy" $sim_n
# Not quiet: the progress counts each pose the simulator finishes, not only each chunk (one
# chunk here), so a long chunk is not silent.
check simulated 0 "^generate: 1/$sim_n \\(" -- "$kdsm" generate --out "$work/sim" --kdsm "$work/full/model.kdsm" \
  "${sim_cloth[@]}" --poses "$work/r_sim.npy" --max-body-piercing 0 --max-self-piercing 0 --table-poses all --backend cpu
# The same bytes from another KDSM: a property of the bytes, not of memory, so only in the
# normal suite (under the sanitizers it would simulate the same pose again, ~70 s).
if [ -z "${KDSM_SANITIZE:-}" ]; then
  check build-thicker 0 'tets' -- "$kdsm" build --sample --thickness 9 --tet-size 3 --out "$work/thick"
  check simulated-other-kdsm 0 "kdsm generate: $sim_n poses" -- "$kdsm" generate --out "$work/sim2" \
    --kdsm "$work/thick/model.kdsm" "${sim_cloth[@]}" --poses "$work/r_sim.npy" --max-body-piercing 0 \
    --max-self-piercing 0 --table-poses all --backend cpu --quiet
  check gt-independent-of-kdsm 0 '' -- cmp "$work/sim/gt.npy" "$work/sim2/gt.npy"
  check kdsms-differ 1 '' -- cmp -s "$work/full/model.kdsm" "$work/thick/model.kdsm"
fi
pycheck simulated-dataset '
import csv, json, sys, numpy as np
d, n, nv = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
m = json.load(open(d + "/manifest.json")); split = json.load(open(d + "/split.json"))
rows = list(csv.DictReader(open(d + "/stats.csv")))
assert len(rows) == n and "simulated here" in m["inputs"]["gt"], m["inputs"]
for c in ("gt_frames", "gt_settled", "gt_body_piercing", "gt_self_piercing", "gt_strain_p99", "error"):
    assert c in rows[0], c
kept = sorted(split["train"] + split["val"] + split["test"])
rejected = [int(r["pose"]) for r in rows if "implausible ground truth: " in r["error"]]
# No limit on the body crossing itself by default (--max-body-self-piercing): all simulated.
unsimulated = [int(r["pose"]) for r in rows if r["gt_simulated"] == "0"]
assert unsimulated == [], unsimulated
for r in rows:
    p, over = int(r["pose"]), int(r["gt_body_piercing"]) > 0 or int(r["gt_self_piercing"]) > 0
    assert int(r["gt_frames"]) > int(r["gt_drive_frames"]) > 0 and int(r["gt_body_self_piercing"]) >= 0, r
    assert over == (p in rejected) and over != (p in kept), r
    if over: assert "pierce the" in r["error"] and "(limit 0)" in r["error"], r["error"]
assert m["rejected"] == len(rejected) and len(m["failures"]) == len(rejected), m
gt = np.load(d + "/gt.npy"); dh = np.load(d + "/d_hybrid.npy")
# Every pose has its cloth in gt.npy, rejected or not (to look at); a rejected pose has no d.
assert gt.shape == (n, nv, 3) and np.isfinite(gt).all() and 0.5 < gt[:, :, 1].mean() < 2
assert np.isnan(dh[rejected]).all() and np.isfinite(dh[kept]).all()
print("%d of %d poses rejected: %s" % (len(rejected), n, [r["error"][-60:] for r in rows if r["error"]]))
' "$work/sim" $sim_n $sim_v

for f in "$work"/{short,seven,absent,nanstop}; do
  [ -e "$f/manifest.json" ] && { echo "FAIL $f has a manifest after a failed run"; failures=$((failures + 1)); }
done

finish
