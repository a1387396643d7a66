//! Timing of one training step on synthetic data, for `lgsf bench step`, and the synthetic
//! clouds of `lgsf bench scale`.

use crate::train::{learning_rate, Trainer, TrainingSet};
use crate::{FitConfig, Preset};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

/// Median step time of one network size.
#[derive(Debug, Clone, serde::Serialize)]
pub struct StepTiming {
    /// Hidden layers.
    pub hidden_layers: usize,
    /// Hidden width.
    pub hidden_width: usize,
    /// Parameters.
    pub params: usize,
    /// Points through the differentiated passes per step (queries, raw points, projections).
    pub points_per_step: usize,
    /// Median milliseconds per step.
    pub median_ms: f64,
    /// Fastest step in milliseconds.
    pub min_ms: f64,
    /// GFLOP per step counted as 12 x points x MACs (forward 2, grad_x 2, reverse 8), plus
    /// the nearest-point normals (4 x queries x MACs), as torch_step.py counts.
    pub gflop: f64,
}

/// Times `steps` training steps (after 2 warm-up steps) of a `hidden x width` network with
/// `queries` queries and `points` raw points per step, on `threads` threads.
pub fn time_step(hidden: usize, width: usize, queries: usize, points: usize, steps: usize, threads: usize) -> StepTiming {
    let mut config = FitConfig::preset(Preset::Paper);
    config.hidden_layers = hidden;
    config.hidden_width = width;
    config.skip_layer = hidden / 2;
    config.queries_per_step = queries;
    config.points_per_step = points;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("thread pool");
    pool.install(|| {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let raw: Vec<[f32; 3]> = (0..20_000).map(|_| std::array::from_fn(|_| rng.gen_range(-0.5f32..0.5))).collect();
        let queries_set: Vec<[f32; 3]> = raw.iter().map(|p| p.map(|v| v + rng.gen_range(-0.01f32..0.01))).collect();
        let knn: Vec<u32> = (0..raw.len() * config.knn_k).map(|_| rng.gen_range(0..raw.len() as u32)).collect();
        let set = TrainingSet { points: &raw, queries: &queries_set, knn: &knn, knn_k: config.knn_k };
        let mut trainer = Trainer::new(&config, &mut rng);
        let mut times = Vec::with_capacity(steps);
        for t in 0..steps + 2 {
            let start = Instant::now();
            trainer.step(&set, learning_rate(t, 1e-3, 10, 1000), &mut rng);
            if t >= 2 {
                times.push(start.elapsed().as_secs_f64() * 1e3);
            }
        }
        times.sort_by(f64::total_cmp);
        let macs = trainer.net.macs_per_point() as f64;
        let differentiated = 2 * queries + points;
        StepTiming {
            hidden_layers: hidden,
            hidden_width: width,
            params: trainer.net.num_params(),
            points_per_step: differentiated,
            median_ms: times[times.len() / 2],
            min_ms: times[0],
            gflop: (12.0 * differentiated as f64 + 4.0 * queries as f64) * macs / 1e9,
        }
    })
}

/// `n` points of a torus (major radius 3, minor 1, about the origin), area-uniform, with
/// Gaussian noise of 0.2% of its size and a `u16` intensity per point: a stand-in for a
/// scan of any size, for timing the stages that grow with the points.
pub fn synthetic_scan(n: usize, seed: u64) -> lgsf_io::PointCloud {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (big, small) = (3.0f64, 1.0f64);
    let mut positions = Vec::with_capacity(n);
    while positions.len() < n {
        let (u, v): (f64, f64) = (rng.gen_range(0.0..std::f64::consts::TAU), rng.gen_range(0.0..std::f64::consts::TAU));
        // rejection for area-uniform sampling: density proportional to big + small cos v
        if rng.gen_range(0.0..big + small) > big + small * v.cos() {
            continue;
        }
        let noise: [f64; 3] = std::array::from_fn(|_| 0.016 * (rng.gen::<f64>() + rng.gen::<f64>() + rng.gen::<f64>() - 1.5));
        positions.push([(big + small * v.cos()) * u.cos() + noise[0], (big + small * v.cos()) * u.sin() + noise[1], small * v.sin() + noise[2]]);
    }
    let intensity = (0..n).map(|i| (i % 65_536) as u16).collect();
    lgsf_io::PointCloud {
        extra: vec![lgsf_io::VertexProperty::new("intensity", lgsf_io::PropertyValues::U16(intensity))],
        ..lgsf_io::PointCloud::from_positions(positions)
    }
}
