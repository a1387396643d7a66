#!/usr/bin/env python3
"""Renders a fit's normals and mesh to a PNG, with numpy only (no display, no GPU).

    pip install numpy
    python3 scripts/render_normals.py --normals OUT/normals.ply --mesh OUT/mesh.ply --out picture.png

Left: the points of normals.ply, each a small splat coloured by its normal (red, green, blue
= x, y, z mapped from [-1, 1] to [0, 255]), nearest first (a z-buffer). Right: the mesh's
triangles, filled with a z-buffer and shaded by the angle between their normal and the
light (flat shading), so wrong winding or holes show. Both are seen along --view, an
orthographic projection, the cloud's bounding box filling the frame.
"""
import argparse
import struct
import zlib

import numpy as np

PLY_TYPES = {"char": "i1", "uchar": "u1", "int8": "i1", "uint8": "u1", "short": "i2", "ushort": "u2",
             "int16": "i2", "uint16": "u2", "int": "i4", "uint": "u4", "int32": "i4", "uint32": "u4",
             "float": "f4", "float32": "f4", "double": "f8", "float64": "f8"}


def read_ply(path):
    """Vertices (structured array) and faces (n x 3) of a binary little-endian PLY."""
    data = open(path, "rb").read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode().splitlines()
    assert "format binary_little_endian 1.0" in header, f"{path}: binary little-endian PLY only"
    elements, current = [], None
    for line in header:
        tok = line.split()
        if tok[0] == "element":
            current = [tok[1], int(tok[2]), []]
            elements.append(current)
        elif tok[0] == "property":
            current[2].append(tok[1:])
    offset, vertices, faces = end, None, np.zeros((0, 3), int)
    for name, count, props in elements:
        if props and props[0][0] == "list":
            count_t, index_t = PLY_TYPES[props[0][1]], PLY_TYPES[props[0][2]]
            dt = np.dtype([("n", "<" + count_t), ("i", "<" + index_t, 3)])
            rows = np.frombuffer(data, dt, count, offset)
            assert np.all(rows["n"] == 3), "triangles only"
            faces = rows["i"].astype(int)
            offset += dt.itemsize * count
        else:
            dt = np.dtype([(p[1], "<" + PLY_TYPES[p[0]]) for p in props])
            vertices = np.frombuffer(data, dt, count, offset)
            offset += dt.itemsize * count
    return vertices, faces


