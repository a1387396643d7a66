//! Evaluation metrics (method.md section 7): normal angle errors and PGP, the PointCleanNet
//! denoising errors, and surface reconstruction errors from point samples.

use lgsf_io::TriangleMesh;
use rayon::prelude::*;

use crate::knn::PointIndex;
use crate::mesh::{dot, norm, norm2, point_to_mesh_distances, sub};
use crate::normalize::Normalization;

/// Angle thresholds (degrees) at which PGP is reported.
pub const PGP_THRESHOLDS: [f64; 18] = [
    5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0, 45.0, 50.0, 55.0, 60.0, 65.0, 70.0, 75.0, 80.0,
    85.0, 90.0,
];

/// Factor applied to the denoising errors (they are reported "x 10^4").
const DENOISE_FACTOR: f64 = 1e4;

/// Normal angle errors of one shape.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NormalErrors {
    /// RMSE in degrees of `arccos(|n . n_gt|)`.
    pub rmse_unoriented: f64,
    /// RMSE in degrees of `arccos(n . n_gt)`, after the whole-shape flip if [`NormalErrors::flipped`].
    pub rmse_oriented: f64,
    /// Fewer than half the points were within 90 degrees, so the prediction was flipped.
    pub flipped: bool,
    /// `(threshold in degrees, percent of points with unoriented error below it)` per [`PGP_THRESHOLDS`].
    pub pgp_unoriented: Vec<(f64, f64)>,
    /// The same for the oriented errors.
    pub pgp_oriented: Vec<(f64, f64)>,
}

/// Angle errors in degrees between predicted and ground-truth normals (any length, normalized
/// here; a zero or non-finite vector counts as 90 degrees unoriented and 180 oriented). Oriented
/// errors are `arccos(n . n_gt)`, except that when fewer than 50% of the points are within 90
/// degrees the whole prediction is flipped first (NeuralGF's protocol). All values are NaN for
/// empty input. Panics if the slices differ in length.
pub fn normal_errors(pred: &[[f32; 3]], gt: &[[f32; 3]]) -> NormalErrors {
    assert_eq!(
        pred.len(),
        gt.len(),
        "normal_errors: {} predictions for {} ground-truth normals",
        pred.len(),
        gt.len()
    );
    let unit = |n: &[f32; 3]| {
        let v = n.map(f64::from);
        let len = norm(v);
        (len > 0.0 && len.is_finite()).then(|| v.map(|x| x / len))
    };
    let cosines: Vec<Option<f64>> = pred
        .iter()
        .zip(gt)
        .map(|(p, g)| Some(dot(unit(p)?, unit(g)?).clamp(-1.0, 1.0)))
        .collect();
    let unoriented: Vec<f64> = cosines
        .iter()
        .map(|c| c.map_or(90.0, |c| c.abs().acos().to_degrees()))
        .collect();
    let mut oriented: Vec<f64> = cosines
        .iter()
        .map(|c| c.map_or(180.0, |c| c.acos().to_degrees()))
        .collect();
    let within = oriented.iter().filter(|&&a| a < 90.0).count();
    let flipped = 2 * within < oriented.len();
    if flipped {
        for (a, c) in oriented.iter_mut().zip(&cosines) {
            if c.is_some() {
                *a = 180.0 - *a;
            }
        }
    }
    NormalErrors {
        rmse_unoriented: rmse(&unoriented),
        rmse_oriented: rmse(&oriented),
        flipped,
        pgp_unoriented: pgp(&unoriented),
        pgp_oriented: pgp(&oriented),
    }
}

fn rmse(errors: &[f64]) -> f64 {
    mean(errors.iter().map(|e| e * e)).sqrt()
}

fn pgp(errors: &[f64]) -> Vec<(f64, f64)> {
    PGP_THRESHOLDS
        .iter()
        .map(|&t| {
            (
                t,
                100.0 * errors.iter().filter(|&&e| e < t).count() as f64 / errors.len() as f64,
            )
        })
        .collect()
}

/// Mean of the values, NaN when there are none.
fn mean(values: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    sum / n as f64
}

/// Denoising errors of one shape (PointCleanNet protocol), both times 10^4.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DenoiseErrors {
    /// Mean squared nearest-neighbour distance denoised -> clean plus clean -> denoised.
    pub chamfer: f64,
    /// Mean squared distance from the denoised points to the mesh surface.
    pub point_to_mesh: f64,
}

