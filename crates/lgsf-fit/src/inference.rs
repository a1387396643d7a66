//! Normal inference (Sec. 3.4, Eq. 12) and denoising (Sec. 4.3) from a fitted field.

use crate::losses::{normalize, project, V3};
use crate::network::{Mlp, Workspace};
use lgsf_geom::PointIndex;
use rayon::prelude::*;

/// Rows per evaluation chunk.
pub(crate) const EVAL_CHUNK: usize = 4096;

/// The field at a set of points: f, the length of its gradient and the path-averaged normal
/// nbar = normalize(n(x) + n(x - f(x) n(x))) (n the unit gradient, pointing inward, to f > 0).
pub(crate) struct FieldSample {
    /// f per point.
    pub f: Vec<f32>,
    /// |grad f| per point (1 for a signed distance).
    pub gradient_norm: Vec<f32>,
    /// nbar per point (inward).
    pub nbar: Vec<V3>,
}

/// Evaluates f and nbar at `points`.
pub(crate) fn sample_field(net: &Mlp, ws: &mut Workspace, points: &[[f32; 3]]) -> FieldSample {
    let mut f = vec![0.0f32; points.len()];
    let mut g = vec![[0.0f32; 3]; points.len()];
    net.evaluate(ws, points, &mut f, Some(&mut g));
    let projected: Vec<[f32; 3]> = points
        .par_iter()
        .zip(&f)
        .zip(&g)
        .map(|((p, &fv), gv)| project(p.map(f64::from), f64::from(fv), gv.map(f64::from)).map(|v| v as f32))
        .collect();
    let mut f_proj = vec![0.0f32; points.len()];
    let mut g_proj = vec![[0.0f32; 3]; points.len()];
    net.evaluate(ws, &projected, &mut f_proj, Some(&mut g_proj));
    let nbar = g
        .par_iter()
        .zip(&g_proj)
        .map(|(a, b)| {
            let (na, nb) = (normalize(a.map(f64::from)), normalize(b.map(f64::from)));
            normalize([na[0] + nb[0], na[1] + nb[1], na[2] + nb[2]])
        })
        .collect();
    let gradient_norm = g.iter().map(|v| v.iter().map(|c| c * c).sum::<f32>().sqrt()).collect();
    FieldSample { f, gradient_norm, nbar }
}

/// Parameters of Eq. 12.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Aggregation {
    /// kappa neighbours.
    pub kappa: usize,
    /// theta in radians.
    pub theta: f64,
}

/// The weight mu = exp(-delta - phi) of a neighbour at distance `delta` whose averaged normal
/// has cosine `cos` with the point's own (Eq. 12).
pub(crate) fn neighbour_weight(delta: f64, cos: f64, theta: f64) -> f64 {
    let phi = ((1.0 - cos) / (1.0 - theta.cos())).powi(2);
    (-delta - phi).exp()
}

/// Eq. 12 for every point of `targets` (with its own samples `own`): the normalized
/// weighted average of its nbar and the nbar of its kappa nearest points in the support set
/// (P u Q, indexed by `support_index`, sampled in `support`), excluding the point itself.
/// Returns inward unit normals.
pub(crate) fn aggregate_normals(
    targets: &[[f32; 3]],
    own: &FieldSample,
    support_points: &[[f32; 3]],
    support_index: &PointIndex,
    support: &FieldSample,
    params: Aggregation,
) -> Vec<[f32; 3]> {
    targets
        .par_iter()
        .enumerate()
        .map(|(i, p)| {
            let np = own.nbar[i];
            let mut neighbours = support_index.nearest(*p, params.kappa + 1);
            // drop the point itself (distance 0) if present, else the farthest extra one
            if neighbours.first().is_some_and(|&(_, d)| d == 0.0) {
                neighbours.remove(0);
            }
            neighbours.truncate(params.kappa);
            let mut sum = np;
            for (j, _) in neighbours {
                let x = support_points[j as usize];
                let delta = (0..3).map(|c| (f64::from(p[c]) - f64::from(x[c])).powi(2)).sum::<f64>().sqrt();
                let nj = support.nbar[j as usize];
                let cos = np[0] * nj[0] + np[1] * nj[1] + np[2] * nj[2];
                let mu = neighbour_weight(delta, cos, params.theta);
                for c in 0..3 {
                    sum[c] += mu * nj[c];
                }
            }
            normalize(sum).map(|v| v as f32)
        })
        .collect()
}

/// Projects each point onto the zero level set along its (inward) normal: p - f(p) n_p.
pub(crate) fn project_points(points: &[[f32; 3]], f: &[f32], normals: &[[f32; 3]]) -> Vec<[f32; 3]> {
    points.iter().zip(f).zip(normals).map(|((p, &fv), n)| std::array::from_fn(|c| p[c] - fv * n[c])).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn neighbour_weight_hand_cases() {
        let theta = std::f64::consts::PI / 12.0;
        // same normal, zero distance: weight 1
        assert!((neighbour_weight(0.0, 1.0, theta) - 1.0).abs() < 1e-15);
        // at the angle theta exactly phi = 1
        assert!((neighbour_weight(0.5, theta.cos(), theta) - (-1.5f64).exp()).abs() < 1e-12);
        // opposite normals get a negligible weight
        assert!(neighbour_weight(0.0, -1.0, theta) < 1e-100);
    }

    #[test]
    fn aggregation_excludes_self_and_weights_neighbours() {
        // a point with nbar +z; neighbours: +z at 0.1, and one tilted by 10 degrees at 0.2
        let t = 10f64.to_radians();
        let support_points = vec![[0.0f32, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.2, 0.0]];
        let index = PointIndex::new(&support_points);
        let support = FieldSample { f: vec![0.0; 3], gradient_norm: vec![1.0; 3], nbar: vec![[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [t.sin(), 0.0, t.cos()]] };
        let own = FieldSample { f: vec![0.0], gradient_norm: vec![1.0], nbar: vec![[0.0, 0.0, 1.0]] };
        let theta = std::f64::consts::PI / 12.0;
        let out = aggregate_normals(&[[0.0, 0.0, 0.0]], &own, &support_points, &index, &support, Aggregation { kappa: 2, theta });
        // by hand: own + exp(-0.1) z + exp(-0.2 - ((1 - cos 10)/(1 - cos 15))^2) (sin 10, 0, cos 10)
        let w = (-0.2 - ((1.0 - t.cos()) / (1.0 - theta.cos())).powi(2)).exp();
        let sum = [w * t.sin(), 0.0, 1.0 + (-0.1f64).exp() + w * t.cos()];
        let len = (sum[0] * sum[0] + sum[2] * sum[2]).sqrt();
        assert!(w > 0.5, "the tilted neighbour must matter: {w}");
        assert!((out[0][0] as f64 - sum[0] / len).abs() < 1e-6);
        assert!((out[0][2] as f64 - sum[2] / len).abs() < 1e-6);
    }
}
