#!/usr/bin/env bash
# End-to-end checks of the kdsm command line: help, version, devices, `kdsm lbs` on both
# backends with its outputs loaded in numpy, bad arguments, and the no-device fallback.
# Everything runs under a folder named with a tab, a quote, a backslash, a newline and
# non-ASCII (odd_paths, e2e_lib.sh): at the end every JSON file written parses in Python.
# usage: e2e_cli.sh path/to/kdsm
set -u
kdsm=$1
odd_paths=1
. "$(dirname "$0")/e2e_lib.sh"

check version 0 '^kdsm [0-9]+\.[0-9]+' -- "$kdsm" --version
# Only kdsm-train links libtorch (`kdsm train` execs it): no other command loads it.
check no-libtorch 0 'kdsm links no libtorch' -- bash -c '! ldd "$1" | grep -q libtorch && echo "kdsm links no libtorch"' _ "$kdsm"
check help 0 'commands:' -- "$kdsm" --help
check no-command 2 'usage: kdsm' -- "$kdsm"
check devices-help 0 'usage: kdsm devices' -- "$kdsm" devices --help
check lbs-help 0 'usage: kdsm lbs' -- "$kdsm" lbs --help
check unknown-command 2 'usage error: cli: unknown command' -- "$kdsm" frobnicate
check unknown-option 2 'unknown argument --verts' -- "$kdsm" lbs --verts 10
check bad-integer 2 '--poses abc: expected an integer' -- "$kdsm" lbs --poses abc
check bad-backend 2 'expected cpu, vulkan or auto' -- "$kdsm" lbs --backend cuda
check devices 0 'llvmpipe|discrete|integrated' -- "$kdsm" devices
# kdsm lbs skins a real KDSM: the run's sample KDSM (e2e_lib.sh, sample_kdsm).
sk="$(sample_kdsm)"
check lbs-cpu 0 'G vertex·poses/s' -- "$kdsm" lbs --kdsm "$sk" --backend cpu --poses 8 \
  --repeat 2 --out "$work/cpu"
check lbs-vulkan 0 'max relative error .* ok' -- "$kdsm" lbs --kdsm "$sk" --backend vulkan \
  --poses 8 --repeat 2 --check --out "$work/vk"
check lbs-indices 0 '[0-9]+ vertices \(500 skinned\)' -- "$kdsm" lbs --kdsm "$sk" --backend vulkan \
  --poses 3 --indices 500 --check
check lbs-too-many-indices 2 '--indices 99999999: the KDSM has [0-9]+ vertices' -- "$kdsm" lbs \
  --kdsm "$sk" --indices 99999999
check lbs-bad-kdsm 5 'absent\.kdsm' -- "$kdsm" lbs --kdsm "$work/absent.kdsm"
check too-big 2 'needs more than half of this machine' -- "$kdsm" lbs --kdsm "$sk" --poses 9000000
check bad-device 2 'device 57 does not exist' -- "$kdsm" lbs --kdsm "$sk" --backend vulkan --device 57 \
  --poses 1

# No Vulkan driver at all: auto falls back with a one-line notice; vulkan fails clearly.
check no-device-auto 0 'no usable Vulkan device.*using the CPU backend' -- \
  env VK_DRIVER_FILES=/nonexistent/icd.json "$kdsm" lbs --kdsm "$sk" --poses 2 --repeat 1
check no-device-vulkan 6 'device error: vulkan: no Vulkan driver' -- \
  env VK_DRIVER_FILES=/nonexistent/icd.json "$kdsm" lbs --kdsm "$sk" --backend vulkan --poses 1

# Bodies: a real glTF character when ../shared/assets is beside the checkout, and
# malformed files, which must give one clear line and a non-zero exit.
check body-help 0 'usage: kdsm body' -- "$kdsm" body --help
# The scratch folder's name holds a newline, so a message naming a file spans two lines:
# the patterns match the part after it, the exit code the kind of error.
check body-missing 5 'absent\.glb: no such file' -- "$kdsm" body "$work/absent.glb"
printf 'glTF\x02\x00\x00\x00' > "$work/cut.glb"
check body-truncated 3 'cut\.glb: not a valid glTF' -- "$kdsm" body "$work/cut.glb"
check body-no-file 2 'takes one FILE' -- "$kdsm" body
ybot="$(cd "$(dirname "$0")" && pwd)/../../shared/assets/ybot.glb"
if [ -f "$ybot" ]; then
  check body-ybot 0 '65 joints, 35434 vertices.*' -- "$kdsm" body "$ybot" --out "$work/ybot" \
    --animation idle --frame 30
  check body-bad-frame 2 'idle has 61 frames' -- "$kdsm" body "$ybot" --animation idle --frame 99
