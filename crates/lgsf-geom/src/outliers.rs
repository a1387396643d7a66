//! Outliers of a scanned surface: flying points, mixed pixels and reflections that lie off
//! the sheet the rest of the cloud samples.
//!
//! A point's isolation is the mean distance to its `neighbours` nearest points. Three tests,
//! any of which marks a point:
//! - **global**: isolation above `global_ratio` times the cloud's median isolation: points
//!   far from everything (in empty space, among other outliers);
//! - **local**: isolation above `local_ratio` times the median isolation of its own
//!   neighbours: a point a few spacings off a sheet, whose neighbours sit close together on
//!   it. Comparing with the neighbours, not the whole cloud, keeps sparse but regular parts
//!   of a cloud with varying density (scan stripes, far ends) in;
//! - **plane**: distance from the plane of its `2 * neighbours` nearest points above
//!   `plane_ratio` times their RMS distance from it: a point a spacing or two off a clean
//!   sheet, which its neighbours' isolation cannot tell from the sheet's own points. On a
//!   noisy sheet the RMS is the noise, so only points beyond it count.
//!
//! BENCHMARKS.md ("Outliers") has the measurements the defaults come from.

use rayon::prelude::*;

use crate::knn::PointIndex;
use crate::local_fit::{mean_and_covariance, smallest_eigenvector, symmetric_eigenvalues};

/// How [`find_outliers`] decides.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OutlierRule {
    /// Nearest points whose mean distance is a point's isolation (`>= 1`).
    pub neighbours: usize,
    /// Isolation, in medians of the cloud's, above which a point is an outlier.
    pub global_ratio: f64,
    /// Isolation, in medians of its neighbours', above which a point is an outlier.
    pub local_ratio: f64,
    /// Distance from the plane of its `2 * neighbours` nearest, in their RMS distances from
    /// it, above which a point is an outlier.
    pub plane_ratio: f64,
}

/// Marks the outliers among `points` (the points `index` holds, in its order) by `rule`.
/// A cloud with too few points for a neighbourhood, or whose median isolation is zero
/// (mostly duplicates), has none.
pub fn find_outliers(points: &[[f32; 3]], index: &PointIndex, rule: &OutlierRule) -> Vec<bool> {
    let k = rule.neighbours.max(1);
    let plane_k = 2 * k;
    if points.len() <= plane_k {
        return vec![false; points.len()];
    }
    // The point itself comes first among its nearest.
    let neighbourhoods: Vec<Neighbourhood> = points
        .par_iter()
        .map(|&p| {
            let found = index.nearest(p, plane_k + 1);
            let others = &found[1..];
            let isolation = others[..k].iter().map(|n| n.1).sum::<f32>() / k as f32;
            let hood: Vec<[f64; 3]> = others.iter().map(|n| points[n.0 as usize].map(f64::from)).collect();
            Neighbourhood { isolation, nearest: others[..k].iter().map(|n| n.0).collect(), off_plane: off_plane(p, &hood) }
        })
        .collect();
    let isolation: Vec<f32> = neighbourhoods.iter().map(|n| n.isolation).collect();
    let cloud_median = median(&mut isolation.clone());
    if cloud_median <= 0.0 {
        return vec![false; points.len()];
    }
    let global_limit = rule.global_ratio * f64::from(cloud_median);
    // A sheet sampled without noise leaves no RMS to speak of: a thousandth of the spacing.
    let rms_floor = 1e-3 * f64::from(cloud_median);
    neighbourhoods
        .par_iter()
        .map(|hood| {
            let own = f64::from(hood.isolation);
            if own > global_limit {
                return true;
            }
            if hood.off_plane.is_some_and(|(distance, rms)| distance > rule.plane_ratio * rms.max(rms_floor)) {
                return true;
            }
            let mut theirs: Vec<f32> = hood.nearest.iter().map(|&j| isolation[j as usize]).collect();
            let local = f64::from(median(&mut theirs));
            local > 0.0 && own > rule.local_ratio * local
        })
        .collect()
}

/// What [`find_outliers`] measures around one point.
struct Neighbourhood {
    /// Mean distance to the `neighbours` nearest.
    isolation: f32,
    /// Those nearest.
    nearest: Vec<u32>,
    /// Distance from the plane of the `2 * neighbours` nearest and their RMS distance from
    /// it; `None` when they fix no plane.
    off_plane: Option<(f64, f64)>,
}

/// The distance of `p` from the least-squares plane of `hood` and the RMS distance of
/// `hood` from it (`None` for a neighbourhood without a unique plane).
fn off_plane(p: [f32; 3], hood: &[[f64; 3]]) -> Option<(f64, f64)> {
    let (centre, m) = mean_and_covariance(hood);
    let smallest = symmetric_eigenvalues(m)[0].max(0.0);
    let normal = smallest_eigenvector(m, smallest)?;
    let distance = (0..3).map(|a| (f64::from(p[a]) - centre[a]) * normal[a]).sum::<f64>().abs();
    Some((distance, smallest.sqrt()))
}

