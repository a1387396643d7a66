//! How noisy a cloud is, from the shape of its local neighbourhoods.
//!
//! On a clean surface the few nearest neighbours of a point lie close to a plane, so the
//! smallest eigenvalue of their covariance is tiny next to the middle one; noise thickens
//! the neighbourhood until it is a blob. The ratio sqrt(lambda_min / lambda_mid) measures
//! noise against the size of the neighbourhood, needs no scale and no normals.

use crate::knn::PointIndex;
use crate::local_fit::{covariance, symmetric_eigenvalues};

/// Neighbours (besides the point itself) in each local covariance of [`noise_ratio`] for a
/// cloud of up to [`NOISE_REFERENCE_POINTS`] points: few enough that curvature adds little on
/// clean detailed shapes, and that the other side of a clean wall a spacing or two away is not
/// among them (with 12, a clean folded sheet measured as noisy as medium noise; BENCHMARKS.md,
/// "Six neighbours for the noise ratio").
pub const NOISE_NEIGHBOURS: usize = 6;

/// Cloud size up to which [`noise_neighbours`] is [`NOISE_NEIGHBOURS`]; denser clouds get
/// proportionally more, so that the neighbourhood keeps the extent it has at this density.
pub const NOISE_REFERENCE_POINTS: usize = 20_000;

/// The most neighbours [`noise_neighbours`] gives (reached at 320,000 points).
pub const MAX_NOISE_NEIGHBOURS: usize = 96;

/// Points sampled by [`noise_ratio`] (evenly strided, so the result is deterministic).
pub const NOISE_SAMPLES: usize = 2_000;

/// Neighbours for the [`noise_ratio`] of a cloud of `points` points: [`NOISE_NEIGHBOURS`] up to
/// [`NOISE_REFERENCE_POINTS`] points, then in proportion to the points (at most
/// [`MAX_NOISE_NEIGHBOURS`]), so that the neighbourhood covers the same share of the surface as
/// at the reference density. The ratio then compares the noise with the spacing of a
/// 20K-point cloud, not with the cloud's own: at 100K points 0.12%-of-diagonal noise is about a
/// spacing deep and measured 0.41-0.54 with 6 neighbours on the twenty public shapes, near 0.6%
/// and 1.2% noise (0.57-0.59), but 0.21-0.41 with 30, against 0.71-0.83 (BENCHMARKS.md, "The
/// noise ratio of dense clouds").
pub fn noise_neighbours(points: usize) -> usize {
    let scaled = (NOISE_NEIGHBOURS * points + NOISE_REFERENCE_POINTS / 2) / NOISE_REFERENCE_POINTS;
    scaled.clamp(NOISE_NEIGHBOURS, MAX_NOISE_NEIGHBOURS)
}

/// The noise ratio a fit measures its cloud by: [`noise_ratio`] of `points` (indexed by `index`)
/// with [`noise_neighbours`] of their count and [`NOISE_SAMPLES`] samples.
pub fn cloud_noise_ratio(points: &[[f32; 3]], index: &PointIndex) -> f64 {
    noise_ratio(points, index, noise_neighbours(points.len()), NOISE_SAMPLES)
}