def frame(view):
    """Unit axes (right, up, towards the viewer) of an orthographic camera looking along -view."""
    back = np.asarray(view, float) / np.linalg.norm(view)
    up = np.array([0.0, 0.0, 1.0]) if abs(back[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
    right = np.cross(up, back)
    right /= np.linalg.norm(right)
    return right, np.cross(back, right), back


def project(points, axes, lo, scale, size):
    right, up, back = axes
    x = (points @ right - lo[0]) * scale
    y = size - 1 - (points @ up - lo[1]) * scale
    return x, y, points @ back


def render_points(points, normals, axes, lo, scale, size, radius=1):
    image = np.full((size, size, 3), 255, np.uint8)
    depth = np.full((size, size), -np.inf)
    x, y, z = project(points, axes, lo, scale, size)
    colour = np.clip((normals + 1.0) * 127.5, 0, 255).astype(np.uint8)
    for dx in range(-radius, radius + 1):
        for dy in range(-radius, radius + 1):
            xi, yi = np.round(x).astype(int) + dx, np.round(y).astype(int) + dy
            ok = (xi >= 0) & (xi < size) & (yi >= 0) & (yi < size)
            order = np.argsort(z[ok])  # farthest first: nearer ones overwrite
            xi, yi, zz, cc = xi[ok][order], yi[ok][order], z[ok][order], colour[ok][order]
            nearer = zz >= depth[yi, xi]
            depth[yi[nearer], xi[nearer]] = zz[nearer]
            image[yi[nearer], xi[nearer]] = cc[nearer]
    return image


def render_mesh(vertices, faces, axes, lo, scale, size):
    image = np.full((size, size, 3), 255, np.uint8)
    depth = np.full((size, size), -np.inf)
    x, y, z = project(vertices, axes, lo, scale, size)
    a, b, c = vertices[faces[:, 0]], vertices[faces[:, 1]], vertices[faces[:, 2]]
    n = np.cross(b - a, c - a)
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)
    light = axes[2] * 0.8 + axes[1] * 0.6
    shade = np.clip(n @ light, 0.0, 1.0)
    facing = n @ axes[2] > 0  # back faces are drawn dark red: a wrong winding shows
    for f in range(len(faces)):
        i, j, k = faces[f]
        xs, ys = np.array([x[i], x[j], x[k]]), np.array([y[i], y[j], y[k]])
        x0, x1 = max(int(np.floor(xs.min())), 0), min(int(np.ceil(xs.max())), size - 1)
        y0, y1 = max(int(np.floor(ys.min())), 0), min(int(np.ceil(ys.max())), size - 1)
        if x0 > x1 or y0 > y1:
            continue
        gx, gy = np.meshgrid(np.arange(x0, x1 + 1), np.arange(y0, y1 + 1))
        det = (ys[1] - ys[2]) * (xs[0] - xs[2]) + (xs[2] - xs[1]) * (ys[0] - ys[2])
        if abs(det) < 1e-12:
            continue
        w0 = ((ys[1] - ys[2]) * (gx - xs[2]) + (xs[2] - xs[1]) * (gy - ys[2])) / det
        w1 = ((ys[2] - ys[0]) * (gx - xs[2]) + (xs[0] - xs[2]) * (gy - ys[2])) / det
        w2 = 1.0 - w0 - w1
        inside = (w0 >= 0) & (w1 >= 0) & (w2 >= 0)
        zz = w0 * z[i] + w1 * z[j] + w2 * z[k]
        px, py, pz = gx[inside], gy[inside], zz[inside]
        nearer = pz > depth[py, px]
        depth[py[nearer], px[nearer]] = pz[nearer]
        if facing[f]:
            value = int(40 + 200 * shade[f])
            image[py[nearer], px[nearer]] = (value, value, value)
        else:
            image[py[nearer], px[nearer]] = (120, 20, 20)
    return image


def write_png(path, image):
    h, w, _ = image.shape
    raw = b"".join(b"\x00" + image[r].tobytes() for r in range(h))
    chunk = lambda tag, body: struct.pack(">I", len(body)) + tag + body + struct.pack(">I", zlib.crc32(tag + body) & 0xFFFFFFFF)
    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)) + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b"")
    open(path, "wb").write(png)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--normals", required=True, help="normals.ply of a fit")
    ap.add_argument("--mesh", help="mesh.ply of the same fit")
    ap.add_argument("--out", required=True, help="PNG to write")
    ap.add_argument("--view", default="0,-1,0.3", help="direction from the object to the viewer")
    ap.add_argument("--size", type=int, default=600, help="pixels per panel side")
    args = ap.parse_args()
    v, _ = read_ply(args.normals)
    points = np.stack([v["x"], v["y"], v["z"]], axis=1).astype(float)
    normals = np.stack([v["nx"], v["ny"], v["nz"]], axis=1).astype(float)
    axes = frame([float(c) for c in args.view.split(",")])
    px, py = points @ axes[0], points @ axes[1]
    lo = np.array([px.min(), py.min()])
    extent = max(px.max() - lo[0], py.max() - lo[1])
    margin = 0.04 * extent
    lo -= margin
    scale = (args.size - 1) / (extent + 2 * margin)
    panels = [render_points(points, normals, axes, lo, scale, args.size, radius=max(1, args.size // 250))]
    if args.mesh:
        mv, mf = read_ply(args.mesh)
        vertices = np.stack([mv["x"], mv["y"], mv["z"]], axis=1).astype(float)
        panels.append(render_mesh(vertices, mf, axes, lo, scale, args.size))
    write_png(args.out, np.concatenate(panels, axis=1))
    print(f"wrote {args.out}: {len(points)} points" + (f", {len(mf)} triangles" if args.mesh else ""))


if __name__ == "__main__":
    main()
