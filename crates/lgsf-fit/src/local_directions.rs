//! The field's normal directions replaced by local fits where those resolve the surface.
//!
//! On a dense, nearly noise-free cloud the plane through a point's few nearest neighbours is
//! as exact as a direction gets, while a smooth field fitted to the whole cloud can lose
//! detail, and on a thin shell can even lie along the surface instead of across it. Where the
//! neighbourhood is flat ([`LocalPlane::variation`] small: resolved, and no second sheet
//! among the neighbours) and the field disagrees with it, the plane's direction is taken,
//! with the field's sign; everywhere else the field's normal (Eq. 12) stays. An adaptive jet
//! ([`LocalJet`]) has chosen its own neighbourhood; a point takes its direction, on the side
//! its normal was on, everywhere when the field is too coarse to be the better of the two
//! ([`take_jets`]), or weighed against the field's by what each is measured to miss
//! ([`blend_jets`]).

use crate::orientation::dot;
use lgsf_geom::{facing_nearest, LocalJet, LocalPlane, PointIndex};
use rayon::prelude::*;

/// When a plane's direction replaces the field's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct LocalFitParams {
    /// Largest surface variation of a resolved neighbourhood.
    pub max_variation: f64,
    /// Least angle (degrees) between the field's direction and the plane's.
    pub min_disagreement_deg: f64,
}

/// Replaces the directions of the unit `normals` by their `planes`' where `params` say the
/// plane resolves the surface and the field disagrees with it, keeping each normal's sign
/// (the side of the plane it points to); returns how many were replaced.
pub(crate) fn take_resolved_planes(normals: &mut [[f32; 3]], planes: &[LocalPlane], params: LocalFitParams) -> usize {
    assert_eq!(normals.len(), planes.len(), "one plane per normal");
    let directions = planes.iter().map(|plane| (f64::from(plane.variation) < params.max_variation).then_some(plane.normal));
    take_directions(normals, directions, params.min_disagreement_deg)
}

/// Replaces the directions of the unit `normals` by their `jets`' wherever there is one,
/// keeping each normal's sign; returns how many were replaced.
pub(crate) fn take_jets(normals: &mut [[f32; 3]], jets: &[Option<LocalJet>]) -> usize {
    assert_eq!(normals.len(), jets.len(), "one jet per normal");
    take_directions(normals, jets.iter().map(|jet| jet.map(|jet| jet.normal)), 0.0)
}

/// Points around a point (itself included) whose disagreements and jet variances are pooled
/// in [`blend_jets`].
pub(crate) const BLEND_NEIGHBOURS: usize = 64;

/// The neighbour whose distance is a point's local spacing in [`blend_jets`].
const BLEND_SPACING_NEIGHBOUR: usize = 4;

/// Share of the jets' noise level (a residual variance) that the squared distances of the
/// points from the field's zero set reach where the field follows the surface: a smooth fit
/// takes up part of the noise it is fitted through, so its residual is below the noise
/// level (0.4 to 0.9 of it, median 0.6 to 0.7, on the 20K-point low-noise public clouds,
/// whose fields are better than their jets; BENCHMARKS.md, "Field or jet on a dense scan").
const FOLLOWED_NOISE_SHARE: f64 = 0.8;

/// How [`blend_jets`] weighs a jet's error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct BlendParams {
    /// How many times its noise variance a jet's error variance is where the field follows
    /// the points as closely as their noise allows.
    pub bias_factor: f64,
    /// Squared local spacings by which the points' mean squared distance from the field's
    /// zero set may exceed [`FOLLOWED_NOISE_SHARE`] of their noise level before the bias
    /// factor falls halfway to 1 (0: `bias_factor` everywhere).
    pub field_excess: f64,
}

impl BlendParams {
    /// The bias factor where the points lie `excess` squared spacings further from the field's
    /// zero set, on average, than their noise explains.
    fn bias_factor_at(&self, excess: f64) -> f64 {
        if self.field_excess <= 0.0 {
            return self.bias_factor;
        }
        1.0 + (self.bias_factor - 1.0) / (1.0 + excess.max(0.0) / self.field_excess)
    }
}

