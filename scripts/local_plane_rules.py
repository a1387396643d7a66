#!/usr/bin/env python3
"""Prototype for issue 18: per-point local planes and jets against the field's normals.

    pip install numpy scipy
    python3 scripts/local_plane_rules.py --normals OUT/normals.ply --truth CLOUD [--k 10] [--jets]

OUT/normals.ply is what `lgsf fit` wrote; CLOUD holds the reference normals: a binary PLY
with nx ny nz (a scan with its scanner normals) or a PCPNet `.normals` file. For each point
the plane through its k nearest points (the point included) is signed by the field's normal
and taken where a rule says so; the rest keep the field's normal. Prints RMSE in degrees,
unoriented / oriented, with the PCPNet flip rule over the whole shape, for the field and for
each rule: the surface variation lambda_min / sum lambda below a threshold, the angle between
plane and field, and the spread of the field's normals over the neighbourhood (the mean angle
between a point's normal and those of its k nearest points). With --jets, also degree-2
jets (height functions in each neighbourhood's plane frame, origin at the point) at fixed
sizes and at the adaptive size `lgsf_geom::adaptive_jets` chooses: the largest of 10 to 64
points whose residual variance is within a factor of the noise level (the median, over the
30 nearest points, of the residuals of jets at a reference size), the smallest when none is,
every neighbourhood taken among the points whose normal faces the point's way; an
independent implementation of that rule. BENCHMARKS.md, "What is not measured yet" and
"Local jets", has the figures.
"""
import argparse

import numpy as np
from scipy.spatial import cKDTree

TYPES = {"float": "<f4", "float32": "<f4", "double": "<f8", "float64": "<f8", "uchar": "u1",
         "uint8": "u1", "int": "<i4", "int32": "<i4", "uint": "<u4", "uint32": "<u4"}


def read_binary_ply(path):
    """Points and normals of a binary little-endian PLY with x y z nx ny nz vertex properties."""
    data = read_ply_vertices(path)
    points = np.stack([data[c] for c in "xyz"], 1).astype(np.float64)
    normals = np.stack([data["n" + c] for c in "xyz"], 1).astype(np.float64)
    return points, normals


def read_ply_vertices(path):
    """The vertex properties of a binary little-endian PLY, as a numpy structured array."""
    with open(path, "rb") as f:
        header = []
        while not header or header[-1] != "end_header":
            header.append(f.readline().decode("ascii").strip())
        if "format binary_little_endian 1.0" not in header:
            raise SystemExit(f"{path}: only binary little-endian PLY is read here")
        count, props, in_vertex = 0, [], False
        for line in header:
            words = line.split()
            if words[:1] == ["element"]:
                in_vertex = words[1] == "vertex"
                count = int(words[2]) if in_vertex else count
            elif words[:1] == ["property"] and in_vertex:
                props.append((words[2], TYPES[words[1]]))
        return np.frombuffer(f.read(np.dtype(props).itemsize * count), dtype=np.dtype(props))


def rmse(normals, truth):
    """Unoriented and oriented RMSE in degrees, flipping the whole shape when that is better."""
    n = normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    cos = np.sum(n * truth, 1)
    if np.mean(cos > 0) < 0.5:
        cos = -cos
    unoriented = np.degrees(np.arccos(np.clip(np.abs(cos), 0, 1)))
    oriented = np.degrees(np.arccos(np.clip(cos, -1, 1)))
    return np.sqrt(np.mean(unoriented ** 2)), np.sqrt(np.mean(oriented ** 2))


JET_SCALES = (10, 15, 20, 30, 45, 64)


def jets(points, idx):
    """Normals and residual variances of degree-2 jets at each of JET_SCALES (idx: the 64
    nearest points, nearest first)."""
    normals, residuals = [], []
    for k in JET_SCALES:
        hood = points[idx[:, :k]]
        centred = hood - hood.mean(1, keepdims=True)
        frame = np.linalg.eigh(np.einsum("nki,nkj->nij", centred, centred))[1]  # columns: normal, t1, t2
        local = np.einsum("nkd,nde->nke", hood - points[:, None, :], frame)
        w, u, v = local[..., 0], local[..., 1], local[..., 2]
        spread = np.sqrt(np.mean(u * u + v * v, 1))[:, None]
        u, v = u / spread, v / spread
        terms = np.stack([np.ones_like(u), u, v, u * u, u * v, v * v], -1)
        coef = np.linalg.solve(np.einsum("nki,nkj->nij", terms, terms) + 1e-12 * np.eye(6), np.einsum("nki,nk->ni", terms, w)[..., None])[..., 0]
        residuals.append(np.sum((np.einsum("nki,ni->nk", terms, coef) - w) ** 2, 1) / (k - 6))
        local_normal = np.stack([np.ones(len(points)), -coef[:, 1] / spread[:, 0], -coef[:, 2] / spread[:, 0]], 1)
        normal = np.einsum("nde,ne->nd", frame, local_normal)
        normals.append(normal / np.linalg.norm(normal, axis=1, keepdims=True))
    return np.stack(normals, 1), np.stack(residuals, 1)


