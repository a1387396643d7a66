#!/usr/bin/env python3
"""Open3D PCA + MST baseline on a PCPNet-layout benchmark, scored like `lgsf eval`.

    pip install numpy open3d-cpu
    python3 scripts/pca_mst_baseline.py --data bench-20k/normals --list LIST [--knn 30 --mst 10]

For every cloud: estimate_normals(KDTreeSearchParamKNN(knn)), then
orient_normals_consistent_tangent_plane(mst); RMSE in degrees over all points, unoriented
arccos|n.g| and oriented arccos(n.g) with the whole-shape flip rule (flip when fewer than 50%
of points are within 90 degrees), and the share of points within 90 degrees after that rule.
With --towards-viewpoint the normals are turned toward NAME.viewpoint (the sensor of a
partial scan, scripts/make_partial_scans.py) with orient_normals_towards_camera_location.
Points whose ground-truth normal is zero (outliers added by scripts/add_outliers.py) are not
scored. Prints one JSON line per cloud, then the mean per variant.
"""
import argparse
import json
import time

import numpy as np
import open3d as o3d

SUFFIXES = [("_noise_white_1.00e-02", "low"), ("_noise_white_5.00e-02", "med"), ("_noise_white_1.00e-01", "high"),
            ("_ddist_minmax_layers", "stripe"), ("_ddist_minmax", "gradient")]


def variant(name):
    for suffix, v in SUFFIXES:
        if name.endswith(suffix):
            return v
    return "none"


def rmse(pred, gt):
    pred = pred / np.maximum(np.linalg.norm(pred, axis=1, keepdims=True), 1e-12)
    gt = gt / np.maximum(np.linalg.norm(gt, axis=1, keepdims=True), 1e-12)
    cos = np.sum(pred * gt, axis=1)
    if np.mean(cos > 0) < 0.5:
        cos = -cos
    unoriented = np.degrees(np.arccos(np.clip(np.abs(cos), -1, 1)))
    oriented = np.degrees(np.arccos(np.clip(cos, -1, 1)))
    return float(np.sqrt(np.mean(unoriented ** 2))), float(np.sqrt(np.mean(oriented ** 2))), float(100 * np.mean(cos > 0))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", required=True)
    ap.add_argument("--list", required=True)
    ap.add_argument("--knn", type=int, default=30)
    ap.add_argument("--mst", type=int, default=10)
    ap.add_argument("--towards-viewpoint", action="store_true",
                    help="orient toward NAME.viewpoint (orient_normals_towards_camera_location) instead of the MST")
    args = ap.parse_args()
    names = [n.strip() for n in open(args.list) if n.strip()]
    per = {}
    for name in names:
        pts = np.loadtxt(f"{args.data}/{name}.xyz")
        gt = np.loadtxt(f"{args.data}/{name}.normals")
        t0 = time.time()
        pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
        pcd.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(args.knn))
        if args.towards_viewpoint:
            pcd.orient_normals_towards_camera_location(np.loadtxt(f"{args.data}/{name}.viewpoint"))
        else:
            pcd.orient_normals_consistent_tangent_plane(args.mst)
        secs = time.time() - t0
        # A zero ground-truth normal marks an outlier (scripts/add_outliers.py): not scored.
        scored = np.any(gt != 0, axis=1)
        u, o, within = rmse(np.asarray(pcd.normals)[scored], gt[scored])
        print(json.dumps({"name": name, "variant": variant(name), "rmse_unoriented": u, "rmse_oriented": o,
                          "within_90": within, "seconds": secs}), flush=True)
        per.setdefault(variant(name), []).append((u, o, within))
    for v, rows in per.items():
        print(f"{v}: U {np.mean([r[0] for r in rows]):.2f} O {np.mean([r[1] for r in rows]):.2f} "
              f"within 90 {np.mean([r[2] for r in rows]):.1f}% (worst {np.min([r[2] for r in rows]):.1f}%) ({len(rows)} clouds)")


if __name__ == "__main__":
    main()
