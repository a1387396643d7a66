#!/usr/bin/env python3
"""Procedural thin-part stress shapes for orientation tests (issue 12), as triangle meshes.

    pip install numpy scikit-image
    python3 scripts/make_stress_meshes.py --out stress-meshes
    python3 ../shared/bench/make_bench.py --meshes stress-meshes --out stress-20k --points 20000
    python3 scripts/make_stress_meshes.py --out held-out-meshes --set held-out

Every shape is a constructive solid (unions, intersections and differences of exact signed
distance functions of boxes, spheres, cylinders and tori) with thin parts: plates, fins,
shells, handles and nearby parallel sheets, from 0.5% to 5% of the bounding-box diagonal
thick. Each is meshed by marching cubes on a grid fine enough to hold four or more cells
across its thinnest part, wound outward, and written as binary PLY in the layout
`make_bench.py` reads, which then builds the same six PCPNet variants (clean, three noise
levels, striped and gradient density) as for the public shapes. None of these shapes is, or
is modelled on, a public benchmark shape. Deterministic: no randomness at all.

Each shape is laid out in a box of diagonal 0.8-1.2; the script prints its thinnest part as
a share of the shape's own bounding-box diagonal, which is what reads against the noise
levels (0.12%, 0.6%, 1.2% of the diagonal): 0.5% to 1.9% for the thinnest parts, up to 6%
for the thickest fin.

`--set held-out` writes other shapes instead, which no rule or preset was chosen on, for
checking a choice made on the stress set: four thin shells (a pipe, an open bin, a vase and a
lampshade on legs, walls 1.2%-1.8% of the diagonal) and a heat sink whose eight fins,
0.6%-1.0% of the diagonal thick, are thinner than a 20K-point sample's spacing.
"""
import argparse
import os
import struct

import numpy as np
from skimage import measure


# ---- exact signed distances (negative inside) -------------------------------------------

def box(p, lo, hi):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    c, h = (lo + hi) / 2, (hi - lo) / 2
    q = np.abs(p - c) - h
    outside = np.linalg.norm(np.maximum(q, 0), axis=-1)
    return outside + np.minimum(q.max(axis=-1), 0)


def sphere(p, c, r):
    return np.linalg.norm(p - np.asarray(c, float), axis=-1) - r


def cylinder(p, c, r, half_len, axis):
    """Capped cylinder along coordinate `axis` (0, 1, 2) centred at c."""
    d = p - np.asarray(c, float)
    along = d[..., axis]
    radial = np.linalg.norm(np.delete(d, axis, axis=-1), axis=-1)
    q = np.stack([radial - r, np.abs(along) - half_len], axis=-1)
    return np.linalg.norm(np.maximum(q, 0), axis=-1) + np.minimum(q.max(axis=-1), 0)


def torus(p, c, major, minor, axis):
    """Torus around coordinate `axis` centred at c."""
    d = p - np.asarray(c, float)
    along = d[..., axis]
    radial = np.linalg.norm(np.delete(d, axis, axis=-1), axis=-1)
    return np.hypot(radial - major, along) - minor


def union(*s):
    return np.minimum.reduce(s)


def inter(*s):
    return np.maximum.reduce(s)


def minus(a, b):
    return np.maximum(a, -b)


# ---- the shapes ---------------------------------------------------------------------------
# Each function takes points p (..., 3) and returns the signed distance; sizes are in the
# units of the layout box (diagonal about 1).


def finned_block(p):
    """A block with five parallel fins 0.5%-5% thick, 2.5%-6% apart: thin plates and
    nearby parallel sheets."""
    base = box(p, (-0.30, -0.20, -0.15), (0.30, -0.05, 0.15))
    fins, x = [], -0.26
    for t, gap in ((0.005, 0.05), (0.01, 0.04), (0.02, 0.06), (0.03, 0.025), (0.05, 0.0)):
        fins.append(box(p, (x, -0.05, -0.13), (x + t, 0.22, 0.13)))
        x += t + gap
    return union(base, *fins)


def bracket(p):
    """An L bracket of 1.5% plates with a 1% gusset and a bolt hole through each leg."""
    t = 0.015
    floor = box(p, (-0.30, -0.20, -0.18), (0.30, -0.20 + t, 0.18))
    wall = box(p, (-0.30, -0.20, -0.18), (-0.30 + t, 0.25, 0.18))
    diag = (p[..., 0] + 0.30) + (p[..., 1] + 0.20) - 0.35  # below the hypotenuse: < 0
    gusset = inter(box(p, (-0.30, -0.20, -0.005), (0.10, 0.25, 0.005)), diag / np.sqrt(2))
    hole_floor = cylinder(p, (0.15, -0.2, 0.0), 0.05, 0.05, 1)
    hole_wall = cylinder(p, (-0.3, 0.05, 0.08), 0.04, 0.05, 0)
    return minus(union(floor, wall, gusset), union(hole_floor, hole_wall))


