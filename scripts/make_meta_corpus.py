#!/usr/bin/env python3
"""Random procedural point clouds for meta-training a network initialization (Reptile).

    pip install numpy scikit-image
    python3 scripts/make_meta_corpus.py --out corpus-dir [--shapes 40] [--points 20000] \
        [--seed 0] [--variants none,low,med,high,stripe,gradient]

Shape i comes from family i % 6, so every family appears:
  superquadric  a superellipsoid, random half-axes, each exponent boxy (sharp edges), round
                or pinched (concave faces);
  csg           2-5 random boxes, rounded boxes, spheres, cylinders, tori and capsules, each
                centred in the solid so far and joined by union, intersection or difference;
  thin          a flat plate (rounded rectangle, disc or polygon) 0.5%-5% of its own diagonal
                thick with 1-6 drilled holes, or a shell of a capsule, rounded box, rounded
                cylinder or torus cut open by one or two planes, about 1.5%-5% thick (the
                printed share is of the final, rotated box's diagonal, a little lower);
  holes         genus > 0: 1-3 fused rings of flat or stadium section, a frame of 1x1-3x3
                windows, or a block drilled through by 2-4 holes;
  cad           a box with edge and corner chamfers (half-spaces), a boss, through and blind
                holes and a pocket;
  patch         an open surface (no inside): a height field of Gaussians, sinusoids and a
                quadric over a disc or square, a sphere cap or a cylinder strip, sampled
                directly, uniformly by area, with analytic normals (the convex or +z side).
Closed shapes are exact or conservative signed distances (the superquadric's inside-outside
function is exact in sign only), meshed by marching cubes with 4+ cells across the thinnest
part and at most 200^3 cells, redrawn unless the solid and the space around it are each one
piece, wound outward (positive signed volume) and rotated at random. None is, or is modelled
on, a public benchmark shape or a shape of make_stress_meshes.py.

Each shape is normalized with make_bench.normalize (box centre at the origin, box diagonal 1)
and written as make_bench.build_shape writes its PCPNet variants (clean, three noise levels,
striped and gradient density), with make_bench's functions, seeds and suffixes, as
OUT/meta_<family>_<index>[suffix].{xyz,normals,pidx}; OUT/list/all.txt names every cloud.
Deterministic: shape i is drawn from a Generator seeded with (seed, i) and its clouds from
make_bench's per-name seeds, so the same arguments give byte-identical files. Generated data
is never committed.
"""
import argparse
import os
import sys
from collections import namedtuple

import numpy as np
from skimage import measure

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "shared", "bench"))
import make_bench as mb  # noqa: E402

VARIANTS = {"none": "", **{key: suffix for key, suffix, _ in mb.NOISE},
            "stripe": "_ddist_minmax_layers", "gradient": "_ddist_minmax"}
RES, MAX_CELLS = 180, 200 ** 3          # cells along a shape's longest side; at most per shape
COARSE = np.arange(-1.0, 1.0001, 0.025)  # the layout box, and the grid that finds a solid in it
AXES = [np.eye(3)[:, [1, 2, 0]], np.eye(3)[:, [2, 0, 1]], np.eye(3)]  # local z along x, y, z

Solid = namedtuple("Solid", "sdf thin thin_axis kind")  # thin: thinnest part, None if unknown
Patch = namedtuple("Patch", "draw kind")                # draw(n, rng) -> points, normals


# ---- signed distances in a primitive's own frame (negative inside) --------------------------

def corner(*d):
    """Exact distance from the per-axis distances d of a box-like intersection."""
    return np.sqrt(sum(np.maximum(x, 0) ** 2 for x in d)) + np.minimum(np.max(d, axis=0), 0)


def box(q, h, r=0.0):
    """A box of half-sizes h (2D or 3D) with edges rounded by r."""
    return corner(*np.moveaxis(np.abs(q) - (h - r), -1, 0)) - r


def cylinder(q, r, h, rounding=0.0):
    """Along z, radius r, half-length h, rims rounded by `rounding`."""
    radial = np.hypot(q[..., 0], q[..., 1])
    return corner(radial - r + rounding, np.abs(q[..., 2]) - h + rounding) - rounding


def capsule(q, h, r):
    return np.sqrt(q[..., 0] ** 2 + q[..., 1] ** 2 + np.maximum(np.abs(q[..., 2]) - h, 0) ** 2) - r


