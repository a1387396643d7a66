#!/usr/bin/env python3
"""Prototype for issue 12: the winding ambiguity as a sign rule on a fit's oriented normals.

    pip install numpy scipy
    python3 scripts/winding_sign_rules.py --rule clusters|patches|pairs CLOUD:OUT [CLOUD:OUT ...]
    python3 scripts/winding_sign_rules.py --rule regions CLOUD:OUT:OTHER [...]

CLOUD is a PCPNet-layout cloud without its extension (CLOUD.xyz, CLOUD.normals, the ground
truth); OUT holds the `normals.ply` that `lgsf fit` (or `lgsf eval --keep-outputs`) wrote for
it. The ambiguity is `lgsf_geom::winding_ambiguity`'s, re-implemented: the generalized
winding number of the oriented cloud (areas: the 10th neighbour's disc over 10) at 2,000
probes drawn in the 5%-padded bounding box at least three median spacings from every point,
and the mean distance of each value from the nearer of 0 and 1. Each rule prints the oriented
RMSE (degrees, every point, the whole-shape flip rule) and the share inward before and after.

- `clusters` (diagnostic, uses the truth): the connected groups of inward points (10 nearest
  neighbours), each with its size, the median distance to a point of the opposite-facing
  side (in spacings), the share of that side that is right, the mean confidence, and the
  ambiguity if the group alone were flipped.
- `patches`: the cloud cut into patches (10-nearest-neighbour edges whose normals agree within
  `--cos` and whose offsets along both normals are under `--tau` spacings); patches of at
  least `--min` points with mean confidence under `--conf` are candidates, and the candidate
  whose flip lowers the ambiguity most is flipped, again and again, while that lowers it by
  more than `--gain`.
- `pairs`: points with a parallel layer (|n.n| > 0.8) 0.7-4 spacings in front or behind that
  faces their way (a contradiction for a closed surface) grouped into connected regions;
  for each region, largest first, the reading "wall" (turn the points that face their
  partner) or "gap" (turn the others) whose ambiguity is lower is taken where it is lower
  than now.
- `regions`: OUT and OTHER are the two fields of one cloud (a weak field's refit: the kept
  one and the other); each connected region of at least `--min` points (20 is what was
  measured) where their signs disagree, largest first, takes OTHER's sign where that lowers
  the ambiguity by more than `--gain`.

BENCHMARKS.md, "The winding number as a sign rule", has the figures; neither rule was built.
"""
import argparse
import os
import sys

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from local_plane_rules import read_ply_vertices  # noqa: E402


class FittedCloud:
    """A cloud with its truth, its fitted normals and confidences, and its 10 nearest
    neighbours (`idx`, the point itself first; `dist`, their distances)."""

    def __init__(self, cloud, out):
        self.p = np.loadtxt(cloud + ".xyz")
        gt = np.loadtxt(cloud + ".normals")
        self.gt = gt / np.linalg.norm(gt, axis=1, keepdims=True)
        v = read_ply_vertices(os.path.join(out, "normals.ply"))
        self.n = np.stack([v["nx"], v["ny"], v["nz"]], 1).astype(np.float64)
        self.conf = v["confidence"].astype(np.float64)
        self.tree = cKDTree(self.p)
        self.dist, self.idx = self.tree.query(self.p, 11)
        self.sp = np.median(self.dist[:, 1])

    def score(self, normals):
        """Oriented RMSE (degrees) and percent inward after the whole-shape flip rule."""
        cos = (normals * self.gt).sum(1)
        if (cos < 0).mean() > 0.5:
            cos = -cos
        return np.sqrt((np.degrees(np.arccos(np.clip(cos, -1, 1))) ** 2).mean()), 100 * (cos < 0).mean()

    def components(self, ids, extra_pairs=None):
        """Connected groups of `ids` over their 10-nearest-neighbour edges (plus `extra_pairs`)."""
        pos = -np.ones(len(self.p), int)
        pos[ids] = np.arange(len(ids))
        rows, cols = [], []
        for k in range(1, 11):
            j = pos[self.idx[ids, k]]
            rows.append(np.arange(len(ids))[j >= 0])
            cols.append(j[j >= 0])
        if extra_pairs is not None:
            rows.append(extra_pairs[:, 0])
            cols.append(extra_pairs[:, 1])
        rows, cols = np.concatenate(rows), np.concatenate(cols)
        graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(len(ids), len(ids)))
        return connected_components(graph, directed=False)[1]