else
  echo "skip body-ybot: $ybot not found"
fi

# KDSM builds: the sample (byte-identical to another build), the files a user opens, bad options.
check build-help 0 'usage: kdsm build' -- "$kdsm" build --help
check build-sample 0 'kdsm build: mannequin → [0-9]+ tets' -- "$kdsm" build --sample \
  --out "$work/kdsm1" --report-poses 3 --backend cpu
# Byte-identical to another process's build at the same settings: the run's sample KDSM
# (e2e_lib.sh, sample_kdsm), built without the report options.
check build-deterministic 0 '' -- cmp "$work/kdsm1/model.kdsm" "$(sample_kdsm)"
if "$kdsm" --version | grep -q tetgen; then
  check build-tetgen 0 'kdsm build: mannequin → [0-9]+ tets' -- "$kdsm" build --sample \
    --out "$work/tetgen" --mesher tetgen --tet-size 4
else
  check build-tetgen 4 'built without TetGen' -- "$kdsm" build --sample --out "$work/x" \
    --mesher tetgen
fi
check build-bad-spacing 2 '--spacing 0: expected centimetres' -- "$kdsm" build --sample \
  --out "$work/x" --spacing 0
check build-needs-input 2 'exactly one of --sample and --body' -- "$kdsm" build --out "$work/x"
check build-bad-region 3 'none of the region joints' -- "$kdsm" build --sample --out "$work/x" \
  --region Tail,Wing
walk="$(cd "$(dirname "$0")" && pwd)/../../shared/assets/cmu_02_01_walk.bvh"
if [ -f "$walk" ]; then
  check build-bvh-report 0 'mean [0-9.]+ inverted tets per pose' -- "$kdsm" build --sample \
    --out "$work/kdsm_walk" --tet-size 4 --report-bvh "$walk" --backend cpu
fi
if [ -f "$ybot" ]; then
  check build-ybot 0 'kdsm build: .*ybot.glb → [0-9]+ tets' -- "$kdsm" build --body "$ybot" \
    --out "$work/kdsm_ybot" --report-animation idle
fi

# The sample T-shirt.
check shirt-sample 0 'kdsm shirt: mannequin → [0-9]+ vertices .* 4 openings' -- "$kdsm" shirt \
  --sample --out "$work/shirt"
check shirt-bad-offset 2 '--offset 20: expected centimetres' -- "$kdsm" shirt --sample \
  --out "$work/x" --offset 20
check shirt-bad-ease 2 '--hem-ease -1: expected centimetres in \[0, 10\]' -- "$kdsm" shirt --sample \
  --out "$work/x" --hem-ease -1

# What a user loads: numpy sees the shapes, both backends agree, the PLYs are complete.
py=/usr/bin/python3
if "$py" -c 'import numpy' 2>/dev/null; then
  check numpy 0 'numpy ok' -- "$py" - "$work" <<'PY'
import sys, numpy as np
w = sys.argv[1]
a = np.load(f"{w}/cpu/positions.npy"); b = np.load(f"{w}/vk/positions.npy")
t = np.load(f"{w}/cpu/transforms.npy")
# The sample KDSM's tet vertices, as many as its VTU holds points.
import xml.etree.ElementTree as ET
nv = int(ET.parse(f"{w}/kdsm1/kdsm.vtu").getroot().find(".//Piece").get("NumberOfPoints"))
assert nv > 10000 and a.shape == (8, nv, 3) and a.dtype == np.float32, (nv, a.shape)
assert t.shape == (8, 20, 3, 4), t.shape
assert np.isfinite(a).all()
assert np.abs(a - b).max() < 1e-5, np.abs(a - b).max()
# Sampled poses move the points (not identity), within a 3 m box around the body.
assert np.abs(a[0] - a[1]).max() > 0.01 and np.abs(a).max() < 3
plys = {}
for name in ("rest.ply", "pose0.ply"):
    data = open(f"{w}/cpu/{name}", "rb").read()
    body = data[data.index(b"end_header\n") + 11:]
    assert len(body) == nv * 12, (name, len(body))
    plys[name] = np.frombuffer(body, "<f4").reshape(nv, 3)
