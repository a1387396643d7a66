//! Local jets at an adaptive scale: a second-order height function (a degree-2 Monge jet, as
//! CGAL's `jet_estimate_normals` fits) through a point's nearest neighbours, at the largest
//! neighbourhood whose fit the local noise explains.
//!
//! A plane through few neighbours is exact on a clean surface but follows the noise on a
//! noisy one; through many it averages the noise out but cuts across curvature. A quadratic
//! takes the curvature in, so what is left of its fit is noise, unless the neighbourhood
//! reaches a crease or a second sheet. Each point's noise level is the median, over its
//! [`JET_NOISE_NEIGHBOURS`] nearest points, of the residual variance of their jets at
//! [`JET_NOISE_SCALE`] points; its jet is the one at the largest of [`JET_SCALES`] whose
//! residual variance is within `noise_factor` times that level (at the smallest when none
//! is). On a clean surface that is a small neighbourhood, under noise a large one, at a
//! crease the smallest.
//!
//! Each jet also carries the variance the noise leaves in its direction (from the
//! least-squares fit), to weigh it against a smooth field's.

use rayon::prelude::*;

use crate::knn::PointIndex;
use crate::local_fit::{covariance, smallest_eigenvector, symmetric_eigenvalues};
use crate::mesh::{cross, dot, norm, sub};
use crate::visibility::dot as facing_dot;

/// Neighbourhood sizes (the point included) a point's jet is fitted at, ascending.
pub const JET_SCALES: [usize; 6] = [10, 15, 20, 30, 45, 64];

/// Points (the point included) whose residuals give a point's noise level.
pub const JET_NOISE_NEIGHBOURS: usize = 30;

/// The neighbourhood size of the jets whose residuals measure the noise: at 10 points (four
/// degrees of freedom) the fit absorbs so much of the noise that medium noise measured as
/// half its level (BENCHMARKS.md, "Local jets").
pub const JET_NOISE_SCALE: usize = 15;

/// How many times a neighbourhood's size of nearest points are searched for the points that
/// face a point's way (`adaptive_jets`' `sides`): a thin wall's two sides are each about
/// half of a neighbourhood that reaches across it.
pub const SIDE_SEARCH: usize = 2;

/// Coefficients of a degree-2 height function: 1, u, v, u^2, uv, v^2.
const TERMS: usize = 6;

/// Residual deviation, as a fraction of the neighbourhood's tangent spread, below which a fit
/// counts as exact: f32 coordinates of a cloud in the unit box round at about 1e-7, which is
/// up to 1e-4 of the spread of a neighbourhood of a million-point cloud.
const EXACT_FIT: f64 = 1e-4;

/// The jet chosen for one point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalJet {
    /// Unit normal of the jet's surface at the point (its sign is arbitrary).
    pub normal: [f32; 3],
    /// The neighbourhood size it was fitted at: one of [`JET_SCALES`], or every point of a
    /// cloud smaller than the smallest.
    pub neighbours: usize,
    /// Variance (radians squared) the noise leaves in the normal's direction: the fit's
    /// residual variance carried through the least-squares solution to its two slopes at
    /// the point. What the fit does not model (a crease, higher-order terms) is not in it.
    pub variance: f32,
    /// The point's local noise level: the residual variance (squared units of the cloud's
    /// coordinates) its noise explains, the median over its nearest points of their small
    /// jets' residual variances.
    pub noise_level: f32,
}

/// One jet fit: its normal at the point, the residual variance of the fit and the variance
/// that leaves in the normal's direction.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Jet {
    normal: [f64; 3],
    residual: f64,
    variance: f64,
    /// RMS distance of the neighbourhood from the point along the plane.
    spread: f64,
}

impl Jet {
    /// Whether the noise `level` (a residual variance) explains this fit: its residual is
    /// within `factor` times the level, or the fit is exact ([`EXACT_FIT`]).
    fn explained_by(&self, level: f64, factor: f64) -> bool {
        self.residual <= factor * level.max((EXACT_FIT * self.spread).powi(2))
    }
}