def bowl(p):
    """A hemispherical shell 2% thick, open at the top, on a ring foot."""
    shell = minus(sphere(p, (0, 0.12, 0), 0.36), sphere(p, (0, 0.12, 0), 0.34))
    cut = p[..., 1] - 0.12  # keep below the equator
    foot = minus(cylinder(p, (0, -0.23, 0), 0.13, 0.02, 1), cylinder(p, (0, -0.23, 0), 0.11, 0.03, 1))
    return union(inter(shell, cut), foot)


def mug(p):
    """A cylindrical cup with 1.5% walls and a 3% bottom, open top, and a torus handle 2.4%
    thick."""
    outer = cylinder(p, (0, 0, 0), 0.20, 0.25, 1)
    inner = cylinder(p, (0, 0.03, 0), 0.185, 0.25, 1)
    handle = minus(torus(p, (0.26, 0.0, 0), 0.11, 0.012, 2), cylinder(p, (0, 0, 0), 0.195, 0.3, 1))
    return union(minus(outer, inner), handle)


def aircraft(p):
    """A fuselage with a 1% wing, a 0.6% tailplane and a 0.7% fin."""
    fuselage = cylinder(p, (0, 0, 0), 0.05, 0.38, 0)
    nose = sphere(p, (0.38, 0, 0), 0.05)
    wing = box(p, (0.0, -0.005, -0.40), (0.15, 0.005, 0.40))
    tailplane = box(p, (-0.38, -0.003, -0.15), (-0.28, 0.003, 0.15))
    fin = box(p, (-0.38, 0.0, -0.0035), (-0.28, 0.17, 0.0035))
    return union(fuselage, nose, wing, tailplane, fin)


def folded_sheet(p):
    """A sheet 1% thick folded back on itself with a 2% gap: two parallel sheets a plate's
    thickness apart, joined by a half-cylinder bend."""
    t, gap = 0.01, 0.02
    lower = box(p, (-0.35, -t - gap / 2, -0.25), (0.30, -gap / 2, 0.25))
    upper = box(p, (-0.35, gap / 2, -0.25), (0.30, gap / 2 + t, 0.25))
    ring = minus(cylinder(p, (0.30, 0, 0), gap / 2 + t, 0.25, 2), cylinder(p, (0.30, 0, 0), gap / 2, 0.3, 2))
    bend = inter(ring, -(p[..., 0] - 0.30))
    return union(lower, upper, bend)


def chair(p):
    """A 3% seat, four legs 2.4% thick and a 1.5% backrest on two 2% posts."""
    seat = box(p, (-0.20, -0.015, -0.20), (0.20, 0.015, 0.20))
    legs = [cylinder(p, (x, -0.20, z), 0.012, 0.19, 1) for x in (-0.17, 0.17) for z in (-0.17, 0.17)]
    back = box(p, (-0.18, 0.12, -0.19), (0.18, 0.30, -0.175))
    posts = [box(p, (x - 0.01, 0.0, -0.19), (x + 0.01, 0.30, -0.17)) for x in (-0.17, 0.17)]
    return union(seat, back, *legs, *posts)


def tray(p):
    """An open box with 1% walls, a 2% floor and a 0.5% divider."""
    outer = box(p, (-0.32, -0.12, -0.22), (0.32, 0.12, 0.22))
    inner = box(p, (-0.31, -0.10, -0.21), (0.31, 0.20, 0.21))
    divider = box(p, (-0.0025, -0.11, -0.215), (0.0025, 0.10, 0.215))
    return union(minus(outer, inner), divider)


def pipe(p):
    """A straight pipe open at both ends, its wall 1.2% thick."""
    return minus(cylinder(p, (0, 0, 0), 0.20, 0.35, 2), cylinder(p, (0, 0, 0), 0.188, 0.4, 2))


def bin_box(p):
    """An open bin with 1.4% walls and a 2% floor, taller than it is wide."""
    outer = box(p, (-0.22, -0.25, -0.16), (0.22, 0.25, 0.16))
    inner = box(p, (-0.207, -0.232, -0.147), (0.207, 0.30, 0.147))
    return minus(outer, inner)


def vase(p):
    """A spherical body with a 1.5% wall and a cylindrical neck, open at the top."""
    body = minus(sphere(p, (0, 0, 0), 0.26), sphere(p, (0, 0, 0), 0.247))
    neck = minus(cylinder(p, (0, 0.30, 0), 0.09, 0.08, 1), cylinder(p, (0, 0.30, 0), 0.077, 0.2, 1))
    return minus(union(body, neck), cylinder(p, (0, 0.25, 0), 0.077, 0.3, 1))


