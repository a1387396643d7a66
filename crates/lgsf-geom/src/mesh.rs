//! Triangle-mesh analysis: topology (manifoldness, orientation, genus), signed volume,
//! area-weighted surface sampling and exact point-to-mesh distances through an AABB BVH.

use std::collections::HashMap;

use crate::normalize::bounding_box;
use lgsf_io::TriangleMesh;
use rand::Rng;
use rayon::prelude::*;

/// Triangles per BVH leaf.
const LEAF_SIZE: usize = 4;

/// Combinatorial summary of a triangle mesh. Counts consider only vertices used by a face.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Topology {
    /// Vertices referenced by at least one face.
    pub vertices: usize,
    /// Distinct undirected edges.
    pub edges: usize,
    /// Faces.
    pub faces: usize,
    /// Edges used by exactly one face.
    pub boundary_edges: usize,
    /// Edges used by more than two faces.
    pub non_manifold_edges: usize,
    /// Connected components (faces joined through shared vertices).
    pub components: usize,
    /// Edges shared by two faces that traverse them in the same direction.
    pub inconsistent_orientation_edges: usize,
    /// `vertices - edges + faces`.
    pub euler_characteristic: i64,
}

impl Topology {
    /// Every edge is shared by exactly two faces (no boundary, no fins) and the mesh is non-empty.
    pub fn is_closed_manifold(&self) -> bool {
        self.faces > 0 && self.boundary_edges == 0 && self.non_manifold_edges == 0
    }

    /// Genus `(2 - chi) / 2` of a closed, consistently oriented, single-component manifold;
    /// `None` otherwise.
    pub fn genus(&self) -> Option<i64> {
        (self.is_closed_manifold()
            && self.inconsistent_orientation_edges == 0
            && self.components == 1)
            .then(|| (2 - self.euler_characteristic) / 2)
    }
}

/// Computes the [`Topology`] of `mesh`.
pub fn topology(mesh: &TriangleMesh) -> Topology {
    // undirected edge -> (uses, uses in the direction low -> high)
    let mut edges: HashMap<(u32, u32), (usize, usize)> =
        HashMap::with_capacity(mesh.faces.len() * 2);
    let mut parent: Vec<u32> = (0..mesh.vertices.len() as u32).collect();
    let mut used = vec![false; mesh.vertices.len()];
    for f in &mesh.faces {
        for e in 0..3 {
            let (a, b) = (f[e], f[(e + 1) % 3]);
            used[a as usize] = true;
            let entry = edges.entry((a.min(b), a.max(b))).or_default();
            entry.0 += 1;
            entry.1 += usize::from(a < b);
            union(&mut parent, a, b);
        }
    }
    let mut t = Topology {
        vertices: used.iter().filter(|&&u| u).count(),
        edges: edges.len(),
        faces: mesh.faces.len(),
        boundary_edges: 0,
        non_manifold_edges: 0,
        components: (0..parent.len() as u32)
            .filter(|&v| used[v as usize] && find(&mut parent, v) == v)
            .count(),
        inconsistent_orientation_edges: 0,
        euler_characteristic: 0,
    };
    for &(uses, forward) in edges.values() {
        match uses {
            1 => t.boundary_edges += 1,
            2 if forward != 1 => t.inconsistent_orientation_edges += 1,
            2 => {}
            _ => t.non_manifold_edges += 1,
        }
    }
    t.euler_characteristic = t.vertices as i64 - t.edges as i64 + t.faces as i64;
    t
}

fn find(parent: &mut [u32], mut v: u32) -> u32 {
    while parent[v as usize] != v {
        parent[v as usize] = parent[parent[v as usize] as usize];
        v = parent[v as usize];
    }
    v
}

fn union(parent: &mut [u32], a: u32, b: u32) {
    let (ra, rb) = (find(parent, a), find(parent, b));
    parent[ra.max(rb) as usize] = ra.min(rb);
}