/// Each unit normal (the field's, or a local plane's) averaged with its jet, signed to its
/// side, by inverse error variances: the jet's is its noise variance times a bias factor
/// (what the fit does not model adds to what the noise leaves), the field's what is left of
/// the squared angle between the two once the jet's is taken out, both pooled over the
/// [`BLEND_NEIGHBOURS`] nearest points that face the point's way. Where the field smooths
/// detail a dense cloud resolves, it disagrees with the jets by more than their noise
/// explains and the jets win; where the noise is large against the spacing, the jets'
/// variance is and the field keeps its direction. The bias factor falls towards 1 where the
/// points lie further from the field's zero set than their noise explains (`offsets`: the
/// field's value at each point, its distance from the zero set; `params`): there the field
/// does not follow the surface the points resolve, as on a dense scan's fine detail, and
/// the jets are as good as their noise says. With `planes` (one per point) each point's
/// plane is a third candidate: its error is what the field's leaves of their squared
/// disagreement, and it shares with the jet, fitted to many of the same points, what their
/// own disagreement does not explain ([`candidate_weights`]); points then take the
/// minimum-variance average of the three. Returns how many normals took more than half of
/// their jet's direction, and of their plane's.
pub(crate) fn blend_jets(points: &[[f32; 3]], normals: &mut [[f32; 3]], jets: &[Option<LocalJet>], planes: Option<&[LocalPlane]>, index: &PointIndex, params: BlendParams, offsets: &[f32]) -> BlendCounts {
    assert_eq!(normals.len(), jets.len(), "one jet per normal");
    assert_eq!(offsets.len(), jets.len(), "one offset per normal");
    let spacing = if params.field_excess > 0.0 { index.kth_neighbor_distances(points, BLEND_SPACING_NEIGHBOUR) } else { vec![0.0; points.len()] };
    let on_side = |n: [f32; 3], d: [f32; 3]| if dot(n, d) < 0.0 { d.map(|c| -c) } else { d };
    let squared_angle = |a: [f32; 3], b: [f32; 3]| f64::from(dot(a, b).clamp(-1.0, 1.0)).acos().powi(2);
    let signed: Vec<Option<[f32; 3]>> = normals.iter().zip(jets).map(|(n, jet)| jet.map(|jet| on_side(*n, jet.normal))).collect();
    let signed_planes: Option<Vec<[f32; 3]>> = planes.map(|planes| normals.iter().zip(planes).map(|(n, plane)| on_side(*n, plane.normal)).collect());
    // squared angles field-jet, field-plane and jet-plane, pooled below
    let angles: Vec<[f64; 3]> = (0..normals.len())
        .map(|i| {
            let Some(jet) = signed[i] else { return [0.0; 3] };
            let n = normals[i];
            match &signed_planes {
                Some(p) => [squared_angle(n, jet), squared_angle(n, p[i]), squared_angle(jet, p[i])],
                None => [squared_angle(n, jet), 0.0, 0.0],
            }
        })
        .collect();
    let sides: &[[f32; 3]] = normals;
    let weights: Vec<[f64; 2]> = (0..normals.len())
        .into_par_iter()
        .map(|i| {
            if jets[i].is_none() {
                return [0.0; 2];
            }
            let (mut disagreement, mut variance, mut count) = ([0.0; 3], 0.0, 0usize);
            let (mut offset, mut noise, mut spaced) = (0.0, 0.0, 0.0);
            for j in facing_nearest(points, Some(sides), index, i, BLEND_NEIGHBOURS) {
                let Some(other) = jets[j as usize] else { continue };
                for (d, a) in disagreement.iter_mut().zip(angles[j as usize]) {
                    *d += a;
                }
                variance += f64::from(other.variance);
                offset += f64::from(offsets[j as usize]).powi(2);
                noise += f64::from(other.noise_level);
                spaced += f64::from(spacing[j as usize]).powi(2);
                count += 1;
            }
            if count == 0 {
                return [0.0; 2];
            }
            let count = count as f64;
            let excess = if spaced > 0.0 { (offset - FOLLOWED_NOISE_SHARE * noise) / spaced } else { 0.0 };
            let jet_error = params.bias_factor_at(excess) * variance / count;
            let disagreement = disagreement.map(|d| d / count);
            if signed_planes.is_some() {
                candidate_weights(disagreement, jet_error)
            } else {
                let field_error = (disagreement[0] - jet_error).max(0.0);
                [if field_error + jet_error > 0.0 { field_error / (field_error + jet_error) } else { 0.0 }, 0.0]
            }
        })
        .collect();
    let mut counts = BlendCounts::default();
    for (i, (normal, w)) in normals.iter_mut().zip(&weights).enumerate() {
        let Some(jet) = signed[i] else { continue };
        let [wj, wp] = w.map(|w| w as f32);
        if wj <= 0.0 && wp <= 0.0 {
            continue;
        }
        let plane = signed_planes.as_ref().map_or([0.0; 3], |p| p[i]);
        let mixed: [f32; 3] = std::array::from_fn(|c| wj * jet[c] + wp * plane[c] + (1.0 - wj - wp) * normal[c]);
        let len = dot(mixed, mixed).sqrt();
        if len > 0.0 {
            *normal = mixed.map(|c| c / len);
        }
        counts.jet_points += usize::from(wj > 0.5);
        counts.plane_points += usize::from(wp > 0.5);
    }
    counts
}

