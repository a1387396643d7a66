//! The sign of the fitted normals, checked against what the cloud looks like from outside.
//!
//! A field fitted to a noisy cloud can lose the inside of a part thinner than the noise (a
//! shell, a plate, a fin): it puts one zero crossing through both sides, and the normals of
//! one side point inward, often with a whole region beyond. The field cannot see this; the
//! cloud's visibility can ([`lgsf_geom::visibility_votes`]): a point on the front surface seen
//! from a direction d has an outward normal facing d. Each point's evidence is pooled over its
//! nearest neighbours (with each neighbour's vote turned into the point's frame by the sign
//! of their normals' dot product), and a normal is flipped where the pooled evidence clearly
//! says it points inward. Before that, a cloud whose evidence as a whole says it points
//! inward (a field that came out inside-out) is flipped as a whole. Every point also gets a
//! confidence in its sign from the same evidence.

use lgsf_geom::{visibility_votes, PointIndex, VisibilityParams};
use rayon::prelude::*;

/// Neighbours (the point included) whose votes are pooled for each point.
const POOLED_NEIGHBOURS: usize = 16;

/// The neighbour whose distance measures the point spacing for the depth buffers.
const SPACING_NEIGHBOUR: usize = 4;

/// At most this many evenly strided points give the spacing (the median of their distances
/// to that neighbour): every point of the 20K-point benchmark clouds, a bounded cost for
/// million-point scans.
const SPACING_SAMPLES: usize = 100_000;

/// Pooled evidence a flip needs at least: about one view that sees one of the neighbours
/// face on.
const MIN_FLIP_WEIGHT: f32 = 1.0;

/// Pooled evidence at which the confidence is halfway between "no evidence" (0.5) and the
/// share of agreeing evidence: about one view's worth for each pooled neighbour.
const EVIDENCE_SCALE: f32 = POOLED_NEIGHBOURS as f32;

/// How a fit checks its normals' signs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct OrientationParams {
    /// View directions of the visibility votes.
    pub views: usize,
    /// Flip every normal when the whole cloud's evidence says it points inward.
    pub global_sign: bool,
    /// Flip a normal when its pooled evidence ratio is below `-threshold` (`None`: only rate).
    pub flip_threshold: Option<f64>,
}

/// The result of the check.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct OrientationCheck {
    /// Per point: confidence in the sign of its (possibly flipped) normal, in [0, 1]; 0.5 where
    /// no view sees the point's neighbourhood, towards 1 where the views agree with the sign
    /// and towards 0 where they contradict it.
    pub confidence: Vec<f32>,
    /// Whether the whole cloud was flipped first (its evidence said it points inward).
    pub inverted: bool,
    /// Normals that were flipped in the end (when `inverted`, all of them but those the
    /// per-point check flipped back).
    pub flipped: usize,
}

/// Checks (and with `params.global_sign` or `params.flip_threshold`, corrects) the signs of
/// the outward unit `normals` of `points` (normalized coordinates; `index` indexes exactly
/// these points).
pub(crate) fn check_orientation(points: &[[f32; 3]], normals: &mut [[f32; 3]], index: &PointIndex, params: OrientationParams) -> OrientationCheck {
    let n = points.len();
    let stride = (n / SPACING_SAMPLES).max(1);
    let sample: Vec<[f32; 3]> = points.iter().step_by(stride).copied().collect();
    let spacing = median(&mut index.kth_neighbor_distances(&sample, SPACING_NEIGHBOUR));
    let visibility = VisibilityParams { views: params.views, ..VisibilityParams::default() };
    let mut votes = visibility_votes(points, normals, spacing, &visibility);
    // the votes are odd in the normals: a cloud that points inward as a whole is turned
    // outward by negating both
    let inverted = params.global_sign && votes.vote.iter().map(|&v| f64::from(v)).sum::<f64>() < 0.0;
    if inverted {
        normals.iter_mut().for_each(|n| *n = n.map(|c| -c));
        votes.vote.iter_mut().for_each(|v| *v = -*v);
    }
    // pooled evidence ratio and weight per point, in the frame of the point's current normal
    let pooled: Vec<(f32, f32)> = (0..n)
        .into_par_iter()
        .map(|i| {
            let (mut vote, mut weight) = (0.0f32, 0.0f32);
            for (j, _) in index.nearest(points[i], POOLED_NEIGHBOURS) {
                let j = j as usize;
                let same_side = dot(normals[i], normals[j]) >= 0.0;
                vote += if same_side { votes.vote[j] } else { -votes.vote[j] };
                weight += votes.weight[j];
            }
            (if weight > 0.0 { vote / weight } else { 0.0 }, weight)
        })
        .collect();
    let mut point_flips = 0;
    let confidence = pooled
        .iter()
        .zip(normals.iter_mut())
        .map(|(&(ratio, weight), normal)| {
            let flip = params.flip_threshold.is_some_and(|t| f64::from(ratio) < -t && weight >= MIN_FLIP_WEIGHT);
            let agreement = if flip {
                *normal = normal.map(|c| -c);
                point_flips += 1;
                -ratio
            } else {
                ratio
            };
            confidence_of(agreement, weight)
        })
        .collect();
    let flipped = if inverted { n - point_flips } else { point_flips };
    OrientationCheck { confidence, inverted, flipped }
}