/// The adaptive-scale jet of each of `points` (`index` indexes exactly `points`), with its
/// variance, in parallel; `None` where no neighbourhood supports a jet (a cloud of fewer than seven
/// points, or neighbourhoods all coincident or on a line). With `sides` (a vector per point,
/// e.g. its oriented normal) a point's neighbourhoods hold only points whose side faces its
/// way, among its [`SIDE_SEARCH`] times as many nearest: the other side of a thin wall,
/// facing away, is left out even where it is nearer than a neighbourhood reaches.
pub fn adaptive_jets(points: &[[f32; 3]], sides: Option<&[[f32; 3]]>, index: &PointIndex, noise_factor: f64) -> Vec<Option<LocalJet>> {
    debug_assert_eq!(index.len(), points.len(), "the index must be built on `points`");
    assert!(sides.is_none_or(|s| s.len() == points.len()), "one side per point");
    let facing = |i: usize, k: usize| facing_nearest(points, sides, index, i, k);
    let coordinates = |ids: &[u32]| -> Vec<[f64; 3]> { ids.iter().map(|&j| points[j as usize].map(f64::from)).collect() };
    let smallest = JET_SCALES[0];
    let residuals: Vec<f64> = (0..points.len())
        .into_par_iter()
        .map(|i| fit_jet(points[i].map(f64::from), &coordinates(&facing(i, JET_NOISE_SCALE))).map_or(f64::NAN, |jet| jet.residual))
        .collect();
    let largest = JET_SCALES[JET_SCALES.len() - 1];
    (0..points.len())
        .into_par_iter()
        .map(|i| {
            let p = points[i];
            let ids = facing(i, largest.max(JET_NOISE_NEIGHBOURS));
            let mut noise: Vec<f64> = ids.iter().take(JET_NOISE_NEIGHBOURS).map(|&j| residuals[j as usize]).filter(|r| r.is_finite()).collect();
            noise.sort_unstable_by(f64::total_cmp);
            let level = noise.get(noise.len() / 2).copied()?;
            let near = coordinates(&ids);
            let centre = p.map(f64::from);
            let fitted = |k: usize| fit_jet(centre, &near[..k]).map(|jet| (jet, k));
            let chosen = JET_SCALES
                .iter()
                .rev()
                .filter(|&&k| k <= near.len())
                .filter_map(|&k| fitted(k))
                .find(|(jet, _)| jet.explained_by(level, noise_factor))
                .or_else(|| fitted(smallest.min(near.len())))?;
            let (jet, neighbours) = chosen;
            Some(LocalJet { normal: jet.normal.map(|c| c as f32), neighbours, variance: jet.variance as f32, noise_level: level as f32 })
        })
        .collect()
}

/// The `k` nearest of `points` to point `i` (itself first; `index` indexes exactly `points`)
/// whose `sides` face its way (a non-negative dot product), among its [`SIDE_SEARCH`] times
/// `k` nearest; without `sides` simply its `k` nearest.
pub fn facing_nearest(points: &[[f32; 3]], sides: Option<&[[f32; 3]]>, index: &PointIndex, i: usize, k: usize) -> Vec<u32> {
    let Some(sides) = sides else { return index.nearest(points[i], k).into_iter().map(|(j, _)| j).collect() };
    index.nearest(points[i], SIDE_SEARCH * k).into_iter().map(|(j, _)| j).filter(|&j| facing_dot(sides[i], sides[j as usize]) >= 0.0).take(k).collect()
}

