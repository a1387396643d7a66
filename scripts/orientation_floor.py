#!/usr/bin/env python3
"""The orientation floor of a PCPNet-layout benchmark built by make_bench.py: for every cloud,
the share of points whose nearest point on the true surface faces the other way from the
point's own ground-truth normal.

    pip install numpy scipy
    python3 scripts/orientation_floor.py --bench stress-20k [--list LIST] [--normals DIR]

Where noise carries a point past the middle of a thin part, the point lies nearer the other
side: any method that orients by position, however good, gives it the other side's normal,
which is 180 degrees off its ground truth. This share is what no such method can get below
(the nearest-surface rule is the Bayes rule for two equally dense sides under isotropic
noise). Prints one JSON line per cloud with `floor_inward` in percent, then the mean per
variant. Each line also holds `bound_deg`: the oriented RMSE (degrees, on the cloud's .pidx
subset, as the benchmark scores) of the true directions signed by that rule, 180 sqrt(share),
what no positional sign rule gets below; with `--normals DIR` (holding DIR/NAME/normals.ply,
as `lgsf eval` writes them) also `bound_own_deg`, the same for those normals' directions, and
`own_deg`, their oriented RMSE as they are.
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
    ap.add_argument("--normals", help="folder of fits, DIR/NAME/normals.ply, to bound with their own directions")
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
        facing = nrm[nearest]
        floor = 100.0 * float(np.mean(np.sum(facing * truth, axis=1) < 0))
        subset = np.loadtxt(os.path.join(data, name + ".pidx")).astype(int)
        by_side = lambda normals: normals * np.where(np.sum(normals * facing[subset], axis=1) < 0, -1.0, 1.0)[:, None]
        row = {"name": name, "variant": variant, "floor_inward": floor,
               "bound_deg": oriented_rmse(by_side(truth[subset]), truth[subset])}
        if args.normals:
            own = read_normals(os.path.join(args.normals, name, "normals.ply"))[subset]
            row["bound_own_deg"] = oriented_rmse(by_side(own), truth[subset])
            row["own_deg"] = oriented_rmse(own, truth[subset])
        print(json.dumps(row), flush=True)
        per.setdefault(variant, []).append(floor)
    for variant, rows in per.items():
        print(f"{variant}: floor {np.mean(rows):.1f}% inward (worst {np.max(rows):.1f}%, {len(rows)} clouds)")


def oriented_rmse(est, ref):
    """Oriented RMSE in degrees after the benchmark's whole-shape flip rule."""
    est = est / np.linalg.norm(est, axis=1, keepdims=True)
    ref = ref / np.linalg.norm(ref, axis=1, keepdims=True)
    cos = np.clip(np.sum(est * ref, axis=1), -1.0, 1.0)
    if cos.sum() < 0:
        cos = -cos
    return float(np.sqrt(np.mean(np.degrees(np.arccos(cos)) ** 2)))


def read_normals(path):
    """nx, ny, nz of an lgsf normals.ply (binary little endian; the properties it writes)."""
    with open(path, "rb") as f:
        props, count = [], 0
        while (line := f.readline().decode("ascii").strip()) != "end_header":
            words = line.split()
            if words[:2] == ["element", "vertex"]:
                count = int(words[2])
            elif words[0] == "property":
                props.append((words[2], {"double": "<f8", "float": "<f4", "uchar": "u1"}[words[1]]))
        data = np.frombuffer(f.read(), dtype=np.dtype(props), count=count)
    return np.stack([data["nx"], data["ny"], data["nz"]], axis=1).astype(np.float64)


SUFFIXES = [("_noise_white_1.00e-02", "low"), ("_noise_white_5.00e-02", "med"), ("_noise_white_1.00e-01", "high"),
            ("_ddist_minmax_layers", "stripe"), ("_ddist_minmax", "gradient")]

if __name__ == "__main__":
    main()