assert (plys["pose0.ply"] == a[0]).all()
# The rest points are the KDSM's: a shell around the mannequin's upper body (the shirt's
# region, from the hips to the head), arms out in the T-pose (1.7 m from hand to hand).
r = plys["rest.ply"]
height, span = np.ptp(r[:, 1]), np.ptp(r[:, 0])
assert 0.8 < height < 1.8 and 1.5 < span < 2.0, (height, span)
import json, xml.etree.ElementTree as ET
report = json.load(open(f"{w}/kdsm1/build.json"))
assert 50000 <= report["counts"]["tets"] <= 600000, report["counts"]  # δ = 12 cm: ~458k
assert report["quality"]["inverted"] == 0 and report["quality"]["dihedral_deg"][0] > 29
vtu = ET.parse(f"{w}/kdsm1/kdsm.vtu").getroot()
piece = vtu.find("UnstructuredGrid/Piece")
assert int(piece.get("NumberOfCells")) == report["counts"]["tets"]
names = [a.get("Name") for a in piece.iter("DataArray")]
assert "dominant_joint" in names and "min_dihedral_deg" in names, names
node = open(f"{w}/kdsm1/kdsm.node").readline().split()
assert int(node[0]) == report["counts"]["vertices"], node
rows = open(f"{w}/kdsm1/pose_report.csv").read().split()
assert rows[0] == "pose,inverted_tets,fraction" and len(rows) == 4, rows
obj = open(f"{w}/shirt/tshirt.obj").read().split("\n")
nv = sum(1 for l in obj if l.startswith("v ")); nt = sum(1 for l in obj if l.startswith("vt "))
nf = sum(1 for l in obj if l.startswith("f "))
assert 3000 <= nv <= 10000 and nt == nv and nf > nv, (nv, nt, nf)
uv = np.array([[float(x) for x in l.split()[1:3]] for l in obj if l.startswith("vt ")])
assert (uv >= 0).all() and (uv <= 1).all(), (uv.min(), uv.max())
assert (uv[:, 0] < 0.5).sum() > nv / 3 and (uv[:, 0] > 0.5).sum() > nv / 3  # front and back
assert open(f"{w}/shirt/tshirt_pixels.png", "rb").read(8) == b"\x89PNG\r\n\x1a\n"
print("numpy ok")
PY
else
  echo "FAIL numpy: /usr/bin/python3 has no numpy (scripts/test.sh installs python3-numpy)"
  failures=$((failures + 1))
fi

# Cloth data import: a 3×3 grid rest mesh and 5 poses, of which 0 and 1 are good, 2 has
# a vertex too many, 3 a NaN and 4 no file.
if "$py" -c 'import numpy' 2>/dev/null; then
  check import-data 0 'data ok' -- "$py" - "$work/cloth" <<'PY'
import os, sys, numpy as np
d = sys.argv[1]; os.makedirs(f"{d}/gt")
v = np.array([[0.1 * x, 0.1 * y, 0.0] for y in range(3) for x in range(3)], np.float32)
f = [t for y in range(2) for x in range(2) for a in [3 * y + x] for t in ((a, a + 1, a + 4), (a, a + 4, a + 3))]
def obj(path, verts):
    with open(path, "w") as out:
        out.writelines(f"v {p[0]!r} {p[1]!r} {p[2]!r}\n" for p in verts.tolist())
        out.writelines(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in f)
