#!/usr/bin/env python3
"""Prototype for issue 12: orient each point away from its field's zero set (merged thin walls).

    pip install numpy scipy
    python3 scripts/zero_set_side_rule.py [--tau 0.05,0.1,0.15] [--min 0,2,4,6] CLOUD:OUT [...]
    python3 scripts/zero_set_side_rule.py --region-share 0.3,0.5,0.7 --region-max 0.01,0.03 ...
    python3 scripts/zero_set_side_rule.py --spacing-neighbour 4 --tau 0.05,0.06,0.07 --min 0 \
        --gap-neighbours 64,128 --gap-share 0.1,0.15,0.2 ...

CLOUD is a PCPNet-layout cloud without its extension (CLOUD.xyz, CLOUD.normals, the ground
truth); OUT holds the `normals.ply` and `field.safetensors` that `lgsf fit` (or `lgsf eval
--keep-outputs`) wrote for it. The field is evaluated here in numpy, independently of the
Rust network (ReLU layers, the skip layer's input `[a, x] / sqrt 2`, the stored
normalization), its gradient by central differences.

Where a field merged a thin wall's two sides into one zero sheet, the two sides lie on either
side of it, and each side's outward normal points away from it: `sign(f(p)) grad f(p)`,
whatever the field's own sign convention (the rule's global sign is taken from the output's).
The rule proposes that normal wherever it disagrees with the output and `|f|` is at least
`tau` spacings (the median distance to the `--spacing-neighbour`-th neighbour, 6 unless
given; `lgsf` takes the 4th); with `--min M > 0` only where at
least M of the 16 nearest points lie across the zero sheet (the other sign of f, at least
`tau` from it, behind the point along its gradient, facing within about 37 degrees of it):
the wall's other side. For each `tau` and M it prints how many points would turn, the share of
those that the truth says are right, and the share inward (every point, the whole-shape flip
rule) before and after.

With `--region-share S` the points the rule would turn (at `tau`) are joined into connected
regions along 10-nearest-neighbour edges, and a region of at least 5 points and at most
`--region-max` of the cloud is turned whole where at least a share S of its points have M
points across the sheet (M from `--min`, at least 1).

With `--gap-share Q` (and `--gap-neighbours K`, 128 unless given) a point is turned only
where at most a share Q of its K nearest lie on the zero set (`|f|` under `--gap` spacings,
`tau` unless given) and
between a fifth and four fifths on its positive side: the gap about a merged wall's sheet, which
a single surface's points, on it or about it under noise, fill. This is the rule `lgsf` runs
(`--orient-zero-set-sides`) at `--spacing-neighbour 4 --tau 0.06 --min 0 --gap-neighbours 128
--gap-share 0.1`.

With `--region-kurtosis G` as well, the points the gap test turns are joined into connected
regions along 10-nearest-neighbour edges, and a region is turned only where it holds at least
50 points and their mean kurtosis of f over each one's K nearest is under G: a noisy wall's two
sides put those values in two layers, a single noisy surface's scatter as the noise does.
`lgsf` runs this on noisy clouds at `--gap-share 0.2 --region-kurtosis 2.65` (the rest as
above).

BENCHMARKS.md, "Away from the zero set on clean and low-noise walls", "The gap about the
zero set" and "Noisy merged walls: two layers in the field's values", has the figures.
"""
import argparse
import json
import os
import struct
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from winding_sign_rules import FittedCloud  # noqa: E402

NEIGHBOURS = 16
REGION_MIN_POINTS = 5
KURTOSIS_REGION_MIN_POINTS = 50


