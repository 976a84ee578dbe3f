"""Writes the bad inputs of tests/e2e_bad_input.sh into a folder (argv[1]).

Each file is wrong in one way only; the catalogue says which and what kdsm must answer.
Uses numpy (Debian's python3-numpy) for the .npy files; everything else is written by hand.
"""
import json
import math
import os
import struct
import sys

import numpy as np

out = sys.argv[1]
os.makedirs(out, exist_ok=True)


def path(name):
    return os.path.join(out, name)


# ---- glTF: a two-joint skinned quad, then spoiled -------------------------------------

def glb(name, positions, extra_attributes=None, skin=True, position_count=None):
    """A binary glTF: one mesh (a quad), optionally skinned by two joints."""
    blob = bytearray()
    views, accessors = [], []

    def add(data, component, kind, count):
        while len(blob) % 4:
            blob.append(0)
        views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": len(data)})
        blob.extend(data)
        accessors.append({"bufferView": len(views) - 1, "componentType": component,
                          "type": kind, "count": count})
        return len(accessors) - 1

    n = len(positions) // 3
    attributes = {"POSITION": add(struct.pack(f"<{len(positions)}f", *positions), 5126, "VEC3",
                                  position_count or n)}
    indices = add(struct.pack("<6H", 0, 1, 2, 0, 2, 3), 5123, "SCALAR", 6)
    nodes = [{"name": "body", "mesh": 0}]
    if skin:
        attributes["JOINTS_0"] = add(struct.pack(f"<{4 * n}B", *([0, 1, 0, 0] * n)), 5121, "VEC4", n)
        attributes["WEIGHTS_0"] = add(struct.pack(f"<{4 * n}f", *([0.5, 0.5, 0, 0] * n)), 5126, "VEC4", n)
        for key in extra_attributes or []:
            kind = 5121 if key.startswith("JOINTS") else 5126
            fmt = "B" if kind == 5121 else "f"
            attributes[key] = add(struct.pack(f"<{4 * n}{fmt}", *([0] * 4 * n)), kind, "VEC4", n)
        nodes = [{"name": "body", "mesh": 0, "skin": 0},
                 {"name": "Hips", "children": [2], "translation": [0, 1, 0]},
                 {"name": "Spine", "translation": [0, 0.2, 0]}]
    doc = {"asset": {"version": "2.0"}, "scene": 0,
           "scenes": [{"nodes": [0, 1] if skin else [0]}], "nodes": nodes,
           "meshes": [{"primitives": [{"attributes": attributes, "indices": indices}]}],
           "buffers": [{"byteLength": len(blob)}], "bufferViews": views, "accessors": accessors}
    if skin:
        doc["skins"] = [{"joints": [1, 2]}]
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    while len(blob) % 4:
        blob.append(0)
    body = struct.pack("<II", len(text), 0x4E4F534A) + text + struct.pack("<II", len(blob), 0x004E4942) + blob
    with open(path(name), "wb") as f:
        f.write(struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body)


quad = [0, 1, 0, 0.2, 1, 0, 0.2, 1.2, 0, 0, 1.2, 0]
glb("valid.glb", quad)
glb("noskin.glb", quad, skin=False)
glb("joints2.glb", quad, extra_attributes=["JOINTS_1", "WEIGHTS_1", "JOINTS_2", "WEIGHTS_2"])
glb("nan.glb", [math.nan] + quad[1:])
glb("inf.glb", quad[:4] + [math.inf] + quad[5:])
glb("huge_accessor.glb", quad, position_count=10**12)
with open(path("valid.glb"), "rb") as f:
    whole = f.read()