/// Volume enclosed by a closed mesh; positive when faces are wound outward.
pub fn signed_volume(mesh: &TriangleMesh) -> f64 {
    mesh.faces
        .iter()
        .map(|f| {
            let [a, b, c] = corners(mesh, f);
            dot(a, cross(b, c)) / 6.0
        })
        .sum()
}

/// `n` points sampled uniformly by area on the surface, with the unit normal of the face each
/// lies on. Empty when the mesh has no area.
pub fn sample_surface(
    mesh: &TriangleMesh,
    n: usize,
    rng: &mut impl Rng,
) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let mut cumulative = Vec::with_capacity(mesh.faces.len());
    let mut total = 0.0;
    for f in &mesh.faces {
        let [a, b, c] = corners(mesh, f);
        total += 0.5 * norm(cross(sub(b, a), sub(c, a)));
        cumulative.push(total);
    }
    if total <= 0.0 || !total.is_finite() {
        return (Vec::new(), Vec::new());
    }
    let mut points = Vec::with_capacity(n);
    let mut normals = Vec::with_capacity(n);
    for _ in 0..n {
        let u = rng.gen::<f64>() * total;
        // first face whose cumulative area exceeds u; zero-area faces are never picked
        let fi = cumulative
            .partition_point(|&c| c <= u)
            .min(mesh.faces.len() - 1);
        let [a, b, c] = corners(mesh, &mesh.faces[fi]);
        let (r1, r2): (f64, f64) = (rng.gen::<f64>().sqrt(), rng.gen());
        let (wa, wb, wc) = (1.0 - r1, r1 * (1.0 - r2), r1 * r2);
        points.push(std::array::from_fn(|k| wa * a[k] + wb * b[k] + wc * c[k]));
        let nrm = cross(sub(b, a), sub(c, a));
        normals.push(scale(nrm, 1.0 / norm(nrm)));
    }
    (points, normals)
}

/// Unsigned distance from each point to the mesh surface (exact point-triangle distance through
/// an AABB BVH over the triangles), in parallel. Infinite for a mesh without faces.
pub fn point_to_mesh_distances(mesh: &TriangleMesh, points: &[[f64; 3]]) -> Vec<f64> {
    let bvh = Bvh::new(mesh);
    points
        .par_iter()
        .map(|p| bvh.distance_squared(*p).sqrt())
        .collect()
}

/// Bounding-volume hierarchy over a mesh's triangles.
struct Bvh {
    triangles: Vec<[[f64; 3]; 3]>,
    nodes: Vec<Node>,
}

/// A BVH node: leaves cover `triangles[start..start + count]`, inner nodes have children at
/// `start` and `start + 1` in `nodes`.
struct Node {
    lo: [f64; 3],
    hi: [f64; 3],
    start: usize,
    count: usize,
}

impl Bvh {
    fn new(mesh: &TriangleMesh) -> Self {
        let mut triangles: Vec<[[f64; 3]; 3]> =
            mesh.faces.iter().map(|f| corners(mesh, f)).collect();
        let mut nodes = Vec::with_capacity(2 * triangles.len() / LEAF_SIZE + 1);
        if !triangles.is_empty() {
            nodes.push(Node {
                lo: [0.0; 3],
                hi: [0.0; 3],
                start: 0,
                count: triangles.len(),
            });
            Self::split(&mut triangles, &mut nodes, 0);
        }
        Self { triangles, nodes }
    }