/// The cloud's noise-to-spacing ratio: the median, over up to `samples` evenly strided points,
/// of sqrt(lambda_min / lambda_mid) of the covariance of the point and its `k` nearest
/// neighbours (found with `index`, built on `points`). 0 on a plane; on the 20K-point
/// benchmark, with [`NOISE_NEIGHBOURS`], at most 0.17 for clean shapes, 0.21 to 0.39 at 0.12%
/// noise and 0.55 to 0.60 at 0.6% and 1.2% (BENCHMARKS.md). A fit measures its cloud with
/// [`cloud_noise_ratio`]. Returns 0 for fewer than `k + 1` points.
pub fn noise_ratio(points: &[[f32; 3]], index: &PointIndex, k: usize, samples: usize) -> f64 {
    debug_assert_eq!(index.len(), points.len(), "the index must be built on `points`");
    if points.len() <= k || samples == 0 {
        return 0.0;
    }
    let stride = (points.len() / samples).max(1);
    let mut ratios: Vec<f64> = points
        .iter()
        .step_by(stride)
        .take(samples)
        .map(|&p| {
            let neighbours: Vec<[f64; 3]> = index
                .nearest(p, k + 1)
                .into_iter()
                .map(|(j, _)| points[j as usize].map(f64::from))
                .collect();
            let [min, mid, _] = symmetric_eigenvalues(covariance(&neighbours));
            if mid > 0.0 {
                (min.max(0.0) / mid).sqrt()
            } else {
                0.0
            }
        })
        .collect();
    ratios.sort_unstable_by(f64::total_cmp);
    ratios[ratios.len() / 2]
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_distr::{Distribution, Normal};

    /// [`noise_ratio`] with its own index.
    fn ratio_of(points: &[[f32; 3]], k: usize, samples: usize) -> f64 {
        noise_ratio(points, &PointIndex::new(points), k, samples)
    }


    #[test]
    fn hand_computed_neighbourhood() {
        // the origin and its six neighbours on the axes: variances 8/7, 2/7 and 0.5/7,
        // so the ratio is sqrt(0.5 / 2) = 0.5
        let points = [[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [-2.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 0.5], [0.0, 0.0, -0.5]];
        assert!((ratio_of(&points, 6, 1) - 0.5).abs() < 1e-6);
        assert_eq!(ratio_of(&points[..3], 6, 1), 0.0, "too few points");
        assert_eq!(ratio_of(&[[1.0, 2.0, 3.0]; 20], 6, 5), 0.0, "coincident points");
    }

    /// Uniform points on the unit sphere, moved along the normal by N(0, sigma).
    fn noisy_sphere(n: usize, sigma: f64, seed: u64) -> Vec<[f32; 3]> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let normal = Normal::new(0.0, 1.0).unwrap();
        (0..n)
            .map(|_| {
                let z: f64 = rng.gen_range(-1.0..1.0);
                let t: f64 = rng.gen_range(0.0..std::f64::consts::TAU);
                let r = (1.0 - z * z).sqrt();
                let radius = 1.0 + sigma * normal.sample(&mut rng);
                [r * t.cos(), r * t.sin(), z].map(|c| (c * radius) as f32)
            })
            .collect()
    }

    #[test]
    fn separates_clean_from_noisy_surfaces() {
        // 20K points on a sphere of diagonal 2 sqrt 3 ~ 3.46: the benchmark's noise levels
        // are 0.12%, 0.6% and 1.2% of the diagonal
        let diagonal = 2.0 * 3f64.sqrt();
        let ratio = |fraction: f64| ratio_of(&noisy_sphere(20_000, fraction * diagonal, 3), NOISE_NEIGHBOURS, NOISE_SAMPLES);
        let (clean, low, med, high) = (ratio(0.0), ratio(0.0012), ratio(0.006), ratio(0.012));
        assert!(clean < 0.05, "clean sphere {clean}");
        assert!(low > clean && low < 0.4, "low noise {low}");
        assert!(med > 0.5 && high > med, "medium {med}, high {high}");
        // a plane has no thickness at all
        let plane: Vec<[f32; 3]> = (0..900).map(|i| [(i % 30) as f32, (i / 30) as f32 * 1.1, 0.0]).collect();
        assert!(ratio_of(&plane, NOISE_NEIGHBOURS, NOISE_SAMPLES) < 1e-6);
    }

    #[test]
    fn neighbours_grow_with_the_points_beyond_the_reference() {
        assert_eq!(noise_neighbours(0), NOISE_NEIGHBOURS);
        assert_eq!(noise_neighbours(NOISE_REFERENCE_POINTS), NOISE_NEIGHBOURS);
        // rounded: 6 x 21,666 / 20,000 = 6.4998, 6 x 21,667 / 20,000 = 6.5001
        assert_eq!((noise_neighbours(21_666), noise_neighbours(21_667)), (6, 7));
        assert_eq!((noise_neighbours(95_435), noise_neighbours(100_000)), (29, 30));
        assert_eq!(noise_neighbours(320_000), MAX_NOISE_NEIGHBOURS);
        assert_eq!(noise_neighbours(usize::MAX / 8), MAX_NOISE_NEIGHBOURS, "no overflow");
    }

    #[test]
    fn dense_low_noise_is_not_taken_for_noise() {
        // 100K points on the sphere of the test above: 0.12% noise is about a spacing deep, so
        // six neighbours see a blob; neighbours covering a 20K-point neighbourhood see a sheet
        let diagonal = 2.0 * 3f64.sqrt();
        let cloud = |fraction: f64| noisy_sphere(100_000, fraction * diagonal, 4);
        let (low, med) = (cloud(0.0012), cloud(0.006));
        let k = noise_neighbours(low.len());
        let (low_six, low_scaled) = (ratio_of(&low, NOISE_NEIGHBOURS, NOISE_SAMPLES), ratio_of(&low, k, NOISE_SAMPLES));
        let med_scaled = ratio_of(&med, k, NOISE_SAMPLES);
        // numpy, same construction: 0.46 with six, 0.25 with 30; medium noise 0.75 with 30
        assert!(low_six > 1.5 * low_scaled, "six neighbours: low noise {low_six}, {k}: {low_scaled}");
        assert!(low_scaled < 0.35 && med_scaled > 0.6, "{k} neighbours: low {low_scaled}, medium {med_scaled}");
    }
}