/// The median (the upper one for an even count) of non-empty `values`, which it reorders.
pub(crate) fn median(values: &mut [f32]) -> f32 {
    let mid = values.len() / 2;
    *values.select_nth_unstable_by(mid, f32::total_cmp).1
}

#[cfg(test)]
mod tests {
    use super::*;

    const RULE: OutlierRule = OutlierRule { neighbours: 8, global_ratio: 4.0, local_ratio: 2.5, plane_ratio: 6.0 };

    /// A `side` x `side` grid of unit spacing in the plane z = 0.
    fn grid(side: usize) -> Vec<[f32; 3]> {
        (0..side * side).map(|i| [(i % side) as f32, (i / side) as f32, 0.0]).collect()
    }

    fn outliers_of(points: &[[f32; 3]]) -> Vec<usize> {
        let index = PointIndex::new(points);
        find_outliers(points, &index, &RULE).iter().enumerate().filter(|(_, &o)| o).map(|(i, _)| i).collect()
    }

    #[test]
    fn a_clean_plane_has_none() {
        assert!(outliers_of(&grid(40)).is_empty());
    }

    #[test]
    fn points_off_the_sheet_and_far_away_are_found_and_nothing_else() {
        // On a unit grid the 8 nearest are 4 at 1 and 4 at sqrt 2: isolation 1.207.
        let mut points = grid(40);
        let n = points.len();
        // Above grid nodes at height h the 8 nearest are the node (h), 4 at sqrt(1 + h^2)
        // and 3 of the 4 at sqrt(2 + h^2): isolation 4.15 for h = 4, about 3x its
        // neighbours' (1.2 to 1.5), over the local ratio 2.5.
        let off: Vec<[f32; 3]> = (0..10).map(|i| [5.0 + 3.0 * i as f32, 20.0, 4.0]).collect();
        // At h = 1 the isolation (1.52) is close to the sheet's, but the sheet is flat: the
        // plane test finds them.
        let near: Vec<[f32; 3]> = (0..10).map(|i| [5.0 + 3.0 * i as f32, 10.0, 1.0]).collect();
        // Far from everything: caught by the global ratio.
        let far: Vec<[f32; 3]> = (0..5).map(|i| [20.0, 20.0, 100.0 + 50.0 * i as f32]).collect();
        // On the sheet between its nodes: denser sampling, not outliers.
        let between: Vec<[f32; 3]> = (0..10).map(|i| [5.5 + 3.0 * i as f32, 30.5, 0.0]).collect();
        for part in [&off, &near, &far, &between] {
            points.extend(part.iter());
        }
        assert_eq!(outliers_of(&points), (n..n + 25).collect::<Vec<_>>());
    }

    #[test]
    fn on_a_noisy_sheet_only_points_beyond_the_noise_are_off_it() {
        // Heights spread evenly over [-0.5, 0.5] (RMS 0.29): a point 1 above the sheet is 3.4
        // RMS off its neighbours' plane, within the noise; one 3 above is 10 RMS off.
        let mut points: Vec<[f32; 3]> = grid(40)
            .into_iter()
            .enumerate()
            .map(|(i, p)| [p[0], p[1], ((i * 7919) % 101) as f32 / 100.0 - 0.5])
            .collect();
        // (Six apart: outliers among each other's nearest would tilt and widen the plane.)
        let n = points.len();
        points.extend((0..6).map(|i| [4.0 + 6.0 * i as f32, 10.0, 1.0]));
        points.extend((0..6).map(|i| [4.0 + 6.0 * i as f32, 30.0, 3.0]));
        assert_eq!(outliers_of(&points), (n + 6..n + 12).collect::<Vec<_>>());
    }

    #[test]
    fn sparse_regular_parts_of_a_varying_density_cloud_pass_the_local_test() {
        // Spacing growing from 1 to 6 across the sheet: the sparse end's isolation is up to
        // 6 times the median's, but it matches its neighbours'.
        let mut points = Vec::new();
        let mut x = 0.0f32;
        while x < 200.0 {
            let spacing = 1.0 + 5.0 * x / 200.0;
            for j in 0..40 {
                points.push([x, j as f32 * spacing, 0.0]);
            }
            x += spacing;
        }
        let index = PointIndex::new(&points);
        let local_only = OutlierRule { global_ratio: f64::INFINITY, ..RULE };
        assert!(find_outliers(&points, &index, &local_only).iter().all(|&o| !o));
        // The global test takes only the sparsest part, spacing above 4 medians' worth.
        let flagged = find_outliers(&points, &index, &RULE);
        assert!(flagged.iter().any(|&o| o));
        for (p, _) in points.iter().zip(&flagged).filter(|(_, &o)| o) {
            assert!(1.0 + 5.0 * p[0] / 200.0 > 3.0, "{p:?} flagged");
        }
    }

    #[test]
    fn duplicates_and_tiny_clouds_have_none() {
        assert!(outliers_of(&[[1.0, 2.0, 3.0]; 50]).is_empty());
        assert!(outliers_of(&grid(3)).is_empty());
    }
}