/// How many normals [`blend_jets`] gave more than half of their jet's direction, and more
/// than half of their plane's.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(crate) struct BlendCounts {
    /// Normals that took more than half of their jet's direction.
    pub jet_points: usize,
    /// Normals that took more than half of their plane's direction.
    pub plane_points: usize,
}

/// The weights of the jet and the plane (the field's is what is left of 1) in the
/// minimum-variance average of the three directions, from their mean squared disagreements
/// `[field-jet, field-plane, jet-plane]` and the jet's error variance: the field's error is
/// what the jet's leaves of the field-jet disagreement, the plane's what the field's leaves
/// of the field-plane one (and at least what the jet's leaves of the jet-plane one: where
/// the field's error swamps both, the difference alone would call a plane exact), and the
/// jet and the plane, fitted to many of the same points, share the part of their errors
/// that their own disagreement does not show (at most the smaller error, so that no weight
/// is negative). The field's error is taken to be independent of both. A field without
/// error keeps all of the weight; a jet and a plane that share all of the smaller error
/// count as that one estimate.
fn candidate_weights(disagreement: [f64; 3], jet_error: f64) -> [f64; 2] {
    let [field_jet, field_plane, jet_plane] = disagreement;
    let field = (field_jet - jet_error).max(0.0);
    if field <= 0.0 {
        return [0.0; 2];
    }
    let plane = (field_plane - field).max(jet_plane - jet_error).max(0.0);
    let shared = (0.5 * (jet_error + plane - jet_plane)).clamp(0.0, jet_error.min(plane));
    // the rows of the inverse of the jet's and the plane's covariance [[J, c], [c, P]], summed
    let det = jet_error * plane - shared * shared;
    if det <= 0.0 {
        let (error, on_plane) = if plane < jet_error { (plane, true) } else { (jet_error, false) };
        let local = field / (field + error);
        return if on_plane { [0.0, local] } else { [local, 0.0] };
    }
    let (jet, plane, field) = ((plane - shared) / det, (jet_error - shared) / det, 1.0 / field);
    let total = field + jet + plane;
    [jet / total, plane / total]
}

/// Replaces each normal by its unit `direction`, where there is one that differs from it by
/// more than `min_disagreement_deg` (every one for 0), on the normal's side; returns how many
/// were replaced.
fn take_directions(normals: &mut [[f32; 3]], directions: impl Iterator<Item = Option<[f32; 3]>>, min_disagreement_deg: f64) -> usize {
    let max_cos = min_disagreement_deg.to_radians().cos() as f32;
    let mut replaced = 0;
    for (normal, direction) in normals.iter_mut().zip(directions) {
        let Some(direction) = direction else { continue };
        let dot = dot(*normal, direction);
        if min_disagreement_deg <= 0.0 || dot.abs() < max_cos {
            let sign = if dot < 0.0 { -1.0 } else { 1.0 };
            *normal = direction.map(|c| sign * c);
            replaced += 1;
        }
    }
    replaced
}

#[cfg(test)]
mod tests {
    use super::*;

    const PARAMS: LocalFitParams = LocalFitParams { max_variation: 0.005, min_disagreement_deg: 15.0 };

    fn plane(normal: [f32; 3], variation: f32) -> LocalPlane {
        LocalPlane { normal, variation }
    }

    #[test]
    fn hand_cases() {
        let (c20, s20) = (20f32.to_radians().cos(), 20f32.to_radians().sin());
        let (c10, s10) = (10f32.to_radians().cos(), 10f32.to_radians().sin());
        let mut normals = vec![
            [s20, 0.0, c20],  // 20 degrees off a resolved plane: replaced
            [s10, 0.0, c10],  // 10 degrees off: kept (they agree)
            [s20, 0.0, -c20], // 20 degrees off the plane's other side: replaced, sign kept
            [s20, 0.0, c20],  // 20 degrees off, but the neighbourhood is not flat: kept
        ];
        let planes = [plane([0.0, 0.0, 1.0], 0.001), plane([0.0, 0.0, 1.0], 0.001), plane([0.0, 0.0, 1.0], 0.001), plane([0.0, 0.0, 1.0], 0.02)];
        let before = normals.clone();
        assert_eq!(take_resolved_planes(&mut normals, &planes, PARAMS), 2);
        assert_eq!(normals, vec![[0.0, 0.0, 1.0], before[1], [0.0, 0.0, -1.0], before[3]]);
    }