class StoredField:
    """An `lgsf` field.safetensors: f and its gradient at world points (normalized units)."""

    def __init__(self, path):
        raw = open(path, "rb").read()
        size = struct.unpack("<Q", raw[:8])[0]
        header = json.loads(raw[8:8 + size])
        meta = header.pop("__metadata__")
        data = raw[8 + size:]
        self.tensors = {}
        for name, entry in header.items():
            start, end = entry["data_offsets"]
            self.tensors[name] = np.frombuffer(data[start:end], dtype="<f4").reshape(entry["shape"]).astype(np.float64)
        self.hidden = int(meta["hidden_layers"])
        self.skip = int(meta["skip_layer"])
        frame = json.loads(meta["normalization"])
        self.center = np.array(frame["center"])
        self.scale = float(frame["scale"])

    def _forward(self, x):
        a = x
        for layer in range(self.hidden):
            if layer > 0 and layer == self.skip:
                a = np.concatenate([a, x], 1) / np.sqrt(2.0)
            a = np.maximum(a @ self.tensors[f"layer{layer}.weight"].T + self.tensors[f"layer{layer}.bias"], 0.0)
        out = a @ self.tensors[f"layer{self.hidden}.weight"].T + self.tensors[f"layer{self.hidden}.bias"]
        return out[:, 0]

    def value(self, points):
        return self._forward((points - self.center) / self.scale)

    def gradient(self, points, step=1e-4):
        x = (points - self.center) / self.scale
        grad = np.zeros_like(x)
        for axis in range(3):
            delta = np.zeros(3)
            delta[axis] = step
            grad[:, axis] = (self._forward(x + delta) - self._forward(x - delta)) / (2 * step)
        return grad


def region_turns(c, candidates, confirmed, share, largest):
    """The candidates in connected regions (`c.components`) of REGION_MIN_POINTS to `largest`
    points in which at least `share` of the points are confirmed."""
    turn = np.zeros(len(candidates), bool)
    ids = np.flatnonzero(candidates)
    if ids.size == 0:
        return turn
    label = c.components(ids)
    size = np.bincount(label)
    backed = np.bincount(label, weights=confirmed[ids])
    taken = (size >= REGION_MIN_POINTS) & (size <= largest) & (backed >= share * size)
    turn[ids] = taken[label]
    return turn


def gap_turns(f, candidates, gap, nb, share):
    """The candidates where at most `share` of their nearest points (`nb`, one row each) lie
    within `gap` of the zero set and between a fifth and four fifths on its positive side."""
    on = np.mean(np.abs(f[nb]) < gap, 1)
    positive = np.mean(f[nb] > 0, 1)
    return candidates & (on <= share) & (positive > 0.2) & (positive < 0.8)


def kurtosis_regions(c, turn, f, nb, gate):
    """The points of `turn` in connected regions (`c.components`) of at least
    KURTOSIS_REGION_MIN_POINTS points whose mean kurtosis of `f` over each one's nearest points
    (`nb`, one row each) is under `gate`."""
    keep = np.zeros(len(turn), bool)
    ids = np.flatnonzero(turn)
    if ids.size == 0:
        return keep
    values = f[nb[ids]]
    dev = values - values.mean(1, keepdims=True)
    kurtosis = (dev ** 4).mean(1) / (dev ** 2).mean(1) ** 2
    label = c.components(ids)
    size = np.bincount(label)
    mean = np.bincount(label, weights=kurtosis) / size
    keep[ids] = ((size >= KURTOSIS_REGION_MIN_POINTS) & (mean < gate))[label]
    return keep


