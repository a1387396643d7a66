//! Timings of the geometry kernels on synthetic data:
//! `cargo run --release -p lgsf-geom --example geom_bench`.

use std::time::Instant;

use lgsf_geom::{
    build_query_set, extract_isosurface, point_to_mesh_distances, GridSpec, PointIndex,
    QuerySampling,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// `n` points on a sphere of radius 0.4 (a surface-like cloud).
fn sphere_cloud(n: usize, rng: &mut impl Rng) -> Vec<[f32; 3]> {
    (0..n)
        .map(|_| loop {
            let p: [f32; 3] = std::array::from_fn(|_| rng.gen_range(-1.0f32..1.0));
            let r = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
            if r > 0.1 && r <= 1.0 {
                break p.map(|x| 0.4 * x / r);
            }
        })
        .collect()
}

fn main() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    println!("rayon threads: {}", rayon::current_num_threads());

    let points = sphere_cloud(20_000, &mut rng);
    let t = Instant::now();
    let index = PointIndex::new(&points);
    println!(
        "kd-tree over 20K points: {:.1} ms",
        t.elapsed().as_secs_f64() * 1e3
    );
    let params = QuerySampling {
        dis_k: 10,
        scale_base: 0.15,
        pool: 1_000_000,
        knn_k: 8,
    };
    let t = Instant::now();
    let set = build_query_set(&points, &index, &params, &mut rng);
    println!(
        "query set of {} queries (k=8): {:.2} s",
        set.queries.len(),
        t.elapsed().as_secs_f64()
    );
    let t = Instant::now();
    let knn = index.nearest_batch(&set.queries, 8);
    let s = t.elapsed().as_secs_f64();
    println!(
        "nearest_batch 1M queries into 20K, k=8: {s:.2} s ({:.2} M queries/s)",
        knn.len() as f64 / 8.0 / s / 1e6
    );

    for resolution in [128, 256] {
        let mut evaluations = 0usize;
        let mut sphere = |p: &[[f32; 3]], out: &mut [f32]| {
            evaluations += p.len();
            for (x, o) in p.iter().zip(out.iter_mut()) {
                *o = 0.4 - (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt();
            }
        };
        let grid = GridSpec {
            min: [-0.55; 3],
            max: [0.55; 3],
            resolution,
        };
        let t = Instant::now();
        let mesh = extract_isosurface(&grid, &mut sphere);
        let s = t.elapsed().as_secs_f64();
        let dense = (resolution + 1).pow(3);
        println!(
            "sphere r=0.4 res {resolution}: {evaluations} evaluations vs {dense} dense ({:.1}x fewer), {} faces, {s:.2} s",
            dense as f64 / evaluations as f64,
            mesh.faces.len()
        );
        if resolution == 256 {
            let probes: Vec<[f64; 3]> = sphere_cloud(100_000, &mut rng)
                .iter()
                .map(|p| p.map(|x| f64::from(x) * 1.1))
                .collect();
            let t = Instant::now();
            let d = point_to_mesh_distances(&mesh, &probes);
            println!(
                "point_to_mesh 100K points vs {} faces: {:.2} s (mean {:.4}, expect 0.04)",
                mesh.faces.len(),
                t.elapsed().as_secs_f64(),
                d.iter().sum::<f64>() / d.len() as f64
            );
        }
    }
}