def adaptive(normals, residuals, idx, level_scale, factor):
    """The adaptive jet of each point: the largest scale whose residual is within `factor`
    times the median over the 30 nearest points of the residuals at `level_scale`."""
    level = np.median(residuals[:, JET_SCALES.index(level_scale)][idx[:, :30]], 1)
    ok = residuals <= factor * level[:, None]
    chosen = np.where(ok.any(1), len(JET_SCALES) - 1 - np.argmax(ok[:, ::-1], 1), 0)
    return normals[np.arange(len(normals)), chosen], chosen


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--normals", required=True)
    ap.add_argument("--truth", required=True)
    ap.add_argument("--k", type=int, default=10)
    ap.add_argument("--jets", action="store_true", help="also degree-2 jets, fixed and adaptive")
    args = ap.parse_args()
    points, field = read_binary_ply(args.normals)
    if args.truth.endswith(".normals"):
        truth = np.loadtxt(args.truth)
    else:
        truth = read_binary_ply(args.truth)[1]
    truth = truth / np.linalg.norm(truth, axis=1, keepdims=True)
    _, idx = cKDTree(points).query(points, args.k)
    centred = points[idx] - points[idx].mean(1, keepdims=True)
    values, vectors = np.linalg.eigh(np.einsum("nki,nkj->nij", centred, centred))
    plane = vectors[:, :, 0]
    plane *= np.sign(np.sum(plane * field, 1))[:, None]
    variation = values[:, 0] / values.sum(1)
    angle = np.degrees(np.arccos(np.clip(np.sum(plane * field, 1), -1, 1)))
    spread = np.degrees(np.arccos(np.clip(np.abs(np.sum(field[idx] * field[:, None, :], 2)), 0, 1))).mean(1)
    rules = [("the field", np.zeros(len(points), bool))]
    rules += [(f"variation < {t}", variation < t) for t in (0.005, 0.02, 0.05)]
    rules += [(f"plane-field angle < {t} deg", angle < t) for t in (5, 10, 20)]
    rules += [(f"spread < {t} deg", spread < t) for t in (5, 8, 12, 16, 25)]
    rules += [("planes everywhere", np.ones(len(points), bool))]
    for name, take in rules:
        u, o = rmse(np.where(take[:, None], plane, field), truth)
        print(f"{name:28s} U {u:6.2f}  O {o:6.2f}  planes {100 * take.mean():5.1f}%")
    if args.jets:
        # each point's neighbourhoods among the points that face its way (the normals given):
        # the 64 nearest of those among its 128 nearest (the nearest others fill up a shortfall)
        _, idx128 = cKDTree(points).query(points, 2 * max(JET_SCALES))
        away = np.sum(field[idx128] * field[:, None, :], 2) < 0
        idx64 = np.take_along_axis(idx128, np.argsort(away, axis=1, kind="stable"), 1)[:, :max(JET_SCALES)]
        normals, residuals = jets(points, idx64)
        signed = lambda n: n * np.where(np.sum(n * field, 1) < 0, -1.0, 1.0)[:, None]
        for i, k in enumerate(JET_SCALES):
            u, o = rmse(signed(normals[:, i]), truth)
            print(f"{f'jets of {k} points':28s} U {u:6.2f}  O {o:6.2f}")
        for level_scale in (10, 15, 20):
            for factor in (1.5, 2.0, 3.0):
                chosen_normals, chosen = adaptive(normals, residuals, idx64, level_scale, factor)
                u, o = rmse(signed(chosen_normals), truth)
                sizes = " ".join(f"{k}:{100 * np.mean(chosen == i):.0f}%" for i, k in enumerate(JET_SCALES))
                print(f"{f'adaptive, level {level_scale}, x{factor}':28s} U {u:6.2f}  O {o:6.2f}  sizes {sizes}")


if __name__ == "__main__":
    main()
