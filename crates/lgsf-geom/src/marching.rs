//! Zero-level-set extraction that evaluates the field only near the surface.
//!
//! # Algorithm
//!
//! The box is covered by a lattice of `resolution` cells along its longest side; each cubic cell
//! is split into six tetrahedra around its main diagonal (the Kuhn/Freudenthal split: corner
//! `0 -> 0 + e_a -> 0 + e_a + e_b -> 1` for each order `a, b, c` of the axes). Every cell is split
//! the same way, so each square face is cut by the same diagonal from both sides and the
//! tetrahedra form one simplicial complex of the whole box. Marching tetrahedra then polygonizes
//! the piecewise-linear interpolant of the field on that complex: each vertex is classified
//! inside (`f >= 0`: an exact zero is treated as a tiny positive value, NaN as outside), so zero
//! is never a vertex value and the zero set of the interpolant is a 2-manifold. One output
//! vertex is made per crossed lattice edge (shared by every tetrahedron around that edge), each
//! tetrahedron contributes one triangle or one quad, and a quad's diagonal joins two opposite
//! edges of its tetrahedron, which no other tetrahedron contains. Hence every mesh edge is shared
//! by exactly two triangles where the surface stays inside the box: the mesh is watertight and
//! manifold, with no ambiguous cases to resolve. Triangles are wound counter-clockwise seen from
//! the outside (normals toward decreasing f). Exact zeros can produce zero-area triangles (a
//! crossing at a lattice vertex); they are kept, since dropping them would open the mesh.
//!
//! # Sparsity
//!
//! Evaluation is coarse to fine. The field is first evaluated at the corners of cells 8 final
//! cells wide. A cell is kept when its corners change sign or the smallest `|f|` at a corner is
//! below the cell diagonal (a signed-distance-like field cannot reach zero further away); kept
//! cells are split into 8 children and tested again, down to final cells, whose crossed
//! tetrahedra are polygonized. Values are cached per lattice vertex, so each is evaluated once.
//! For a Lipschitz-1 field every final cell containing the surface survives, because all its
//! ancestors contain the same zero. Where the field is steeper than that, the surface is then
//! followed: a kept final cell whose face has corners of both signs pulls in the neighbour
//! across that face, repeatedly, so the mesh is closed wherever one cell of each connected
//! piece was found. The work is proportional to the surface area in cells, not the volume.

use std::collections::{HashMap, HashSet};
use std::hash::{BuildHasherDefault, Hasher};

use lgsf_io::TriangleMesh;
use rayon::prelude::*;

/// Refinement levels: the coarsest cells are `2^LEVELS` final cells wide.
const LEVELS: u32 = 3;
/// Final cells polygonized per parallel task.
const CELLS_PER_TASK: usize = 4096;
/// Most points handed to the field in one call.
const BATCH: usize = 65_536;

/// The six Kuhn tetrahedra of a cell, as corner numbers `x | y << 1 | z << 2`, each listed
/// in positive orientation (`det(v1 - v0, v2 - v0, v3 - v0) > 0`).
const TETS: [[usize; 4]; 6] = [
    [0, 1, 3, 7],
    [0, 2, 6, 7],
    [0, 4, 5, 7],
    [0, 1, 7, 5],
    [0, 4, 7, 6],
    [0, 2, 7, 3],
];

/// Even permutations of a tetrahedron's corners putting corner `i` first.
const EVEN_FIRST: [[usize; 4]; 4] = [[0, 1, 2, 3], [1, 0, 3, 2], [2, 3, 0, 1], [3, 2, 1, 0]];

/// The box and the fineness of the extraction lattice.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GridSpec {
    /// Lower corner of the box.
    pub min: [f32; 3],
    /// Upper corner of the box (each coordinate greater than `min`'s).
    pub max: [f32; 3],
    /// Cells along the longest side (at least 1); the other sides get as many cells as make
    /// them closest to cubic while still spanning the box exactly.
    pub resolution: usize,
}

/// An undirected lattice edge, by the ids of its end vertices (smaller first).
type EdgeKey = (u64, u64);

/// The extraction lattice: vertex `(i, j, k)` sits at `min + (i, j, k) * step`.
struct Lattice {
    cells: [usize; 3],
    min: [f64; 3],
    step: [f64; 3],
}