/// The degree-2 jet through `hood` (the point's neighbourhood, the point included) in the
/// frame of the neighbourhood's plane, with its origin at `centre`: its normal at `centre`,
/// its residual variance (squared residuals over the degrees of freedom) and the variance of
/// the normal's direction (the residual variance times the diagonal of the inverse normal
/// matrix at the two slopes, in radians squared for small angles). `None` for
/// fewer than seven points or a neighbourhood without a plane or with too little spread in
/// it to determine a quadratic.
fn fit_jet(centre: [f64; 3], hood: &[[f64; 3]]) -> Option<Jet> {
    if hood.len() <= TERMS {
        return None;
    }
    let m = covariance(hood);
    let [min, _, max] = symmetric_eigenvalues(m);
    if max <= 0.0 {
        return None;
    }
    let n = smallest_eigenvector(m, min)?;
    let t1 = unit(cross(n, least_aligned_axis(n)));
    let t2 = cross(n, t1);
    let local: Vec<[f64; 3]> = hood.iter().map(|q| {
        let d = sub(*q, centre);
        [dot(d, t1), dot(d, t2), dot(d, n)]
    }).collect();
    // the tangent coordinates in units of their spread, for a well-conditioned system
    let spread = (local.iter().map(|l| l[0] * l[0] + l[1] * l[1]).sum::<f64>() / local.len() as f64).sqrt();
    if spread <= 0.0 {
        return None;
    }
    let terms = |l: &[f64; 3]| {
        let (u, v) = (l[0] / spread, l[1] / spread);
        [1.0, u, v, u * u, u * v, v * v]
    };
    let mut normal_matrix = [[0.0; TERMS]; TERMS];
    let mut rhs = [0.0; TERMS];
    for l in &local {
        let a = terms(l);
        for r in 0..TERMS {
            rhs[r] += a[r] * l[2];
            for c in 0..TERMS {
                normal_matrix[r][c] += a[r] * a[c];
            }
        }
    }
    let factor = cholesky(normal_matrix)?;
    let coef = factor.solve(rhs);
    let squared: f64 = local.iter().map(|l| {
        let a = terms(l);
        let fit: f64 = a.iter().zip(&coef).map(|(x, c)| x * c).sum();
        (fit - l[2]).powi(2)
    }).sum();
    let (du, dv) = (coef[1] / spread, coef[2] / spread);
    let normal = unit([n[0] - du * t1[0] - dv * t2[0], n[1] - du * t1[1] - dv * t2[1], n[2] - du * t1[2] - dv * t2[2]]);
    let residual = squared / (hood.len() - TERMS) as f64;
    let variance = residual * (factor.inverse_diagonal(1) + factor.inverse_diagonal(2)) / (spread * spread);
    Some(Jet { normal, residual, variance, spread })
}

/// The Cholesky factor `L` of a symmetric positive definite matrix (`a = L L^T`).
struct Cholesky([[f64; TERMS]; TERMS]);