obj(f"{d}/rest.obj", v)
obj(f"{d}/gt/frame_0000.obj", v + np.float32(0.01))
obj(f"{d}/gt/frame_0001.obj", v * np.float32(2))
obj(f"{d}/gt/frame_0002.obj", np.vstack([v, [[1, 1, 1]]]).astype(np.float32))
nan = v.copy(); nan[4, 1] = np.nan
obj(f"{d}/gt/frame_0003.obj", nan)
q = np.zeros((5, 3, 4), np.float32); q[..., 0] = 1
np.save(f"{d}/poses.npy", q)
print("data ok")
PY
  c="$work/cloth"
  check import-skip 0 'kept 2 of 5 poses, 3 skipped' -- "$kdsm" import --cloth "$c/rest.obj" \
    --gt "$c/gt" --poses "$c/poses.npy" --out "$c/out" --on-error skip
  check import-skip-problems 0 'frame_0002.obj: 10 vertices, the rest mesh has 9' -- "$kdsm" \
    import --cloth "$c/rest.obj" --gt "$c/gt" --poses "$c/poses.npy" --out "$c/out2" --on-error=skip
  check import-stop 3 'frame_0002\.obj: 10 vertices, the rest mesh has 9' -- \
    "$kdsm" import --cloth "$c/rest.obj" --gt "$c/gt" --poses "$c/poses.npy" --out "$c/x"
  check import-bad-on-error 2 '--on-error maybe: expected skip or stop' -- "$kdsm" import \
    --cloth "$c/rest.obj" --gt "$c/gt" --poses "$c/poses.npy" --out "$c/x" --on-error maybe
  check import-no-rest 5 'absent\.obj: no such file' -- "$kdsm" import \
    --cloth "$c/absent.obj" --gt "$c/gt" --poses "$c/poses.npy" --out "$c/x"
  check import-loads 0 'import ok' -- "$py" - "$c" <<'PY'
import sys, json, numpy as np
c = sys.argv[1]
gt = np.load(f"{c}/out/gt.npy"); poses = np.load(f"{c}/out/poses.npy")
assert gt.shape == (2, 9, 3) and gt.dtype == np.float32, (gt.shape, gt.dtype)
assert poses.tolist() == [0, 1] and poses.dtype == np.uint32, poses
v = np.array([[0.1 * x, 0.1 * y, 0.0] for y in range(3) for x in range(3)], np.float32)
assert (gt[0] == v + np.float32(0.01)).all() and (gt[1] == v * np.float32(2)).all()
report = json.load(open(f"{c}/out/import.json"))
assert report["counts"]["kept"] == 2 and report["counts"]["skipped"] == 3, report["counts"]
assert len(report["problems"]) == 3 and "pose 4: no file" in report["problems"][2], report
assert open(f"{c}/out/rest.ply", "rb").read(3) == b"ply"
print("import ok")
PY
fi

# The sample world with ground truth simulated for two poses (src/sim/ground_truth.h);
# numpy reads what it wrote, and the plausibility figures are where the docs say.
# Under the sanitizers (~10× slower) one pose of a coarser shirt: the same code, ~3× fewer
# vertices.
s="$work/sample"
gt_n=2 spacing=2
[ -n "${KDSM_SANITIZE:-}" ] && gt_n=1 spacing=3.5
# The limits one below the defaults: the simulation's options are read (and recorded).
check sample-gt 0 'ground truth: .* poses/s' -- "$kdsm" sample --poses $gt_n --gt \
  --previews 1 --seed 5 --shirt-spacing $spacing --max-body-piercing 34 --max-self-piercing 299 --out "$s"
check sample-no-out 2 'kdsm sample needs --out DIR' -- "$kdsm" sample --poses 3
check sample-bad-poses 2 '--poses 0' -- "$kdsm" sample --poses 0 --out "$s"
check sample-loads 0 'sample ok' -- "$py" - "$s" $gt_n <<'PY'
import sys, json, numpy as np
s, n = sys.argv[1], int(sys.argv[2])
names = open(f"{s}/joints.txt").read().split()
rot = np.load(f"{s}/rotations.npy"); inp = np.load(f"{s}/inputs.npy"); gt = np.load(f"{s}/gt.npy")
meta = json.load(open(f"{s}/sample.json"))
v = meta["shirt_vertices"]
assert rot.shape == (n, len(names), 4) and rot.dtype == np.float32, rot.shape
assert np.allclose(np.linalg.norm(rot, axis=2), 1, atol=1e-5)
assert inp.shape == (n, 90) and gt.shape == (n, v, 3) and gt.dtype == np.float32, (inp.shape, gt.shape)
R = inp.reshape(n, 10, 3, 3)  # rotations: orthonormal, det 1
assert np.allclose(R @ R.transpose(0, 1, 3, 2), np.eye(3), atol=1e-5)
rows = [l.split(",") for l in open(f"{s}/drape.csv").read().splitlines()]
assert len(rows) == n + 1 and rows[0][0] == "pose" and "gt_body_piercing" in rows[0] and rows[0][-1] == "rejected", rows[0]
col = {c: i for i, c in enumerate(rows[0])}
# A pose whose body crosses itself under the cloth is rejected unsimulated: a NaN row.
sim = np.array([int(r[col["gt_simulated"]]) == 1 for r in rows[1:]])
assert sim[0], "the seed's pose 0 is simulated (its settling strip is below)"
assert np.isfinite(gt[sim]).all() and np.isnan(gt[~sim]).all() and 0.5 < gt[sim][:, :, 1].mean() < 2.0  # metres, chest height
obj = [l for l in open(f"{s}/gt_0000.obj") if l.startswith("v ")]
assert len(obj) == v and np.allclose([float(x) for x in obj[0].split()[1:]], gt[0, 0], atol=1e-5)
for f in ["body.glb", "model.kdsm", "tshirt.obj", "gt_0000.png", "gt_0000_settle.png", "drape.csv"]:
    assert open(f"{s}/{f}", "rb").read(4), f