impl Lattice {
    fn new(grid: &GridSpec) -> Self {
        assert!(
            grid.resolution >= 1,
            "GridSpec::resolution must be at least 1"
        );
        let extent: [f64; 3] =
            std::array::from_fn(|a| f64::from(grid.max[a]) - f64::from(grid.min[a]));
        assert!(
            extent.iter().all(|&e| e > 0.0 && e.is_finite()),
            "GridSpec needs max > min on every axis"
        );
        let longest = extent.iter().copied().fold(0.0, f64::max);
        let h = longest / grid.resolution as f64;
        let cells = extent.map(|e| ((e / h - 1e-9).ceil() as usize).max(1));
        Self {
            cells,
            min: grid.min.map(f64::from),
            step: std::array::from_fn(|a| extent[a] / cells[a] as f64),
        }
    }

    fn id(&self, v: [usize; 3]) -> u64 {
        ((v[0] * (self.cells[1] + 1) + v[1]) * (self.cells[2] + 1) + v[2]) as u64
    }

    fn coords(&self, id: u64) -> [usize; 3] {
        let id = id as usize;
        let (ny, nz) = (self.cells[1] + 1, self.cells[2] + 1);
        [id / (ny * nz), (id / nz) % ny, id % nz]
    }

    fn position(&self, id: u64) -> [f64; 3] {
        let v = self.coords(id);
        std::array::from_fn(|a| self.min[a] + v[a] as f64 * self.step[a])
    }

    /// Upper corner of the cell `size` final cells wide at `lo`, clipped to the lattice.
    fn cell_hi(&self, lo: [usize; 3], size: usize) -> [usize; 3] {
        std::array::from_fn(|a| (lo[a] + size).min(self.cells[a]))
    }

    /// Ids of the eight corners of the cell `size` final cells wide at `lo` (clipped).
    fn corner_ids(&self, lo: [usize; 3], size: usize) -> [u64; 8] {
        let hi = self.cell_hi(lo, size);
        std::array::from_fn(|c| {
            self.id(std::array::from_fn(|a| {
                if c >> a & 1 == 1 {
                    hi[a]
                } else {
                    lo[a]
                }
            }))
        })
    }

    /// Whether the cell `size` final cells wide at `lo` may contain the surface: its corners
    /// change sign or one is closer to zero than the cell diagonal.
    fn may_contain_surface(&self, values: &Values, lo: [usize; 3], size: usize) -> bool {
        let hi = self.cell_hi(lo, size);
        let diagonal = (0..3)
            .map(|a| ((hi[a] - lo[a]) as f64 * self.step[a]).powi(2))
            .sum::<f64>()
            .sqrt();
        let v = self.corner_ids(lo, size).map(|id| values[&id]);
        v.iter().any(|&x| inside(x)) != v.iter().all(|&x| inside(x))
            || v.iter().any(|&x| f64::from(x.abs()) < diagonal)
    }

    /// Lower corners of the (up to 8) children, `half` final cells wide, of the cell at `lo`.
    fn children(&self, lo: [usize; 3], half: usize) -> impl Iterator<Item = [usize; 3]> + '_ {
        (0..8)
            .map(move |c| std::array::from_fn(|a| lo[a] + if c >> a & 1 == 1 { half } else { 0 }))
            .filter(|child: &[usize; 3]| (0..3).all(|a| child[a] < self.cells[a]))
    }

    /// Lower corners of all cells `size` final cells wide, x-major.
    fn all_cells(&self, size: usize) -> Vec<[usize; 3]> {
        let n = self.cells;
        (0..n[0])
            .step_by(size)
            .flat_map(|i| {
                (0..n[1])
                    .step_by(size)
                    .flat_map(move |j| (0..n[2]).step_by(size).map(move |k| [i, j, k]))
            })
            .collect()
    }

    /// Ids of all lattice vertices in the box `lo..=hi`, x-major.
    fn vertex_ids(&self, lo: [usize; 3], hi: [usize; 3]) -> impl Iterator<Item = u64> + '_ {
        (lo[0]..=hi[0]).flat_map(move |i| {
            (lo[1]..=hi[1]).flat_map(move |j| (lo[2]..=hi[2]).map(move |k| self.id([i, j, k])))
        })
    }
}

/// A field callback: fills `values` for a batch of `points` (positive inside).
type Field<'a> = dyn FnMut(&[[f32; 3]], &mut [f32]) + 'a;

/// Hashes lattice ids (already well spread integers) with one multiply-xorshift instead of
/// SipHash; lookups dominate polygonization time.
#[derive(Default)]
struct IdHasher(u64);

