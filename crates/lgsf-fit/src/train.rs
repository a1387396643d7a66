//! The training loop: batch sampling, the two network passes of a step, the loss, Adam
//! with linear warm-up and half-cosine decay. A [`Trainer`] owns every buffer a step
//! needs, so steps allocate nothing.

use crate::linalg::vectorized;
use crate::losses::{project, step_loss, LossWeights, QueryGrad, QueryRow, V3};
use crate::network::{Mlp, Workspace};
use crate::{FitConfig, LossTerms};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

/// Learning rate at step `t` (0-based): linear warm-up to `base` over `warm_up` steps, then
/// a half cosine down to 0 at `max_iter`.
pub fn learning_rate(t: usize, base: f64, warm_up: usize, max_iter: usize) -> f64 {
    if t < warm_up {
        base * (t + 1) as f64 / warm_up as f64
    } else {
        let span = (max_iter - warm_up).max(1) as f64;
        let progress = ((t - warm_up) as f64 / span).min(1.0);
        base * 0.5 * (1.0 + (std::f64::consts::PI * progress).cos())
    }
}

/// The warm-up that keeps the share `warm_up / max_iter` of a schedule stretched or shrunk to
/// `new_max_iter` steps (rounded, at most `new_max_iter`).
pub fn scaled_warm_up(warm_up: usize, max_iter: usize, new_max_iter: usize) -> usize {
    ((warm_up as f64 * new_max_iter as f64 / max_iter.max(1) as f64).round() as usize).min(new_max_iter)
}

/// The learning rates of one fit: [`learning_rate`] up to a cap, which a fit may bring
/// forward (it converged, or its time ran short): from then on a half cosine from the rate
/// it had down to 0 at the new end; brought forward again only to end sooner still.
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    base: f64,
    warm_up: usize,
    max_iter: usize,
    /// (first step of the final decay, the rate it starts from, steps it lasts).
    decay: Option<(usize, f64, usize)>,
}

impl Schedule {
    /// Warm-up over `warm_up` steps to `base`, half cosine to 0 at `max_iter`.
    pub fn new(base: f64, warm_up: usize, max_iter: usize) -> Self {
        Self { base, warm_up, max_iter, decay: None }
    }

    /// The rate of step `t`.
    pub fn rate(&self, t: usize) -> f64 {
        match self.decay {
            Some((start, from, len)) if t >= start => {
                let progress = ((t - start) as f64 / len as f64).min(1.0);
                from * 0.5 * (1.0 + (std::f64::consts::PI * progress).cos())
            }
            _ => learning_rate(t, self.base, self.warm_up, self.max_iter),
        }
    }

    /// Steps the fit runs: the cap, or where the final decay ends.
    pub fn end(&self) -> usize {
        self.decay.map_or(self.max_iter, |(start, _, len)| start.saturating_add(len))
    }

    /// Ends the fit `len` steps after step `t` (the next step to run) with a half cosine from
    /// the current rate, unless the schedule already ends as soon. Returns whether it did.
    pub fn finish_after(&mut self, t: usize, len: usize) -> bool {
        let len = len.max(1);
        if t.saturating_add(len) >= self.end() {
            return false;
        }
        self.decay = Some((t, self.rate(t), len));
        true
    }
}

/// Adam state for a flat parameter vector.
#[derive(Debug, Clone)]
pub struct Adam {
    m: Vec<f32>,
    v: Vec<f32>,
    t: i32,
    beta1: f64,
    beta2: f64,
    eps: f64,
}

impl Adam {
    /// Zeroed moments for `n` parameters.
    pub fn new(n: usize, beta1: f64, beta2: f64, eps: f64) -> Self {
        Self { m: vec![0.0; n], v: vec![0.0; n], t: 0, beta1, beta2, eps }
    }