assert open(f"{s}/body.glb", "rb").read(4) == b"glTF"
for r in rows[1:]:
    simulated = int(r[col["gt_simulated"]]) == 1
    assert len(r) == len(rows[0]) and (int(r[col["gt_frames"]]) > 0) == simulated, r
    assert simulated, "no limit on the body's own crossings by default: every pose is simulated"
    assert int(r[col["gt_body_self_piercing"]]) >= 0, r
    assert (r[-1] != "") == (int(r[col["gt_body_piercing"]]) > 34 or int(r[col["gt_self_piercing"]]) > 299
                             or float(r[col["gt_strain_max"]]) > 1.0 or not simulated), r
assert meta["gt_max_body_piercing"] == 34 and meta["gt_max_self_piercing"] == 299 and meta["gt_self_collision"], meta
assert meta["gt_revision"] >= 3 and meta["gt_body_smoothing"] == 8 and not meta["gt_require_settled"], meta
assert meta["gt_settled"] <= n and len(meta["gt_rejected"]) == sum(r[-1] != "" for r in rows[1:]), meta
print("sample ok")
PY

# The three methods and Table 1 on two poses of the sample.
check methods 0 '^\| Hybrid \|' -- "$kdsm" methods --kdsm "$(sample_kdsm)" --poses 2 --ground-truth drape --quiet \
  --out "$work/methods"
check methods-table 0 'table ok' -- "$py" -c "
import json, sys
t = json.load(open(sys.argv[1] + '/table1.json'))
assert t['poses'] == 2, t
assert t['method1']['mean_error_cm'] < 1e-3, t['method1']
assert t['hybrid']['mean_error_cm'] < t['method2']['mean_error_cm'], t
assert open(sys.argv[1] + '/d_pose0.png', 'rb').read(4) == b'\\x89PNG'
print('table ok')" "$work/methods"
# Point-in-tet and Jacobi are bit-equal across backends: the same table on Vulkan.
check methods-vulkan 0 '^\| Hybrid \|' -- "$kdsm" methods --kdsm "$(sample_kdsm)" --backend vulkan --poses 2 --ground-truth drape --quiet \
  --out "$work/methods_vk"
check methods-same-table 0 '' -- cmp "$work/methods/table1.json" "$work/methods_vk/table1.json"
check methods-bad-threshold 2 '--threshold 0: expected a number in \(0, 100\)' -- "$kdsm" methods \
  --threshold 0 --out "$work/x"

# kdsm simulate: three frames of the CMU walk on a coarse shirt (the lead-in, then the clip
# frame by frame); numpy reads cloth.npy, the CSV has a row a frame, the PLYs are there.

m="$work/simulate"
if [ -f "$walk" ]; then
"$kdsm" shirt --sample --spacing 3.5 --out "$work/coarse" >/dev/null 2>&1
check simulate 0 'kdsm simulate: 3 frames of .* lead-in' -- "$kdsm" simulate --motion "$walk" --start 100 \
  --frames 3 --cloth "$work/coarse/tshirt.obj" --out "$m"
