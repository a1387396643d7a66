//! The four loss terms of the paper (Eqs. 5-11), each a small function of one query's
//! quantities returning its value and its partial derivatives, and [`step_loss`], which
//! combines them over a batch and chains the derivatives back to f and grad f of both
//! network passes (through the projection q' = q - f(q) n_q).
//!
//! Everything is computed in f64 per row; rows are independent and run in parallel.

use crate::LossTerms;
use rayon::prelude::*;

/// A 3-vector in f64.
pub type V3 = [f64; 3];

fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn scale(a: V3, s: f64) -> V3 {
    [a[0] * s, a[1] * s, a[2] * s]
}

/// Added under square roots so that zero vectors have a finite derivative.
pub const NORM_EPS: f64 = 1e-12;

/// v / sqrt(|v|^2 + eps), the normalization used for every normal.
pub fn normalize(v: V3) -> V3 {
    scale(v, 1.0 / (dot(v, v) + NORM_EPS).sqrt())
}

/// Chains an adjoint of `normalize(v)` back to `v`.
pub fn normalize_backward(v: V3, adj: V3) -> V3 {
    let r2 = dot(v, v) + NORM_EPS;
    let r = r2.sqrt();
    sub(scale(adj, 1.0 / r), scale(v, dot(adj, v) / (r2 * r)))
}

/// L_sd for one value: `weight * f^2`; returns (value, d/df).
pub fn sd_term(f: f64, weight: f64) -> (f64, f64) {
    (weight * f * f, 2.0 * weight * f)
}

/// NeuralGF's point-distance term on one raw point p: ||p' - p|| = |f(p)| for the
/// projection p' = p - f(p) n_p; returns (value, d/df).
pub fn raw_distance_term(f: f64) -> (f64, f64) {
    (f.abs(), f.signum())
}

/// The eikonal term for one gradient: the squared distance of |g| from the band
/// [`floor`, 1], (|g| - 1)^2 for a floor of 1 (a signed distance has |grad f| = 1); a lower
/// floor only keeps the field from flattening, as LGSF's losses alone let it between the
/// close sides of thin parts (BENCHMARKS.md, "Holding |grad f| up"; not in the paper's
/// equations). Returns (value, d/dg).
pub fn eikonal_term(g: V3, floor: f64) -> (f64, V3) {
    let len = (dot(g, g) + NORM_EPS).sqrt();
    let off = if len < floor { len - floor } else { (len - 1.0).max(0.0) };
    (off * off, scale(g, 2.0 * off / len))
}

/// Multi-scale L_v for one query: sum_j || f nbar - H_j ||; returns (value, d/df, d/dnbar).
pub fn v_term(f: f64, nbar: V3, targets: &[V3]) -> (f64, f64, V3) {
    let (mut value, mut df, mut dn) = (0.0, 0.0, [0.0; 3]);
    for &h in targets {
        let u = sub(scale(nbar, f), h);
        let len = (dot(u, u) + NORM_EPS).sqrt();
        value += len;
        let unit = scale(u, 1.0 / len);
        df += dot(unit, nbar);
        dn = add(dn, scale(unit, f));
    }
    (value, df, dn)
}

/// L_d for one query: ||r|| + |r . n_p| + |r . n_q'| with r = q' - p_q and n_p the field's
/// normal at p_q. Returns (value, d/dq', d/dn_p, d/dn_q').
pub fn d_term(q_proj: V3, p_near: V3, n_p: V3, n_proj: V3) -> (f64, V3, V3, V3) {
    let r = sub(q_proj, p_near);
    let len = (dot(r, r) + NORM_EPS).sqrt();
    let (a, b) = (dot(r, n_p), dot(r, n_proj));
    let value = len + a.abs() + b.abs();
    let dr = add(add(scale(r, 1.0 / len), scale(n_p, a.signum())), scale(n_proj, b.signum()));
    (value, dr, scale(r, a.signum()), scale(r, b.signum()))
}