/// PointCleanNet's denoising errors: everything is translated and scaled so that the clean
/// cloud has its centroid at the origin and its farthest point at radius 1, then the squared
/// distances are averaged and multiplied by 10^4. NaN when a cloud is empty.
pub fn denoise_errors(
    denoised: &[[f64; 3]],
    clean: &[[f64; 3]],
    mesh: &TriangleMesh,
) -> DenoiseErrors {
    let centroid: [f64; 3] = std::array::from_fn(|a| mean(clean.iter().map(|p| p[a])));
    let radius = clean
        .iter()
        .map(|p| norm(sub(*p, centroid)))
        .fold(0.0, f64::max);
    let radius = if radius > 0.0 { radius } else { 1.0 };
    let to_sphere = |points: &[[f64; 3]]| -> Vec<[f64; 3]> {
        points
            .iter()
            .map(|p| sub(*p, centroid).map(|x| x / radius))
            .collect()
    };
    let (denoised, clean) = (to_sphere(denoised), to_sphere(clean));
    let mesh = TriangleMesh {
        vertices: to_sphere(&mesh.vertices),
        faces: mesh.faces.clone(),
    };
    let (to_clean, _) = nearest(&denoised, &clean);
    let (to_denoised, _) = nearest(&clean, &denoised);
    let chamfer = mean(to_clean.iter().map(|d| d * d)) + mean(to_denoised.iter().map(|d| d * d));
    let p2m = mean(
        point_to_mesh_distances(&mesh, &denoised)
            .iter()
            .map(|d| d * d),
    );
    DenoiseErrors {
        chamfer: chamfer * DENOISE_FACTOR,
        point_to_mesh: p2m * DENOISE_FACTOR,
    }
}

/// Surface reconstruction errors between two sampled surfaces.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SurfaceErrors {
    /// `0.5 * (mean d(a -> b) + mean d(b -> a))`, Euclidean nearest-neighbour distances.
    pub chamfer_l1: f64,
    /// `mean d(a -> b)^2 + mean d(b -> a)^2`.
    pub chamfer_l2: f64,
    /// `0.5 * (mean |n_a . n_nn(a)| + mean |n_b . n_nn(b)|)` with unit normals.
    pub normal_consistency: f64,
    /// Harmonic mean of precision (points of `a` within `tau` of `b`) and recall (points of `b`
    /// within `tau` of `a`), in percent.
    pub f_score: f64,
}

/// Reconstruction metrics from point samples with normals of a reconstructed surface `a` and a
/// reference surface `b`; distances are to the nearest sample of the other set, and a point
/// counts for the F-score when that distance is below `tau`. Normals need not be unit length
/// (zero normals contribute 0 to the consistency). NaN when a set is empty; panics if a set and
/// its normals differ in length.
pub fn surface_errors(
    a: &[[f64; 3]],
    a_normals: &[[f64; 3]],
    b: &[[f64; 3]],
    b_normals: &[[f64; 3]],
    tau: f64,
) -> SurfaceErrors {
    assert_eq!(
        a.len(),
        a_normals.len(),
        "surface_errors: a and a_normals differ in length"
    );
    assert_eq!(
        b.len(),
        b_normals.len(),
        "surface_errors: b and b_normals differ in length"
    );
    let (d_ab, nn_ab) = nearest(a, b);
    let (d_ba, nn_ba) = nearest(b, a);
    let consistency = |normals: &[[f64; 3]], others: &[[f64; 3]], nn: &[u32]| {
        mean(normals.iter().zip(nn).map(|(n, &j)| {
            let m = others[j as usize];
            let len = (norm2(*n) * norm2(m)).sqrt();
            if len > 0.0 {
                dot(*n, m).abs() / len
            } else {
                0.0
            }
        }))
    };
    let within = |d: &[f64]| d.iter().filter(|&&x| x < tau).count() as f64 / d.len() as f64;
    let (precision, recall) = (within(&d_ab), within(&d_ba));
    SurfaceErrors {
        chamfer_l1: 0.5 * (mean(d_ab.iter().copied()) + mean(d_ba.iter().copied())),
        chamfer_l2: mean(d_ab.iter().map(|d| d * d)) + mean(d_ba.iter().map(|d| d * d)),
        normal_consistency: 0.5
            * (consistency(a_normals, b_normals, &nn_ab)
                + consistency(b_normals, a_normals, &nn_ba)),
        f_score: if precision + recall > 0.0 {
            200.0 * precision * recall / (precision + recall)
        } else {
            0.0
        },
    }
}

