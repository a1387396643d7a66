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

/// Each unit normal (the field's, or a local plane's) averaged with its jet, signed to its
/// side, by inverse error variances: the jet's is `bias_factor` times its noise variance
/// (what the fit does not model adds to what the noise leaves),
/// the field's what is left of the squared angle between the two once the jet's is taken out,
/// both pooled over the [`BLEND_NEIGHBOURS`] nearest points that face the point's way. Where
/// the field smooths detail a dense cloud resolves, it disagrees with the jets by more than
/// their noise explains and the jets win; where the noise is large against the spacing, the
/// jets' variance is and the field keeps its direction. Returns how many normals took more
/// than half of their jet's direction.
pub(crate) fn blend_jets(points: &[[f32; 3]], normals: &mut [[f32; 3]], jets: &[Option<LocalJet>], index: &PointIndex, bias_factor: f64) -> usize {
    assert_eq!(normals.len(), jets.len(), "one jet per normal");
    let signed: Vec<Option<[f32; 3]>> = normals.iter().zip(jets).map(|(n, jet)| jet.map(|jet| if dot(*n, jet.normal) < 0.0 { jet.normal.map(|c| -c) } else { jet.normal })).collect();
    let squared_angle: Vec<f64> = normals.iter().zip(&signed).map(|(n, jet)| jet.map_or(0.0, |jet| f64::from(dot(*n, jet).clamp(-1.0, 1.0)).acos().powi(2))).collect();
    let sides: &[[f32; 3]] = normals;
    let weights: Vec<f64> = (0..normals.len())
        .into_par_iter()
        .map(|i| {
            if jets[i].is_none() {
                return 0.0;
            }
            let (mut disagreement, mut variance, mut count) = (0.0, 0.0, 0usize);
            for j in facing_nearest(points, Some(sides), index, i, BLEND_NEIGHBOURS) {
                let Some(other) = jets[j as usize] else { continue };
                disagreement += squared_angle[j as usize];
                variance += f64::from(other.variance);
                count += 1;
            }
            if count == 0 {
                return 0.0;
            }
            let jet_error = bias_factor * variance / count as f64;
            let field_error = (disagreement / count as f64 - jet_error).max(0.0);
            if field_error + jet_error > 0.0 { field_error / (field_error + jet_error) } else { 0.0 }
        })
        .collect();
    let mut jet_points = 0;
    for ((normal, jet), w) in normals.iter_mut().zip(&signed).zip(&weights) {
        let Some(jet) = jet else { continue };
        if *w <= 0.0 {
            continue;
        }
        let w = *w as f32;
        let mixed: [f32; 3] = std::array::from_fn(|c| w * jet[c] + (1.0 - w) * normal[c]);
        let len = dot(mixed, mixed).sqrt();
        if len > 0.0 {
            *normal = mixed.map(|c| c / len);
        }
        jet_points += usize::from(w > 0.5);
    }
    jet_points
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
        let jet = |normal| Some(LocalJet { normal, neighbours: 30, variance: 0.0 });
        let mut normals = vec![[s20, 0.0, -c20], [s20, 0.0, c20], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]];
        let jets = [jet([0.0, 0.0, 1.0]), None, jet([0.0, 0.0, 1.0]), jet([0.0, 0.0, -1.0])];
        assert_eq!(take_jets(&mut normals, &jets), 3);
        assert_eq!(normals, vec![[0.0, 0.0, -1.0], [s20, 0.0, c20], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]);
    }

    /// Blends on a 10 x 10 grid where every point has the same field normal, 10 degrees off
    /// its jet's `[0, 0, 1]` (each point's jet given by `jet`), so the pooled means are one
    /// point's values: the angle of each result from the jet, in degrees.
    fn blended(jet: impl Fn(usize) -> Option<LocalJet>, bias_factor: f64) -> (Vec<f64>, usize) {
        let points: Vec<[f32; 3]> = (0..100).map(|i| [(i % 10) as f32 * 0.01, (i / 10) as f32 * 0.01, 0.0]).collect();
        let (c10, s10) = (10f32.to_radians().cos(), 10f32.to_radians().sin());
        let mut normals = vec![[s10, 0.0, c10]; 100];
        let jets: Vec<Option<LocalJet>> = (0..100).map(jet).collect();
        let taken = blend_jets(&points, &mut normals, &jets, &PointIndex::new(&points), bias_factor);
        (normals.iter().map(|n| f64::from(n[0].atan2(n[2])).to_degrees()).collect(), taken)
    }

    #[test]
    fn a_jet_is_weighed_against_the_field_by_what_each_is_measured_to_miss() {
        let jet = |variance_deg: f64| Some(LocalJet { normal: [0.0, 0.0, -1.0], neighbours: 30, variance: variance_deg.to_radians().powi(2) as f32 });
        let factor = 3.0;
        // a noise-free jet: the field's 10 degrees are all its own error, the jet is taken
        let (angles, taken) = blended(|_| jet(0.0), factor);
        assert!(angles.iter().all(|a| a.abs() < 1e-3) && taken == 100, "{angles:?}");
        // a jet whose error (3 x 6^2 = 108 square degrees) explains the 100 of disagreement
        let (angles, taken) = blended(|_| jet(6.0), factor);
        assert!(angles.iter().all(|a| (a - 10.0).abs() < 1e-3) && taken == 0, "{angles:?}");
        // 3 x 4^2 = 48 of the 100 square degrees are the jet's, 52 the field's: weight 0.52
        // for the jet; the unit mean of the two directions is then 4.80 degrees from the jet
        let (w, theta) = (0.52f64, 10f64.to_radians());
        let expected = ((1.0 - w) * theta.sin()).atan2(w + (1.0 - w) * theta.cos()).to_degrees();
        let (angles, taken) = blended(|_| jet(4.0), factor);
        assert!(angles.iter().all(|a| (a - expected).abs() < 1e-3) && taken == 100, "{expected}: {angles:?}");
        // a point without a jet keeps the field's direction
        let (angles, taken) = blended(|i| if i == 5 { None } else { jet(0.0) }, factor);
        assert!((angles[5] - 10.0).abs() < 1e-3 && taken == 99, "{angles:?}");
    }

    #[test]
    fn a_field_along_the_surface_gets_the_plane_with_either_sign() {
        // the field's direction at right angles to the plane: the sign is the plane's own
        let mut normals = vec![[1.0, 0.0, 0.0]];
        assert_eq!(take_resolved_planes(&mut normals, &[plane([0.0, 0.0, -1.0], 0.0)], PARAMS), 1);
        assert_eq!(normals, vec![[0.0, 0.0, -1.0]]);
    }
}