/// L_n for one query: (1 - n_q' . n_q) exp(-rho |f(q)|); returns (value, d/df, d/dn_q, d/dn_q').
pub fn n_term(f: f64, n_q: V3, n_proj: V3, rho: f64) -> (f64, f64, V3, V3) {
    let w = (-rho * f.abs()).exp();
    let c = 1.0 - dot(n_proj, n_q);
    (c * w, -rho * f.signum() * c * w, scale(n_proj, -w), scale(n_q, -w))
}

/// Weights of the total loss.
#[derive(Debug, Clone, Copy)]
pub struct LossWeights {
    /// Weight of f(q')^2 in L_sd (paper 10).
    pub sd_projected: f64,
    /// lambda1.
    pub lambda_d: f64,
    /// lambda2.
    pub lambda_n: f64,
    /// rho.
    pub rho: f64,
    /// Weight of the raw points' mean |f(p)| ([`raw_distance_term`]; 0 leaves it out).
    pub raw_distance: f64,
    /// Weight of [`eikonal_term`] at the queries and at the raw points (0 leaves it out).
    pub eikonal: f64,
    /// The floor of [`eikonal_term`]'s band.
    pub eikonal_floor: f64,
}

/// One query of a batch, as seen by the loss.
#[derive(Debug, Clone, Copy)]
pub struct QueryRow<'a> {
    /// The query q.
    pub q: V3,
    /// f(q) and grad f(q).
    pub f: f64,
    /// grad f(q).
    pub g: V3,
    /// f(q') and grad f(q') at the projection q' = q - f(q) n_q.
    pub f_proj: f64,
    /// grad f(q').
    pub g_proj: V3,
    /// The nearest raw point p_q of q.
    pub p_near: V3,
    /// grad f(p_q), whose direction is the field's normal n_p in L_d.
    pub g_near: V3,
    /// H_j(q) = q - mean of the K_j nearest raw points, for every scale j.
    pub targets: &'a [V3],
}

/// Derivatives of the batch loss with respect to one query's network outputs.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct QueryGrad {
    /// d L / d f(q).
    pub f: f64,
    /// d L / d grad f(q).
    pub g: V3,
    /// d L / d f(q').
    pub f_proj: f64,
    /// d L / d grad f(q').
    pub g_proj: V3,
    /// d L / d grad f(p_q) (used when the step differentiates through n_p).
    pub g_near: V3,
}

/// The projection q' = q - f(q) n_q used by the loss (and to build the second pass).
pub fn project(q: V3, f: f64, g: V3) -> V3 {
    sub(q, scale(normalize(g), f))
}

/// The loss terms of one query (unweighted, unnormalized) and their derivatives with
/// respect to f and g at q and q'. The raw points' f(p)^2 ([`sd_term`]) and the eikonal
/// term are separate ([`step_loss`]).
pub fn query_loss(row: &QueryRow<'_>, w: &LossWeights) -> (LossTerms, QueryGrad) {
    let n = normalize(row.g);
    let n_proj = normalize(row.g_proj);
    let q_proj = sub(row.q, scale(n, row.f));
    let s = add(n, n_proj);
    let nbar = normalize(s);

    let (sd_q, dsd_q) = sd_term(row.f, 1.0);
    let (sd_p, dsd_p) = sd_term(row.f_proj, w.sd_projected);
    let (v, dv_f, dv_nbar) = v_term(row.f, nbar, row.targets);
    let (d, dd_qproj, dd_nnear, dd_nproj) = d_term(q_proj, row.p_near, normalize(row.g_near), n_proj);
    let (nl, dn_f, dn_n, dn_nproj) = n_term(row.f, n, n_proj, w.rho);

    let total = sd_q + sd_p + v + w.lambda_d * d + w.lambda_n * nl;
    let terms = LossTerms { sd: sd_q + sd_p, v, d, n: nl, raw_distance: 0.0, eikonal: 0.0, total };

    // f(q') depends on the weights directly and through q'; grad_x f(q') is constant in x
    // (the Hessian of a ReLU network vanishes), so q' receives dL/df(q') * grad f(q').
    let df_proj = dsd_p;
    let dq_proj = add(scale(dd_qproj, w.lambda_d), scale(row.g_proj, df_proj));
    let ds = normalize_backward(s, dv_nbar);
    let dn_proj_total = add(add(ds, scale(dd_nproj, w.lambda_d)), scale(dn_nproj, w.lambda_n));
    // q' = q - f n
    let df = dsd_q + dv_f + w.lambda_n * dn_f - dot(dq_proj, n);
    let dn = add(add(ds, scale(dn_n, w.lambda_n)), scale(dq_proj, -row.f));
    let grad = QueryGrad {
        f: df,
        g: normalize_backward(row.g, dn),
        f_proj: df_proj,
        g_proj: normalize_backward(row.g_proj, dn_proj_total),
        g_near: normalize_backward(row.g_near, scale(dd_nnear, w.lambda_d)),
    };
    (terms, grad)
}