/// Confidence from the pooled evidence ratio `agreement` (in [-1, 1], positive when the views
/// agree with the sign) and its weight: 0.5 without evidence, `(1 + agreement) / 2` with much.
fn confidence_of(agreement: f32, weight: f32) -> f32 {
    let certainty = weight / (weight + EVIDENCE_SCALE);
    0.5 + 0.5 * agreement.clamp(-1.0, 1.0) * certainty
}

/// The median of `values` (reordered; 0 when empty).
fn median(values: &mut [f32]) -> f32 {
    if values.is_empty() {
        return 0.0;
    }
    let mid = values.len() / 2;
    *values.select_nth_unstable_by(mid, f32::total_cmp).1
}

fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[cfg(test)]
mod tests {
    use super::*;
    use lgsf_geom::sphere_directions;

    fn sphere(n: usize) -> (Vec<[f32; 3]>, Vec<[f32; 3]>) {
        let normals = sphere_directions(n);
        (normals.iter().map(|d| d.map(|c| 0.4 * c)).collect(), normals)
    }

    const FLIP: OrientationParams = OrientationParams { views: 64, global_sign: true, flip_threshold: Some(0.3) };
    const RATE: OrientationParams = OrientationParams { global_sign: false, flip_threshold: None, ..FLIP };

    #[test]
    fn correct_signs_are_kept_and_trusted() {
        let (points, mut normals) = sphere(3000);
        let before = normals.clone();
        let index = PointIndex::new(&points);
        let check = check_orientation(&points, &mut normals, &index, FLIP);
        assert_eq!(check.flipped, 0);
        assert_eq!(normals, before);
        assert!(check.confidence.iter().all(|&c| c > 0.85), "min {:?}", check.confidence.iter().cloned().fold(1.0, f32::min));
    }

    #[test]
    fn an_inverted_cap_is_flipped_back() {
        // a field that got a whole region inward: the cap z > 0.2 of a sphere
        let (points, truth) = sphere(3000);
        let mut normals: Vec<[f32; 3]> = points.iter().zip(&truth).map(|(p, n)| if p[2] > 0.2 { n.map(|c| -c) } else { *n }).collect();
        let index = PointIndex::new(&points);
        let rated = check_orientation(&points, &mut normals.clone(), &index, RATE);
        for (i, p) in points.iter().enumerate() {
            if p[2] > 0.25 {
                assert!(rated.confidence[i] < 0.15, "an inward normal is distrusted: {}", rated.confidence[i]);
            }
        }
        let check = check_orientation(&points, &mut normals, &index, FLIP);
        assert_eq!(normals, truth, "every normal of the cap flipped back, and no other");
        assert_eq!(check.flipped, points.iter().filter(|p| p[2] > 0.2).count());
    }

    #[test]
    fn rating_alone_changes_nothing() {
        let (points, truth) = sphere(2000);
        let mut normals: Vec<[f32; 3]> = truth.iter().map(|n| n.map(|c| -c)).collect();
        let inward = normals.clone();
        let index = PointIndex::new(&points);
        let check = check_orientation(&points, &mut normals, &index, RATE);
        assert_eq!((check.flipped, check.inverted, &normals), (0, false, &inward));
        assert!(check.confidence.iter().all(|&c| c < 0.15));
    }

    #[test]
    fn an_inside_out_cloud_is_turned_outward() {
        // all normals inward but a small outward cap: the cloud is flipped as a whole, and
        // with per-point flips the cap is flipped back
        let (points, truth) = sphere(3000);
        let inside_out: Vec<[f32; 3]> = points.iter().zip(&truth).map(|(p, n)| if p[2] > 0.3 { *n } else { n.map(|c| -c) }).collect();
        let index = PointIndex::new(&points);
        let mut normals = inside_out.clone();
        let global_only = OrientationParams { global_sign: true, ..RATE };
        let check = check_orientation(&points, &mut normals, &index, global_only);
        assert!(check.inverted);
        assert_eq!(check.flipped, points.len());
        assert!(normals.iter().zip(&inside_out).all(|(a, b)| *a == b.map(|c| -c)));
        let mut normals = inside_out;
        let check = check_orientation(&points, &mut normals, &index, FLIP);
        assert_eq!(normals, truth);
        assert_eq!(check.flipped, points.iter().filter(|p| p[2] <= 0.3).count());
    }

    #[test]
    fn confidence_hand_cases() {
        assert_eq!(confidence_of(1.0, 0.0), 0.5);
        assert!((confidence_of(1.0, EVIDENCE_SCALE) - 0.75).abs() < 1e-6);
        assert!((confidence_of(-1.0, EVIDENCE_SCALE) - 0.25).abs() < 1e-6);
        assert!(confidence_of(1.0, 1e9) > 0.999);
    }
}
