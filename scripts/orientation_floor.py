#!/usr/bin/env python3
"""The orientation floor of a PCPNet-layout benchmark built by make_bench.py: for every cloud,
the share of points whose nearest point on the true surface faces the other way from the
point's own ground-truth normal.

    pip install numpy scipy
    python3 scripts/orientation_floor.py --bench stress-20k [--list LIST]

Where noise carries a point past the middle of a thin part, the point lies nearer the other
side: any method that orients by position, however good, gives it the other side's normal,
which is 180 degrees off its ground truth. This share is what no such method can get below
(the nearest-surface rule is the Bayes rule for two equally dense sides under isotropic
noise). Prints one JSON line per cloud with `floor_inward` in percent, then the mean per
variant.
"""
import argparse
import json
import os
import re
import sys

import numpy as np
from scipy.spatial import cKDTree

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "shared", "bench"))
import make_bench  # noqa: E402  (read_ply_mesh, sample_surface, LISTS)

SURFACE_SAMPLES = 2_000_000


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bench", required=True, help="make_bench.py output folder (normals/ and meshes/)")
    ap.add_argument("--list", help="cloud list (default: normals/list/testset_all.txt)")
    args = ap.parse_args()
    data = os.path.join(args.bench, "normals")
    names = [n.strip() for n in open(args.list or os.path.join(data, "list", "testset_all.txt")) if n.strip()]
    surfaces, per = {}, {}
    for name in names:
        variant, base = next(((v, name[: -len(sfx)]) for sfx, v in SUFFIXES if name.endswith(sfx)), ("none", name))
        shape = re.sub(r"\d+k$", "", base)
        if shape not in surfaces:
            v, f = make_bench.read_ply_mesh(os.path.join(args.bench, "meshes", shape + ".ply"))
            pts, nrm = make_bench.sample_surface(v, f, SURFACE_SAMPLES, np.random.default_rng(0))
            surfaces[shape] = (cKDTree(pts), nrm)
        tree, nrm = surfaces[shape]
        points = np.loadtxt(os.path.join(data, name + ".xyz"))
        truth = np.loadtxt(os.path.join(data, name + ".normals"))
        _, nearest = tree.query(points)
        floor = 100.0 * float(np.mean(np.sum(nrm[nearest] * truth, axis=1) < 0))
        print(json.dumps({"name": name, "variant": variant, "floor_inward": floor}), flush=True)
        per.setdefault(variant, []).append(floor)
    for variant, rows in per.items():
        print(f"{variant}: floor {np.mean(rows):.1f}% inward (worst {np.max(rows):.1f}%, {len(rows)} clouds)")


SUFFIXES = [("_noise_white_1.00e-02", "low"), ("_noise_white_5.00e-02", "med"), ("_noise_white_1.00e-01", "high"),
            ("_ddist_minmax_layers", "stripe"), ("_ddist_minmax", "gradient")]

if __name__ == "__main__":
    main()