impl Hasher for IdHasher {
    fn finish(&self) -> u64 {
        let h = self.0.wrapping_mul(0x9E37_79B9_7F4A_7C15);
        h ^ (h >> 29)
    }

    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0.rotate_left(8) ^ u64::from(b)).wrapping_mul(0x100_0000_01B3);
        }
    }

    fn write_u64(&mut self, n: u64) {
        self.0 = (self.0.rotate_left(23) ^ n).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    }
}

/// Hash map keyed by lattice ids (or pairs of them).
type IdMap<K, V> = HashMap<K, V, BuildHasherDefault<IdHasher>>;
/// Set of lattice ids.
type IdSet = HashSet<u64, BuildHasherDefault<IdHasher>>;

/// Field values cached per lattice vertex id.
type Values = IdMap<u64, f32>;

fn inside(v: f32) -> bool {
    v >= 0.0
}

/// Evaluates the field at the lattice vertices `ids` not cached yet, in batches.
fn evaluate(lattice: &Lattice, field: &mut Field<'_>, values: &mut Values, mut ids: Vec<u64>) {
    ids.sort_unstable();
    ids.dedup();
    ids.retain(|id| !values.contains_key(id));
    let mut out = Vec::with_capacity(BATCH.min(ids.len()));
    for chunk in ids.chunks(BATCH) {
        let points: Vec<[f32; 3]> = chunk
            .iter()
            .map(|&id| lattice.position(id).map(|x| x as f32))
            .collect();
        out.clear();
        out.resize(chunk.len(), 0.0);
        field(&points, &mut out);
        values.extend(chunk.iter().copied().zip(out.iter().copied()));
    }
}

/// Extracts the zero level set of `field` inside `grid` as a triangle mesh (vertices in the
/// grid's coordinates, faces wound outward). `field` fills `values` for a batch of up to 65,536
/// `points`; it must be positive inside and negative outside. See the module docs for the
/// algorithm and its guarantees. Panics if `grid` is empty or has `resolution == 0`.
pub fn extract_isosurface(grid: &GridSpec, field: &mut Field<'_>) -> TriangleMesh {
    let lattice = Lattice::new(grid);
    let mut values = Values::default();
    let mut cells = lattice.all_cells(1 << LEVELS);
    for level in (1..=LEVELS).rev() {
        let size = 1 << level;
        evaluate(
            &lattice,
            field,
            &mut values,
            cells
                .iter()
                .flat_map(|&c| lattice.corner_ids(c, size))
                .collect(),
        );
        cells = cells
            .into_iter()
            .filter(|&c| lattice.may_contain_surface(&values, c, size))
            .flat_map(|c| lattice.children(c, size / 2))
            .collect();
    }
    let mut kept: IdSet = cells.iter().map(|&c| lattice.id(c)).collect();
    let mut frontier = cells.clone();
    while !frontier.is_empty() {
        evaluate(
            &lattice,
            field,
            &mut values,
            frontier
                .iter()
                .flat_map(|&c| lattice.corner_ids(c, 1))
                .collect(),
        );
        let next: Vec<[usize; 3]> = frontier
            .iter()
            .flat_map(|&c| leaking_neighbours(&lattice, &values, c))
            .filter(|&n| kept.insert(lattice.id(n)))
            .collect();
        cells.extend_from_slice(&next);
        frontier = next;
    }
    cells.sort_unstable_by_key(|&c| lattice.id(c));
    polygonize(&lattice, &values, &cells)
}

/// Neighbours of final cell `c` across faces that the surface crosses (face corners of both signs).
fn leaking_neighbours(lattice: &Lattice, values: &Values, c: [usize; 3]) -> Vec<[usize; 3]> {
    let mut out = Vec::new();
    for axis in 0..3 {
        for side in 0..2 {
            let neighbour = if side == 0 {
                c[axis].checked_sub(1)
            } else {
                Some(c[axis] + 1).filter(|&x| x < lattice.cells[axis])
            };
            let Some(coord) = neighbour else { continue };
            let (mut lo, mut hi) = (c, lattice.cell_hi(c, 1));
            (lo[axis], hi[axis]) = if side == 0 {
                (c[axis], c[axis])
            } else {
                (hi[axis], hi[axis])
            };
            let mut signs = lattice.vertex_ids(lo, hi).map(|id| inside(values[&id]));
            let first = signs.next().unwrap_or(false);
            if signs.any(|s| s != first) {
                let mut n = c;
                n[axis] = coord;
                out.push(n);
            }
        }
    }
    out
}