class Cloud(FittedCloud):
    """A fitted cloud with point areas and winding-number probes."""

    def __init__(self, cloud, out):
        super().__init__(cloud, out)
        self.area = np.pi * self.dist[:, 10] ** 2 / 10
        rng = np.random.default_rng(0)
        lo, hi = self.p.min(0), self.p.max(0)
        pad = 0.05 * (hi - lo)
        cand = rng.uniform(lo - pad, hi + pad, (20000, 3))
        clear, _ = self.tree.query(cand)
        self.probes = cand[clear > 3 * self.sp][:2000]

    def winding(self, ids, normals):
        """The winding number of points `ids` (with `normals`) at every probe."""
        out = np.zeros(len(self.probes))
        for s in range(0, len(self.probes), 200):
            d = self.p[ids][None] - self.probes[s:s + 200, None]
            r = np.linalg.norm(d, axis=2)
            out[s:s + 200] = (self.area[ids][None] * (d * normals[None]).sum(2) / (4 * np.pi * r ** 3)).sum(1)
        return out


def ambiguity(w):
    return np.abs(w - np.round(np.clip(w, 0, 1))).mean(-1)


def clusters(c, _args):
    cos = (c.n * c.gt).sum(1)
    n = -c.n if (cos < 0).mean() > 0.5 else c.n
    inward = np.where((n * c.gt).sum(1) < 0)[0]
    w = c.winding(np.arange(len(c.p)), n)
    print(f"  inward {100 * len(inward) / len(c.p):.2f}%, ambiguity {ambiguity(w):.4f}")
    dd, ii = c.tree.query(c.p, 64)
    opposite = (c.gt[ii] * c.gt[:, None]).sum(2) < -0.5
    label = c.components(inward)
    for g in np.argsort(-np.bincount(label))[:8]:
        m = inward[label == g]
        other = np.unique(ii[m][opposite[m]])
        thick = np.where(opposite[m], dd[m], np.inf).min(1) / c.sp
        flipped = w - 2 * c.winding(m, n[m])
        other_right = ((n[other] * c.gt[other]).sum(1) > 0).mean()
        print(f"  {len(m):5d} points, opposite side at {np.median(thick):.2f} spacings, "
              f"{other_right:.2f} of it right, confidence "
              f"{c.conf[m].mean():.2f}, ambiguity if flipped {ambiguity(flipped):.4f}")


def patches(c, args):
    k = 10
    i = np.repeat(np.arange(len(c.p)), k)
    j = c.idx[:, 1:k + 1].ravel()
    d = c.p[j] - c.p[i]
    keep = (((c.n[i] * c.n[j]).sum(1) > args.cos) & (np.abs((d * c.n[i]).sum(1)) < args.tau * c.sp)
            & (np.abs((d * c.n[j]).sum(1)) < args.tau * c.sp))
    graph = coo_matrix((np.ones(keep.sum()), (i[keep], j[keep])), shape=(len(c.p), len(c.p)))
    label = connected_components(graph, directed=False)[1]
    sizes = np.bincount(label)
    cands = [g for g in np.where(sizes >= args.min)[0] if c.conf[label == g].mean() < args.conf]
    parts = [c.winding(np.where(label == g)[0], c.n[label == g]) for g in cands]
    w = c.winding(np.arange(len(c.p)), c.n)
    start, n = ambiguity(w), c.n.copy()
    while parts:
        trial = w[None] - 2 * np.array(parts)
        values = ambiguity(trial)
        b = int(np.argmin(values))
        if values[b] >= ambiguity(w) - args.gain:
            break
        w, parts[b] = trial[b], -parts[b]
        n[label == cands[b]] *= -1
    return start, ambiguity(w), n


