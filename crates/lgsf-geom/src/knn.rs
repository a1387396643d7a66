//! k-nearest-neighbour queries over f32 3D points (kiddo's immutable kd-tree).

use std::num::NonZeroUsize;

use kiddo::immutable::float::kdtree::ImmutableKdTree;
use kiddo::SquaredEuclidean;
use rayon::prelude::*;

/// Bucket size of the tree's leaves. The immutable tree splits at medians and lets leaves
/// grow past this size when points coincide, so any number of duplicates is fine.
const BUCKET: usize = 32;

/// A kd-tree over a fixed set of points; items are the points' indices in the input slice.
pub struct PointIndex {
    tree: ImmutableKdTree<f32, u32, 3, BUCKET>,
    len: usize,
}

impl PointIndex {
    /// Builds the index. Panics if there are more than `u32::MAX` points.
    pub fn new(points: &[[f32; 3]]) -> Self {
        assert!(
            u32::try_from(points.len()).is_ok(),
            "PointIndex holds at most u32::MAX points"
        );
        Self {
            tree: ImmutableKdTree::new_from_slice(points),
            len: points.len(),
        }
    }

    /// Number of indexed points.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the index holds no points.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Indices of the `k` nearest points (nearest first) and their Euclidean distances (not
    /// squared); fewer than `k` when the index holds fewer points.
    pub fn nearest(&self, q: [f32; 3], k: usize) -> Vec<(u32, f32)> {
        let Some(k) = NonZeroUsize::new(k.min(self.len)) else {
            return Vec::new();
        };
        self.tree
            .nearest_n::<SquaredEuclidean>(&q, k)
            .into_iter()
            .map(|n| (n.item, n.distance.sqrt()))
            .collect()
    }

    /// The `k` nearest indices for every query, row-major `|queries| x k`, nearest first,
    /// computed in parallel (rayon). When `k` exceeds [`PointIndex::len`] each row is padded
    /// with its farthest neighbour. Panics on an empty index with `k > 0`.
    pub fn nearest_batch(&self, queries: &[[f32; 3]], k: usize) -> Vec<u32> {
        let mut out = vec![0u32; queries.len() * k];
        if k == 0 {
            return out;
        }
        assert!(!self.is_empty(), "nearest_batch on an empty PointIndex");
        out.par_chunks_mut(k)
            .zip(queries.par_iter())
            .for_each(|(row, q)| {
                let found = self.nearest(*q, k);
                for (slot, j) in row.iter_mut().zip(
                    found
                        .iter()
                        .map(|n| n.0)
                        .chain(std::iter::repeat(found[found.len() - 1].0)),
                ) {
                    *slot = j;
                }
            });
        out
    }