    /// One bias-corrected Adam update of `params` with gradient `grad` and step size `lr`.
    pub fn step(&mut self, params: &mut [f32], grad: &[f32], lr: f64) {
        self.t += 1;
        let (b1, b2) = (self.beta1 as f32, self.beta2 as f32);
        let c1 = 1.0 - self.beta1.powi(self.t);
        let c2 = 1.0 - self.beta2.powi(self.t);
        let step = (lr * c2.sqrt() / c1) as f32;
        let eps = (self.eps * c2.sqrt()) as f32;
        params
            .par_chunks_mut(4096)
            .zip(self.m.par_chunks_mut(4096))
            .zip(self.v.par_chunks_mut(4096))
            .zip(grad.par_chunks(4096))
            .for_each(|(((p, m), v), g)| {
                vectorized(|| {
                    for i in 0..p.len() {
                        m[i] = b1 * m[i] + (1.0 - b1) * g[i];
                        v[i] = b2 * v[i] + (1.0 - b2) * g[i] * g[i];
                        p[i] -= step * m[i] / (v[i].sqrt() + eps);
                    }
                })
            });
    }
}

/// What a step samples from: normalized raw points, the query set and each query's
/// nearest raw points.
pub struct TrainingSet<'a> {
    /// Raw points P (normalized).
    pub points: &'a [[f32; 3]],
    /// Queries Q (normalized).
    pub queries: &'a [[f32; 3]],
    /// `knn_k` nearest raw points of every query, nearest first (|Q| x knn_k).
    pub knn: &'a [u32],
    /// Neighbours kept per query.
    pub knn_k: usize,
}

/// The network, its optimizer and every per-step buffer (a clone continues the same fit
/// independently).
#[derive(Clone)]
pub struct Trainer {
    /// The network being fitted.
    pub net: Mlp,
    adam: Adam,
    weights: LossWeights,
    scales: Vec<usize>,
    queries_per_step: usize,
    points_per_step: usize,
    first: Workspace,
    /// The nearest raw points' pass, kept for its backward when the step differentiates
    /// through n_p (`FitConfig::near_normal_gradient`); otherwise `second` evaluates them.
    near_pass: Option<Workspace>,
    second: Workspace,
    pub(crate) grad: Vec<f32>,
    pub(crate) batch: Vec<[f32; 3]>,
    query_idx: Vec<usize>,
    pub(crate) near: Vec<[f32; 3]>,
    pub(crate) targets: Vec<V3>,
    query_grads: Vec<QueryGrad>,
    df_raw: Vec<f32>,
    df: Vec<f32>,
    dg: Vec<f32>,
    df2: Vec<f32>,
    dg2: Vec<f32>,
    pub(crate) near_grads: Vec<V3>,
    dg_near: Vec<f32>,
    projected: Vec<[f32; 3]>,
    row_terms: Vec<LossTerms>,
}

impl Trainer {
    /// A freshly initialised network and its buffers for `config`'s batch sizes.
    pub fn new(config: &FitConfig, rng: &mut impl Rng) -> Self {
        let arch = config.architecture();
        let net = Mlp::new(arch, config.init_radius, rng);
        let (bq, bp) = (config.queries_per_step, config.points_per_step);
        let mut scales = vec![1, (config.knn_k / 2).max(1), config.knn_k];
        scales.dedup();
        Self {
            adam: Adam::new(net.num_params(), config.adam_beta1, config.adam_beta2, config.adam_eps),
            grad: vec![0.0; net.num_params()],
            weights: LossWeights {
                sd_projected: config.sd_projected_weight as f64,
                lambda_d: config.lambda_d as f64,
                lambda_n: config.lambda_n as f64,
                rho: config.rho as f64,
                raw_distance: config.raw_distance_weight as f64,
                eikonal: config.eikonal_weight as f64,
                eikonal_floor: config.eikonal_floor as f64,
            },
            first: Workspace::new(arch, bq + bp),
            near_pass: config.near_normal_gradient.then(|| Workspace::new(arch, bq)),
            second: Workspace::new(arch, bq),
            batch: Vec::with_capacity(bq + bp),
            query_idx: Vec::with_capacity(bq),
            near: Vec::with_capacity(bq),
            targets: vec![[0.0; 3]; bq * scales.len()],
            query_grads: vec![QueryGrad::default(); bq],
            df_raw: vec![0.0; bp],
            df: vec![0.0; bq + bp],
            dg: vec![0.0; 3 * (bq + bp)],
            df2: vec![0.0; bq],
            dg2: vec![0.0; 3 * bq],
            near_grads: vec![[0.0; 3]; bq],
            dg_near: vec![0.0; 3 * bq],
            projected: Vec::with_capacity(bq),
            row_terms: Vec::with_capacity(bq),
            scales,
            queries_per_step: bq,
            points_per_step: bp,
            net,
        }
    }

