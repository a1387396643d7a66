#!/usr/bin/env python3
"""A second capture of benchmark shapes, for measuring warm starts (`init_from`, issue 13).

    pip install numpy
    python3 scripts/second_capture.py --bench bench-20k --out capture2 --points 20000 \
        --shapes bunny,dragon --variants none,med

For each shape and variant, the same mesh as `make_bench.py`'s (read back from the bench's
`meshes/`, already normalized) is sampled again with other random draws, and noised with the
same noise level: a second scan of the same part in the same frame, as a scanning pipeline
posts them. Written in the PCPNet layout (`.xyz`, `.normals`) under the first capture's
names, so `lgsf eval --data OUT` scores them. Deterministic: the draws are seeded by shape
and variant.
"""
import argparse
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "shared", "bench"))
import make_bench as mb  # noqa: E402

SUFFIX = {"none": ("", 0.0)}
SUFFIX.update({key: (suffix, std) for key, suffix, std in mb.NOISE})


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bench", required=True, help="a make_bench.py output folder (for its meshes/)")
    ap.add_argument("--out", required=True)
    ap.add_argument("--points", type=int, default=20000)
    ap.add_argument("--shapes", required=True, help="comma-separated shape names")
    ap.add_argument("--variants", default="none,med", help="comma-separated: none, low, med, high")
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    for name in args.shapes.split(","):
        v, f = mb.read_ply_mesh(os.path.join(args.bench, "meshes", name + ".ply"))
        for variant in args.variants.split(","):
            suffix, std = SUFFIX[variant]
            rng = np.random.default_rng(mb.seed_for(name, "capture2/" + variant))
            pts, nrm = mb.sample_surface(v, f, args.points, rng)
            pts = pts + rng.normal(0, std, pts.shape)
            base = os.path.join(args.out, f"{name}{args.points // 1000}k{suffix}")
            np.savetxt(base + ".xyz", pts, fmt="%.6f")
            np.savetxt(base + ".normals", nrm, fmt="%.6f")
            print(base)


if __name__ == "__main__":
    main()
