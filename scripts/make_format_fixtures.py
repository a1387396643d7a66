#!/usr/bin/env python3
"""Writes the scanner-format test files of lgsf-io with writers other than lgsf's own.

    pip install numpy laspy lazrs pye57 open3d-cpu
    python3 scripts/make_format_fixtures.py --out crates/lgsf-io/tests/data/formats

Every file holds points on spheres (so the clouds are neither lines nor planes) and
`expected.json` records, per file, what a reader must return: the positions in world
coordinates as float64 and the attributes that lgsf carries into normals.ply. The files:

- `georef.las` (laspy, LAS 1.4 point format 7: RGB, GPS time) with offsets of millions of
  metres and a 1 mm scale, and `georef.laz`, the same points compressed by lazrs;
- `two_scans.e57` (pye57 / libE57Format): two scans, each in its sensor's frame with its
  own pose (rotation and translation), with intensity and colour;
- `open3d_ascii.pcd`, `open3d_binary.pcd`, `open3d_compressed.pcd` (Open3D, PCL's
  layout): positions, normals and packed `rgb`;
- `organized.pcd` (written here byte by byte as PCL does for an organized cloud): float
  positions, `intensity`, NaN positions for pixels without a return, and the sensor's
  position as its `VIEWPOINT`.

The script is deterministic (fixed seed); rerunning it rewrites the same content, except the
GUIDs pye57 draws for the E57 file.
"""

import argparse
import json
import os

import numpy as np


def sphere(rng, n, center, radius):
    """`n` points on a sphere, float64."""
    v = rng.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    return np.asarray(center) + radius * v


def write_las(out, rng, expected):
    import laspy

    n = 300
    pts = sphere(rng, n, [512345.678, 5401234.567, 250.0], 10.0)
    header = laspy.LasHeader(point_format=7, version="1.4")
    header.offsets = np.array([512000.0, 5401000.0, 0.0])
    header.scales = np.array([0.001, 0.001, 0.001])
    las = laspy.LasData(header)
    las.x, las.y, las.z = pts[:, 0], pts[:, 1], pts[:, 2]
    las.intensity = rng.integers(0, 65535, n, dtype=np.uint16)
    las.classification = rng.integers(0, 20, n, dtype=np.uint8)
    las.return_number = rng.integers(1, 4, n, dtype=np.uint8)
    las.number_of_returns = np.full(n, 3, dtype=np.uint8)
    las.gps_time = 1.0e8 + np.arange(n) * 1e-5
    las.red = rng.integers(0, 65535, n, dtype=np.uint16)
    las.green = rng.integers(0, 65535, n, dtype=np.uint16)
    las.blue = rng.integers(0, 65535, n, dtype=np.uint16)
    for name, compress in (("georef.las", False), ("georef.laz", True)):
        las.write(os.path.join(out, name), do_compress=compress)
    back = laspy.read(os.path.join(out, "georef.las"))
    record = {
        "points": n,
        # laspy's own scaled coordinates: raw integer * scale + offset, in float64.
        "positions": np.stack([back.x, back.y, back.z], axis=1).tolist(),
        "properties": {
            "intensity": back.intensity.tolist(),
            "classification": np.asarray(back.classification).tolist(),
            "return_number": np.asarray(back.return_number).tolist(),
            "number_of_returns": np.asarray(back.number_of_returns).tolist(),
            "gps_time": np.asarray(back.gps_time).tolist(),
            "red": back.red.tolist(),
            "green": back.green.tolist(),
            "blue": back.blue.tolist(),
        },
    }
    expected["georef.las"] = record
    expected["georef.laz"] = record


def quaternion_matrix(q):
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def write_e57(out, rng, expected):
    import pye57

    path = os.path.join(out, "two_scans.e57")
    if os.path.exists(path):
        os.remove(path)
    e57 = pye57.E57(path, mode="w")
    world, intensity, scan, sensors = [], [], [], []
    poses = [
        ([1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0]),
        # 90 degrees about z, then moved 2 m along x and 0.5 m up.
        ([np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)], [2.0, 0.0, 0.5]),
    ]
    for k, (q, t) in enumerate(poses):
        n = 150
        # pye57 stores Cartesian coordinates as single-precision floats.
        local = sphere(rng, n, [3.0, 1.0, 0.0], 1.0).astype(np.float32).astype(np.float64)
        inten = rng.uniform(0.0, 1.0, n)
        data = {
            "cartesianX": local[:, 0],
            "cartesianY": local[:, 1],
            "cartesianZ": local[:, 2],
            "intensity": inten,
            "colorRed": rng.integers(0, 256, n, dtype=np.uint8),
            "colorGreen": rng.integers(0, 256, n, dtype=np.uint8),
            "colorBlue": rng.integers(0, 256, n, dtype=np.uint8),
        }
        e57.write_scan_raw(data, name=f"scan {k}", rotation=np.array(q), translation=np.array(t))
        world.append(local @ quaternion_matrix(q).T + np.asarray(t))
        intensity.append(inten)
        scan.append(np.full(n, k))
        sensors.append(t)
    e57.close()
    expected["two_scans.e57"] = {
        "points": 300,
        "positions": np.concatenate(world).tolist(),
        "properties": {
            "intensity": np.concatenate(intensity).tolist(),
            "scan": np.concatenate(scan).tolist(),
        },
        "sensors": sensors,
    }