    /// Fits node `ni`'s box and, if it holds more than a leaf's worth, splits its triangles at
    /// the median centroid along the longest box axis.
    fn split(triangles: &mut [[[f64; 3]; 3]], nodes: &mut Vec<Node>, ni: usize) {
        let (start, count) = (nodes[ni].start, nodes[ni].count);
        let tris = &mut triangles[start..start + count];
        let (lo, hi) =
            bounding_box(tris.iter().flatten()).expect("BVH nodes hold at least one triangle");
        (nodes[ni].lo, nodes[ni].hi) = (lo, hi);
        if count <= LEAF_SIZE {
            return;
        }
        let axis = (0..3)
            .max_by(|&a, &b| (hi[a] - lo[a]).total_cmp(&(hi[b] - lo[b])))
            .unwrap_or(0);
        let centroid = |t: &[[f64; 3]; 3]| t[0][axis] + t[1][axis] + t[2][axis];
        let half = count / 2;
        tris.select_nth_unstable_by(half, |a, b| centroid(a).total_cmp(&centroid(b)));
        let first = nodes.len();
        nodes.push(Node {
            lo,
            hi,
            start,
            count: half,
        });
        nodes.push(Node {
            lo,
            hi,
            start: start + half,
            count: count - half,
        });
        (nodes[ni].start, nodes[ni].count) = (first, 0);
        Self::split(triangles, nodes, first);
        Self::split(triangles, nodes, first + 1);
    }

    fn distance_squared(&self, p: [f64; 3]) -> f64 {
        let mut best = f64::INFINITY;
        let mut stack = Vec::with_capacity(64);
        if !self.nodes.is_empty() {
            stack.push((0usize, box_distance_squared(&self.nodes[0], p)));
        }
        while let Some((ni, d)) = stack.pop() {
            if d >= best {
                continue;
            }
            let node = &self.nodes[ni];
            if node.count > 0 {
                for t in &self.triangles[node.start..node.start + node.count] {
                    best = best.min(point_triangle_distance_squared(p, t));
                }
            } else {
                let (a, b) = (node.start, node.start + 1);
                let (da, db) = (
                    box_distance_squared(&self.nodes[a], p),
                    box_distance_squared(&self.nodes[b], p),
                );
                // push the farther child first so the nearer is explored first
                if da < db {
                    stack.extend([(b, db), (a, da)]);
                } else {
                    stack.extend([(a, da), (b, db)]);
                }
            }
        }
        best
    }
}

fn box_distance_squared(node: &Node, p: [f64; 3]) -> f64 {
    (0..3)
        .map(|a| (node.lo[a] - p[a]).max(p[a] - node.hi[a]).max(0.0).powi(2))
        .sum()
}

