//! Checks of the hand-derived passes against an independent f64 reference: a plain-loop
//! forward pass written from the documented parameter layout, spatial gradients by central
//! differences of it, and weight gradients by central differences of whole losses.

use crate::losses::{eikonal_term, project, query_loss, raw_distance_term, sd_term, LossWeights, QueryRow, V3};
use crate::network::{Architecture, Mlp, Workspace};
use crate::train::{Trainer, TrainingSet};
use crate::{FitConfig, Preset};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// f(x) from the flat parameters: per linear layer, W (out x in, row-major) then b.
fn reference_f(arch: Architecture, params: &[f64], x: V3) -> f64 {
    let mut a: Vec<f64> = x.to_vec();
    let mut offset = 0;
    for l in 0..=arch.hidden {
        let mut input = a.clone();
        if arch.skip > 0 && l == arch.skip {
            input.extend_from_slice(&x);
            input.iter_mut().for_each(|v| *v /= 2f64.sqrt());
        }
        let outputs = if l == arch.hidden {
            1
        } else if arch.skip > 0 && l + 1 == arch.skip {
            arch.width - 3
        } else {
            arch.width
        };
        let (w, rest) = params[offset..].split_at(input.len() * outputs);
        let b = &rest[..outputs];
        offset += input.len() * outputs + outputs;
        a = (0..outputs)
            .map(|o| {
                let z = b[o] + (0..input.len()).map(|i| w[o * input.len() + i] * input[i]).sum::<f64>();
                if l == arch.hidden { z } else { z.max(0.0) }
            })
            .collect();
    }
    a[0]
}

/// grad_x f by central differences of the reference (exact inside a linear region).
fn reference_g(arch: Architecture, params: &[f64], x: V3) -> V3 {
    let h = 1e-6;
    std::array::from_fn(|c| {
        let (mut p, mut m) = (x, x);
        p[c] += h;
        m[c] -= h;
        (reference_f(arch, params, p) - reference_f(arch, params, m)) / (2.0 * h)
    })
}

fn random_points(n: usize, rng: &mut impl Rng) -> Vec<[f32; 3]> {
    (0..n).map(|_| std::array::from_fn(|_| rng.gen_range(-0.5f32..0.5))).collect()
}

const ARCHS: [Architecture; 3] = [
    Architecture { hidden: 4, width: 16, skip: 2 },
    Architecture { hidden: 3, width: 12, skip: 0 },
    Architecture { hidden: 1, width: 8, skip: 0 },
];

#[test]
fn forward_and_spatial_gradient_match_the_reference() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for arch in ARCHS {
        let net = Mlp::new(arch, 0.5, &mut rng);
        let params: Vec<f64> = net.params.iter().map(|&v| v as f64).collect();
        let points = random_points(300, &mut rng);
        let mut ws = Workspace::new(arch, 300);
        ws.load(&points);
        net.forward(&mut ws, true);
        for (i, p) in points.iter().enumerate() {
            let x = p.map(|v| v as f64);
            let f = reference_f(arch, &params, x);
            let g = reference_g(arch, &params, x);
            assert!((ws.f()[i] as f64 - f).abs() < 1e-5, "{arch:?} f {} vs {f}", ws.f()[i]);
            for (c, want) in g.iter().enumerate() {
                let got = ws.g()[3 * i + c] as f64;
                assert!((got - want).abs() < 1e-4 * (1.0 + want.abs()), "{arch:?} g[{c}] {got} vs {want}");
            }
        }
    }
}

/// The weight gradient of L = sum_i c_i f(x_i) + d_i . grad f(x_i) (any loss's first-order
/// expansion in f and grad f) matches central differences over every parameter.
#[test]
fn weight_gradient_of_a_gradient_dependent_loss_matches_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for arch in ARCHS {
        let net = Mlp::new(arch, 0.5, &mut rng);
        let points = random_points(40, &mut rng);
        let c: Vec<f32> = (0..40).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let d: Vec<f32> = (0..120).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let mut ws = Workspace::new(arch, 40);
        ws.load(&points);
        net.forward(&mut ws, true);
        let mut grad = vec![0.0f32; net.num_params()];
        net.backward(&mut ws, &c, &d, &mut grad);
        let loss = |params: &[f64]| -> f64 {
            points
                .iter()
                .enumerate()
                .map(|(i, p)| {
                    let x = p.map(|v| v as f64);
                    let g = reference_g(arch, params, x);
                    c[i] as f64 * reference_f(arch, params, x) + (0..3).map(|k| d[3 * i + k] as f64 * g[k]).sum::<f64>()
                })
                .sum()
        };
        let base: Vec<f64> = net.params.iter().map(|&v| v as f64).collect();
        let h = 1e-5;
        let mut worst: f64 = 0.0;
        for k in 0..base.len() {
            let (mut p, mut m) = (base.clone(), base.clone());
            p[k] += h;
            m[k] -= h;
            let want = (loss(&p) - loss(&m)) / (2.0 * h);
            worst = worst.max((grad[k] as f64 - want).abs() / (1.0 + want.abs()));
        }
        assert!(worst < 2e-3, "{arch:?}: worst relative gradient error {worst}");
    }
}