def torus(q, major, minor):
    return np.hypot(np.hypot(q[..., 0], q[..., 1]) - major, q[..., 2]) - minor


def extrude(d2, z, h):
    """A 2D distance d2 extruded to |z| <= h."""
    return corner(d2, np.abs(z) - h)


def placed(sdf, rot, centre):
    """`sdf` moved to `centre`, its local axes the columns of `rot`."""
    return lambda p: sdf((p - centre) @ rot)


def combine(a, b, op):
    """Union (+), intersection (&) or difference (-) of two distances, conservative."""
    if op == "+":
        return lambda p: np.minimum(a(p), b(p))
    return lambda p: np.maximum(a(p), b(p) if op == "&" else -b(p))


def rotation(rng):
    """A uniformly random rotation."""
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def drill(rng, half, blind=False):
    """A hole along a random axis through the box of half-sizes `half`, or into one face."""
    axis = rng.integers(3)
    side = np.delete(half, axis)
    r = rng.uniform(0.1, 0.35) * side.min()
    c = np.zeros(3)
    c[np.arange(3) != axis] = rng.uniform(-1, 1, 2) * (side - r - 0.03)
    c[axis] = rng.choice([-1, 1]) * half[axis] if blind else 0.0
    depth = rng.uniform(0.6, 1.6) * half[axis] if blind else 2.0
    return placed(lambda q: cylinder(q, r, depth), AXES[axis], c)


# ---- the families ---------------------------------------------------------------------------

def superquadric(rng):
    """A superellipsoid; each exponent boxy (0.1-0.4), round (0.6-1.4) or pinched (1.8-2.6)."""
    a = rng.uniform(0.15, 0.45, 3)
    styles = rng.integers(3, size=2)
    e1, e2 = (rng.uniform(*[(0.1, 0.4), (0.6, 1.4), (1.8, 2.6)][s]) for s in styles)

    def sdf(p):
        x, y, z = np.moveaxis(np.abs(p) / a, -1, 0)
        g = ((x ** (2 / e2) + y ** (2 / e2)) ** (e2 / e1) + z ** (2 / e1)) ** (e1 / 2)
        return (g - 1) * a.min()
    style = "/".join(["boxy", "round", "pinched"][s] for s in styles)
    return Solid(sdf, None, None, f"{style}, exponents {e1:.2f} {e2:.2f}")


def primitive(rng, size):
    """One of six primitives about `size` in half-size, in its own frame, and its name."""
    h = size * rng.uniform(0.4, 1.0, 3)
    r = rng.uniform(0.15, 0.45) * h.min()
    k = rng.integers(6)
    sdf = [lambda q: box(q, h), lambda q: box(q, h, r), lambda q: capsule(q, 0.0, h[0]),
           lambda q: cylinder(q, h[0], h[2]), lambda q: torus(q, h[0], r),
           lambda q: capsule(q, h[2], h[0] / 2)][k]
    return sdf, ["box", "rounded box", "sphere", "cylinder", "torus", "capsule"][k]


def csg(rng):
    """2-5 random primitives, each centred in the solid so far (on its surface for a
    difference) and joined to it by union, intersection or difference."""
    grid = np.stack(np.meshgrid(*[COARSE[::2]] * 3, indexing="ij"), -1).reshape(-1, 3)
    first, kind = primitive(rng, 0.35)
    sdf = placed(first, rotation(rng), 0.0)
    for _ in range(rng.integers(1, 5)):
        op = rng.choice(["+", "+", "&", "-"])
        d = sdf(grid)
        at = np.abs(d) < 0.03 if op == "-" else d < 0
        centre = grid[rng.choice(np.flatnonzero(at))] if at.any() else grid[np.argmin(d)]
        part, name = primitive(rng, 0.25 if op == "-" else 0.3)
        sdf = combine(sdf, placed(part, rotation(rng), centre), op)
        kind += f" {op} {name}"
    return Solid(sdf, None, None, kind)


