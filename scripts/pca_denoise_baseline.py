#!/usr/bin/env python3
"""Denoising baselines on the benchmark's `denoise/` set, scored like `lgsf eval --denoise-data`.

    pip install numpy open3d-cpu
    python3 scripts/pca_denoise_baseline.py --data bench-20k/denoise [--shapes bunny,fandisk] [--knn 30]

For every noisy cloud NAME_RES_K.xyz: the noisy input itself, and each point projected onto
the PCA plane of its `knn` nearest neighbours (the reference of ../shared/bench/README.md).
Both are scored against NAME_RES.clean.xyz and NAME.mesh.ply after translating and scaling
so the clean cloud has its centroid at the origin and its farthest point at radius 1:
CD = mean squared nearest-neighbour distance both ways, P2M = mean squared distance to the
mesh surface, both x 1e4. Prints one JSON line per cloud.
"""
import argparse
import glob
import json
import os
import re

import numpy as np
import open3d as o3d


def nearest_sq(a, b):
    tree = o3d.geometry.KDTreeFlann(o3d.geometry.PointCloud(o3d.utility.Vector3dVector(b)))
    return np.array([tree.search_knn_vector_3d(p, 1)[2][0] for p in a])


class Scorer:
    """CD and P2M (x 1e4) against one clean cloud and its mesh, in the clean cloud's unit sphere."""

    def __init__(self, clean, mesh):
        self.centroid = clean.mean(axis=0)
        self.radius = np.linalg.norm(clean - self.centroid, axis=1).max() or 1.0
        self.clean = self.to_sphere(clean)
        verts = self.to_sphere(np.asarray(mesh.vertices))
        self.scene = o3d.t.geometry.RaycastingScene()
        self.scene.add_triangles(verts.astype(np.float32), np.asarray(mesh.triangles).astype(np.uint32))

    def to_sphere(self, points):
        return (points - self.centroid) / self.radius

    def errors(self, points):
        points = self.to_sphere(points)
        p2m = self.scene.compute_distance(o3d.core.Tensor(points.astype(np.float32))).numpy().astype(np.float64)
        cd = nearest_sq(points, self.clean).mean() + nearest_sq(self.clean, points).mean()
        return float(cd * 1e4), float((p2m ** 2).mean() * 1e4)


def pca_project(points, knn):
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    tree = o3d.geometry.KDTreeFlann(cloud)
    out = np.empty_like(points)
    for i, p in enumerate(points):
        idx = np.asarray(tree.search_knn_vector_3d(p, knn)[1])
        nb = points[idx]
        c = nb.mean(axis=0)
        normal = np.linalg.eigh(np.cov((nb - c).T))[1][:, 0]
        out[i] = p - np.dot(p - c, normal) * normal
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", required=True)
    ap.add_argument("--shapes", default="")
    ap.add_argument("--knn", type=int, default=30)
    args = ap.parse_args()
    wanted = set(filter(None, args.shapes.split(",")))
    for path in sorted(glob.glob(os.path.join(args.data, "*_*_[0-9].xyz"))):
        name = os.path.basename(path)[:-4]
        shape, res, _ = re.match(r"(.+)_(\d+k)_(\d+)$", name).groups()
        if wanted and shape not in wanted:
            continue
        noisy = np.loadtxt(path)
        clean = np.loadtxt(os.path.join(args.data, f"{shape}_{res}.clean.xyz"))
        mesh = o3d.io.read_triangle_mesh(os.path.join(args.data, f"{shape}.mesh.ply"))
        scorer = Scorer(clean, mesh)
        cd_in, p2m_in = scorer.errors(noisy)
        cd_pca, p2m_pca = scorer.errors(pca_project(noisy, args.knn))
        print(json.dumps({"name": name, "input_cd": cd_in, "input_p2m": p2m_in, "pca_cd": cd_pca, "pca_p2m": p2m_pca}), flush=True)


if __name__ == "__main__":
    main()