/// Factors `a`; `None` when a pivot is not clearly positive (the points do not determine a
/// quadratic).
fn cholesky(a: [[f64; TERMS]; TERMS]) -> Option<Cholesky> {
    let scale = (0..TERMS).map(|i| a[i][i]).fold(0.0, f64::max);
    let mut l = [[0.0; TERMS]; TERMS];
    for i in 0..TERMS {
        for j in 0..=i {
            let s: f64 = a[i][j] - (0..j).map(|k| l[i][k] * l[j][k]).sum::<f64>();
            if i == j {
                if s <= 1e-10 * scale {
                    return None;
                }
                l[i][i] = s.sqrt();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    Some(Cholesky(l))
}

impl Cholesky {
    /// `L^-1 b` (forward substitution).
    fn forward(&self, b: [f64; TERMS]) -> [f64; TERMS] {
        let l = &self.0;
        let mut y = [0.0; TERMS];
        for i in 0..TERMS {
            y[i] = (b[i] - (0..i).map(|k| l[i][k] * y[k]).sum::<f64>()) / l[i][i];
        }
        y
    }

    /// Solves `a x = b`.
    fn solve(&self, b: [f64; TERMS]) -> [f64; TERMS] {
        let l = &self.0;
        let y = self.forward(b);
        let mut x = [0.0; TERMS];
        for i in (0..TERMS).rev() {
            x[i] = (y[i] - (i + 1..TERMS).map(|k| l[k][i] * x[k]).sum::<f64>()) / l[i][i];
        }
        x
    }

    /// Entry `(i, i)` of `a^-1 = L^-T L^-1`: the squared length of `L^-1 e_i`.
    fn inverse_diagonal(&self, i: usize) -> f64 {
        self.forward(std::array::from_fn(|r| if r == i { 1.0 } else { 0.0 })).iter().map(|v| v * v).sum()
    }
}

/// The coordinate axis least aligned with the unit `n`.
fn least_aligned_axis(n: [f64; 3]) -> [f64; 3] {
    let i = (0..3).min_by(|&a, &b| n[a].abs().total_cmp(&n[b].abs())).unwrap_or(0);
    std::array::from_fn(|a| if a == i { 1.0 } else { 0.0 })
}

fn unit(a: [f64; 3]) -> [f64; 3] {
    let len = norm(a);
    a.map(|c| c / len)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    /// Angle between two lines (either sign), in degrees, exact for small angles.
    fn angle_deg(a: [f32; 3], b: [f32; 3]) -> f64 {
        let (a, b) = (a.map(f64::from), b.map(f64::from));
        norm(cross(a, b)).atan2(dot(a, b).abs()).to_degrees()
    }

    /// A `side` x `side` grid of spacing `h` in the plane z = `z`, with Gaussian noise of
    /// deviation `sigma` along z.
    fn grid(side: usize, h: f32, z: f32, sigma: f32, seed: u64) -> Vec<[f32; 3]> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let noise = Normal::new(0.0f32, sigma.max(f32::MIN_POSITIVE)).unwrap();
        (0..side * side).map(|i| [(i % side) as f32 * h, (i / side) as f32 * h, z + if sigma > 0.0 { noise.sample(&mut rng) } else { 0.0 }]).collect()
    }

    #[test]
    fn solves_and_inverts_a_hand_computed_system() {
        // a = L L^T with L lower triangular of ones: x = (1, ..., 1) gives b_i = sum_j a_ij;
        // L^-1 is the bidiagonal matrix of 1 on and -1 below the diagonal, so (a^-1)_ii =
        // |L^-1 e_i|^2 = 2 for every i but the last, 1 for the last
        let l: [[f64; TERMS]; TERMS] = std::array::from_fn(|i| std::array::from_fn(|j| if j <= i { 1.0 } else { 0.0 }));
        let a: [[f64; TERMS]; TERMS] = std::array::from_fn(|i| std::array::from_fn(|j| (0..TERMS).map(|k| l[i][k] * l[j][k]).sum()));
        let b: [f64; TERMS] = std::array::from_fn(|i| a[i].iter().sum());
        let factor = cholesky(a).unwrap();
        let x = factor.solve(b);
        assert!(x.iter().all(|v| (v - 1.0).abs() < 1e-12), "{x:?}");
        for i in 0..TERMS {
            let expected = if i + 1 < TERMS { 2.0 } else { 1.0 };
            assert!((factor.inverse_diagonal(i) - expected).abs() < 1e-12, "{i}: {}", factor.inverse_diagonal(i));
        }
        let mut singular = a;
        singular[5] = singular[4];
        for r in 0..TERMS {
            singular[r][5] = singular[r][4];
        }
        assert!(cholesky(singular).is_none());
    }

    #[test]
    fn a_tilted_plane_is_exact_at_the_largest_scale() {
        let plane: Vec<[f32; 3]> = grid(24, 0.01, 0.0, 0.0, 0).into_iter().map(|p| [p[0], p[1], 0.5 * p[0] - 0.25 * p[1]]).collect();
        let truth = [-0.5f32, 0.25, 1.0].map(|c| c / 1.3125f32.sqrt());
        for jet in adaptive_jets(&plane, None, &PointIndex::new(&plane), 2.0) {
            let jet = jet.unwrap();
            assert!(angle_deg(jet.normal, truth) < 1e-3 && jet.neighbours == 64, "{jet:?}");
        }
    }

    #[test]
    fn a_sphere_is_followed_more_closely_than_by_planes() {
        // unit sphere, spacing ~0.02: the 10-point plane is within about h / 2 radians (0.6
        // degrees); the quadratic takes the curvature in and is an order of magnitude closer
        let sphere = crate::visibility::sphere_directions(30_000);
        let index = PointIndex::new(&sphere);
        let planes = crate::local_fit::local_planes(&sphere, &index, 10);
        let plane_worst = sphere.iter().zip(&planes).map(|(p, f)| angle_deg(*p, f.normal)).fold(0.0, f64::max);
        let jet_worst = sphere.iter().zip(adaptive_jets(&sphere, None, &index, 2.0)).map(|(p, j)| angle_deg(*p, j.unwrap().normal)).fold(0.0, f64::max);
        assert!(jet_worst < 0.05 && jet_worst < plane_worst / 5.0, "jets {jet_worst} degrees, planes {plane_worst}");
    }

    #[test]
    fn noise_widens_the_neighbourhood_and_its_level_is_measured() {
        // a plane with noise a fifth of the spacing: the largest scale explains it, and its
        // normals beat the 10-point planes' by far
        let (h, sigma) = (0.01, 0.002);
        let cloud = grid(40, h, 0.0, sigma, 7);
        let index = PointIndex::new(&cloud);
        let jets: Vec<LocalJet> = adaptive_jets(&cloud, None, &index, 2.0).into_iter().map(Option::unwrap).collect();
        let largest = jets.iter().filter(|j| j.neighbours == 64).count();
        assert!(largest * 10 >= jets.len() * 8, "{largest} of {} at 64 neighbours", jets.len());
        let rms = |errors: Vec<f64>| (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
        let jet_rms = rms(jets.iter().map(|j| angle_deg(j.normal, [0.0, 0.0, 1.0])).collect());
        let plane_rms = rms(crate::local_fit::local_planes(&cloud, &index, 10).iter().map(|p| angle_deg(p.normal, [0.0, 0.0, 1.0])).collect());
        assert!(jet_rms < plane_rms / 2.0, "jets {jet_rms} degrees, planes {plane_rms}");
        // the residual variance of a 64-point jet estimates sigma^2
        let p = cloud[20 * 40 + 20].map(f64::from);
        let near: Vec<[f64; 3]> = index.nearest(cloud[20 * 40 + 20], 64).into_iter().map(|(j, _)| cloud[j as usize].map(f64::from)).collect();
        let residual = fit_jet(p, &near).unwrap().residual;
        let expected = f64::from(sigma).powi(2);
        assert!((residual / expected - 1.0).abs() < 0.4, "{residual} for sigma^2 {expected}");
        // and so does each point's noise level, the median of its neighbours' 15-point jets'
        let levels: Vec<f64> = jets.iter().map(|j| f64::from(j.noise_level) / expected).collect();
        let mean_level = levels.iter().sum::<f64>() / levels.len() as f64;
        assert!((mean_level - 1.0).abs() < 0.2, "mean noise level {mean_level} sigma^2");
    }

    #[test]
    fn a_second_sheet_within_reach_keeps_the_neighbourhood_small() {
        // two parallel sheets 0.03 apart at spacing 0.01, nearly noise free: 64 neighbours
        // reach across, so a smaller scale is taken and every normal stays across the sheets
        let mut cloud = grid(30, 0.01, 0.0, 1e-4, 1);
        cloud.extend(grid(30, 0.01, 0.03, 1e-4, 2));
        let index = PointIndex::new(&cloud);
        for (p, jet) in cloud.iter().zip(adaptive_jets(&cloud, None, &index, 2.0)) {
            let jet = jet.unwrap();
            let crosses = index.nearest(*p, 64).iter().any(|&(j, _)| (cloud[j as usize][2] - p[2]).abs() > 0.015);
            assert!(!crosses || jet.neighbours < 64, "{jet:?} at {p:?}");
            assert!(angle_deg(jet.normal, [0.0, 0.0, 1.0]) < 5.0, "{jet:?} at {p:?}");
        }
    }

    #[test]
    fn a_thin_wall_is_fitted_side_by_side() {
        // a wall 1.2 spacings thick, its sides facing away from each other: every
        // neighbourhood of 15 or more points reaches across, but not among the points that
        // face the same way, so each side's jets are its own plane at the largest size
        let mut cloud = grid(30, 0.01, 0.0, 1e-4, 3);
        cloud.extend(grid(30, 0.01, 0.012, 1e-4, 4));
        let sides: Vec<[f32; 3]> = cloud.iter().map(|p| if p[2] > 0.006 { [0.0, 0.0, 1.0] } else { [0.0, 0.0, -1.0] }).collect();
        let index = PointIndex::new(&cloud);
        let jets: Vec<LocalJet> = adaptive_jets(&cloud, Some(&sides), &index, 2.0).into_iter().map(Option::unwrap).collect();
        assert!(jets.iter().all(|j| angle_deg(j.normal, [0.0, 0.0, 1.0]) < 5.0), "every normal across the wall");
        let largest = jets.iter().filter(|j| j.neighbours == 64).count();
        assert!(largest * 10 >= jets.len() * 9, "{largest} of {} at 64 neighbours", jets.len());
    }

    #[test]
    fn the_variance_of_a_direction_is_what_the_noise_leaves_in_it() {
        // a noisy plane, its jets fitted many times over fresh noise: the spread of the
        // normals' directions about the truth matches the variance each fit predicts
        let (h, sigma) = (0.01, 0.002);
        let centre_id = 20 * 40 + 20;
        let (mut predicted, mut observed) = (0.0, 0.0);
        let trials = 200;
        for seed in 0..trials {
            let cloud = grid(40, h, 0.0, sigma, 100 + seed);
            let index = PointIndex::new(&cloud);
            let near: Vec<[f64; 3]> = index.nearest(cloud[centre_id], 64).into_iter().map(|(j, _)| cloud[j as usize].map(f64::from)).collect();
            let jet = fit_jet(cloud[centre_id].map(f64::from), &near).unwrap();
            predicted += jet.variance / trials as f64;
            observed += (jet.normal[0].powi(2) + jet.normal[1].powi(2)) / trials as f64;
        }
        assert!((observed / predicted - 1.0).abs() < 0.25, "observed {observed}, predicted {predicted}");
        let clean = grid(40, h, 0.0, 0.0, 0);
        let jets = adaptive_jets(&clean, None, &PointIndex::new(&clean), 1.5);
        assert!(jets.iter().all(|j| j.unwrap().variance < 1e-12), "a clean plane leaves no variance");
    }

    #[test]
    fn degenerate_neighbourhoods_have_no_jet() {
        let line: Vec<[f32; 3]> = (0..100).map(|i| [i as f32 * 0.01, 0.0, 0.0]).collect();
        assert!(adaptive_jets(&line, None, &PointIndex::new(&line), 2.0).iter().all(Option::is_none));
        let same = vec![[1.0f32, 2.0, 3.0]; 80];
        assert!(adaptive_jets(&same, None, &PointIndex::new(&same), 2.0).iter().all(Option::is_none));
        let few = grid(2, 0.01, 0.0, 0.0, 0);
        assert!(adaptive_jets(&few, None, &PointIndex::new(&few), 2.0).iter().all(Option::is_none));
        // seven points in general position are the fewest that determine a quadratic
        let seven: Vec<[f32; 3]> = (0..7).map(|i| { let a = i as f32; [a.cos(), a.sin() * 0.7, 0.01 * a * a] }).collect();
        assert!(adaptive_jets(&seven, None, &PointIndex::new(&seven), 2.0).iter().all(|j| j.is_some_and(|j| j.neighbours == 7)));
    }
}