def plate(rng):
    """A flat plate in z, 0.5%-5% of its own diagonal thick, drilled with 1-6 holes."""
    half = rng.uniform(0.25, 0.45, 2)
    t = np.exp(rng.uniform(np.log(0.005), np.log(0.05))) * 2 * np.hypot(*half)
    k = rng.integers(3)
    rounding = rng.uniform(0, 0.5) * half.min()
    if k == 0:
        edge = lambda q: box(q, half, rounding)
    elif k == 1:
        edge = lambda q: np.hypot(q[..., 0], q[..., 1]) - half[0]
    else:
        n = rng.integers(5, 9)
        ang = 2 * np.pi * (np.arange(n) + rng.uniform(-0.3, 0.3, n)) / n
        normals, apothem = np.stack([np.cos(ang), np.sin(ang)], -1), rng.uniform(0.25, 0.45, n)
        edge = lambda q: (q @ normals.T - apothem).max(-1)
    holes = rng.uniform(-0.7, 0.7, (rng.integers(1, 7), 2)) * half
    radii = rng.uniform(0.02, 0.08, len(holes))

    def sdf(p):
        q = p[..., :2]
        drilled = np.min([np.hypot(*np.moveaxis(q - c, -1, 0)) - r for c, r in zip(holes, radii)], axis=0)
        return extrude(np.maximum(edge(q), -drilled), p[..., 2], t / 2)
    return Solid(sdf, t, 2, f"plate, {['rounded rectangle', 'disc', 'polygon'][k]}, holes: {len(holes)}")


def shell(rng):
    """A shell of a capsule, rounded box, rounded cylinder or torus cut open by one or two
    planes (each keeping the centre), 1.5%-5% as thick as the cut solid's diagonal."""
    s = rng.uniform(0.25, 0.4)
    h = s * rng.uniform(0.5, 1.0, 3)
    k = rng.integers(4)
    base = [lambda q: capsule(q, h[2], h[0] / 1.5), lambda q: box(q, h, 0.3 * h.min()),
            lambda q: cylinder(q, h[0], h[2], 0.2 * h.min()), lambda q: torus(q, s, 0.45 * s)][k]
    normals = rng.normal(size=(rng.integers(1, 3), 3))
    cuts = [(n / np.linalg.norm(n), rng.uniform(0, 0.3) * s) for n in normals]
    cut = lambda p, d: np.max([d] + [p @ n - o for n, o in cuts], axis=0)
    lo, hi = bounds(lambda p: cut(p, base(p)), 0.0)
    t = np.exp(rng.uniform(np.log(0.015), np.log(0.05))) * np.linalg.norm(hi - lo)
    sdf = lambda p: cut(p, np.abs(base(p)) - t / 2)
    names = ["capsule", "rounded box", "rounded cylinder", "torus"]
    return Solid(sdf, t, None, f"open shell of a {names[k]}, plane cuts: {len(cuts)}")


def rings(rng):
    """1-3 fused rings in a chain along x, each tilted about x, of a flat rounded or a stadium
    section (never a circle)."""
    n = rng.integers(1, 4)
    major = rng.uniform(0.6, 1.0, n) * 0.45 / n
    w, hz = major.min() * rng.uniform(0.12, 0.3, 2) * rng.permutation([1.0, 1.8])
    stadium = rng.random() < 0.5
    r = min(w, hz) * (1.0 if stadium else 0.3)
    x = np.concatenate([[0], np.cumsum(major[:-1] + major[1:] - w)])
    section = np.array([w, hz])
    ring = lambda q, m: box(np.stack([np.hypot(q[..., 0], q[..., 1]) - m, q[..., 2]], -1), section, r)
    parts = []
    for m, xi in zip(major, x - x[-1] / 2):
        a = rng.uniform(-0.5, 0.5)
        tilt = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
        parts.append(placed(lambda q, m=m: ring(q, m), tilt, (xi, 0, 0)))
    sdf = lambda p: np.min([part(p) for part in parts], axis=0)
    return Solid(sdf, 2 * min(w, hz), None, f"rings: {n}, {'stadium' if stadium else 'flat'} section")


def frame(rng):
    """A slab with a grid of 1x1 to 3x3 windows (corners rounded or not) through it."""
    half, bar, depth = rng.uniform(0.25, 0.45, 2), rng.uniform(0.03, 0.08), rng.uniform(0.03, 0.2)
    grid = rng.integers(1, 4, 2)
    pane = (2 * half - (grid + 1) * bar) / grid / 2
    centres = [-half + bar + pane + np.array(i) * (2 * pane + bar) for i in np.ndindex(*grid)]
    r = rng.uniform(0, 0.9) * pane.min()

    def sdf(p):
        windows = np.min([box(p[..., :2] - c, pane, r) for c in centres], axis=0)
        return extrude(np.maximum(box(p[..., :2], half), -windows), p[..., 2], depth)
    return Solid(sdf, min(bar, 2 * depth), None, f"frame of {grid[0]}x{grid[1]} windows")