def measure(cloud, out, taus, mins, shares, largest_shares, spacing_neighbour=6, gaps=(), kurtosis_gates=(None,)):
    c = FittedCloud(cloud, out)
    p, gt, n = c.p, c.gt, c.n
    if np.mean(np.sum(n * gt, 1)) < 0:
        n = -n
    field = StoredField(os.path.join(out, "field.safetensors"))
    spacing = np.median(c.dist[:, spacing_neighbour])
    f = field.value(p) * field.scale / spacing
    g = field.gradient(p)
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    rule = np.sign(f)[:, None] * g
    if np.mean(np.sum(rule * n, 1)) < 0:
        rule = -rule
    inward = np.sum(n * gt, 1) < 0
    rule_right = np.sum(rule * gt, 1) > 0
    disagree = np.sum(rule * n, 1) < 0
    nb = c.tree.query(p, NEIGHBOURS + 1)[1][:, 1:]
    # each neighbourhood size of the gap test queried once, for every tau, M and share
    gap_rows = {k: c.tree.query(p, k + 1)[1][:, 1:] for k in sorted({k for k, _, _ in gaps})}
    rel = (p[nb] - p[:, None, :]) / spacing
    along = np.einsum("ikj,ij->ik", rel, g)
    lateral = np.linalg.norm(rel - along[..., None] * g[:, None, :], axis=2)
    facing = np.einsum("ikj,ij->ik", g[nb], g) > 0.8
    rows = []
    for tau in taus:
        across = (np.sign(f[nb]) != np.sign(f)[:, None]) & (np.abs(f[nb]) >= tau) \
            & (np.sign(along) == -np.sign(f)[:, None]) & (lateral < 1.5 * np.abs(along) + 1.0) & facing
        count = across.sum(1)
        candidates = disagree & (np.abs(f) >= tau)
        for least in mins:
            if gaps:
                turns = []
                for k, share, gap in gaps:
                    width = tau if gap is None else gap
                    turn = gap_turns(f, candidates & (count >= least), width, gap_rows[k], share)
                    for gate in kurtosis_gates:
                        label = f"{least}, gap {share} of {k} within {width}"
                        if gate is None:
                            turns.append((label, turn))
                        else:
                            turns.append((f"{label}, regions under kurtosis {gate}", kurtosis_regions(c, turn, f, gap_rows[k], gate)))
            elif shares:
                turns = [(f"{least}, region {share} of at most {largest}",
                          region_turns(c, candidates, count >= max(least, 1), share, largest * len(p)))
                         for share in shares for largest in largest_shares]
            else:
                turns = [(str(least), candidates & (count >= least))]
            for label, turn in turns:
                after = np.where(turn, ~rule_right, inward)
                right = np.mean(rule_right[turn]) if turn.any() else float("nan")
                rows.append((tau, label, int(turn.sum()), right, inward.mean(), after.mean()))
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("pairs", nargs="+", help="CLOUD:OUT")
    ap.add_argument("--tau", default="0.05,0.1,0.15", help="least |f| in spacings, comma-separated")
    ap.add_argument("--min", default="0,2,4,6", help="least points across the zero sheet, comma-separated")
    ap.add_argument("--region-share", default="", help="decide per connected region: least shares confirmed, comma-separated")
    ap.add_argument("--region-max", default="0.01", help="with --region-share: largest regions, as shares of the cloud")
    ap.add_argument("--spacing-neighbour", type=int, default=6, help="the neighbour whose median distance is the spacing")
    ap.add_argument("--gap-share", default="", help="most shares of the nearest points on the zero set, comma-separated")
    ap.add_argument("--gap-neighbours", default="128", help="with --gap-share: nearest points looked at, comma-separated")
    ap.add_argument("--gap", default="", help="with --gap-share: |f| in spacings under which a point is on the zero set "
                    "(default: tau), comma-separated")
    ap.add_argument("--region-kurtosis", default="", help="with --gap-share: turn only regions whose mean kurtosis "
                    "of f over the K nearest is under each of these, comma-separated")
    args = ap.parse_args()
    if args.spacing_neighbour >= 11:
        ap.error("--spacing-neighbour must be under 11 (the neighbours FittedCloud keeps)")
    taus = [float(t) for t in args.tau.split(",")]
    mins = [int(m) for m in args.min.split(",")]
    shares = [float(v) for v in args.region_share.split(",") if v]
    largest_shares = [float(v) for v in args.region_max.split(",")]
    gap_widths = [float(g) for g in args.gap.split(",") if g] or [None]
    gaps = [(int(k), float(q), g) for k in args.gap_neighbours.split(",") for q in args.gap_share.split(",") if q
            for g in gap_widths]
    kurtosis_gates = [float(g) for g in args.region_kurtosis.split(",") if g] or [None]
    if kurtosis_gates != [None] and not gaps:
        ap.error("--region-kurtosis needs --gap-share")
    print("| cloud | field | tau | min | turned | of them right | inward before | inward after |")
    print("|---|---|---|---|---|---|---|---|")
    for pair in args.pairs:
        cloud, out = pair.split(":")
        for tau, least, turned, right, before, after in measure(cloud, out, taus, mins, shares, largest_shares, args.spacing_neighbour, gaps, kurtosis_gates):
            print(f"| {os.path.basename(cloud)} | {os.path.basename(out.rstrip('/'))} | {tau} | {least} | {turned} | "
                  f"{right * 100:.0f}% | {before * 100:.2f}% | {after * 100:.2f}% |", flush=True)


if __name__ == "__main__":
    main()
