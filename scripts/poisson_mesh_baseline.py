#!/usr/bin/env python3
"""Open3D PCA + MST normals + screened Poisson surfaces, scored like `lgsf eval --meshes`.

    pip install numpy open3d-cpu
    python3 scripts/poisson_mesh_baseline.py --data bench-20k/normals --meshes bench-20k/meshes \
        --list LIST [--knn 30 --mst 10 --depth 9]

For every cloud: estimate_normals(KDTreeSearchParamKNN(knn)),
orient_normals_consistent_tangent_plane(mst), then create_from_point_cloud_poisson(depth)
(no density trimming: the benchmark's shapes are closed). The surface and the ground-truth
mesh NAME.ply (the shape's name without its variant suffix) are each sampled with 100,000
points by area, with face normals, and scored as `lgsf_geom::surface_errors` does:
Chamfer-L1 = 0.5 (mean d(a->b) + mean d(b->a)), normal consistency = 0.5 (mean |n_a . n_nn|
+ mean |n_b . n_nn|), F-score (%) at tau = 1% of the ground truth's bounding-box diagonal.
Prints one JSON line per cloud. With `--surfaces DIR` it scores DIR/NAME/mesh.ply (what
`lgsf fit NAME.xyz -o DIR/NAME` writes) instead, to check this scorer against `lgsf eval`.
"""
import argparse
import json
import re
import time

import numpy as np
import open3d as o3d

SAMPLES = 100_000
VARIANT_SUFFIX = re.compile(r"_(noise_white_[0-9.e+-]+|ddist_minmax_layers|ddist_minmax)$")


def mesh_name(name):
    """`bunny20k_noise_white_1.00e-02` -> `bunny`, as `lgsf eval` names the benchmark's meshes."""
    return re.sub(r"(?<=[a-z])[0-9]+k$", "", VARIANT_SUFFIX.sub("", name))


def nearest(points, tree):
    """Index of and distance to the nearest point of `tree`'s cloud, for each point."""
    idx = np.empty(len(points), dtype=np.int64)
    for i, p in enumerate(points):
        idx[i] = tree.search_knn_vector_3d(p, 1)[1][0]
    return idx


def surface_errors(a, an, b, bn, tau):
    ia = nearest(a, o3d.geometry.KDTreeFlann(o3d.geometry.PointCloud(o3d.utility.Vector3dVector(b))))
    ib = nearest(b, o3d.geometry.KDTreeFlann(o3d.geometry.PointCloud(o3d.utility.Vector3dVector(a))))
    d_ab = np.linalg.norm(a - b[ia], axis=1)
    d_ba = np.linalg.norm(b - a[ib], axis=1)
    nc = 0.5 * (np.mean(np.abs(np.sum(an * bn[ia], axis=1))) + np.mean(np.abs(np.sum(bn * an[ib], axis=1))))
    precision, recall = np.mean(d_ab < tau), np.mean(d_ba < tau)
    f = 200.0 * precision * recall / (precision + recall) if precision + recall > 0 else 0.0
    return 0.5 * (d_ab.mean() + d_ba.mean()), nc, f


def sample(mesh):
    mesh.compute_triangle_normals()
    pcd = mesh.sample_points_uniformly(SAMPLES, use_triangle_normal=True)
    normals = np.asarray(pcd.normals)
    return np.asarray(pcd.points), normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", required=True)
    ap.add_argument("--meshes", required=True)
    ap.add_argument("--list", required=True)
    ap.add_argument("--knn", type=int, default=30)
    ap.add_argument("--mst", type=int, default=10)
    ap.add_argument("--depth", type=int, default=9)
    ap.add_argument("--f-score-tau", type=float, default=0.01)
    ap.add_argument("--surfaces", help="score DIR/NAME/mesh.ply instead of reconstructing")
    args = ap.parse_args()
    for name in [n.strip() for n in open(args.list) if n.strip()]:
        t0 = time.time()
        if args.surfaces:
            mesh = o3d.io.read_triangle_mesh(f"{args.surfaces}/{name}/mesh.ply")
        else:
            pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.loadtxt(f"{args.data}/{name}.xyz")))
            pcd.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(args.knn))
            pcd.orient_normals_consistent_tangent_plane(args.mst)
            mesh, _ = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(pcd, depth=args.depth)
        secs = time.time() - t0
        truth = o3d.io.read_triangle_mesh(f"{args.meshes}/{mesh_name(name)}.ply")
        diagonal = np.linalg.norm(truth.get_max_bound() - truth.get_min_bound())
        a, an = sample(mesh)
        b, bn = sample(truth)
        cd, nc, f = surface_errors(a, an, b, bn, args.f_score_tau * diagonal)
        print(json.dumps({"name": name, "chamfer_l1": cd, "normal_consistency": nc, "f_score": f,
                          "seconds": secs, "triangles": len(mesh.triangles)}), flush=True)


if __name__ == "__main__":
    main()