def drilled_block(rng):
    """A rounded box drilled through by 2-4 holes along random axes."""
    half = rng.uniform(0.2, 0.4, 3)
    holes = [drill(rng, half) for _ in range(rng.integers(2, 5))]
    rounding = rng.uniform(0, 0.3) * half.min()
    sdf = lambda p: np.maximum(box(p, half, rounding), -np.min([hole(p) for hole in holes], axis=0))
    return Solid(sdf, None, None, f"block drilled by {len(holes)} holes")


def cad(rng):
    """A box with edge and corner chamfers, a boss, through and blind holes and a pocket."""
    half = rng.uniform(0.15, 0.4, 3)
    planes = []
    for _ in range(rng.integers(0, 6)):
        n = rng.choice([-1.0, 1.0], 3)
        if rng.random() < 0.7:
            n[rng.integers(3)] = 0  # an edge chamfer, else a corner one
        depth = rng.uniform(0.05, 0.5) * half.min()
        planes.append((n / np.linalg.norm(n), (np.abs(n) @ half - depth) / np.linalg.norm(n)))
    boxes = []  # a boss standing out of one face, then a pocket sunk into one
    for standing in (True, False):
        axis, side = rng.integers(3), rng.choice([-1, 1])
        size = half * rng.uniform(0.2, 0.6, 3)
        size[axis] = rng.uniform(0.03, 0.08) if standing else rng.uniform(0.1, 0.5) * half[axis]
        centre = np.zeros(3)
        centre[axis] = side * (half[axis] + size[axis] - 0.01 if standing else half[axis])
        boxes.append(placed(lambda q, s=size: box(q, s), np.eye(3), centre))
    boss, pocket = boxes
    cuts = [drill(rng, half, blind=rng.random() < 0.5) for _ in range(rng.integers(1, 5))] + [pocket]

    def sdf(p):
        body = np.max([box(p, half)] + [p @ n - o for n, o in planes], axis=0)
        return np.maximum(np.minimum(body, boss(p)), -np.min([cut(p) for cut in cuts], axis=0))
    return Solid(sdf, None, None, f"block, chamfers: {len(planes)}, holes: {len(cuts) - 1}, a boss, a pocket")


def height_field(rng):
    """z = h(x, y) of 2-4 Gaussians, 0-2 sinusoids and a quadric over a disc or a square."""
    n_g, n_s = rng.integers(2, 5), rng.integers(0, 3)
    centres, sigma = rng.uniform(-0.4, 0.4, (n_g, 2)), rng.uniform(0.08, 0.3, n_g)
    amp = rng.uniform(0.05, 0.2, n_g) * rng.choice([-1, 1], n_g)
    waves, wave_amp = rng.normal(size=(n_s, 2)) * 8, rng.uniform(0.005, 0.025, n_s)
    phase, quad = rng.uniform(0, 2 * np.pi, n_s), rng.uniform(-0.4, 0.4, 3)
    disc, radius = rng.random() < 0.5, rng.uniform(0.35, 0.5)

    def height(xy):
        x, y = xy.T
        d = xy[:, None, :] - centres
        g = amp * np.exp(-(d ** 2).sum(-1) / (2 * sigma ** 2))
        arg = xy @ waves.T + phase
        h = g.sum(1) + (wave_amp * np.sin(arg)).sum(1) + quad @ [x * x, x * y, y * y]
        grad = -((g / sigma ** 2)[..., None] * d).sum(1) + (wave_amp * np.cos(arg)) @ waves
        return h, grad + np.stack([2 * quad[0] * x + quad[1] * y, quad[1] * x + 2 * quad[2] * y], -1)
    square = np.stack(np.meshgrid(*[np.linspace(-radius, radius, 300)] * 2), -1).reshape(-1, 2)
    steepest = np.sqrt(1 + (height(square)[1] ** 2).sum(-1)).max()

    def draw(n, rng):
        """Uniform by area: uniform in the domain, kept with probability of the area element."""
        rows = []
        while sum(map(len, rows)) < n:
            xy = rng.uniform(-radius, radius, (2 * n, 2))
            h, g = height(xy)
            keep = rng.random(len(xy)) * steepest < np.sqrt(1 + (g ** 2).sum(-1))
            keep &= (not disc) | (np.hypot(*xy.T) < radius)
            rows.append(np.concatenate([xy, h[:, None], -g, np.ones((len(xy), 1))], 1)[keep])
        rows = np.concatenate(rows)[:n]
        return rows[:, :3], rows[:, 3:] / np.linalg.norm(rows[:, 3:], axis=1, keepdims=True)
    return Patch(draw, f"height field over a {'disc' if disc else 'square'}")