def pairs(c, args):
    n = c.n.copy()
    near = c.tree.query_ball_point(c.p, 4 * c.sp)
    front, back, opposed = (np.zeros(len(c.p), int) for _ in range(3))
    for i, q in enumerate(near):
        q = np.array(q)
        d = c.p[q] - c.p[i]
        o = d @ n[i]
        t = np.linalg.norm(d - o[:, None] * n[i], axis=1)
        layer = (np.abs(o) > 0.7 * c.sp) & (t < 1.5 * c.sp) & (np.abs(n[q] @ n[i]) > 0.8)
        same = layer & (n[q] @ n[i] > 0)
        front[i], back[i], opposed[i] = (same & (o > 0)).sum(), (same & (o < 0)).sum(), (layer & ~same).sum()
    ids = np.where(front + back > opposed)[0]
    across = cKDTree(c.p[ids]).query_pairs(4 * c.sp, output_type="ndarray")
    label = c.components(ids, across)
    regions = sorted((ids[label == g] for g in np.unique(label)), key=len, reverse=True)
    w = c.winding(np.arange(len(c.p)), n)
    start = ambiguity(w)
    for region in (r for r in regions if len(r) >= args.min):
        readings = [region[front[region] > back[region]], region[front[region] <= back[region]]]  # wall, gap
        trials = [(turn, w - 2 * c.winding(turn, n[turn])) for turn in readings if len(turn)]
        turn, best = min(trials, key=lambda t: ambiguity(t[1]))
        if ambiguity(best) < ambiguity(w) - args.gain:
            n[turn] *= -1
            w = best
    return start, ambiguity(w), n


def regions(c, args, other):
    no = np.stack([other[k] for k in ("nx", "ny", "nz")], 1).astype(np.float64)
    if (c.n * no).sum(1).mean() < 0:
        no = -no
    n = c.n.copy()
    w = c.winding(np.arange(len(c.p)), n)
    start = ambiguity(w)
    disagree = np.where((n * no).sum(1) < 0)[0]
    if len(disagree):
        label = c.components(disagree)
        for g in np.argsort(-np.bincount(label)):
            region = disagree[label == g]
            if len(region) < args.min:
                break
            trial = w - 2 * c.winding(region, n[region])
            if ambiguity(trial) < ambiguity(w) - args.gain:
                w = trial
                n[region] *= -1
    return start, ambiguity(w), n


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rule", choices=["clusters", "patches", "pairs", "regions"], required=True)
    ap.add_argument("--tau", type=float, default=0.5, help="patches: offset along the normals, spacings")
    ap.add_argument("--cos", type=float, default=0.7, help="patches: normals agree above this cosine")
    ap.add_argument("--min", type=int, default=5, help="smallest patch or region taken")
    ap.add_argument("--conf", type=float, default=0.6, help="patches: mean confidence under this")
    ap.add_argument("--gain", type=float, default=0.0, help="smallest drop of the ambiguity taken")
    ap.add_argument("clouds", nargs="+", help="CLOUD:OUT (regions: CLOUD:OUT:OTHER)")
    args = ap.parse_args()
    for item in args.clouds:
        cloud, out, *other = item.split(":")
        c = Cloud(cloud, out)
        print(f"{os.path.basename(cloud)} ({out})", flush=True)
        if args.rule == "clusters":
            clusters(c, args)
            continue
        if args.rule == "regions":
            before, after, n = regions(c, args, read_ply_vertices(os.path.join(other[0], "normals.ply")))
        else:
            before, after, n = (patches if args.rule == "patches" else pairs)(c, args)
        (o0, i0), (o1, i1) = c.score(c.n), c.score(n)
        print(f"  ambiguity {before:.4f} -> {after:.4f}, oriented {o0:.2f} -> {o1:.2f}, inward {i0:.2f}% -> {i1:.2f}%, "
              f"{int(((n * c.n).sum(1) < 0).sum())} normals turned", flush=True)


if __name__ == "__main__":
    main()
