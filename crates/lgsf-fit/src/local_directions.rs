//! The field's normal directions replaced by local fits where those resolve the surface.
//!
//! On a dense, nearly noise-free cloud the plane through a point's few nearest neighbours is
//! as exact as a direction gets, while a smooth field fitted to the whole cloud can lose
//! detail, and on a thin shell can even lie along the surface instead of across it. Where the
//! neighbourhood is flat ([`LocalPlane::variation`] small: resolved, and no second sheet
//! among the neighbours) and the field disagrees with it, the plane's direction is taken,
//! with the field's sign; everywhere else the field's normal (Eq. 12) stays. An adaptive jet
//! ([`LocalJet`]) has chosen its own neighbourhood, so every point that has one takes its
//! direction, on the side its normal was on.

use lgsf_geom::{LocalJet, LocalPlane};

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

/// Replaces each normal by its unit `direction`, where there is one that differs from it by
/// more than `min_disagreement_deg` (every one for 0), on the normal's side; returns how many
/// were replaced.
fn take_directions(normals: &mut [[f32; 3]], directions: impl Iterator<Item = Option<[f32; 3]>>, min_disagreement_deg: f64) -> usize {
    let max_cos = min_disagreement_deg.to_radians().cos() as f32;
    let mut replaced = 0;
    for (normal, direction) in normals.iter_mut().zip(directions) {
        let Some(direction) = direction else { continue };
        let dot: f32 = normal.iter().zip(direction).map(|(a, b)| a * b).sum();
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
        let jet = |normal| Some(LocalJet { normal, neighbours: 30 });
        let mut normals = vec![[s20, 0.0, -c20], [s20, 0.0, c20], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]];
        let jets = [jet([0.0, 0.0, 1.0]), None, jet([0.0, 0.0, 1.0]), jet([0.0, 0.0, -1.0])];
        assert_eq!(take_jets(&mut normals, &jets), 3);
        assert_eq!(normals, vec![[0.0, 0.0, -1.0], [s20, 0.0, c20], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]);
    }

    #[test]
    fn a_field_along_the_surface_gets_the_plane_with_either_sign() {
        // the field's direction at right angles to the plane: the sign is the plane's own
        let mut normals = vec![[1.0, 0.0, 0.0]];
        assert_eq!(take_resolved_planes(&mut normals, &[plane([0.0, 0.0, -1.0], 0.0)], PARAMS), 1);
        assert_eq!(normals, vec![[0.0, 0.0, -1.0]]);
    }
}