/// Marching tetrahedra over the final `cells` (whose corners must all be in `values`), in
/// parallel chunks; vertices are numbered in cell order, so the output is deterministic.
fn polygonize(lattice: &Lattice, values: &Values, cells: &[[usize; 3]]) -> TriangleMesh {
    let per_task: Vec<Vec<[EdgeKey; 3]>> = cells
        .par_chunks(CELLS_PER_TASK)
        .map(|chunk| {
            let mut out = Vec::new();
            for &c in chunk {
                cell_triangles(lattice, values, c, &mut out);
            }
            out
        })
        .collect();
    let mut vertex_of: IdMap<EdgeKey, u32> = IdMap::default();
    let mut mesh = TriangleMesh::default();
    for tri in per_task.iter().flatten() {
        let face = tri.map(|key| {
            *vertex_of.entry(key).or_insert_with(|| {
                let (pa, pb) = (lattice.position(key.0), lattice.position(key.1));
                let (fa, fb) = (f64::from(values[&key.0]), f64::from(values[&key.1]));
                let t = fa / (fa - fb);
                let t = if t.is_finite() {
                    t.clamp(0.0, 1.0)
                } else {
                    0.5
                };
                mesh.vertices
                    .push(std::array::from_fn(|a| pa[a] + t * (pb[a] - pa[a])));
                (mesh.vertices.len() - 1) as u32
            })
        });
        mesh.faces.push(face);
    }
    mesh
}

/// Appends the triangles (as crossed edges) of final cell `c`.
fn cell_triangles(lattice: &Lattice, values: &Values, c: [usize; 3], out: &mut Vec<[EdgeKey; 3]>) {
    let ids = lattice.corner_ids(c, 1);
    let inside_corner = ids.map(|id| inside(values[&id]));
    if inside_corner.iter().all(|&s| s == inside_corner[0]) {
        return;
    }
    for tet in TETS {
        tet_triangles(tet.map(|k| ids[k]), tet.map(|k| inside_corner[k]), out);
    }
}

