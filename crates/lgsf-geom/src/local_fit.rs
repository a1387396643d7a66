//! Local plane fits: the plane through a point's nearest neighbours (the smallest
//! eigenvector of their covariance) and how far the neighbourhood is from flat.
//!
//! On a well-sampled, nearly noise-free surface a handful of neighbours lie on a plane up to
//! curvature, and that plane resolves detail no smooth field fitted to the whole cloud does;
//! its surface variation `lambda_min / (lambda_min + lambda_mid + lambda_max)` (Pauly et al.
//! 2002) says where this holds: near 0 on a flat, resolved patch, up to 1/3 for a blob of
//! noise or a neighbourhood that spans two sheets.

use rayon::prelude::*;

use crate::knn::PointIndex;
use crate::mesh::{cross, norm2};

/// The plane fitted to one point's neighbourhood.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalPlane {
    /// Unit normal of the plane (its sign is arbitrary).
    pub normal: [f32; 3],
    /// Surface variation of the neighbourhood, in [0, 1/3].
    pub variation: f32,
}

/// The plane through each of `points` and its nearest neighbours, `neighbours` points in all
/// (the point included), in parallel; `index` indexes exactly `points`. A neighbourhood with
/// no spread (coincident points) gets the normal (0, 0, 1) and variation 1/3.
pub fn local_planes(points: &[[f32; 3]], index: &PointIndex, neighbours: usize) -> Vec<LocalPlane> {
    debug_assert_eq!(index.len(), points.len(), "the index must be built on `points`");
    points
        .par_iter()
        .map(|&p| {
            let hood: Vec<[f64; 3]> = index.nearest(p, neighbours).into_iter().map(|(j, _)| points[j as usize].map(f64::from)).collect();
            plane_of(covariance(&hood))
        })
        .collect()
}

/// The plane of a neighbourhood with covariance `m`.
fn plane_of(m: [[f64; 3]; 3]) -> LocalPlane {
    let [min, mid, max] = symmetric_eigenvalues(m);
    let total = min + mid + max;
    match smallest_eigenvector(m, min) {
        Some(normal) if total > 0.0 => LocalPlane { normal: normal.map(|c| c as f32), variation: (min.max(0.0) / total) as f32 },
        _ => LocalPlane { normal: [0.0, 0.0, 1.0], variation: 1.0 / 3.0 },
    }
}

/// The unit eigenvector of the symmetric `m` for its smallest eigenvalue `min`: the longest
/// cross product of two rows of `m - min I` (their common orthogonal direction); `None` when
/// `m - min I` has rank below 2 there (a repeated smallest eigenvalue).
pub(crate) fn smallest_eigenvector(m: [[f64; 3]; 3], min: f64) -> Option<[f64; 3]> {
    let r: [[f64; 3]; 3] = std::array::from_fn(|i| std::array::from_fn(|j| m[i][j] - if i == j { min } else { 0.0 }));
    let best = [cross(r[0], r[1]), cross(r[0], r[2]), cross(r[1], r[2])].into_iter().max_by(|a, b| norm2(*a).total_cmp(&norm2(*b)))?;
    let scale = m.iter().flatten().map(|v| v.abs()).fold(0.0, f64::max);
    let len = norm2(best).sqrt();
    (len > 1e-12 * scale * scale).then(|| best.map(|c| c / len))
}

/// The covariance matrix (about the mean, divided by the count) of a non-empty point set.
pub(crate) fn covariance(points: &[[f64; 3]]) -> [[f64; 3]; 3] {
    mean_and_covariance(points).1
}

/// The mean and the covariance matrix (about the mean, divided by the count) of a
/// non-empty point set.
pub(crate) fn mean_and_covariance(points: &[[f64; 3]]) -> ([f64; 3], [[f64; 3]; 3]) {
    let n = points.len() as f64;
    let mean: [f64; 3] = std::array::from_fn(|a| points.iter().map(|p| p[a]).sum::<f64>() / n);
    let covariance = std::array::from_fn(|r| {
        std::array::from_fn(|c| {
            points
                .iter()
                .map(|p| (p[r] - mean[r]) * (p[c] - mean[c]))
                .sum::<f64>()
                / n
        })
    });
    (mean, covariance)
}