/// The batch loss: the mean over the `queries` rows given by `row(i)` of [`query_loss`]
/// plus the mean of f(p)^2 (and, weighted, |f(p)| and [`eikonal_term`]) over the raw points,
/// whose f and grad f (3 per point) are `f_raw` and `g_raw`. Fills the per-row derivatives
/// (already divided by the batch sizes), `df_raw` and `dg_raw` for the raw points; `terms` is
/// scratch reused between steps. The eikonal term is the mean over queries and raw points
/// together. The sum runs in row order, so the result does not depend on the thread count's
/// scheduling.
#[allow(clippy::too_many_arguments)]
pub fn step_loss<'a>(
    queries: usize,
    row: impl Fn(usize) -> QueryRow<'a> + Sync,
    f_raw: &[f32],
    g_raw: &[f32],
    w: &LossWeights,
    grads: &mut [QueryGrad],
    (df_raw, dg_raw): (&mut [f32], &mut [f32]),
    terms: &mut Vec<LossTerms>,
) -> LossTerms {
    let inv_q = 1.0 / queries as f64;
    let inv_p = 1.0 / f_raw.len() as f64;
    // the eikonal term's mean runs over queries and raw points together
    let inv_e = 1.0 / (queries + f_raw.len()) as f64;
    grads[..queries]
        .par_iter_mut()
        .enumerate()
        .with_min_len(256)
        .map(|(i, out)| {
            let r = row(i);
            let (mut t, g) = query_loss(&r, w);
            let (eik, deik) = eikonal_term(r.g, w.eikonal_floor);
            t.eikonal = eik;
            *out = QueryGrad {
                f: g.f * inv_q,
                g: add(scale(g.g, inv_q), scale(deik, w.eikonal * inv_e)),
                f_proj: g.f_proj * inv_q,
                g_proj: scale(g.g_proj, inv_q),
                g_near: scale(g.g_near, inv_q),
            };
            t
        })
        .collect_into_vec(terms);
    let mut total = LossTerms::default();
    for t in terms.iter() {
        total.sd += t.sd;
        total.v += t.v;
        total.d += t.d;
        total.n += t.n;
        total.eikonal += t.eikonal;
    }
    let (mut sd_raw, mut distance_raw) = (0.0, 0.0);
    for (i, (f, d)) in f_raw.iter().zip(df_raw.iter_mut()).enumerate() {
        let (v, dv) = sd_term(*f as f64, 1.0);
        let (dist, ddist) = raw_distance_term(*f as f64);
        sd_raw += v;
        distance_raw += dist;
        *d = ((dv + w.raw_distance * ddist) * inv_p) as f32;
        let (eik, deik) = eikonal_term(std::array::from_fn(|c| g_raw[3 * i + c] as f64), w.eikonal_floor);
        total.eikonal += eik;
        for c in 0..3 {
            dg_raw[3 * i + c] = (w.eikonal * deik[c] * inv_e) as f32;
        }
    }
    let mean = LossTerms {
        sd: total.sd * inv_q + sd_raw * inv_p,
        v: total.v * inv_q,
        d: total.d * inv_q,
        n: total.n * inv_q,
        raw_distance: distance_raw * inv_p,
        eikonal: total.eikonal * inv_e,
        total: 0.0,
    };
    let total = mean.sd
        + mean.v
        + w.lambda_d * mean.d
        + w.lambda_n * mean.n
        + w.raw_distance * mean.raw_distance
        + w.eikonal * mean.eikonal;
    LossTerms { total, ..mean }
}