def pack_rgb(rgb):
    """PCL's packed float `rgb` field from 8-bit channels."""
    packed = (rgb[:, 0].astype(np.uint32) << 16) | (rgb[:, 1].astype(np.uint32) << 8) | rgb[:, 2]
    return packed


def write_open3d(out, rng, expected):
    import open3d as o3d

    n = 250
    pts = sphere(rng, n, [0.5, -0.25, 2.0], 0.75).astype(np.float32).astype(np.float64)
    normals = ((pts - [0.5, -0.25, 2.0]) / 0.75).astype(np.float32).astype(np.float64)
    rgb8 = rng.integers(0, 256, (n, 3))
    pcd = o3d.geometry.PointCloud()
    pcd.points = o3d.utility.Vector3dVector(pts)
    pcd.normals = o3d.utility.Vector3dVector(normals)
    pcd.colors = o3d.utility.Vector3dVector(rgb8 / 255.0)
    for name, ascii, compressed in (
        ("open3d_ascii.pcd", True, False),
        ("open3d_binary.pcd", False, False),
        ("open3d_compressed.pcd", False, True),
    ):
        path = os.path.join(out, name)
        ok = o3d.io.write_point_cloud(path, pcd, write_ascii=ascii, compressed=compressed)
        assert ok, path
        back = o3d.io.read_point_cloud(path)
        expected[name] = {
            "points": n,
            "positions": np.asarray(back.points).tolist(),
            "normals": np.asarray(back.normals).tolist(),
            "properties": {
                "red": np.round(np.asarray(back.colors)[:, 0] * 255).astype(int).tolist(),
                "green": np.round(np.asarray(back.colors)[:, 1] * 255).astype(int).tolist(),
                "blue": np.round(np.asarray(back.colors)[:, 2] * 255).astype(int).tolist(),
            },
        }


def write_organized(out, rng, expected):
    width, height = 20, 12
    n = width * height
    pts = sphere(rng, n, [0.0, 0.0, 5.0], 1.0).astype(np.float32)
    inten = rng.uniform(0, 100, n).astype(np.float32)
    missing = rng.random(n) < 0.1
    pts[missing] = np.nan
    header = (
        "# .PCD v0.7 - Point Cloud Data file format\n"
        "VERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\n"
        f"WIDTH {width}\nHEIGHT {height}\nVIEWPOINT 0.5 -1 0 1 0 0 0\nPOINTS {n}\nDATA binary\n"
    )
    with open(os.path.join(out, "organized.pcd"), "wb") as f:
        f.write(header.encode())
        rec = np.empty(n, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("i", "<f4")])
        rec["x"], rec["y"], rec["z"], rec["i"] = pts[:, 0], pts[:, 1], pts[:, 2], inten
        f.write(rec.tobytes())
    keep = ~missing
    expected["organized.pcd"] = {
        "points": int(keep.sum()),
        "positions": pts[keep].astype(np.float64).tolist(),
        "properties": {"intensity": inten[keep].astype(np.float64).tolist()},
        "sensors": [[0.5, -1.0, 0.0]],
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, help="directory to write the files into")
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    rng = np.random.default_rng(7)
    expected = {}
    write_las(args.out, rng, expected)
    write_e57(args.out, rng, expected)
    write_open3d(args.out, rng, expected)
    write_organized(args.out, rng, expected)
    with open(os.path.join(args.out, "expected.json"), "w") as f:
        json.dump(expected, f, indent=None, separators=(",", ":"))
        f.write("\n")
    for name in sorted(os.listdir(args.out)):
        print(f"{name}: {os.path.getsize(os.path.join(args.out, name))} bytes")


if __name__ == "__main__":
    main()