check simulate-loads 0 'simulate ok' -- "$py" - "$m" "$work/coarse/tshirt.obj" <<'PY'
import sys, json, numpy as np
m, obj = sys.argv[1], sys.argv[2]
v = sum(1 for l in open(obj) if l.startswith("v "))
c = np.load(f"{m}/cloth.npy")
assert c.shape == (3, v, 3) and c.dtype == np.float32 and np.isfinite(c).all(), c.shape
assert 0.5 < c[:, :, 1].mean() < 2.0  # metres, about chest height
rows = [l.split(",") for l in open(f"{m}/frames.csv").read().splitlines()]
assert len(rows) == 4 and rows[0][:3] == ["frame", "clip_frame", "time_s"], rows
assert [int(r[1]) for r in rows[1:]] == [100, 101, 102], rows
assert int(rows[1][3]) == 0 and all(int(r[3]) >= 8 for r in rows[2:]), rows  # 120 Hz: 8 substeps of 1/960 s
j = json.load(open(f"{m}/simulate.json"))
assert j["frames"] == 3 and j["start"] == 100 and j["lead_in"]["frames"] > 0, j
for k in range(100, 103):
    for part in ("cloth", "body"):
        assert open(f"{m}/frames/{part}_{k:04d}.ply", "rb").read(3) == b"ply", (part, k)
ply = open(f"{m}/frames/cloth_0102.ply", "rb").read()
assert f"element vertex {v}".encode() in ply, "the cloth PLY has the cloth's vertices"
assert open(f"{m}/preview.png", "rb").read(4) == b"\x89PNG"
print("simulate ok")
PY
# Real viewers read what kdsm writes: VTK's own readers (Debian's python3-vtk9, as
# ParaView uses them) open the KDSM's kdsm.vtu and the simulated frames/ PLY series.
check vtk-readers 0 'vtk ok' -- "$py" - "$work/kdsm1" "$m" <<'PY'
import json, sys, numpy as np
from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridReader
from vtkmodules.vtkIOPLY import vtkPLYReader
from vtkmodules.util.numpy_support import vtk_to_numpy
k, m = sys.argv[1], sys.argv[2]
counts = json.load(open(f"{k}/build.json"))["counts"]
r = vtkXMLUnstructuredGridReader(); r.SetFileName(f"{k}/kdsm.vtu"); r.Update()
g = r.GetOutput()
assert g.GetNumberOfPoints() == counts["vertices"] and g.GetNumberOfCells() == counts["tets"], (g.GetNumberOfPoints(), g.GetNumberOfCells(), counts)
types = vtk_to_numpy(g.GetCellTypesArray())
assert (types == 10).all(), set(types.tolist())  # VTK_TETRA
pd, cd = g.GetPointData(), g.GetCellData()
for name, data, n in (("dominant_joint", pd, counts["vertices"]), ("dominant_weight", pd, counts["vertices"]),
                      ("min_dihedral_deg", cd, counts["tets"]), ("volume_cm3", cd, counts["tets"])):
    a = data.GetArray(name)
    assert a is not None and a.GetNumberOfTuples() == n, (name, a)
w = vtk_to_numpy(pd.GetArray("dominant_weight")); vol = vtk_to_numpy(cd.GetArray("volume_cm3"))
assert (w > 0).all() and (w <= 1 + 1e-6).all() and (vol > 0).all(), (w.min(), w.max(), vol.min())
joints = vtk_to_numpy(pd.GetArray("dominant_joint"))
assert joints.min() >= 0 and joints.max() < counts["joints"], (joints.min(), joints.max())
cloth = np.load(f"{m}/cloth.npy")
for i, frame in enumerate(range(100, 103)):
    p = vtkPLYReader(); p.SetFileName(f"{m}/frames/cloth_{frame:04d}.ply"); p.Update()
    mesh = p.GetOutput()
    assert mesh.GetNumberOfPoints() == cloth.shape[1] and mesh.GetNumberOfPolys() > cloth.shape[1], (frame, mesh.GetNumberOfPoints())
    xyz = vtk_to_numpy(mesh.GetPoints().GetData())
    assert np.abs(xyz - cloth[i]).max() < 1e-6, (frame, np.abs(xyz - cloth[i]).max())
print("vtk ok: %d tets, %d frames" % (g.GetNumberOfCells(), 3))
PY
check simulate-both 2 'needs one of --motion' -- "$kdsm" simulate --motion "$walk" --poses "$s/rotations.npy" --out "$m"
check simulate-start 2 '--start 5000: .* has 343 frames' -- "$kdsm" simulate --motion "$walk" --start 5000 --out "$m"
fi
check simulate-no-motion 2 'needs one of --motion FILE.bvh, --poses FILE.npy' -- "$kdsm" simulate --out "$m"
check simulate-missing 5 'nothing.bvh' -- "$kdsm" simulate --motion "$work/nothing.bvh" --out "$m"

# build.json, import.json, sample.json, simulate.json, table1.json.
check_json_files json-odd-paths 5

finish