with open(path("truncated.glb"), "wb") as f:
    f.write(whole[: len(whole) * 2 // 3])

# ---- BVH: two joints, then spoiled ----------------------------------------------------

hierarchy = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT Spine
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Yrotation Xrotation
    End Site
    {
      OFFSET 0 10 0
    }
  }
}
"""
frame = "0 90 0 0 0 0 5 0 0"


def bvh(name, header, frames, claimed=None, rows=None):
    rows = rows if rows is not None else [frame] * frames
    with open(path(name), "w") as f:
        f.write(header + f"MOTION\nFrames: {claimed or frames}\nFrame Time: 0.033333\n" + "\n".join(rows) + "\n")


bvh("valid.bvh", hierarchy, 4)
bvh("billion_frames.bvh", hierarchy, 4, claimed=10**9)
bvh("unknown_channel.bvh", hierarchy.replace("Zrotation Yrotation Xrotation\n    End", "Zrotation Yrotation Wrotation\n    End"), 4)
bvh("wide_frame.bvh", hierarchy, 4, rows=[frame, frame + " 0", frame, frame])

# ---- Cloth meshes (OBJ) ---------------------------------------------------------------

def obj(name, vertices, faces):
    with open(path(name), "w") as f:
        for v in vertices:
            f.write("v %r %r %r\n" % tuple(v))
        for t in faces:
            f.write("f %d %d %d\n" % tuple(i + 1 for i in t))


grid = [(x * 0.05, 1.2 + y * 0.05, 0.15) for y in range(3) for x in range(3)]
tris = []
for y in range(2):
    for x in range(2):
        a = 3 * y + x
        tris += [(a, a + 1, a + 4), (a, a + 4, a + 3)]
obj("cloth.obj", grid, tris)
obj("zero_area.obj", grid + [(0.0, 0.0, 0.0)] * 0, tris + [(0, 1, 2)])        # 0, 1, 2 are collinear
obj("non_manifold.obj", grid + [(0.05, 1.25, 0.3)], tris + [(0, 4, 9)])       # edge 0–4 in 3 triangles
obj("flipped.obj", grid, [tris[0], (0, 3, 4)] + tris[2:])                   # triangle 1 faces the other way
obj("nan_vertex.obj", [(math.nan, 1.2, 0.15)] + grid[1:], tris)
obj("index_out_of_range.obj", grid, tris + [(0, 1, 40)])
obj("far_away.obj", [(x + 10.0, y, z) for x, y, z in grid], tris)
os.makedirs(path("gt_frames"), exist_ok=True)
obj("gt_frames/frame_0000.obj", grid, tris)
obj("gt_frames/frame_0002.obj", grid, tris)                                    # pose 1 has no file
os.makedirs(path("gt_wrong_count"), exist_ok=True)
obj("gt_wrong_count/frame_0000.obj", grid + [(0, 0, 0)], tris)

# ---- Poses (.npy) ---------------------------------------------------------------------

joints = int(sys.argv[2]) if len(sys.argv) > 2 else 1
identity = np.zeros((3, joints, 4), np.float32)
identity[..., 0] = 1
np.save(path("poses3.npy"), identity)
bad = identity.copy()
bad[1, 0, 2] = np.nan
np.save(path("poses_nan.npy"), bad)
np.save(path("poses_wrong_shape.npy"), identity[..., :3].copy())
with open(path("poses3.npy"), "rb") as f:
    whole = f.read()
with open(path("poses_truncated.npy"), "wb") as f:
    f.write(whole[:-10])
np.save(path("poses_wrong_joints.npy"), np.tile(identity[:, :1], (1, joints + 3, 1)))

# ---- Files of kdsm's own formats, spoiled ---------------------------------------------

with open(path("empty.kdsm"), "wb"):
    pass
with open(path("not_a_model.safetensors"), "wb") as f:
    f.write(os.urandom(4096))
with open(path("model_header_past_end.safetensors"), "wb") as f:
    f.write(struct.pack("<Q", 1 << 40) + b'{"__metadata__":{}}')
os.makedirs(path("shard_bad_manifest"), exist_ok=True)
with open(path("shard_bad_manifest/manifest.json"), "w") as f:
    f.write('{"format": "kdsm-dataset", "poses": ')                            # cut short
with open(path("a_file"), "w") as f:
    f.write("not a folder\n")

# A model whose header's architecture (one 16-channel layer to 8×8) needs a 90×16×4×4 first
# kernel; the file holds a 90×3×4×4 one.
spec = {"inputs": 90, "resolution": 8, "out_channels": 6, "widths": [16], "kernel": 4, "bn_eps": 1e-5}
size = 90 * 3 * 4 * 4 * 4
header = json.dumps({"__metadata__": {"format": "kdsm-net-1", "spec": json.dumps(spec)},
                     "layers.0.conv.weight": {"dtype": "F32", "shape": [90, 3, 4, 4],
                                              "data_offsets": [0, size]}}).encode()
with open(path("arch_mismatch.safetensors"), "wb") as f:
    f.write(struct.pack("<Q", len(header)) + header + bytes(size))

# Models whose architecture names a first-layer size or a final kernel kdsm does not build
# (the Jin-style preset's `start` 8 and `final_kernel` 3 are the others than the defaults).
for name, extra in (("bad_start", {"start": 6}), ("bad_final_kernel", {"final_kernel": 4})):
    header = json.dumps({"__metadata__": {"format": "kdsm-net-1", "spec": json.dumps(dict(spec, **extra))}}).encode()
    with open(path(name + ".safetensors"), "wb") as f:
        f.write(struct.pack("<Q", len(header)) + header)