/// For each of `from`, the exact f64 distance to its nearest point of `to` and that point's
/// index. The search runs in f32 after normalizing both sets by `to`'s bounding box, so large
/// coordinate offsets cost no precision; empty results when `to` is empty.
fn nearest(from: &[[f64; 3]], to: &[[f64; 3]]) -> (Vec<f64>, Vec<u32>) {
    if to.is_empty() {
        return (vec![f64::NAN; from.len()], Vec::new());
    }
    let frame = Normalization::from_points(to);
    let index = PointIndex::new(&frame.apply_all(to));
    let nn = index.nearest_batch(&frame.apply_all(from), 1);
    let d = from
        .par_iter()
        .zip(&nn)
        .map(|(p, &j)| norm(sub(*p, to[j as usize])))
        .collect();
    (d, nn)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn in_xz(deg: f64) -> [f32; 3] {
        let r = deg.to_radians();
        [r.sin() as f32, 0.0, r.cos() as f32]
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-4
    }

    #[test]
    fn known_angles_give_exact_rmse_and_pgp() {
        let pred: Vec<[f32; 3]> = [2.0, 22.0, 52.0, 82.0].map(in_xz).to_vec();
        // unnormalized ground truth along z
        let gt = vec![[0.0, 0.0, 3.0]; 4];
        let e = normal_errors(&pred, &gt);
        let want = ((4.0 + 484.0 + 2704.0 + 6724.0) / 4.0f64).sqrt();
        assert!(
            close(e.rmse_unoriented, want) && close(e.rmse_oriented, want),
            "{e:?}"
        );
        assert!(!e.flipped);
        let pgp: Vec<f64> = e.pgp_unoriented.iter().map(|p| p.1).collect();
        let mut expected = vec![25.0; 4];
        expected.extend([50.0; 6]); // 25..50
        expected.extend([75.0; 6]); // 55..80
        expected.extend([100.0; 2]); // 85, 90
        assert_eq!(pgp, expected);
        assert_eq!(e.pgp_oriented, e.pgp_unoriented);
        assert_eq!(
            e.pgp_unoriented.iter().map(|p| p.0).collect::<Vec<_>>(),
            PGP_THRESHOLDS.to_vec()
        );
        // beyond 90 degrees: unoriented folds back, oriented does not
        let e = normal_errors(
            &[in_xz(150.0), in_xz(10.0), in_xz(0.0)],
            &[[0.0, 0.0, 1.0]; 3],
        );
        assert!(close(e.rmse_unoriented, ((900.0 + 100.0) / 3.0f64).sqrt()));
        assert!(close(e.rmse_oriented, ((22500.0 + 100.0) / 3.0f64).sqrt()));
    }

    #[test]
    fn flip_rule() {
        let gt: Vec<[f32; 3]> = [0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 85.0]
            .map(in_xz)
            .to_vec();
        let all_flipped: Vec<[f32; 3]> = gt.iter().map(|n| n.map(|x| -2.0 * x)).collect();
        let e = normal_errors(&all_flipped, &gt);
        assert!(
            e.flipped && e.rmse_oriented < 1e-3 && e.rmse_unoriented < 1e-3,
            "{e:?}"
        );
        // 6 of 10 wrong: flipped, the 4 right ones now count 180
        let mut sixty = gt.clone();
        sixty[..6].iter_mut().for_each(|n| *n = n.map(|x| -x));
        let e = normal_errors(&sixty, &gt);
        assert!(e.flipped);
        assert!(
            close(e.rmse_oriented, (4.0 * 180.0f64.powi(2) / 10.0).sqrt()),
            "{e:?}"
        );
        // exactly half right: not flipped
        let mut half = gt.clone();
        half[..5].iter_mut().for_each(|n| *n = n.map(|x| -x));
        let e = normal_errors(&half, &gt);
        assert!(!e.flipped);
        assert!(close(
            e.rmse_oriented,
            (5.0 * 180.0f64.powi(2) / 10.0).sqrt()
        ));
        assert_eq!(e.pgp_oriented[0].1, 50.0);
    }

    #[test]
    fn zero_vectors() {
        let gt = vec![[0.0, 0.0, 1.0]; 4];
        let pred = vec![
            [0.0, 0.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.0, 0.0, 5.0],
            [0.0, 0.0, 0.1],
        ];
        let e = normal_errors(&pred, &gt);
        assert!(close(e.rmse_unoriented, 45.0) && close(e.rmse_oriented, 90.0));
        assert!(!e.flipped);
        assert_eq!(e.pgp_unoriented.last(), Some(&(90.0, 75.0)));
        // a zero vector is never within 90 degrees: 1 right of 3 flips, and the zero stays at 180
        let e = normal_errors(
            &[[0.0; 3], [0.0, 0.0, -1.0], [0.0, 0.0, 1.0]],
            &[[0.0, 0.0, 1.0]; 3],
        );
        assert!(e.flipped);
        assert!(close(
            e.rmse_oriented,
            (2.0 * 180.0f64.powi(2) / 3.0).sqrt()
        ));
        assert!(normal_errors(&[], &[]).rmse_oriented.is_nan());
    }

    fn plane_mesh() -> TriangleMesh {
        TriangleMesh {
            vertices: vec![[0.0, 5.0, 0.0], [20.0, 5.0, 0.0], [0.0, 5.0, 20.0]],
            faces: vec![[0, 1, 2]],
        }
    }

    #[test]
    fn denoise_hand_case() {
        // clean: centroid (5,5,5), radius 2 -> normalized to (+-1, 0, 0)
        let clean = [[7.0, 5.0, 5.0], [3.0, 5.0, 5.0]];
        let same = denoise_errors(&clean, &clean, &plane_mesh());
        assert_eq!(
            same,
            DenoiseErrors {
                chamfer: 0.0,
                point_to_mesh: 0.0
            }
        );
        // one denoised point 0.2 off (0.1 normalized): chamfer (0.01/2 + 0.01/2) * 1e4 = 100,
        // point-to-plane squared mean 0.01/2 * 1e4 = 50
        let denoised = [[7.0, 5.2, 5.0], [3.0, 5.0, 5.0]];
        let e = denoise_errors(&denoised, &clean, &plane_mesh());
        assert!(
            close(e.chamfer, 100.0) && close(e.point_to_mesh, 50.0),
            "{e:?}"
        );
        // asymmetric: an extra denoised point adds to one direction only
        let extra = [[7.0, 5.0, 5.0], [3.0, 5.0, 5.0], [5.0, 5.0, 5.0]];
        let e = denoise_errors(&extra, &clean, &plane_mesh());
        assert!(
            close(e.chamfer, 1.0 / 3.0 * 1e4) && close(e.point_to_mesh, 0.0),
            "{e:?}"
        );
    }

    #[test]
    fn parallel_planes_closed_form() {
        let d = 0.03;
        let grid: Vec<[f64; 3]> = (0..40)
            .flat_map(|i| (0..40).map(move |j| [i as f64 * 0.01, j as f64 * 0.01, 0.0]))
            .collect();
        let lifted: Vec<[f64; 3]> = grid.iter().map(|p| [p[0], p[1], d]).collect();
        let up = vec![[0.0, 0.0, 2.0]; grid.len()];
        let down = vec![[0.0, 0.0, -1.0]; grid.len()];
        let e = surface_errors(&grid, &up, &lifted, &down, 0.05);
        assert!(
            close(e.chamfer_l1, d) && close(e.chamfer_l2, 2.0 * d * d),
            "{e:?}"
        );
        assert!(close(e.normal_consistency, 1.0) && close(e.f_score, 100.0));
        assert_eq!(
            surface_errors(&grid, &up, &lifted, &down, 0.02).f_score,
            0.0
        );
        // tilted normals on one side: consistency cos(60) = 0.5 each way
        let tilted = vec![[3f64.sqrt() / 2.0, 0.0, 0.5]; grid.len()];
        assert!(close(
            surface_errors(&grid, &tilted, &lifted, &down, 0.05).normal_consistency,
            0.5
        ));
    }

    #[test]
    fn asymmetric_hand_case() {
        let n = [[0.0, 0.0, 1.0]];
        let b = [[100.0, 0.0, 0.0], [103.0, 0.0, 0.0]];
        let e = surface_errors(&[[100.0, 0.0, 0.0]], &n, &b, &[n[0]; 2], 1.0);
        assert!(close(e.chamfer_l1, 0.75) && close(e.chamfer_l2, 4.5));
        // precision 1, recall 0.5
        assert!(close(e.f_score, 200.0 / 3.0), "{e:?}");
    }
}