    /// One optimisation step at learning rate `lr`; returns the step's loss terms.
    pub fn step(&mut self, set: &TrainingSet<'_>, lr: f64, rng: &mut ChaCha8Rng) -> LossTerms {
        self.sample_batch(set, rng);
        let terms = self.loss_and_gradient(set);
        self.adam.step(&mut self.net.params, &self.grad, lr);
        terms
    }

    /// Draws the step's queries and raw points.
    pub(crate) fn sample_batch(&mut self, set: &TrainingSet<'_>, rng: &mut ChaCha8Rng) {
        let (bq, bp) = (self.queries_per_step, self.points_per_step);
        self.batch.clear();
        self.query_idx.clear();
        self.near.clear();
        for _ in 0..bq {
            let i = rng.gen_range(0..set.queries.len());
            self.query_idx.push(i);
            self.batch.push(set.queries[i]);
            self.near.push(set.points[set.knn[i * set.knn_k] as usize]);
        }
        for _ in 0..bp {
            self.batch.push(set.points[rng.gen_range(0..set.points.len())]);
        }
    }

    /// The loss of the sampled batch and its gradient (into `self.grad`).
    pub(crate) fn loss_and_gradient(&mut self, set: &TrainingSet<'_>) -> LossTerms {
        let (bq, bp) = (self.queries_per_step, self.points_per_step);
        // multi-scale targets H_j(q) = q - mean of the K_j nearest raw points
        let nscales = self.scales.len();
        let scales = &self.scales;
        let query_idx = &self.query_idx;
        self.targets.par_chunks_mut(nscales).enumerate().for_each(|(r, out)| {
            let i = query_idx[r];
            let q = set.queries[i];
            let row = &set.knn[i * set.knn_k..(i + 1) * set.knn_k];
            let mut sum = [0.0f64; 3];
            let mut taken = 0;
            for (slot, &k) in out.iter_mut().zip(scales) {
                while taken < k {
                    let p = set.points[row[taken] as usize];
                    for c in 0..3 {
                        sum[c] += p[c] as f64;
                    }
                    taken += 1;
                }
                *slot = std::array::from_fn(|c| q[c] as f64 - sum[c] / k as f64);
            }
        });

        // pass 1: f, grad f at the queries and the raw points
        self.first.load(&self.batch);
        self.net.forward(&mut self.first, true);
        let v3 = |g: &[f32], r: usize| [g[3 * r] as f64, g[3 * r + 1] as f64, g[3 * r + 2] as f64];
        // grad f at each query's nearest raw point: its direction is n_p in L_d
        let near_ws = self.near_pass.as_mut().unwrap_or(&mut self.second);
        near_ws.load(&self.near);
        self.net.forward(near_ws, true);
        for (r, n) in self.near_grads.iter_mut().enumerate() {
            *n = v3(near_ws.g(), r);
        }
        // pass 2: f, grad f at the projections q'
        let (f1, g1) = (self.first.f(), self.first.g());
        self.projected.clear();
        self.projected.extend((0..bq).map(|r| project(self.batch[r].map(f64::from), f1[r] as f64, v3(g1, r)).map(|v| v as f32)));
        self.second.load(&self.projected);
        self.net.forward(&mut self.second, true);

        let (f2, g2) = (self.second.f(), self.second.g());
        let (batch, near, near_grads, targets) = (&self.batch, &self.near, &self.near_grads, &self.targets);
        let row = |r: usize| QueryRow {
            q: batch[r].map(f64::from),
            f: f1[r] as f64,
            g: v3(g1, r),
            f_proj: f2[r] as f64,
            g_proj: v3(g2, r),
            p_near: near[r].map(f64::from),
            g_near: near_grads[r],
            targets: &targets[r * nscales..(r + 1) * nscales],
        };
        let terms = step_loss(
            bq,
            row,
            &f1[bq..bq + bp],
            &g1[3 * bq..3 * (bq + bp)],
            &self.weights,
            &mut self.query_grads,
            (&mut self.df_raw, &mut self.dg[3 * bq..]),
            &mut self.row_terms,
        );
        for (r, qg) in self.query_grads.iter().enumerate() {
            self.df[r] = qg.f as f32;
            self.df2[r] = qg.f_proj as f32;
            for c in 0..3 {
                self.dg[3 * r + c] = qg.g[c] as f32;
                self.dg2[3 * r + c] = qg.g_proj[c] as f32;
                self.dg_near[3 * r + c] = qg.g_near[c] as f32;
            }
        }
        self.df[bq..].copy_from_slice(&self.df_raw);

        self.grad.fill(0.0);
        self.net.backward(&mut self.second, &self.df2, &self.dg2, &mut self.grad);
        self.net.backward(&mut self.first, &self.df, &self.dg, &mut self.grad);
        if let Some(near_ws) = self.near_pass.as_mut() {
            self.net.backward_gradient(near_ws, &self.dg_near, &mut self.grad);
        }
        terms
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schedule_warms_up_linearly_then_decays_to_zero() {
        assert!((learning_rate(0, 1e-3, 10, 100) - 1e-4).abs() < 1e-12);
        assert!((learning_rate(9, 1e-3, 10, 100) - 1e-3).abs() < 1e-12);
        assert!((learning_rate(10, 1e-3, 10, 100) - 1e-3).abs() < 1e-12);
        assert!((learning_rate(55, 1e-3, 10, 100) - 0.5e-3).abs() < 1e-12);
        assert!(learning_rate(100, 1e-3, 10, 100).abs() < 1e-12);
    }

    #[test]
    fn a_warm_up_keeps_its_share_of_the_steps() {
        assert_eq!(scaled_warm_up(3_500, 35_000, 8_500), 850);
        assert_eq!(scaled_warm_up(850, 8_500, 2_000), 200);
        assert_eq!(scaled_warm_up(30, 300, 1), 0);
        assert_eq!(scaled_warm_up(10, 10, 3), 3);
    }

    #[test]
    fn a_schedule_brought_forward_decays_from_its_current_rate() {
        let mut s = Schedule::new(1e-3, 10, 100);
        assert_eq!(s.end(), 100);
        assert!((0..100).all(|t| s.rate(t) == learning_rate(t, 1e-3, 10, 100)), "unchanged until brought forward");
        let at_40 = s.rate(40);
        assert!(s.finish_after(40, 20));
        assert_eq!(s.end(), 60);
        assert!((s.rate(39) - learning_rate(39, 1e-3, 10, 100)).abs() < 1e-15, "earlier steps keep their rates");
        assert!((s.rate(40) - at_40).abs() < 1e-15, "the decay starts where the cosine was");
        assert!((s.rate(50) - at_40 * 0.5).abs() < 1e-12, "halfway down after half the decay");
        assert!(s.rate(60).abs() < 1e-15);
        assert!(!s.finish_after(45, 20), "never later than it ends now");
        let at_45 = s.rate(45);
        assert!(s.finish_after(45, 5) && s.end() == 50, "sooner still");
        assert!((s.rate(45) - at_45).abs() < 1e-15 && s.rate(50).abs() < 1e-15);
        assert!(!s.finish_after(10, usize::MAX), "no overflow");
        let mut late = Schedule::new(1e-3, 10, 100);
        assert!(!late.finish_after(90, 20), "never past the cap");
        assert_eq!(late.end(), 100);
    }

    #[test]
    fn adam_first_step_moves_each_parameter_by_lr() {
        let mut adam = Adam::new(3, 0.9, 0.999, 1e-8);
        let mut p = vec![1.0, 1.0, 1.0];
        adam.step(&mut p, &[0.5, -2.0, 0.0], 0.1);
        assert!((p[0] - 0.9).abs() < 1e-6 && (p[1] - 1.1).abs() < 1e-6 && p[2] == 1.0);
    }
}