#[cfg(test)]
mod tests {
    use super::*;

    const W: LossWeights = LossWeights { sd_projected: 10.0, lambda_d: 0.3, lambda_n: 0.01, rho: 60.0, raw_distance: 0.1, eikonal: 0.5, eikonal_floor: 1.0 };

    #[test]
    fn sd_term_hand_case() {
        assert_eq!(sd_term(0.5, 10.0), (2.5, 10.0));
        assert_eq!(sd_term(-0.25, 1.0), (0.0625, -0.5));
    }

    #[test]
    fn raw_distance_term_hand_case() {
        assert_eq!(raw_distance_term(-0.25), (0.25, -1.0));
        assert_eq!(raw_distance_term(0.5), (0.5, 1.0));
    }

    #[test]
    fn eikonal_term_hand_case() {
        // |(0, 3, 4)| = 5: (5 - 1)^2 = 16, d/dg = 2 * 4 * g / 5, whatever the floor
        for floor in [1.0, 0.3] {
            let (v, dg) = eikonal_term([0.0, 3.0, 4.0], floor);
            assert!((v - 16.0).abs() < 1e-9);
            assert!(dg[0].abs() < 1e-12 && (dg[1] - 4.8).abs() < 1e-9 && (dg[2] - 6.4).abs() < 1e-9, "{dg:?}");
        }
        // a unit gradient costs nothing and is not pushed
        assert!(eikonal_term([0.6, 0.0, -0.8], 1.0).0 < 1e-20);
        assert!(eikonal_term([0.6, 0.0, -0.8], 1.0).1.iter().all(|v| v.abs() < 1e-9));
        // |g| = 0.5: (0.5 - 1)^2 with the floor at 1, nothing within the band [0.3, 1]
        assert!((eikonal_term([0.0, 0.5, 0.0], 1.0).0 - 0.25).abs() < 1e-9);
        assert_eq!(eikonal_term([0.0, 0.5, 0.0], 0.3), (0.0, [0.0; 3]));
        // |g| = 0.1 under a floor of 0.3: (0.1 - 0.3)^2, pushed up along g
        let (v, dg) = eikonal_term([0.1, 0.0, 0.0], 0.3);
        assert!((v - 0.04).abs() < 1e-9 && (dg[0] + 0.4).abs() < 1e-9 && dg[1] == 0.0, "{v} {dg:?}");
        // a flat field costs floor^2 and is pushed nowhere in particular
        let (v, dg) = eikonal_term([0.0; 3], 1.0);
        assert!((v - 1.0).abs() < 1e-5 && dg == [0.0; 3]);
    }

    #[test]
    fn eikonal_term_derivative_matches_finite_differences() {
        for (g, floor) in [([0.2, -0.35, 0.1], 1.0), ([0.1, -0.15, 0.05], 0.3), ([0.9, -0.7, 0.4], 0.3)] {
            let (_, dg) = eikonal_term(g, floor);
            let h = 1e-7;
            for k in 0..3 {
                let (mut p, mut m) = (g, g);
                p[k] += h;
                m[k] -= h;
                let want = (eikonal_term(p, floor).0 - eikonal_term(m, floor).0) / (2.0 * h);
                assert!((dg[k] - want).abs() < 1e-6, "{k}: {} vs {want}", dg[k]);
            }
        }
    }