    #[test]
    fn jets_replace_wherever_they_exist_on_the_normals_side() {
        let (c20, s20) = (20f32.to_radians().cos(), 20f32.to_radians().sin());
        let jet = |normal| Some(LocalJet { normal, neighbours: 30, variance: 0.0, noise_level: 0.0 });
        let mut normals = vec![[s20, 0.0, -c20], [s20, 0.0, c20], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]];
        let jets = [jet([0.0, 0.0, 1.0]), None, jet([0.0, 0.0, 1.0]), jet([0.0, 0.0, -1.0])];
        assert_eq!(take_jets(&mut normals, &jets), 3);
        assert_eq!(normals, vec![[0.0, 0.0, -1.0], [s20, 0.0, c20], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]);
    }

    /// Blends on a 10 x 10 grid of spacing 0.01 where every point has the same field normal,
    /// 10 degrees off its jet's `[0, 0, 1]` (each point's jet given by `jet`), and lies
    /// `offset` from the field's zero set, so the pooled means are one point's values: the
    /// angle of each result from the jet, in degrees.
    fn blended(jet: impl Fn(usize) -> Option<LocalJet>, offset: f32, params: BlendParams) -> (Vec<f64>, usize) {
        let points: Vec<[f32; 3]> = (0..100).map(|i| [(i % 10) as f32 * 0.01, (i / 10) as f32 * 0.01, 0.0]).collect();
        let (c10, s10) = (10f32.to_radians().cos(), 10f32.to_radians().sin());
        let mut normals = vec![[s10, 0.0, c10]; 100];
        let jets: Vec<Option<LocalJet>> = (0..100).map(jet).collect();
        let taken = blend_jets(&points, &mut normals, &jets, None, &PointIndex::new(&points), params, &[offset; 100]).jet_points;
        (normals.iter().map(|n| f64::from(n[0].atan2(n[2])).to_degrees()).collect(), taken)
    }

    /// A jet of noise deviation `variance_deg` (degrees) at the noise level `noise_level`.
    fn jet_of(variance_deg: f64, noise_level: f32) -> Option<LocalJet> {
        Some(LocalJet { normal: [0.0, 0.0, -1.0], neighbours: 30, variance: variance_deg.to_radians().powi(2) as f32, noise_level })
    }

    /// The angle from the jet of the unit mean of the jet's and the field's (10 degrees off)
    /// directions with weight `w` on the jet.
    fn mean_angle(w: f64) -> f64 {
        let theta = 10f64.to_radians();
        ((1.0 - w) * theta.sin()).atan2(w + (1.0 - w) * theta.cos()).to_degrees()
    }

    const FACTOR_3: BlendParams = BlendParams { bias_factor: 3.0, field_excess: 0.0 };

    #[test]
    fn a_jet_is_weighed_against_the_field_by_what_each_is_measured_to_miss() {
        let jet = |variance_deg: f64| jet_of(variance_deg, 0.0);
        // a noise-free jet: the field's 10 degrees are all its own error, the jet is taken
        let (angles, taken) = blended(|_| jet(0.0), 0.0, FACTOR_3);
        assert!(angles.iter().all(|a| a.abs() < 1e-3) && taken == 100, "{angles:?}");
        // a jet whose error (3 x 6^2 = 108 square degrees) explains the 100 of disagreement
        let (angles, taken) = blended(|_| jet(6.0), 0.0, FACTOR_3);
        assert!(angles.iter().all(|a| (a - 10.0).abs() < 1e-3) && taken == 0, "{angles:?}");
        // 3 x 4^2 = 48 of the 100 square degrees are the jet's, 52 the field's: weight 0.52
        // for the jet; the unit mean of the two directions is then 4.80 degrees from the jet
        let expected = mean_angle(0.52);
        let (angles, taken) = blended(|_| jet(4.0), 0.0, FACTOR_3);
        assert!(angles.iter().all(|a| (a - expected).abs() < 1e-3) && taken == 100, "{expected}: {angles:?}");
        // a point without a jet keeps the field's direction
        let (angles, taken) = blended(|i| if i == 5 { None } else { jet(0.0) }, 0.0, FACTOR_3);
        assert!((angles[5] - 10.0).abs() < 1e-3 && taken == 99, "{angles:?}");
    }

    #[test]
    fn points_off_the_field_trust_their_jets_more() {
        let params = BlendParams { field_excess: 0.001, ..FACTOR_3 };
        // the factor falls halfway at the excess given, and is whole without one
        assert!((params.bias_factor_at(0.001) - 2.0).abs() < 1e-12 && (params.bias_factor_at(-1.0) - 3.0).abs() < 1e-12);
        // points as far from the field as a field that follows the surface leaves them (0.8
        // of the noise level): the factor is whole, as without the rule (weight 0.52)
        let level = 1e-6f32;
        let followed = (FOLLOWED_NOISE_SHARE as f32 * level).sqrt();
        let (angles, _) = blended(|_| jet_of(4.0, level), followed, params);
        assert!(angles.iter().all(|a| (a - mean_angle(0.52)).abs() < 1e-3), "{angles:?}");
        // points 5 spacings off the field (an excess of about 25 squared spacings against
        // 0.001): the factor is 1, 16 of the 100 square degrees the jet's: weight 0.84
        let (angles, _) = blended(|_| jet_of(4.0, level), 0.05, params);
        assert!(angles.iter().all(|a| (a - mean_angle(0.84)).abs() < 1e-3), "{angles:?}");
        // without the rule the same points keep the factor
        let (angles, _) = blended(|_| jet_of(4.0, level), 0.05, FACTOR_3);
        assert!(angles.iter().all(|a| (a - mean_angle(0.52)).abs() < 1e-3), "{angles:?}");
    }

    /// `candidate_weights` against the minimum-variance weights worked by hand.
    #[test]
    fn three_candidates_by_their_measured_errors() {
        let close = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9;
        // a plane far off: the two-way weights, 52 / (52 + 48) on the jet
        let w = candidate_weights([100.0, 52.0 + 1e12, 48.0 + 1e12], 48.0);
        assert!((w[0] - 0.52).abs() < 1e-6 && w[1] < 1e-9, "{w:?}");
        // errors 4, 4, 4, the jet's and the plane's independent (they disagree by 4 + 4)
        assert!(close(candidate_weights([8.0, 8.0, 8.0], 4.0), [1.0 / 3.0; 2]));
        // errors F 6, J 4, P 9 with J and P sharing 2 (they disagree by 4 + 9 - 2 x 2): the
        // inverse of [[6, 0, 0], [0, 4, 2], [0, 2, 9]] has row sums 1/6, 7/32, 2/32
        assert!(close(candidate_weights([10.0, 15.0, 9.0], 4.0), [21.0 / 43.0, 6.0 / 43.0]));
        // a plane that agrees with the jet is the same estimate: the two-way weight on the jet
        assert!(close(candidate_weights([100.0, 100.0, 0.0], 48.0), [0.52, 0.0]));
        // errors F 6, J 4 and P at least 8 - 4, independent: weights 1/6, 1/4, 1/4 over 2/3
        assert!(close(candidate_weights([10.0, 6.0, 8.0], 4.0), [0.375, 0.375]));
        // a plane without error takes all; a field without error keeps all
        assert!(close(candidate_weights([10.0, 6.0, 4.0], 4.0), [0.0, 1.0]));
        assert!(close(candidate_weights([3.0, 50.0, 40.0], 4.0), [0.0, 0.0]));
    }

    #[test]
    fn a_plane_that_agrees_with_its_jet_is_not_counted_twice() {
        // every point's plane along its jet: the same weight 0.52 as without planes
        let points: Vec<[f32; 3]> = (0..100).map(|i| [(i % 10) as f32 * 0.01, (i / 10) as f32 * 0.01, 0.0]).collect();
        let (c10, s10) = (10f32.to_radians().cos(), 10f32.to_radians().sin());
        let mut normals = vec![[s10, 0.0, c10]; 100];
        let jets = vec![jet_of(4.0, 0.0); 100];
        let planes = vec![plane([0.0, 0.0, 1.0], 0.0); 100];
        let counts = blend_jets(&points, &mut normals, &jets, Some(&planes), &PointIndex::new(&points), FACTOR_3, &[0.0; 100]);
        let angles: Vec<f64> = normals.iter().map(|n| f64::from(n[0].atan2(n[2])).to_degrees()).collect();
        assert!(angles.iter().all(|a| (a - mean_angle(0.52)).abs() < 1e-3), "{angles:?}");
        assert_eq!(counts, BlendCounts { jet_points: 100, plane_points: 0 });
    }

    #[test]
    fn a_field_along_the_surface_gets_the_plane_with_either_sign() {
        // the field's direction at right angles to the plane: the sign is the plane's own
        let mut normals = vec![[1.0, 0.0, 0.0]];
        assert_eq!(take_resolved_planes(&mut normals, &[plane([0.0, 0.0, -1.0], 0.0)], PARAMS), 1);
        assert_eq!(normals, vec![[0.0, 0.0, -1.0]]);
    }
}
