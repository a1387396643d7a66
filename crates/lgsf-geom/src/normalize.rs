//! Bounding-box normalization into the unit cube used for fitting (method.md section 0).

/// The axis-aligned bounding box `(lo, hi)` of `points`; `None` when there are none.
pub fn bounding_box<'a>(
    points: impl IntoIterator<Item = &'a [f64; 3]>,
) -> Option<([f64; 3], [f64; 3])> {
    let mut points = points.into_iter();
    let first = *points.next()?;
    Some(points.fold((first, first), |(lo, hi), p| {
        (
            std::array::from_fn(|a| lo[a].min(p[a])),
            std::array::from_fn(|a| hi[a].max(p[a])),
        )
    }))
}

/// Maps a cloud into `[-0.5, 0.5]^3`: subtract the bounding-box centre, divide by the largest
/// bounding-box extent.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Normalization {
    /// Bounding-box centre in the caller's coordinates.
    pub center: [f64; 3],
    /// Largest bounding-box extent; always `> 0` (1 for an empty, single-point or all-identical cloud).
    pub scale: f64,
}

impl Normalization {
    /// The normalization of `points`; the normalized cloud fits in `[-0.5, 0.5]^3`.
    pub fn from_points(points: &[[f64; 3]]) -> Self {
        let Some((lo, hi)) = bounding_box(points) else {
            return Self {
                center: [0.0; 3],
                scale: 1.0,
            };
        };
        let center = std::array::from_fn(|a| 0.5 * (lo[a] + hi[a]));
        let extent = (0..3).map(|a| hi[a] - lo[a]).fold(0.0, f64::max);
        let scale = if extent > 0.0 && extent.is_finite() {
            extent
        } else {
            1.0
        };
        Self { center, scale }
    }

    /// Caller coordinates to unit-cube coordinates.
    pub fn to_unit(&self, p: [f64; 3]) -> [f32; 3] {
        std::array::from_fn(|a| ((p[a] - self.center[a]) / self.scale) as f32)
    }

    /// Unit-cube coordinates back to caller coordinates.
    pub fn from_unit(&self, p: [f32; 3]) -> [f64; 3] {
        std::array::from_fn(|a| f64::from(p[a]) * self.scale + self.center[a])
    }

    /// [`Normalization::to_unit`] for every point.
    pub fn apply_all(&self, points: &[[f64; 3]]) -> Vec<[f32; 3]> {
        points.iter().map(|&p| self.to_unit(p)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn hand_case() {
        let pts = [[1.0, 2.0, 3.0], [3.0, 3.0, 3.5], [2.0, 2.5, 3.0]];
        let n = Normalization::from_points(&pts);
        assert_eq!(n.center, [2.0, 2.5, 3.25]);
        assert_eq!(n.scale, 2.0);
        assert_eq!(n.to_unit([1.0, 2.0, 3.0]), [-0.5, -0.25, -0.125]);
        assert_eq!(n.from_unit([0.5, 0.25, 0.125]), [3.0, 3.0, 3.5]);
    }

    #[test]
    fn degenerate_clouds_have_unit_scale() {
        assert_eq!(Normalization::from_points(&[]).scale, 1.0);
        let one = Normalization::from_points(&[[4.0, -1.0, 2.0]]);
        assert_eq!((one.center, one.scale), ([4.0, -1.0, 2.0], 1.0));
        assert_eq!(one.to_unit([4.0, -1.0, 2.0]), [0.0; 3]);
        assert_eq!(Normalization::from_points(&[[1.0; 3]; 5]).scale, 1.0);
    }

    #[test]
    fn round_trip_and_extents() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let pts: Vec<[f64; 3]> = (0..500)
            .map(|_| {
                [
                    rng.gen_range(-3.0..7.0),
                    rng.gen_range(100.0..101.0),
                    rng.gen_range(-0.2..0.2),
                ]
            })
            .collect();
        let n = Normalization::from_points(&pts);
        let unit = n.apply_all(&pts);
        let mut lo = [f32::MAX; 3];
        let mut hi = [f32::MIN; 3];
        for (p, u) in pts.iter().zip(&unit) {
            for a in 0..3 {
                assert!(u[a].abs() <= 0.5, "{u:?}");
                lo[a] = lo[a].min(u[a]);
                hi[a] = hi[a].max(u[a]);
            }
            let back = n.from_unit(*u);
            for a in 0..3 {
                assert!((back[a] - p[a]).abs() < 1e-5 * n.scale, "{back:?} vs {p:?}");
            }
        }
        // the longest axis (x) spans the whole unit interval
        assert!((hi[0] - lo[0] - 1.0).abs() < 1e-6);
        assert!(hi[1] - lo[1] < 0.2);
    }

    #[test]
    fn bounding_box_of_points_and_of_nothing() {
        let points = [[1.0, -2.0, 0.5], [4.0, 2.0, 0.5], [2.0, 0.0, 12.5]];
        assert_eq!(
            bounding_box(&points),
            Some(([1.0, -2.0, 0.5], [4.0, 2.0, 12.5]))
        );
        assert_eq!(bounding_box(&[]), None);
    }
}
