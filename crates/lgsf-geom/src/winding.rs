//! Winding numbers of an oriented point cloud, and how far they fall from a clear inside or
//! outside: a check of a whole cloud's normal signs that needs no field (the principle GCNO
//! and WNNC orient by).

use crate::knn::PointIndex;
use crate::outliers::median;
use rand::seq::index::sample;
use rand::Rng;
use rayon::prelude::*;

/// How [`winding_ambiguity`] samples the cloud and the space around it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindingParams {
    /// Probes at which the winding number is taken.
    pub probes: usize,
    /// Most points summed (a random subset of a larger cloud, whose areas then grow).
    pub max_points: usize,
    /// Least distance of a probe from every point, in median point spacings: close to the
    /// points the sum is dominated by the nearest few and says nothing of the whole.
    pub clearance: f32,
    /// Neighbours whose disc gives a point's area ([`point_areas`]).
    pub area_neighbours: usize,
}

impl Default for WindingParams {
    fn default() -> Self {
        Self { probes: 2000, max_points: 20_000, clearance: 3.0, area_neighbours: 10 }
    }
}

/// The generalized winding number of the oriented cloud at each probe: the sum over points of
/// `areas[i] (p_i - x) . n_i / (4 pi |p_i - x|^3)`, about 1 inside a closed surface whose unit
/// `normals` face outward and 0 outside it (summed in f64, each probe in a fixed order).
pub fn winding_numbers(points: &[[f32; 3]], normals: &[[f32; 3]], areas: &[f32], probes: &[[f32; 3]]) -> Vec<f64> {
    probes
        .par_iter()
        .map(|x| {
            let mut w = 0.0f64;
            for ((p, n), &a) in points.iter().zip(normals).zip(areas) {
                let d = [0, 1, 2].map(|c| f64::from(p[c]) - f64::from(x[c]));
                let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                if r2 > 0.0 {
                    let along = d[0] * f64::from(n[0]) + d[1] * f64::from(n[1]) + d[2] * f64::from(n[2]);
                    w += f64::from(a) * along / (r2 * r2.sqrt());
                }
            }
            w / (4.0 * std::f64::consts::PI)
        })
        .collect()
}

/// The surface area each point stands for: the disc `pi r^2 / k`, `r` the distance to its
/// `k`-th nearest neighbour (`index` indexes exactly `points`).
pub fn point_areas(points: &[[f32; 3]], index: &PointIndex, k: usize) -> Vec<f32> {
    index.kth_neighbor_distances(points, k).into_iter().map(|r| std::f32::consts::PI * r * r / k as f32).collect()
}