    /// For each of `points` (the indexed points themselves), the distance to its `k`-th nearest
    /// neighbour excluding itself (`k >= 1`; clamped to `len - 1`, 0 for a single point), in
    /// parallel. Coincident duplicates count as neighbours at distance 0.
    pub fn kth_neighbor_distances(&self, points: &[[f32; 3]], k: usize) -> Vec<f32> {
        assert!(k >= 1, "kth_neighbor_distances needs k >= 1");
        let k = k.min(self.len.saturating_sub(1));
        if k == 0 {
            return vec![0.0; points.len()];
        }
        // The point itself is at distance 0, so the k-th neighbour excluding it is the
        // (k+1)-th including it, whichever duplicate the tree returns first.
        points
            .par_iter()
            .map(|p| self.nearest(*p, k + 1)[k].1)
            .collect()
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    pub(crate) fn random_points(n: usize, seed: u64) -> Vec<[f32; 3]> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| std::array::from_fn(|_| rng.gen_range(-0.5f32..0.5)))
            .collect()
    }

    /// Brute-force sorted distances from `q` to all points.
    pub(crate) fn brute_sorted(points: &[[f32; 3]], q: [f32; 3]) -> Vec<(u32, f32)> {
        let mut all: Vec<(u32, f32)> = points
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let d2: f64 = (0..3).map(|a| f64::from(p[a] - q[a]).powi(2)).sum();
                (i as u32, d2.sqrt() as f32)
            })
            .collect();
        all.sort_by(|a, b| a.1.total_cmp(&b.1));
        all
    }

    /// Brute-force sorted distances from point `i` of `points` to all the others.
    pub(crate) fn brute_others(points: &[[f32; 3]], i: usize) -> Vec<f32> {
        brute_sorted(points, points[i])
            .into_iter()
            .filter(|n| n.0 as usize != i)
            .map(|n| n.1)
            .collect()
    }

    fn dist(a: [f32; 3], b: [f32; 3]) -> f32 {
        (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f32>().sqrt()
    }

    #[test]
    fn nearest_matches_brute_force() {
        let pts = random_points(3000, 1);
        let index = PointIndex::new(&pts);
        assert_eq!(index.len(), 3000);
        let queries = random_points(200, 2);
        for k in [1, 4, 8, 33, 100] {
            let batch = index.nearest_batch(&queries, k);
            assert_eq!(batch.len(), queries.len() * k);
            for (qi, q) in queries.iter().enumerate() {
                let want = brute_sorted(&pts, *q);
                let got = index.nearest(*q, k);
                assert_eq!(got.len(), k);
                for (j, (idx, d)) in got.iter().enumerate() {
                    assert!(
                        (d - want[j].1).abs() < 1e-5,
                        "k={k} rank {j}: {d} vs {}",
                        want[j].1
                    );
                    assert!((dist(pts[*idx as usize], *q) - d).abs() < 1e-5);
                    let b = batch[qi * k + j];
                    assert!((dist(pts[b as usize], *q) - want[j].1).abs() < 1e-5);
                }
            }
        }
    }

    #[test]
    fn many_duplicates() {
        let mut pts = vec![[0.1f32, 0.2, 0.3]; 1000];
        pts.push([0.5, 0.5, 0.5]);
        let index = PointIndex::new(&pts);
        let got = index.nearest([0.1, 0.2, 0.3], 10);
        assert_eq!(got.len(), 10);
        assert!(got.iter().all(|&(i, d)| i < 1000 && d == 0.0));
        let far = index.nearest([0.5, 0.5, 0.5], 3);
        assert_eq!(far[0], (1000, 0.0));
        assert!((far[1].1 - dist([0.1, 0.2, 0.3], [0.5, 0.5, 0.5])).abs() < 1e-6);
        let kth = index.kth_neighbor_distances(&pts, 5);
        assert!(kth[..1000].iter().all(|&d| d == 0.0));
        assert!((kth[1000] - far[1].1).abs() < 1e-6);
        // all-identical cloud
        let same = PointIndex::new(&vec![[0.0f32; 3]; 1000]);
        assert_eq!(same.nearest_batch(&[[0.0; 3]], 8).len(), 8);
    }

    #[test]
    fn kth_neighbor_distances_exclude_self() {
        let pts = random_points(500, 5);
        let index = PointIndex::new(&pts);
        for k in [1, 3, 10] {
            let got = index.kth_neighbor_distances(&pts, k);
            for (i, d) in got.iter().enumerate() {
                assert!((d - brute_others(&pts, i)[k - 1]).abs() < 1e-5);
            }
        }
        // a line of points 1 apart: 2nd neighbour of an end point is 2 away
        let line: Vec<[f32; 3]> = (0..4).map(|i| [i as f32, 0.0, 0.0]).collect();
        let d = PointIndex::new(&line).kth_neighbor_distances(&line, 2);
        assert_eq!(d, vec![2.0, 1.0, 1.0, 2.0]);
        // k clamps to len - 1
        assert_eq!(
            PointIndex::new(&line).kth_neighbor_distances(&line, 99),
            vec![3.0, 2.0, 2.0, 3.0]
        );
        assert_eq!(
            PointIndex::new(&line[..1]).kth_neighbor_distances(&line[..1], 3),
            vec![0.0]
        );
    }

    #[test]
    fn small_index_pads_rows() {
        let pts = [[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0]];
        let index = PointIndex::new(&pts);
        assert_eq!(index.nearest([0.9, 0.0, 0.0], 5).len(), 2);
        assert_eq!(index.nearest_batch(&[[0.9, 0.0, 0.0]], 4), vec![1, 0, 0, 0]);
    }
}