def lampshade(p):
    """A cone frustum's shell open at both ends, its wall 1.2% across, on three 1.5% legs."""
    r = 0.12 + 0.5 * (0.22 - p[..., 1])  # the radius falls from 0.3 at y = -0.14 to 0.12 at 0.22
    radial = np.linalg.norm(p[..., [0, 2]], axis=-1)
    shell = np.abs(radial - r) / np.sqrt(1.25) - 0.006
    band = np.abs(p[..., 1] - 0.04) - 0.18
    legs = [box(p, (0.27 * np.cos(a) - 0.0075, -0.30, 0.27 * np.sin(a) - 0.0075), (0.27 * np.cos(a) + 0.0075, -0.13, 0.27 * np.sin(a) + 0.0075)) for a in (0.3, 2.4, 4.5)]
    return union(inter(shell, band), *legs)


def heat_sink(p):
    """A 5% base plate carrying eight fins 0.4%-0.7% thick, 6% apart: plates thinner than
    the spacing of a 20K-point sample, each beside the next."""
    base = box(p, (-0.27, -0.05, -0.20), (0.27, 0.0, 0.20))
    fins = [box(p, (x - t / 2, 0.0, -0.18), (x + t / 2, 0.20, 0.18))
            for x, t in zip(np.linspace(-0.21, 0.21, 8), (0.004, 0.005, 0.006, 0.007) * 2)]
    return union(base, *fins)


SHAPES = [finned_block, bracket, bowl, mug, aircraft, folded_sheet, chair, tray]
# shapes no rule or preset was chosen on, for held-out checks (`--set held-out`)
HELD_OUT = [pipe, bin_box, vase, lampshade, heat_sink]
# the thinnest part of each shape, which sets its marching-cubes cell size
THINNEST = {"finned_block": 0.005, "bracket": 0.01, "bowl": 0.02, "mug": 0.015,
            "aircraft": 0.006, "folded_sheet": 0.01, "chair": 0.015, "tray": 0.005,
            "pipe": 0.012, "bin_box": 0.013, "vase": 0.013, "lampshade": 0.012, "heat_sink": 0.004}


def shape_bounds(sdf, step=0.01, pad=0.02):
    """The box where `sdf` is negative, from a coarse grid, padded."""
    axis = np.arange(-0.6, 0.6 + step, step)
    p = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1)
    inside = np.argwhere(sdf(p) < step)
    return axis[inside.min(0)] - pad, axis[inside.max(0)] + pad


def mesh_shape(sdf, thinnest, chunk=16):
    """Marching cubes on a grid with three or more cells across `thinnest`."""
    lo, hi = shape_bounds(sdf)
    step = thinnest / 3
    axes = [np.arange(lo[k], hi[k] + step, step) for k in range(3)]
    vol = np.empty([len(a) for a in axes], dtype=np.float32)
    yz = np.stack(np.meshgrid(axes[1], axes[2], indexing="ij"), axis=-1)
    for i0 in range(0, len(axes[0]), chunk):
        xs = axes[0][i0:i0 + chunk]
        p = np.empty((len(xs),) + yz.shape[:2] + (3,))
        p[..., 0] = xs[:, None, None]
        p[..., 1:] = yz[None]
        vol[i0:i0 + len(xs)] = sdf(p)
    verts, faces, _, _ = measure.marching_cubes(vol, 0.0, spacing=(step, step, step))
    verts += lo
    # Outward winding has a positive signed volume; flip the faces where marching cubes
    # wound them the other way.
    a, b, c = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
    if np.einsum("ij,ij->i", a, np.cross(b, c)).sum() < 0:
        faces = faces[:, ::-1]
    return verts, faces


def write_ply_mesh(path, v, f):
    with open(path, "wb") as out:
        out.write((f"ply\nformat binary_little_endian 1.0\nelement vertex {len(v)}\n"
                   "property float x\nproperty float y\nproperty float z\n"
                   f"element face {len(f)}\nproperty list uchar int vertex_indices\n"
                   "end_header\n").encode("ascii"))
        out.write(v.astype("<f4").tobytes())
        rec = np.zeros(len(f), dtype=np.dtype([("n", "u1"), ("i", "<i4", 3)]))
        rec["n"] = 3
        rec["i"] = f
        out.write(rec.tobytes())


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True)
    ap.add_argument("--shapes", default="", help="comma-separated names; default: all")
    ap.add_argument("--set", choices=("stress", "held-out"), default="stress",
                    help="the stress set, or shapes held out of every choice made on it")
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    wanted = set(args.shapes.split(",")) if args.shapes else None
    for sdf in SHAPES if args.set == "stress" else HELD_OUT:
        name = sdf.__name__
        if wanted and name not in wanted:
            continue
        v, f = mesh_shape(sdf, THINNEST[name])
        diag = np.linalg.norm(v.max(0) - v.min(0))
        write_ply_mesh(os.path.join(args.out, name + ".ply"), v, f)
        print(f"{name}: {len(v)} vertices, {len(f)} faces, diagonal {diag:.3f}, "
              f"thinnest part {100 * THINNEST[name] / diag:.2f}% of it", flush=True)


if __name__ == "__main__":
    main()