def sphere_cap(rng):
    """A cap of the unit sphere, 30-150 degrees from its pole, normals outward."""
    top = rng.uniform(30, 150)

    def draw(n, rng):
        z, phi = rng.uniform(np.cos(np.radians(top)), 1, n), rng.uniform(0, 2 * np.pi, n)
        s = np.sqrt(1 - z * z)
        p = np.stack([s * np.cos(phi), s * np.sin(phi), z], -1)
        return p, p
    return Patch(draw, f"sphere cap of {top:.0f} degrees")


def cylinder_strip(rng):
    """A 60-320 degree strip of the unit cylinder, 0.6-3 long, normals outward."""
    span, h = rng.uniform(60, 320), rng.uniform(0.3, 1.5)

    def draw(n, rng):
        phi, z = rng.uniform(0, np.radians(span), n), rng.uniform(-h, h, n)
        nrm = np.stack([np.cos(phi), np.sin(phi), np.zeros(n)], -1)
        return nrm + z[:, None] * [0, 0, 1], nrm
    return Patch(draw, f"cylinder strip of {span:.0f} degrees")


FAMILIES = {"superquadric": [superquadric], "csg": [csg], "thin": [plate, shell],
            "holes": [rings, frame, drilled_block], "cad": [cad],
            "patch": [height_field, sphere_cap, cylinder_strip]}  # family -> its kinds


# ---- meshing, sampling, writing -------------------------------------------------------------

def bounds(sdf, within=2 * (COARSE[1] - COARSE[0])):
    """The box of a solid from the COARSE grid points `within` of it, padded by a step; None when
    the solid is empty or leaves the layout box."""
    step = COARSE[1] - COARSE[0]
    near = np.argwhere(sdf(np.stack(np.meshgrid(COARSE, COARSE, COARSE, indexing="ij"), -1)) < within)
    if len(near) == 0 or near.min() == 0 or near.max() == len(COARSE) - 1:
        return None
    return COARSE[near.min(0)] - step, COARSE[near.max(0)] + step


def mesh(solid):
    """Marching cubes of a solid with 4+ cells across its thinnest part, wound outward, and
    the cells across it; None unless the solid and the space around it are each one piece."""
    found = bounds(solid.sdf)
    if found is None:
        return None
    lo, hi = found
    cell = np.full(3, (hi - lo).max() / RES)
    at = slice(None) if solid.thin_axis is None else solid.thin_axis  # the axes across it
    if solid.thin is not None:
        cell[at] = np.minimum(cell[at], solid.thin / 4)
    while np.prod(np.ceil((hi - lo) / cell) + 5) > MAX_CELLS:
        cell *= 1.02
    axes = [np.arange(lo[k] - 2 * cell[k], hi[k] + 3 * cell[k], cell[k]) for k in range(3)]
    yz = np.stack(np.meshgrid(axes[1], axes[2], indexing="ij"), -1)
    vol = np.stack([solid.sdf(np.concatenate([np.full(yz.shape[:2] + (1,), x), yz], -1))
                    for x in axes[0]]).astype(np.float32)
    inside = vol < 0
    if any(measure.label(part, connectivity=1).max() != 1 for part in (inside, ~inside)):
        return None
    v, f, _, _ = measure.marching_cubes(vol, 0.0, spacing=tuple(cell))
    v = v.astype(np.float64) + [a[0] for a in axes]
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    if np.einsum("ij,ij->i", a, np.cross(b, c)).sum() < 0:  # signed volume: outward is positive
        f = f[:, ::-1]
    across = None if solid.thin is None else solid.thin / np.max(cell[at])
    return v, np.ascontiguousarray(f, dtype=np.int64), across


def closed_shape(makers, rng):
    """Draws solids from one of `makers` until one meshes; returns its mesh, rotated at random and
    normalized, its kind, its thinnest part as a share of the diagonal and the cells across it."""
    meshed = None
    while meshed is None:
        solid = makers[rng.integers(len(makers))](rng)
        meshed = mesh(solid)
    v, f, across = meshed
    v = v @ rotation(rng).T
    diag = np.linalg.norm(v.max(0) - v.min(0))
    return mb.normalize(v), f, solid.kind, None if solid.thin is None else solid.thin / diag, across