/// The whole LGSF step (two passes, projection, four terms and the raw-point distance)
/// against central differences of the same loss evaluated with the reference network; the
/// nearest-point normals are the step's constants, as in the engine's default.
#[test]
fn training_step_gradient_matches_finite_differences() {
    check_training_step_gradient(false);
}

/// The same with L_d differentiated through the nearest-point normals.
#[test]
fn training_step_gradient_through_near_normals_matches_finite_differences() {
    check_training_step_gradient(true);
}

fn check_training_step_gradient(near_normal_gradient: bool) {
    let mut config = FitConfig::preset(Preset::Tiny);
    config.near_normal_gradient = near_normal_gradient;
    config.hidden_layers = 3;
    config.hidden_width = 12;
    config.skip_layer = 2;
    config.queries_per_step = 24;
    config.points_per_step = 10;
    config.lambda_d = 0.3;
    config.raw_distance_weight = 0.2;
    config.eikonal_weight = 0.4;
    config.eikonal_floor = 0.6;
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let points = random_points(60, &mut rng);
    let queries: Vec<[f32; 3]> = points.iter().map(|p| p.map(|v| v + rng.gen_range(-0.02f32..0.02))).collect();
    let knn_k = 4;
    let knn: Vec<u32> = queries
        .iter()
        .flat_map(|q| {
            let mut idx: Vec<u32> = (0..points.len() as u32).collect();
            let d2 = |i: u32| (0..3).map(|c| (points[i as usize][c] - q[c]).powi(2)).sum::<f32>();
            idx.sort_by(|&a, &b| d2(a).total_cmp(&d2(b)));
            idx.truncate(knn_k);
            idx
        })
        .collect();
    config.knn_k = knn_k;
    let set = TrainingSet { points: &points, queries: &queries, knn: &knn, knn_k };
    let mut trainer = Trainer::new(&config, &mut rng);
    trainer.sample_batch(&set, &mut rng);
    let terms = trainer.loss_and_gradient(&set);
    let arch = trainer.net.architecture();
    let bq = config.queries_per_step;
    let batch = trainer.batch.clone();
    let near = trainer.near.clone();
    let near_grads = trainer.near_grads.clone();
    let targets = trainer.targets.clone();
    let nscales = targets.len() / bq;
    let weights = LossWeights { sd_projected: 10.0, lambda_d: 0.3, lambda_n: 0.01, rho: 60.0, raw_distance: 0.2, eikonal: 0.4, eikonal_floor: 0.6 };
    let loss = |params: &[f64]| -> f64 {
        let mut total = 0.0;
        // the eikonal term's mean over queries and raw points together
        let eikonal = batch.iter().map(|p| eikonal_term(reference_g(arch, params, p.map(|v| v as f64)), weights.eikonal_floor).0).sum::<f64>();
        total += weights.eikonal * eikonal / batch.len() as f64;
        for r in 0..bq {
            let q = batch[r].map(|v| v as f64);
            let (f, g) = (reference_f(arch, params, q), reference_g(arch, params, q));
            let qp = project(q, f, g);
            let row = QueryRow {
                q,
                f,
                g,
                f_proj: reference_f(arch, params, qp),
                g_proj: reference_g(arch, params, qp),
                p_near: near[r].map(|v| v as f64),
                g_near: if near_normal_gradient { reference_g(arch, params, near[r].map(|v| v as f64)) } else { near_grads[r] },
                targets: &targets[r * nscales..(r + 1) * nscales],
            };
            total += query_loss(&row, &weights).0.total / bq as f64;
        }
        let raw = &batch[bq..];
        let raw_term = |f: f64| sd_term(f, 1.0).0 + weights.raw_distance * raw_distance_term(f).0;
        total + raw.iter().map(|p| raw_term(reference_f(arch, params, p.map(|v| v as f64)))).sum::<f64>() / raw.len() as f64
    };
    let base: Vec<f64> = trainer.net.params.iter().map(|&v| v as f64).collect();
    assert!((loss(&base) - terms.total).abs() < 1e-4 * (1.0 + terms.total), "loss {} vs {}", loss(&base), terms.total);
    let h = 1e-5;
    let mut worst: f64 = 0.0;
    let mut checked = 0;
    for k in 0..base.len() {
        let (mut p, mut m) = (base.clone(), base.clone());
        p[k] += h;
        m[k] -= h;
        let want = (loss(&p) - loss(&m)) / (2.0 * h);
        let got = trainer.grad[k] as f64;
        worst = worst.max((got - want).abs() / (1e-2 + want.abs()));
        checked += 1;
    }
    assert!(checked == base.len() && worst < 2e-2, "worst relative gradient error {worst}");
}
