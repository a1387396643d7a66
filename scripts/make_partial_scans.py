#!/usr/bin/env python3
"""Single-view partial scans of the benchmark meshes, with the scanner's position (issue 14, part 4).

    pip install numpy open3d-cpu
    python3 scripts/make_partial_scans.py --meshes BENCH/meshes --out partial --shapes bunny,fandisk

A scanner at one place sees one side of an object. For every mesh NAME.ply (the normalized
meshes `make_bench.py` writes: bounding-box diagonal 1, centre at the origin) the sensor
stands at distance --distance (in diagonals) from the centre, in the direction --direction,
and casts rays at directions drawn uniformly in the cone that holds the object's bounding
sphere (as a scanner sweeps its field of view: the density falls off with range and
incidence, like a real capture); the first hit of each ray is a point, its ground-truth
normal the hit triangle's outward normal, until --points points hit. Then Gaussian noise
of each --noise level is added (named and scaled as make_bench.py does). Written in the PCPNet layout:

    OUT/NAME_view[_noise_white_S].xyz / .normals     points and outward normals
    OUT/NAME_view[_noise_white_S].viewpoint          "x y z" of the sensor (read by `lgsf eval`)
    OUT/list.txt

Deterministic: the same arguments give the same files.
"""
import argparse
import os

import numpy as np
import open3d as o3d


def scan(mesh_path, origin, n, rng):
    mesh = o3d.io.read_triangle_mesh(mesh_path)
    vertices = np.asarray(mesh.vertices)
    triangles = np.asarray(mesh.triangles)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(vertices, dtype=o3d.core.float32), o3d.core.Tensor(triangles, dtype=o3d.core.uint32))
    center = 0.5 * (vertices.min(axis=0) + vertices.max(axis=0))
    radius = np.linalg.norm(vertices - center, axis=1).max()
    axis = (center - origin) / np.linalg.norm(center - origin)
    half_angle = np.arcsin(min(1.0, radius / np.linalg.norm(center - origin)))
    # an orthonormal frame around the axis
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(axis, helper)
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    points, normals = [], []
    got = 0
    while got < n:
        m = 4 * (n - got) + 1000
        cos_t = rng.uniform(np.cos(half_angle), 1.0, m)
        sin_t = np.sqrt(1.0 - cos_t**2)
        phi = rng.uniform(0.0, 2.0 * np.pi, m)
        dirs = cos_t[:, None] * axis + sin_t[:, None] * (np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * v)
        rays = np.hstack([np.repeat(origin[None, :], m, axis=0), dirs]).astype(np.float32)
        hit = scene.cast_rays(o3d.core.Tensor(rays))
        t = hit["t_hit"].numpy()
        ok = np.isfinite(t)
        p = origin + dirs[ok] * t[ok, None]
        nrm = hit["primitive_normals"].numpy()[ok].astype(np.float64)
        # the triangles wind outward: a normal facing the sensor means the outside was hit
        points.append(p)
        normals.append(nrm / np.linalg.norm(nrm, axis=1, keepdims=True))
        got += len(p)
    return np.vstack(points)[:n], np.vstack(normals)[:n]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", required=True, help="folder of normalized meshes NAME.ply")
    ap.add_argument("--out", required=True)
    ap.add_argument("--shapes", required=True, help="comma-separated mesh names")
    ap.add_argument("--points", type=int, default=20000)
    ap.add_argument("--distance", type=float, default=2.0, help="sensor distance from the centre, in diagonals")
    ap.add_argument("--direction", default="1,0.6,0.8", help="direction from the centre to the sensor")
    ap.add_argument("--noise", default="0,5.00e-02", help="comma-separated noise levels named as PCPNet does (1.00e-02, 5.00e-02, 1.00e-01: std 0.12%%, 0.6%%, 1.2%% of the diagonal; 0 = clean)")
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    direction = np.array([float(c) for c in args.direction.split(",")])
    direction /= np.linalg.norm(direction)
    names = []
    for k, shape in enumerate(args.shapes.split(",")):
        rng = np.random.default_rng(k)
        origin = args.distance * direction  # meshes are centred at the origin, diagonal 1
        pts, nrm = scan(os.path.join(args.meshes, shape + ".ply"), origin, args.points, rng)
        for level in (float(s) for s in args.noise.split(",")):
            name = f"{shape}_view" + ("" if level == 0 else f"_noise_white_{level:.2e}")
            noisy = pts + rng.normal(0.0, 0.12 * level, pts.shape) if level > 0 else pts
            np.savetxt(os.path.join(args.out, name + ".xyz"), noisy, fmt="%.6f")
            np.savetxt(os.path.join(args.out, name + ".normals"), nrm, fmt="%.6f")
            np.savetxt(os.path.join(args.out, name + ".viewpoint"), origin[None, :], fmt="%.6f")
            names.append(name)
            facing = np.mean(np.sum(nrm * (origin - pts), axis=1) > 0) * 100
            print(f"{name}: {len(noisy)} points, {facing:.1f}% of the true normals face the sensor")
    with open(os.path.join(args.out, "list.txt"), "w") as f:
        f.write("".join(n + "\n" for n in names))


if __name__ == "__main__":
    main()