/// Squared distance from `p` to the closest point of triangle `t` (Ericson, Real-Time
/// Collision Detection, 5.1.5: classify `p` against the Voronoi regions of vertices, edges, face).
pub(crate) fn point_triangle_distance_squared(p: [f64; 3], t: &[[f64; 3]; 3]) -> f64 {
    let [a, b, c] = *t;
    let (ab, ac, ap) = (sub(b, a), sub(c, a), sub(p, a));
    let (d1, d2) = (dot(ab, ap), dot(ac, ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return norm2(ap);
    }
    let bp = sub(p, b);
    let (d3, d4) = (dot(ab, bp), dot(ac, bp));
    if d3 >= 0.0 && d4 <= d3 {
        return norm2(bp);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return norm2(sub(ap, scale(ab, d1 / (d1 - d3))));
    }
    let cp = sub(p, c);
    let (d5, d6) = (dot(ab, cp), dot(ac, cp));
    if d6 >= 0.0 && d5 <= d6 {
        return norm2(cp);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return norm2(sub(ap, scale(ac, d2 / (d2 - d6))));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && d4 - d3 >= 0.0 && d5 - d6 >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return norm2(sub(bp, scale(sub(c, b), w)));
    }
    let denom = va + vb + vc;
    if denom <= 0.0 {
        // degenerate (zero-area) triangle: its closest point lies on one of its edges
        return [(a, b), (b, c), (c, a)]
            .iter()
            .map(|&(u, v)| point_segment_distance_squared(p, u, v))
            .fold(f64::INFINITY, f64::min);
    }
    let (v, w) = (vb / denom, vc / denom);
    norm2(sub(ap, add(scale(ab, v), scale(ac, w))))
}

fn point_segment_distance_squared(p: [f64; 3], u: [f64; 3], v: [f64; 3]) -> f64 {
    let uv = sub(v, u);
    let len2 = norm2(uv);
    let t = if len2 > 0.0 {
        (dot(sub(p, u), uv) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    norm2(sub(sub(p, u), scale(uv, t)))
}

fn corners(mesh: &TriangleMesh, f: &[u32; 3]) -> [[f64; 3]; 3] {
    f.map(|i| mesh.vertices[i as usize])
}

pub(crate) fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

fn scale(a: [f64; 3], s: f64) -> [f64; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}

pub(crate) fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

pub(crate) fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

pub(crate) fn norm2(a: [f64; 3]) -> f64 {
    dot(a, a)
}

pub(crate) fn norm(a: [f64; 3]) -> f64 {
    norm2(a).sqrt()
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// Unit cube [0,1]^3, 12 triangles wound outward.
    pub(crate) fn cube() -> TriangleMesh {
        let vertices = (0..8)
            .map(|i| [(i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64])
            .collect();
        let quads = [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ];
        let faces = quads
            .iter()
            .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
            .collect();
        TriangleMesh { vertices, faces }
    }

    fn tetrahedron() -> TriangleMesh {
        TriangleMesh {
            vertices: vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            faces: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
        }
    }

    #[test]
    fn closed_meshes_by_hand() {
        let t = topology(&cube());
        assert_eq!((t.vertices, t.edges, t.faces), (8, 18, 12));
        assert_eq!(
            (
                t.boundary_edges,
                t.non_manifold_edges,
                t.inconsistent_orientation_edges
            ),
            (0, 0, 0)
        );
        assert_eq!(
            (t.components, t.euler_characteristic, t.genus()),
            (1, 2, Some(0))
        );
        assert!((signed_volume(&cube()) - 1.0).abs() < 1e-12);

        let tet = tetrahedron();
        let t = topology(&tet);
        assert_eq!(
            (t.vertices, t.edges, t.faces, t.euler_characteristic),
            (4, 6, 4, 2)
        );
        assert_eq!(t.genus(), Some(0));
        assert!((signed_volume(&tet) - 1.0 / 6.0).abs() < 1e-12);
    }

    #[test]
    fn open_flipped_and_multi_component() {
        let mut open = cube();
        open.faces.truncate(10);
        let t = topology(&open);
        assert_eq!(t.boundary_edges, 4);
        assert!(!t.is_closed_manifold());
        assert_eq!(t.genus(), None);

        let mut flipped = cube();
        flipped.faces[3].swap(1, 2);
        let t = topology(&flipped);
        assert!(t.is_closed_manifold());
        assert_eq!(t.inconsistent_orientation_edges, 3);
        assert_eq!(t.genus(), None);

        let mut inverted = tetrahedron();
        inverted.faces.iter_mut().for_each(|f| f.swap(1, 2));
        assert!(signed_volume(&inverted) < 0.0);

        let mut two = cube();
        let shift = two.vertices.len() as u32;
        let other = tetrahedron();
        two.vertices
            .extend(other.vertices.iter().map(|v| [v[0] + 5.0, v[1], v[2]]));
        two.faces
            .extend(other.faces.iter().map(|f| f.map(|i| i + shift)));
        let t = topology(&two);
        assert_eq!(
            (t.components, t.euler_characteristic, t.genus()),
            (2, 4, None)
        );

        let mut fin = tetrahedron();
        fin.vertices.push([1.0, 1.0, 1.0]);
        fin.faces.push([1, 2, 4]);
        assert_eq!(topology(&fin).non_manifold_edges, 1);
    }

    fn brute_distance(mesh: &TriangleMesh, p: [f64; 3]) -> f64 {
        mesh.faces
            .iter()
            .map(|f| point_triangle_distance_squared(p, &corners(mesh, f)))
            .fold(f64::INFINITY, f64::min)
            .sqrt()
    }

    #[test]
    fn point_triangle_closed_forms() {
        let t = [[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 2.0, 0.0]];
        let d = |p| point_triangle_distance_squared(p, &t).sqrt();
        assert!((d([0.5, 0.5, 3.0]) - 3.0).abs() < 1e-12); // above the interior
        assert!((d([0.5, 0.5, -0.25]) - 0.25).abs() < 1e-12);
        assert!((d([-1.0, -1.0, 1.0]) - 3f64.sqrt()).abs() < 1e-12); // vertex a region
        assert!((d([3.0, 0.0, 0.0]) - 1.0).abs() < 1e-12); // vertex b
        assert!((d([0.0, 2.5, 0.0]) - 0.5).abs() < 1e-12); // vertex c
        assert!((d([1.0, -2.0, 0.0]) - 2.0).abs() < 1e-12); // edge ab
        assert!((d([-1.0, 1.0, 1.0]) - 2f64.sqrt()).abs() < 1e-12); // edge ac
        assert!((d([2.0, 2.0, 0.0]) - 2f64.sqrt()).abs() < 1e-12); // hypotenuse bc
        let degenerate = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]];
        assert!(
            (point_triangle_distance_squared([1.5, 1.0, 0.0], &degenerate) - 1.0).abs() < 1e-12
        );
    }

    #[test]
    fn bvh_matches_brute_force() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        // a random triangle soup plus the cube
        let mut mesh = cube();
        for _ in 0..300 {
            let base = mesh.vertices.len() as u32;
            let c: [f64; 3] = std::array::from_fn(|_| rng.gen_range(-2.0..2.0));
            for _ in 0..3 {
                mesh.vertices
                    .push(std::array::from_fn(|a| c[a] + rng.gen_range(-0.3..0.3)));
            }
            mesh.faces.push([base, base + 1, base + 2]);
        }
        let points: Vec<[f64; 3]> = (0..500)
            .map(|_| std::array::from_fn(|_| rng.gen_range(-3.0..3.0)))
            .collect();
        let fast = point_to_mesh_distances(&mesh, &points);
        for (p, d) in points.iter().zip(&fast) {
            assert!((d - brute_distance(&mesh, *p)).abs() < 1e-12);
        }
        // closed forms on the cube
        let cube_d = point_to_mesh_distances(
            &cube(),
            &[
                [0.5, 0.5, 0.5],
                [0.5, 0.5, 3.0],
                [2.0, 2.0, 0.5],
                [0.2, 0.3, 0.5],
            ],
        );
        let want = [0.5, 2.0, 2f64.sqrt(), 0.2];
        for (d, w) in cube_d.iter().zip(want) {
            assert!((d - w).abs() < 1e-12, "{d} vs {w}");
        }
        assert_eq!(
            point_to_mesh_distances(
                &TriangleMesh {
                    vertices: vec![],
                    faces: vec![]
                },
                &[[0.0; 3]]
            ),
            vec![f64::INFINITY]
        );
    }

    #[test]
    fn surface_samples_lie_on_faces() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mesh = cube();
        let (pts, normals) = sample_surface(&mesh, 6000, &mut rng);
        assert_eq!((pts.len(), normals.len()), (6000, 6000));
        let mut per_face = [0usize; 6];
        for (p, n) in pts.iter().zip(&normals) {
            assert!(brute_distance(&mesh, *p) < 1e-12);
            // the normal is the outward axis of the face the point is on
            let axis = (0..3).find(|&a| n[a].abs() > 0.5).unwrap();
            assert!((n[axis].abs() - 1.0).abs() < 1e-12);
            assert!((p[axis] - if n[axis] > 0.0 { 1.0 } else { 0.0 }).abs() < 1e-12);
            per_face[axis * 2 + usize::from(n[axis] > 0.0)] += 1;
        }
        // equal-area faces get ~1000 samples each (std ~29)
        assert!(
            per_face.iter().all(|&c| (850..1150).contains(&c)),
            "{per_face:?}"
        );
        assert!(sample_surface(
            &TriangleMesh {
                vertices: vec![],
                faces: vec![]
            },
            5,
            &mut rng
        )
        .0
        .is_empty());
    }
}
