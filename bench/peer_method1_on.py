#!/usr/bin/python3
"""The NumPy/SciPy peer's Method 1 (../shared/tools/peer_method1.py, imported unchanged) on
points and a KDSM that bench_pipeline wrote, so that kdsm and the peer answer the same
queries in one run. Times the peer's method1() per pose, as the peer's own main() does
(skinning left out: the deformed vertices are given), REPEAT times each as kdsm's side is
timed, and prints one JSON line (the median over every run):
{"seconds": [...], "median": s, "points": P, "tets": T, "defined": [...]}.

Usage: peer_method1_on.py PEER_SCRIPT DIR EPSILON [REPEAT, default 3]
DIR holds rest.npy (V×3), tets.npy (T×4, uint32), and per pose k deformed_k.npy (V×3)
and points_k.npy (P×3)."""
import importlib.util, json, os, sys, time
import numpy as np


def main():
    peer_path, folder, eps = sys.argv[1], sys.argv[2], float(sys.argv[3])
    repeat = int(sys.argv[4]) if len(sys.argv) > 4 else 3
    spec = importlib.util.spec_from_file_location("peer_method1", peer_path)
    peer = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(peer)
    rest = np.load(os.path.join(folder, "rest.npy")).astype(np.float64)
    tets = np.load(os.path.join(folder, "tets.npy")).astype(np.int64)
    rng = np.random.default_rng(0)
    seconds, defined, k = [], [], 0
    while os.path.exists(os.path.join(folder, f"points_{k}.npy")):
        deformed = np.load(os.path.join(folder, f"deformed_{k}.npy")).astype(np.float64)
        points = np.load(os.path.join(folder, f"points_{k}.npy")).astype(np.float64)
        for _ in range(repeat):
            t0 = time.perf_counter()
            um, _, _, _ = peer.method1(rest, deformed, tets, points, eps, rng)
            seconds.append(time.perf_counter() - t0)
        defined.append(int((~np.isnan(um).any(1)).sum()))
        k += 1
    print(json.dumps({"seconds": seconds, "median": float(np.median(seconds)), "points": int(len(points)),
                      "tets": int(len(tets)), "defined": defined}))


if __name__ == "__main__":
    main()