/// The eigenvalues of a symmetric 3x3 matrix, ascending (closed form: Smith, CACM 1961).
pub(crate) fn symmetric_eigenvalues(m: [[f64; 3]; 3]) -> [f64; 3] {
    let off = m[0][1].powi(2) + m[0][2].powi(2) + m[1][2].powi(2);
    let q = (m[0][0] + m[1][1] + m[2][2]) / 3.0;
    let spread = (m[0][0] - q).powi(2) + (m[1][1] - q).powi(2) + (m[2][2] - q).powi(2) + 2.0 * off;
    let p = (spread / 6.0).sqrt();
    if p <= f64::EPSILON * q.abs() {
        return [q; 3];
    }
    let b: [[f64; 3]; 3] =
        std::array::from_fn(|r| std::array::from_fn(|c| (m[r][c] - if r == c { q } else { 0.0 }) / p));
    let det = b[0][0] * (b[1][1] * b[2][2] - b[1][2] * b[2][1]) - b[0][1] * (b[1][0] * b[2][2] - b[1][2] * b[2][0])
        + b[0][2] * (b[1][0] * b[2][1] - b[1][1] * b[2][0]);
    let phi = (det / 2.0).clamp(-1.0, 1.0).acos() / 3.0;
    let largest = q + 2.0 * p * phi.cos();
    let smallest = q + 2.0 * p * (phi + 2.0 * std::f64::consts::PI / 3.0).cos();
    [smallest, 3.0 * q - largest - smallest, largest]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn assert_close(a: [f64; 3], b: [f64; 3]) {
        for i in 0..3 {
            assert!((a[i] - b[i]).abs() < 1e-12, "{a:?} vs {b:?}");
        }
    }
    #[test]
    fn eigenvalues_of_diagonal_and_rotated_matrices() {
        assert_close(symmetric_eigenvalues([[3.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 2.0]]), [1.0, 2.0, 3.0]);
        assert_close(symmetric_eigenvalues([[2.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 2.0]]), [2.0; 3]);
        // R diag(1, 4, 9) R^T with R a rotation by 30 degrees about z then 45 about x
        let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
        let (c2, s2) = (45f64.to_radians().cos(), 45f64.to_radians().sin());
        let rz = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]];
        let rx = [[1.0, 0.0, 0.0], [0.0, c2, -s2], [0.0, s2, c2]];
        let r: [[f64; 3]; 3] = std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| rx[i][k] * rz[k][j]).sum()));
        let d = [1.0, 4.0, 9.0];
        let m = std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| r[i][k] * d[k] * r[j][k]).sum()));
        assert_close(symmetric_eigenvalues(m), d);
    }

    #[test]
    fn zero_matrix_has_zero_eigenvalues() {
        assert_eq!(symmetric_eigenvalues([[0.0; 3]; 3]), [0.0; 3]);
    }

    #[test]
    fn eigenvector_of_a_rotated_matrix() {
        // diag(1, 4, 9) rotated by 30 degrees about z: the smallest eigenvector is R e_x
        let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
        let r = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]];
        let d = [1.0, 4.0, 9.0];
        let m = std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| r[i][k] * d[k] * r[j][k]).sum()));
        let v = smallest_eigenvector(m, 1.0).unwrap();
        let dot = v[0] * c + v[1] * s;
        assert!((dot.abs() - 1.0).abs() < 1e-12, "{v:?}");
        assert_eq!(smallest_eigenvector([[2.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 2.0]], 2.0), None, "no unique direction");
    }

    #[test]
    fn planes_of_a_plane_and_a_sphere() {
        // a tilted plane z = 0.5 x: every normal is (-0.5, 0, 1) / |.|, variation 0
        let plane: Vec<[f32; 3]> = (0..400).map(|i| [(i % 20) as f32 * 0.01, (i / 20) as f32 * 0.01, (i % 20) as f32 * 0.005]).collect();
        let index = PointIndex::new(&plane);
        let truth = [-0.5f32, 0.0, 1.0].map(|c| c / 1.25f32.sqrt());
        for fit in local_planes(&plane, &index, 10) {
            let dot = fit.normal.iter().zip(truth).map(|(a, b)| a * b).sum::<f32>();
            assert!(dot.abs() > 1.0 - 1e-5 && fit.variation < 1e-6, "{fit:?}");
        }
        // a unit sphere sampled at spacing h ~ 0.02: the normal is radial to within
        // about h / 2 radians, the variation of order h^2
        let sphere = crate::visibility::sphere_directions(30_000);
        let index = PointIndex::new(&sphere);
        for (p, fit) in sphere.iter().zip(local_planes(&sphere, &index, 10)) {
            let dot = fit.normal.iter().zip(p).map(|(a, b)| a * b).sum::<f32>();
            assert!(dot.abs() > 0.9999 && fit.variation < 1e-3, "{fit:?} at {p:?}");
        }
        // coincident points have no plane
        let same = vec![[1.0f32, 2.0, 3.0]; 12];
        let fits = local_planes(&same, &PointIndex::new(&same), 10);
        assert!(fits.iter().all(|f| f.variation == 1.0 / 3.0 && f.normal == [0.0, 0.0, 1.0]));
    }
}