    /// The batch loss adds the raw points' f(p)^2 and weighted |f(p)| to the query rows'
    /// mean, and the weighted eikonal term's mean over queries and raw points together; the
    /// derivatives are those terms' over their batch sizes.
    #[test]
    fn step_loss_raw_points_hand_case() {
        let targets = [[0.0, 0.0, 0.1]];
        let row = QueryRow { q: [0.0; 3], f: 0.1, g: [0.0, 0.0, 3.0], f_proj: 0.0, g_proj: [0.0, 0.0, 1.0], p_near: [0.0; 3], g_near: G_NEAR, targets: &targets };
        let (one, one_grad) = query_loss(&row, &W);
        let mut grads = [QueryGrad::default(); 1];
        let (mut df_raw, mut dg_raw) = ([0.0f32; 2], [0.0f32; 6]);
        // raw gradients of length 1 and 0.5
        let g_raw = [1.0, 0.0, 0.0, 0.0, 0.3, 0.4];
        let terms = step_loss(1, |_| row, &[0.5, -0.25], &g_raw, &W, &mut grads, (&mut df_raw, &mut dg_raw), &mut Vec::new());
        // raw sd: (0.25 + 0.0625) / 2; raw distance: (0.5 + 0.25) / 2
        assert!((terms.sd - one.sd - 0.15625).abs() < 1e-12 && (terms.raw_distance - 0.375).abs() < 1e-12);
        // eikonal over the three rows: ((3 - 1)^2 + 0 + (0.5 - 1)^2) / 3 = 4.25 / 3
        assert!((terms.eikonal - 4.25 / 3.0).abs() < 1e-6, "{}", terms.eikonal);
        assert!((terms.total - one.total - (0.15625 + 0.1 * 0.375 + 0.5 * 4.25 / 3.0)).abs() < 1e-6);
        // d/df: (2 f + 0.1 sign f) / 2
        assert!((df_raw[0] - 0.55).abs() < 1e-6 && (df_raw[1] + 0.3).abs() < 1e-6, "{df_raw:?}");
        // d/dg of the raw points: 0.5 * 2 (|g| - 1) g / |g| / 3
        let want_raw = [0.0, 0.0, 0.0, 0.0, -0.1, -0.4 / 3.0];
        assert!(dg_raw.iter().zip(want_raw).all(|(&a, b)| (a as f64 - b).abs() < 1e-6), "{dg_raw:?}");
        // the query's d/dg: its own terms' plus 0.5 * 2 * (3 - 1) * z / 3
        let want_z = one_grad.g[2] + 2.0 / 3.0;
        assert!((grads[0].g[2] - want_z).abs() < 1e-9, "{} vs {want_z}", grads[0].g[2]);
    }

    #[test]
    fn v_term_hand_case() {
        // f nbar = (0, 0, 2*1); targets (0,0,1) and (0,3,2): distances 1 and 3
        let (v, df, dn) = v_term(2.0, [0.0, 0.0, 1.0], &[[0.0, 0.0, 1.0], [0.0, 3.0, 2.0]]);
        assert!((v - 4.0).abs() < 1e-9);
        // d/df = unit1.nbar + unit2.nbar = 1 + 0
        assert!((df - 1.0).abs() < 1e-9);
        // d/dnbar = f * (unit1 + unit2) = 2 * ((0,0,1) + (0,-1,0))
        assert!((dn[0]).abs() < 1e-9 && (dn[1] + 2.0).abs() < 1e-9 && (dn[2] - 2.0).abs() < 1e-9);
    }

    #[test]
    fn d_term_hand_case() {
        // r = (3, 4, 0): |r| = 5, r.n_p with n_p = x: 3, r.n' with n' = -y: -4
        let (d, dr, dn_p, dn) = d_term([4.0, 5.0, 1.0], [1.0, 1.0, 1.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]);
        assert!((d - 12.0).abs() < 1e-9);
        let want = [0.6 + 1.0, 0.8 + 1.0, 0.0];
        for k in 0..3 {
            assert!((dr[k] - want[k]).abs() < 1e-9);
        }
        assert_eq!(dn_p, [3.0, 4.0, 0.0]);
        assert_eq!(dn, [-3.0, -4.0, -0.0]);
    }