/// The surface piece of one positively oriented tetrahedron with vertex ids `g` and inside flags
/// `s`, wound so that normals point from inside to outside corners.
fn tet_triangles(g: [u64; 4], s: [bool; 4], out: &mut Vec<[EdgeKey; 3]>) {
    let edge = |a: usize, b: usize| (g[a].min(g[b]), g[a].max(g[b]));
    match s.iter().filter(|&&x| x).count() {
        1 | 3 => {
            // the corner alone on its side, moved first by an even permutation
            let lone = (0..4)
                .find(|&i| s.iter().filter(|&&x| x == s[i]).count() == 1)
                .unwrap_or(0);
            let [a, b, c, d] = EVEN_FIRST[lone];
            // (ab, ac, ad) faces away from a: outward when a is inside
            out.push(if s[a] {
                [edge(a, b), edge(a, c), edge(a, d)]
            } else {
                [edge(a, b), edge(a, d), edge(a, c)]
            });
        }
        2 => {
            // order as (inside, inside, outside, outside) with even parity
            let mut p: Vec<usize> = (0..4)
                .filter(|&i| s[i])
                .chain((0..4).filter(|&i| !s[i]))
                .collect();
            let inversions = (0..4)
                .flat_map(|i| (i + 1..4).map(move |j| (i, j)))
                .filter(|&(i, j)| p[i] > p[j])
                .count();
            if inversions % 2 == 1 {
                p.swap(2, 3);
            }
            let [a, b, c, d] = [p[0], p[1], p[2], p[3]];
            // the quad (ac, ad, bd, bc) faces the outside corners c, d
            out.push([edge(a, c), edge(a, d), edge(b, d)]);
            out.push([edge(a, c), edge(b, d), edge(b, c)]);
        }
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::{signed_volume, topology};

    fn unit_box(resolution: usize) -> GridSpec {
        GridSpec {
            min: [-0.5; 3],
            max: [0.5; 3],
            resolution,
        }
    }

    fn sphere(r: f32) -> impl FnMut(&[[f32; 3]], &mut [f32]) {
        move |p, out| {
            for (x, o) in p.iter().zip(out.iter_mut()) {
                *o = r - (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt();
            }
        }
    }

    /// Dense reference: evaluate every lattice vertex, polygonize every cell.
    fn dense(grid: &GridSpec, field: &mut Field<'_>) -> (TriangleMesh, usize) {
        let lattice = Lattice::new(grid);
        let ids: Vec<u64> = lattice.vertex_ids([0; 3], lattice.cells).collect();
        let points: Vec<[f32; 3]> = ids
            .iter()
            .map(|&id| lattice.position(id).map(|x| x as f32))
            .collect();
        let mut out = vec![0.0; points.len()];
        field(&points, &mut out);
        let values: Values = ids.iter().copied().zip(out).collect();
        let n = lattice.cells;
        let cells: Vec<[usize; 3]> = (0..n[0])
            .flat_map(|i| (0..n[1]).flat_map(move |j| (0..n[2]).map(move |k| [i, j, k])))
            .collect();
        (polygonize(&lattice, &values, &cells), points.len())
    }

    fn counted<'a>(
        mut f: impl FnMut(&[[f32; 3]], &mut [f32]) + 'a,
        count: &'a mut usize,
        max_batch: &'a mut usize,
    ) -> impl FnMut(&[[f32; 3]], &mut [f32]) + 'a {
        move |p, out| {
            *count += p.len();
            *max_batch = (*max_batch).max(p.len());
            f(p, out)
        }
    }

    #[test]
    fn kuhn_tetrahedra_are_positive_and_fill_the_cube() {
        let corner = |c: usize| [(c & 1) as f64, (c >> 1 & 1) as f64, (c >> 2 & 1) as f64];
        let mut volume = 0.0;
        for t in TETS {
            let [a, b, c, d] = t.map(corner);
            let det = crate::mesh::dot(
                crate::mesh::sub(b, a),
                crate::mesh::cross(crate::mesh::sub(c, a), crate::mesh::sub(d, a)),
            );
            assert!((det - 1.0).abs() < 1e-12, "{t:?}");
            volume += det / 6.0;
        }
        assert!((volume - 1.0).abs() < 1e-12);
        for (i, p) in EVEN_FIRST.iter().enumerate() {
            assert_eq!(p[0], i);
            let inversions = (0..4)
                .flat_map(|x| (x + 1..4).map(move |y| (x, y)))
                .filter(|&(x, y)| p[x] > p[y])
                .count();
            assert_eq!(inversions % 2, 0);
        }
    }

    #[test]
    fn sphere_is_closed_outward_and_accurate() {
        let r = 0.3;
        let mesh = extract_isosurface(&unit_box(64), &mut sphere(r));
        let t = topology(&mesh);
        assert!(t.is_closed_manifold(), "{t:?}");
        assert_eq!(t.inconsistent_orientation_edges, 0);
        assert_eq!(t.genus(), Some(0), "{t:?}");
        let volume = signed_volume(&mesh);
        let exact = 4.0 / 3.0 * std::f64::consts::PI * f64::from(r).powi(3);
        assert!(
            volume > 0.0 && (volume / exact - 1.0).abs() < 0.02,
            "{volume} vs {exact}"
        );
        let h = 1.0 / 64.0;
        for v in &mesh.vertices {
            let d = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            assert!((d - f64::from(r)).abs() < 0.05 * h, "{d}");
        }
        // every face normal points away from the centre
        for f in &mesh.faces {
            let [a, b, c] = f.map(|i| mesh.vertices[i as usize]);
            let n = crate::mesh::cross(crate::mesh::sub(b, a), crate::mesh::sub(c, a));
            assert!(crate::mesh::dot(n, a) >= 0.0);
        }
    }

    #[test]
    fn torus_has_genus_one() {
        let (big, small) = (0.3f32, 0.1f32);
        let mut torus = |p: &[[f32; 3]], out: &mut [f32]| {
            for (x, o) in p.iter().zip(out.iter_mut()) {
                let q = (x[0] * x[0] + x[1] * x[1]).sqrt() - big;
                *o = small - (q * q + x[2] * x[2]).sqrt();
            }
        };
        let grid = GridSpec {
            min: [-0.5, -0.5, -0.2],
            max: [0.5, 0.5, 0.2],
            resolution: 80,
        };
        let mesh = extract_isosurface(&grid, &mut torus);
        let t = topology(&mesh);
        assert_eq!(t.genus(), Some(1), "{t:?}");
        let exact = 2.0 * std::f64::consts::PI.powi(2) * f64::from(big) * f64::from(small).powi(2);
        assert!((signed_volume(&mesh) / exact - 1.0).abs() < 0.03);
    }

    #[test]
    fn sparse_equals_dense_and_evaluates_far_less() {
        // a smooth non-spherical field: an ellipsoid-ish blob with a bump
        let mut blob = |p: &[[f32; 3]], out: &mut [f32]| {
            for (x, o) in p.iter().zip(out.iter_mut()) {
                let r = ((x[0] / 1.2).powi(2) + x[1] * x[1] + (x[2] / 0.8).powi(2)).sqrt();
                *o = 0.3 + 0.03 * (7.0 * x[0]).sin() * (5.0 * x[1]).cos() - r;
            }
        };
        let grid = GridSpec {
            min: [-0.5, -0.45, -0.4],
            max: [0.5, 0.45, 0.4],
            resolution: 72,
        };
        let (mut count, mut max_batch) = (0, 0);
        let sparse = extract_isosurface(&grid, &mut counted(&mut blob, &mut count, &mut max_batch));
        let (reference, dense_count) = dense(&grid, &mut blob);
        assert!(!sparse.faces.is_empty());
        assert_eq!(sparse, reference);
        assert!(count < dense_count, "{count} vs {dense_count}");
        assert!(topology(&sparse).genus() == Some(0));

        let (mut count, mut max_batch) = (0, 0);
        let mesh = extract_isosurface(
            &unit_box(128),
            &mut counted(sphere(0.3), &mut count, &mut max_batch),
        );
        let dense_count = 129usize.pow(3);
        eprintln!(
            "sphere res 128: {count} evaluations vs {dense_count} dense, largest batch {max_batch}"
        );
        assert!(count * 8 < dense_count, "{count} vs {dense_count}");
        assert!(max_batch <= BATCH);
        assert!(topology(&mesh).is_closed_manifold());
    }

    #[test]
    fn leaking_surface_activates_neighbours() {
        // A field 50x steeper than a distance, so only corner sign changes keep cells. The
        // sphere's cap pokes 0.002 past the coarse lattice plane x = 0.25 (res 96: coarse planes
        // every 1/12) inside a coarse face's corners, so the coarse cell beyond holds surface but
        // no sign change; only following the surface across faces closes the mesh.
        let c = [0.0f32, -0.5 + 6.5 / 12.0, -0.5 + 6.5 / 12.0];
        let mut steep = |p: &[[f32; 3]], out: &mut [f32]| {
            for (x, o) in p.iter().zip(out.iter_mut()) {
                let d =
                    ((x[0] - c[0]).powi(2) + (x[1] - c[1]).powi(2) + (x[2] - c[2]).powi(2)).sqrt();
                *o = 50.0 * (0.252 - d);
            }
        };
        let mesh = extract_isosurface(&unit_box(96), &mut steep);
        let (reference, _) = dense(&unit_box(96), &mut steep);
        assert_eq!(topology(&mesh).genus(), Some(0));
        assert_eq!(mesh, reference);
    }

    #[test]
    fn exact_zeros_and_empty_fields() {
        // a plane-bounded slab through lattice vertices (x = 0 exactly) and a cube SDF with
        // zeros on the lattice: still closed
        let mut cube = |p: &[[f32; 3]], out: &mut [f32]| {
            for (x, o) in p.iter().zip(out.iter_mut()) {
                *o = 0.25 - x.iter().fold(0.0f32, |m, c| m.max(c.abs()));
            }
        };
        let mesh = extract_isosurface(&unit_box(16), &mut cube);
        let t = topology(&mesh);
        assert_eq!(t.genus(), Some(0), "{t:?}");
        assert!(signed_volume(&mesh) > 0.0);
        let nothing = extract_isosurface(&unit_box(16), &mut |_: &[[f32; 3]], out: &mut [f32]| {
            out.fill(-1.0)
        });
        assert!(nothing.faces.is_empty() && nothing.vertices.is_empty());
    }

    #[test]
    fn lattice_spans_the_box() {
        let l = Lattice::new(&GridSpec {
            min: [0.0, 0.0, 0.0],
            max: [1.0, 0.5, 0.26],
            resolution: 10,
        });
        assert_eq!(l.cells, [10, 5, 3]);
        let far = l.position(l.id(l.cells));
        assert!((far[2] - 0.26).abs() < 1e-6 && (far[1] - 0.5).abs() < 1e-6);
        assert_eq!(l.coords(l.id([3, 4, 2])), [3, 4, 2]);
    }
}