def open_shape(p, rng):
    """A patch's sampler rotated at random and normalized as make_bench.normalize does, with a
    dense sample of it standing in for the vertices."""
    rot = rotation(rng)
    ref = p.draw(100000, rng)[0] @ rot.T
    lo, hi = ref.min(0), ref.max(0)
    centre, diag = (lo + hi) / 2, np.linalg.norm(hi - lo)

    def draw(n, rng):
        pts, nrm = p.draw(n, rng)
        return (pts @ rot.T - centre) / diag, nrm @ rot.T
    return draw, (ref - centre) / diag


def thinned(draw, n, rng, density):
    """make_bench.sample_with_density for a sampler draw(n, rng) instead of a mesh."""
    pts, nrm, got = [], [], 0
    while got < n:
        p, q = draw(4 * n, rng)
        keep = rng.random(len(p)) < density(p)
        pts.append(p[keep])
        nrm.append(q[keep])
        got += int(keep.sum())
    return np.concatenate(pts)[:n], np.concatenate(nrm)[:n]


def write_variants(out, name, draw, draw_density, ref, n, variants):
    """make_bench.build_shape's PCPNet variants from samplers draw(n, rng) and
    draw_density(n, rng, density) of a shape whose vertices (or a dense sample) are `ref`."""
    t = mb.longest_axis_coord(ref)
    rng = np.random.default_rng(mb.seed_for(name, "clean"))
    clean, nrm = draw(n, rng)
    written = []
    if "none" in variants:
        mb.write_cloud(os.path.join(out, name), clean, nrm, rng)
        written.append(name)
    for key, suffix, std in mb.NOISE:
        if key in variants:
            rng = np.random.default_rng(mb.seed_for(name, key))
            noisy = clean + rng.normal(0, std, clean.shape)
            mb.write_cloud(os.path.join(out, name + suffix), noisy, nrm, rng)
            written.append(name + suffix)
    stripes = lambda p: np.where(np.floor(t(p) * 10).astype(int) % 2 == 1, 0.1, 1.0)
    gradient = lambda p: 1.0 - 0.95 * t(p)
    for key, density in (("stripe", stripes), ("gradient", gradient)):
        if key in variants:
            rng = np.random.default_rng(mb.seed_for(name, key))
            mb.write_cloud(os.path.join(out, name + VARIANTS[key]), *draw_density(n, rng, density), rng)
            written.append(name + VARIANTS[key])
    return written


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True)
    ap.add_argument("--shapes", type=int, default=40)
    ap.add_argument("--points", type=int, default=20000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--variants", default=",".join(VARIANTS), help="comma-separated")
    args = ap.parse_args()
    variants = args.variants.split(",")
    if set(variants) - set(VARIANTS):
        sys.exit(f"unknown variants: {', '.join(sorted(set(variants) - set(VARIANTS)))}")
    os.makedirs(os.path.join(args.out, "list"), exist_ok=True)
    names = []
    for i in range(args.shapes):
        family = list(FAMILIES)[i % len(FAMILIES)]
        rng = np.random.default_rng([args.seed, i])
        name = f"meta_{family}_{i:03d}"
        if family == "patch":
            p = FAMILIES[family][rng.integers(len(FAMILIES[family]))](rng)
            draw, ref = open_shape(p, rng)
            names += write_variants(args.out, name, draw, lambda n, r, d: thinned(draw, n, r, d),
                                    ref, args.points, variants)
            print(f"{name}: patch, {p.kind}, {args.points} points per cloud", flush=True)
            continue
        v, f, kind, thinnest, across = closed_shape(FAMILIES[family], rng)
        names += write_variants(args.out, name, lambda n, r: mb.sample_surface(v, f, n, r),
                                lambda n, r, d: mb.sample_with_density(v, f, n, r, d),
                                v, args.points, variants)
        thin_part = "thinnest part not known" if thinnest is None else \
            f"thinnest part {100 * thinnest:.2f}% of the diagonal, {across:.1f} cells across"
        print(f"{name}: {family}, {kind}, {len(v)} vertices, {len(f)} faces, {thin_part}", flush=True)
    with open(os.path.join(args.out, "list", "all.txt"), "w") as fh:
        fh.write("\n".join(names) + "\n")


if __name__ == "__main__":
    main()
