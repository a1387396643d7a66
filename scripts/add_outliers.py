#!/usr/bin/env python3
"""Replaces points of a PCPNet-layout benchmark's clouds by uniform outliers (issue 14, part 3).

    python3 scripts/add_outliers.py --data bench-20k/normals --list LIST --fraction 0.01 --out bench-20k-out1

For every cloud NAME in LIST, writes OUT/NAME.xyz with round(fraction * n) of its points,
drawn at random, moved to uniform random places in the cloud's bounding box, OUT/NAME.normals
with a zero normal for each of them (`lgsf eval` and scripts/pca_mst_baseline.py score only
points with a ground-truth normal, so the RMSE is over the points left in place), NAME.pidx
copied, and OUT/list.txt. Deterministic: a cloud's outliers depend on --seed and its name.
"""
import argparse
import os
import shutil
import zlib

import numpy as np


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", required=True, help="directory with NAME.xyz / NAME.normals / NAME.pidx")
    ap.add_argument("--list", required=True, help="file with one cloud name per line")
    ap.add_argument("--fraction", type=float, required=True, help="share of the points to replace")
    ap.add_argument("--out", required=True)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    names = [n.strip() for n in open(args.list) if n.strip()]
    for name in names:
        pts = np.loadtxt(os.path.join(args.data, name + ".xyz"))
        normals = np.loadtxt(os.path.join(args.data, name + ".normals"))
        rng = np.random.default_rng([args.seed, zlib.crc32(name.encode())])
        m = int(round(args.fraction * len(pts)))
        moved = rng.choice(len(pts), size=m, replace=False)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        pts[moved] = rng.uniform(lo, hi, size=(m, 3))
        normals[moved] = 0.0
        np.savetxt(os.path.join(args.out, name + ".xyz"), pts, fmt="%.6f")
        np.savetxt(os.path.join(args.out, name + ".normals"), normals, fmt="%.6f")
        pidx = os.path.join(args.data, name + ".pidx")
        if os.path.exists(pidx):
            shutil.copy(pidx, os.path.join(args.out, name + ".pidx"))
        print(f"{name}: {m} of {len(pts)} points made outliers")
    with open(os.path.join(args.out, "list.txt"), "w") as f:
        f.write("".join(n + "\n" for n in names))


if __name__ == "__main__":
    main()
