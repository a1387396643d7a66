//! Query points for fitting (method.md section 1): noisy copies of the cloud, each perturbed
//! by Gaussian noise scaled to the local point spacing, plus their nearest raw points.

use rand::Rng;
use rand_distr::StandardNormal;

use crate::knn::PointIndex;

/// Number of points from which a cloud gets the fixed 10 copies instead of `pool / N`.
const LARGE_CLOUD: usize = 100_000;
/// Copies made of a cloud with at least [`LARGE_CLOUD`] points.
const LARGE_CLOUD_COPIES: usize = 10;
/// Cloud size at which the noise scale starts to grow as `sqrt(N / SCALE_REFERENCE)`.
const SCALE_REFERENCE: f64 = 20_000.0;

/// Parameters of the query set.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct QuerySampling {
    /// Neighbour rank whose distance sets each point's noise std (xi; clamped to `1..=N - 1`).
    pub dis_k: usize,
    /// Base noise scale (0.15 in NeuralGF), grown by `max(1, sqrt(N / 20000))`.
    pub scale_base: f64,
    /// Target number of queries for clouds under 100,000 points (1e6 in NeuralGF).
    pub pool: usize,
    /// Raw nearest neighbours kept per query (K = 8).
    pub knn_k: usize,
}

/// Sampled query points and their nearest raw points.
#[derive(Clone, Debug, PartialEq)]
pub struct QuerySet {
    /// Query points, copy-major: query `c * N + i` is copy `c` of point `i`.
    pub queries: Vec<[f32; 3]>,
    /// `|queries| x knn_k` raw point indices, row-major, nearest first.
    pub knn: Vec<u32>,
    /// Row length of [`QuerySet::knn`].
    pub knn_k: usize,
}

/// Number of noisy copies of a cloud of `n` points: 10 from 100,000 points, else `max(1, pool / n)`.
pub fn copies_for(n: usize, pool: usize) -> usize {
    if n >= LARGE_CLOUD {
        LARGE_CLOUD_COPIES
    } else {
        (pool / n.max(1)).max(1)
    }
}

/// Builds the query set of `points` (indexed by `index`). The noise is drawn sequentially from
/// `rng` (so the result is deterministic for a given RNG state); only the kNN runs in parallel.
pub fn build_query_set(
    points: &[[f32; 3]],
    index: &PointIndex,
    params: &QuerySampling,
    rng: &mut impl Rng,
) -> QuerySet {
    let n = points.len();
    if n == 0 {
        return QuerySet {
            queries: Vec::new(),
            knn: Vec::new(),
            knn_k: params.knn_k,
        };
    }
    let scale = params.scale_base * (n as f64 / SCALE_REFERENCE).sqrt().max(1.0);
    let sigmas = index.kth_neighbor_distances(points, params.dis_k.max(1));
    let copies = copies_for(n, params.pool);
    let mut queries = Vec::with_capacity(copies * n);
    for _ in 0..copies {
        for (p, &sigma) in points.iter().zip(&sigmas) {
            let std = f64::from(sigma) * scale;
            queries.push(std::array::from_fn(|a| {
                let z: f64 = rng.sample(StandardNormal);
                (f64::from(p[a]) + z * std) as f32
            }));
        }
    }
    let knn = index.nearest_batch(&queries, params.knn_k);
    QuerySet {
        queries,
        knn,
        knn_k: params.knn_k,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::knn::tests::{brute_others, brute_sorted, random_points};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    const PARAMS: QuerySampling = QuerySampling {
        dis_k: 5,
        scale_base: 0.15,
        pool: 10_000,
        knn_k: 8,
    };

    #[test]
    fn copies_rule() {
        assert_eq!(copies_for(100_000, 1_000_000), 10);
        assert_eq!(copies_for(300_000, 1_000), 10);
        assert_eq!(copies_for(30_000, 1_000_000), 33);
        assert_eq!(copies_for(5_000, 1_000), 1);
        let pts = random_points(3000, 7);
        let index = PointIndex::new(&pts);
        let set = build_query_set(&pts, &index, &PARAMS, &mut ChaCha8Rng::seed_from_u64(1));
        assert_eq!(set.queries.len(), 3 * 3000);
        assert_eq!(set.knn.len(), 3 * 3000 * 8);
        assert_eq!(set.knn_k, 8);
    }

    #[test]
    fn deterministic_for_a_seed() {
        let pts = random_points(2000, 8);
        let index = PointIndex::new(&pts);
        let a = build_query_set(&pts, &index, &PARAMS, &mut ChaCha8Rng::seed_from_u64(42));
        let b = build_query_set(&pts, &index, &PARAMS, &mut ChaCha8Rng::seed_from_u64(42));
        let c = build_query_set(&pts, &index, &PARAMS, &mut ChaCha8Rng::seed_from_u64(43));
        assert_eq!(a, b);
        assert_ne!(a.queries, c.queries);
    }

    #[test]
    fn noise_std_follows_local_spacing() {
        // 100 points on a widely spaced grid, 1000 copies each; every point has its own sigma.
        let pts: Vec<[f32; 3]> = (0..100)
            .map(|i| {
                [
                    (i % 10) as f32 * (1.0 + 0.1 * (i / 10) as f32),
                    (i / 10) as f32 * 0.7,
                    0.0,
                ]
            })
            .collect();
        let index = PointIndex::new(&pts);
        let params = QuerySampling {
            dis_k: 3,
            scale_base: 0.2,
            pool: 100_000,
            knn_k: 4,
        };
        let set = build_query_set(&pts, &index, &params, &mut ChaCha8Rng::seed_from_u64(9));
        let copies = 1000;
        assert_eq!(set.queries.len(), copies * 100);
        for (i, p) in pts.iter().enumerate() {
            let expected = f64::from(brute_others(&pts, i)[2]) * 0.2; // N < 20000: scale = scale_base
            for (a, &coord) in p.iter().enumerate() {
                let var: f64 = (0..copies)
                    .map(|c| (f64::from(set.queries[c * 100 + i][a]) - f64::from(coord)).powi(2))
                    .sum::<f64>()
                    / copies as f64;
                // sample std of 1000 normals: relative error ~ 1/sqrt(2000) = 2.2%; allow 5 sigma
                let rel = var.sqrt() / expected - 1.0;
                assert!(
                    rel.abs() < 0.12,
                    "point {i} axis {a}: std {} vs {expected}",
                    var.sqrt()
                );
            }
        }
    }

    #[test]
    fn knn_rows_sorted_and_exact() {
        let pts = random_points(1500, 10);
        let index = PointIndex::new(&pts);
        let set = build_query_set(&pts, &index, &PARAMS, &mut ChaCha8Rng::seed_from_u64(5));
        for (qi, q) in set.queries.iter().enumerate().step_by(37) {
            let want = brute_sorted(&pts, *q);
            let row = &set.knn[qi * 8..qi * 8 + 8];
            let d = |j: u32| {
                (0..3)
                    .map(|a| (pts[j as usize][a] - q[a]).powi(2))
                    .sum::<f32>()
                    .sqrt()
            };
            for (r, &j) in row.iter().enumerate() {
                assert!((d(j) - want[r].1).abs() < 1e-5);
                if r > 0 {
                    assert!(d(row[r - 1]) <= d(j) + 1e-6);
                }
            }
        }
    }
}