/// Mean distance of the oriented cloud's winding number from the nearer of inside and outside,
/// at probes drawn uniformly in its bounding box (padded by 5%) at least `params.clearance`
/// spacings from every point: near 0 where the normals' signs agree with one closed surface,
/// larger where regions face the wrong way (their share of a turn no longer cancels). Either
/// global sign scores the same. An open surface scores above 0 even when right, so the number
/// compares orientations of one cloud, not clouds. `None` when no probe lies clear of the
/// points (or the cloud has fewer than two points).
pub fn winding_ambiguity(points: &[[f32; 3]], normals: &[[f32; 3]], params: &WindingParams, rng: &mut impl Rng) -> Option<f64> {
    if points.len() < 2 || params.probes == 0 {
        return None;
    }
    let (points, normals): (Vec<[f32; 3]>, Vec<[f32; 3]>) = if points.len() > params.max_points {
        sample(rng, points.len(), params.max_points).into_iter().map(|i| (points[i], normals[i])).unzip()
    } else {
        (points.to_vec(), normals.to_vec())
    };
    let index = PointIndex::new(&points);
    let clearance = params.clearance * median(&mut index.kth_neighbor_distances(&points, 1));
    let areas = point_areas(&points, &index, params.area_neighbours);
    let (lo, hi) = points.iter().fold(([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]), |(lo, hi), p| ([0, 1, 2].map(|c| lo[c].min(p[c])), [0, 1, 2].map(|c| hi[c].max(p[c]))));
    let pad = 0.05 * (0..3).map(|c| hi[c] - lo[c]).fold(0.0f32, f32::max);
    let mut probes = Vec::with_capacity(params.probes);
    for _ in 0..50 * params.probes {
        if probes.len() == params.probes {
            break;
        }
        let x = [0, 1, 2].map(|c| rng.gen_range(lo[c] - pad..=hi[c] + pad));
        if index.nearest(x, 1).first().is_some_and(|&(_, d)| d > clearance) {
            probes.push(x);
        }
    }
    if probes.is_empty() {
        return None;
    }
    let w = winding_numbers(&points, &normals, &areas, &probes);
    let off = |side: f64| w.iter().map(|&v| v.abs().min((v - side).abs())).sum::<f64>() / w.len() as f64;
    Some(off(1.0).min(off(-1.0)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// `n` points drawn uniformly on the unit sphere (their outward normals are themselves).
    fn sphere(n: usize) -> Vec<[f32; 3]> {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        (0..n)
            .map(|_| {
                let z: f32 = rng.gen_range(-1.0..1.0);
                let t: f32 = rng.gen_range(0.0..std::f32::consts::TAU);
                let r = (1.0 - z * z).sqrt();
                [r * t.cos(), r * t.sin(), z]
            })
            .collect()
    }

    #[test]
    fn one_point_gives_its_solid_angle_share() {
        // a disc of area a at the origin facing +z, seen from (0, 0, -2): a / (4 pi 2^2)
        let w = winding_numbers(&[[0.0, 0.0, 0.0]], &[[0.0, 0.0, 1.0]], &[0.5], &[[0.0, 0.0, -2.0], [0.0, 0.0, 2.0], [2.0, 0.0, 0.0]]);
        let expected = 0.5 / (4.0 * std::f64::consts::PI * 4.0);
        assert!((w[0] - expected).abs() < 1e-9 && (w[1] + expected).abs() < 1e-9 && w[2].abs() < 1e-12, "{w:?}");
    }

    #[test]
    fn a_sphere_is_one_inside_and_zero_outside() {
        let p = sphere(4000);
        let index = PointIndex::new(&p);
        let areas = point_areas(&p, &index, 10);
        let total: f32 = areas.iter().sum();
        assert!((total / (4.0 * std::f32::consts::PI) - 1.0).abs() < 0.1, "areas add up to the sphere's: {total}");
        let w = winding_numbers(&p, &p, &areas, &[[0.0, 0.0, 0.0], [0.3, -0.2, 0.4], [2.0, 0.0, 0.0], [0.0, -1.5, 1.5]]);
        for (v, want) in w.iter().zip([1.0, 1.0, 0.0, 0.0]) {
            assert!((v - want).abs() < 0.1, "{w:?}");
        }
    }

    #[test]
    fn flipped_regions_raise_the_ambiguity_and_a_global_flip_does_not() {
        let p = sphere(4000);
        let params = WindingParams { probes: 500, ..WindingParams::default() };
        let score = |normals: &[[f32; 3]]| winding_ambiguity(&p, normals, &params, &mut ChaCha8Rng::seed_from_u64(3)).unwrap();
        let right = score(&p);
        let inward: Vec<[f32; 3]> = p.iter().map(|n| n.map(|v| -v)).collect();
        // a cap of a tenth of the sphere turned inward
        let capped: Vec<[f32; 3]> = p.iter().map(|n| if n[2] > 0.8 { n.map(|v| -v) } else { *n }).collect();
        let capped = score(&capped);
        assert!(right < 0.02, "{right}");
        assert!((score(&inward) - right).abs() < 1e-12);
        assert!(capped > 0.05 && capped > 4.0 * right, "{capped} against {right}");
    }

    #[test]
    fn a_large_cloud_is_summed_over_a_subset_and_a_tight_one_has_no_probes() {
        let p = sphere(6000);
        let params = WindingParams { probes: 300, max_points: 2000, ..WindingParams::default() };
        let a = winding_ambiguity(&p, &p, &params, &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
        assert_eq!(Some(a), winding_ambiguity(&p, &p, &params, &mut ChaCha8Rng::seed_from_u64(1)), "the same for a seed");
        assert!(a < 0.03, "{a}");
        let far = WindingParams { clearance: 1e6, ..params };
        assert_eq!(winding_ambiguity(&p, &p, &far, &mut ChaCha8Rng::seed_from_u64(1)), None);
        assert_eq!(winding_ambiguity(&p[..1], &p[..1], &params, &mut ChaCha8Rng::seed_from_u64(1)), None);
    }
}