    #[test]
    fn n_term_hand_case() {
        // perpendicular normals: 1 - 0 = 1, weight exp(-60 * 0.01)
        let (v, df, _, _) = n_term(0.01, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], 60.0);
        let w = (-0.6f64).exp();
        assert!((v - w).abs() < 1e-12);
        assert!((df + 60.0 * w).abs() < 1e-9);
        // identical normals cost nothing
        assert_eq!(n_term(-0.3, [0.0, 0.0, 1.0], [0.0, 0.0, 1.0], 60.0).0, 0.0);
    }

    /// grad f at the query's nearest raw point in the derivative tests.
    const G_NEAR: V3 = [0.3, 0.9, -0.1];

    /// Total loss of one query where f(q') follows a field that is linear near q'
    /// (f(x) = c + g_proj . x, exactly what a ReLU network is locally), so moving q' by
    /// changing f(q) or grad f(q) changes f(q') as the real network would.
    fn row_value(q: V3, f: f64, g: V3, c: f64, g_proj: V3, targets: &[V3]) -> f64 {
        let f_proj = c + dot(g_proj, project(q, f, g));
        let row = QueryRow { q, f, g, f_proj, g_proj, p_near: [0.1, -0.2, 0.05], g_near: G_NEAR, targets };
        query_loss(&row, &W).0.total
    }

    /// The chained derivatives of one query's total loss match central differences.
    #[test]
    fn query_loss_derivatives_match_finite_differences() {
        let targets = [[0.01, 0.02, -0.03], [0.0, 0.05, 0.01], [-0.02, 0.0, 0.04]];
        let (q, f, g, gp) = ([0.2, 0.1, -0.3], 0.004, [0.3, -0.8, 0.5], [0.2, -0.9, 0.45]);
        let c = -0.002 - dot(gp, project(q, f, g));
        let f_proj = c + dot(gp, project(q, f, g));
        let row = QueryRow { q, f, g, f_proj, g_proj: gp, p_near: [0.1, -0.2, 0.05], g_near: G_NEAR, targets: &targets };
        let (_, grad) = query_loss(&row, &W);
        let h = 1e-7;
        let close = |got: f64, want: f64| (got - want).abs() < 1e-5 * (1.0 + want.abs());
        let fd = |plus: f64, minus: f64| (plus - minus) / (2.0 * h);
        let want_f = fd(row_value(q, f + h, g, c, gp, &targets), row_value(q, f - h, g, c, gp, &targets));
        assert!(close(grad.f, want_f), "f: {} vs {}", grad.f, want_f);
        let want_c = fd(row_value(q, f, g, c + h, gp, &targets), row_value(q, f, g, c - h, gp, &targets));
        assert!(close(grad.f_proj, want_c), "f': {} vs {}", grad.f_proj, want_c);
        for k in 0..3 {
            let (mut gpl, mut gmi) = (g, g);
            gpl[k] += h;
            gmi[k] -= h;
            let want = fd(row_value(q, f, gpl, c, gp, &targets), row_value(q, f, gmi, c, gp, &targets));
            assert!(close(grad.g[k], want), "g[{k}] {} vs {}", grad.g[k], want);
            // grad f(q') as an independent output: hold f(q') itself fixed
            let (mut gpl, mut gmi) = (gp, gp);
            gpl[k] += h;
            gmi[k] -= h;
            let value = |gpv: V3| {
                let row = QueryRow { g_proj: gpv, ..row };
                query_loss(&row, &W).0.total
            };
            let want = fd(value(gpl), value(gmi));
            assert!(close(grad.g_proj[k], want), "g'[{k}] {} vs {}", grad.g_proj[k], want);
            // grad f(p_q) only enters through its direction n_p in L_d
            let (mut gpl, mut gmi) = (G_NEAR, G_NEAR);
            gpl[k] += h;
            gmi[k] -= h;
            let value = |gn: V3| query_loss(&QueryRow { g_near: gn, ..row }, &W).0.total;
            let want = fd(value(gpl), value(gmi));
            assert!(close(grad.g_near[k], want), "g_near[{k}] {} vs {}", grad.g_near[k], want);
        }
    }
}
