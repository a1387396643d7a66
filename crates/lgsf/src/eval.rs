//! `lgsf eval`: the evaluation protocol of method.md section 7 on a PCPNet-layout benchmark
//! (as built by ../shared/bench/make_bench.py): normal angle RMSE (unoriented, oriented with
//! the whole-shape flip rule) and PGP per shape and per variant; optionally reconstruction
//! metrics against the ground-truth meshes and the PointCleanNet denoising metrics. Points
//! whose ground-truth normal is zero (outliers added by `scripts/add_outliers.py`) are
//! fitted but not scored; a cloud with a `NAME.viewpoint` file (`x y z`, as
//! `scripts/make_partial_scans.py` writes) is fitted with that `viewpoint`.
//!
//! Each finished shape is appended to `results.jsonl` at once, so a long run can be stopped
//! and resumed with `--resume`; the markdown and JSON reports are rebuilt from that file.
//! `--keep-outputs DIR` keeps each cloud's `lgsf fit` outputs as well.

use crate::config_flags::ConfigFlags;
use anyhow::Context as _;
use lgsf_fit::{fit_from, read_field, CancelToken, FitConfig, Progress, StopReason, StoredField, Task};
use lgsf_geom::{bounding_box, denoise_errors, normal_errors, sample_surface, surface_errors};
use lgsf_io::{read_mesh_ply, read_pcpnet_normals, read_pcpnet_points, read_shape_list, PointCloud};
use rand::SeedableRng;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashSet};
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

/// Arguments of `lgsf eval`.
#[derive(clap::Args)]
pub struct EvalArgs {
    /// Folder with NAME.xyz / NAME.normals (the benchmark's `normals/` folder).
    #[arg(long)]
    data: PathBuf,
    /// Shape list (e.g. DATA/list/testset_all.txt).
    #[arg(long)]
    list: PathBuf,
    /// Report folder (results.jsonl, report.md, report.json).
    #[arg(short, long)]
    output: PathBuf,
    /// Only shapes whose base name is in this comma-separated list.
    #[arg(long, value_delimiter = ',')]
    shapes: Vec<String>,
    /// Ground-truth meshes folder (NAME.ply, the benchmark's `meshes/`): with the mesh task,
    /// adds Chamfer-L1, normal consistency and F-score of the extracted meshes.
    #[arg(long)]
    meshes: Option<PathBuf>,
    /// Denoising set folder (the benchmark's `denoise/`): adds Chamfer and point-to-mesh x 1e4.
    #[arg(long)]
    denoise_data: Option<PathBuf>,
    /// F-score threshold, in units of the shape's bounding-box diagonal.
    #[arg(long, default_value_t = 0.01)]
    f_score_tau: f64,
    /// Fits run at once (each with the configuration's thread count).
    #[arg(long, default_value_t = 1)]
    jobs: usize,
    /// Keep results already in results.jsonl and evaluate only the missing shapes.
    #[arg(long)]
    resume: bool,
    /// Start every fit from this learned initialization (`lgsf meta-train`'s output)
    /// instead of the configuration's `init`.
    #[arg(long, value_name = "FILE")]
    init_from: Option<PathBuf>,
    /// Also write each normals cloud's fit outputs (`normals.ply`, `field.safetensors`,
    /// `summary.json`, as `lgsf fit` writes them) into DIR/NAME, for study after the run
    /// (the denoising set's fits are scored only).
    #[arg(long, value_name = "DIR")]
    keep_outputs: Option<PathBuf>,
    #[command(flatten)]
    config: ConfigFlags,
}

/// One evaluated cloud.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
struct ShapeResult {
    name: String,
    shape: String,
    variant: String,
    points: usize,
    seconds: f64,
    /// Training steps run, all rounds together.
    steps_run: Option<usize>,
    /// Why the field's training ended.
    stop_reason: Option<StopReason>,
    noise_ratio: Option<f64>,
    noisy_profile: Option<bool>,
    rmse_unoriented: Option<f64>,
    rmse_oriented: Option<f64>,
    flipped: Option<bool>,
    pgp10_unoriented: Option<f64>,
    pgp10_oriented: Option<f64>,
    /// Percent of points within 90 degrees of the truth after the flip rule (not inward).
    within_90: Option<f64>,
    /// Normals flipped by the visibility check.
    orientation_flipped: Option<usize>,
    /// Mean confidence in the normals' signs.
    mean_confidence: Option<f64>,
    /// Share of points where the first field is weak.
    weak_share: Option<f64>,
    /// Whether the cloud was fitted again because of it.
    weak_refit: Option<bool>,
    /// Whether a refit's field was kept.
    weak_refit_kept: Option<bool>,
    /// Which refit's field was kept (none: the first field's).
    kept_refit: Option<lgsf_fit::WeakRefit>,
    /// The winding ambiguity of every field fitted, the first then each refit.
    field_ambiguities: Option<Vec<Option<f64>>>,
    /// How far the oriented cloud's winding number falls from inside or outside.
    winding_ambiguity: Option<f64>,
    chamfer_l1: Option<f64>,
    normal_consistency: Option<f64>,
    f_score: Option<f64>,
    denoise_chamfer: Option<f64>,
    denoise_p2m: Option<f64>,
}

/// Variant of a PCPNet-style name, from its suffix.
fn variant_of(name: &str) -> (&str, &'static str) {
    const SUFFIXES: [(&str, &str); 5] = [
        ("_noise_white_1.00e-02", "low"),
        ("_noise_white_5.00e-02", "med"),
        ("_noise_white_1.00e-01", "high"),
        ("_ddist_minmax_layers", "stripe"),
        ("_ddist_minmax", "gradient"),
    ];
    for (suffix, variant) in SUFFIXES {
        if let Some(base) = name.strip_suffix(suffix) {
            return (base, variant);
        }
    }
    (name, "none")
}

/// A shape name without make_bench.py's point-count suffix (`bunny20k` -> `bunny`), which is
/// how the benchmark's meshes and denoising files are named.
fn mesh_name(shape: &str) -> &str {
    let Some(rest) = shape.strip_suffix('k') else { return shape };
    let stem = rest.trim_end_matches(|c: char| c.is_ascii_digit());
    if stem.len() < rest.len() && !stem.is_empty() {
        stem
    } else {
        shape
    }
}

/// True when `--shapes` is empty or names this shape (with or without the point-count suffix).
fn selected(shapes: &[String], shape: &str) -> bool {
    shapes.is_empty() || shapes.iter().any(|s| s == shape || mesh_name(s) == mesh_name(shape))
}

/// Variants in report order.
const VARIANTS: [&str; 6] = ["none", "low", "med", "high", "stripe", "gradient"];

enum Job {
    Normals { name: String },
    Denoise { name: String, clean: PathBuf, mesh: PathBuf },
}

/// The PGP value at `threshold` degrees.
fn pgp_at(table: &[(f64, f64)], threshold: f64) -> Option<f64> {
    table.iter().find(|(t, _)| (*t - threshold).abs() < 1e-9).map(|&(_, p)| p)
}

fn evaluate_normals(args: &EvalArgs, config: &FitConfig, init: Option<&StoredField>, name: &str) -> anyhow::Result<ShapeResult> {
    let points = read_pcpnet_points(&args.data.join(format!("{name}.xyz")))?;
    let gt = read_pcpnet_normals(&args.data.join(format!("{name}.normals")))?;
    anyhow::ensure!(points.len() == gt.len(), "{name}: {} points but {} normals", points.len(), gt.len());
    let (shape, variant) = variant_of(name);
    let cloud = PointCloud::from_positions(points);
    // A partial scan (scripts/make_partial_scans.py) names where its sensor stood.
    let viewpoint_file = args.data.join(format!("{name}.viewpoint"));
    let config = &if viewpoint_file.exists() {
        let viewpoint = read_pcpnet_points(&viewpoint_file)?.first().copied().with_context(|| format!("{} is empty", viewpoint_file.display()))?;
        FitConfig { viewpoint: Some(viewpoint), ..config.clone() }
    } else {
        config.clone()
    };
    let start = Instant::now();
    let out = fit_from(&cloud, config, init, &|_: &Progress| {}, &CancelToken::new()).with_context(|| format!("fitting {name}"))?;
    let seconds = start.elapsed().as_secs_f64();
    if let Some(dir) = &args.keep_outputs {
        let dir = dir.join(name);
        lgsf_fit::write_artifacts(&cloud, &out, name, &dir).with_context(|| format!("writing {}", dir.display()))?;
    }
    // A zero ground-truth normal marks a point without ground truth (an outlier added to
    // the benchmark): it is fitted with the rest but not scored.
    let scored: Vec<usize> = (0..gt.len()).filter(|&i| gt[i] != [0.0; 3]).collect();
    let pick = |normals: &[[f32; 3]]| scored.iter().map(|&i| normals[i]).collect::<Vec<_>>();
    let errors = normal_errors(&pick(&out.normals), &pick(&gt));
    let mut result = ShapeResult {
        name: name.to_owned(),
        shape: shape.to_owned(),
        variant: variant.to_owned(),
        points: cloud.len(),
        seconds,
        steps_run: Some(out.summary.steps_run),
        stop_reason: Some(out.summary.stop_reason),
        noise_ratio: Some(out.summary.noise_ratio),
        noisy_profile: Some(out.summary.noisy_profile),
        rmse_unoriented: Some(errors.rmse_unoriented),
        rmse_oriented: Some(errors.rmse_oriented),
        flipped: Some(errors.flipped),
        pgp10_unoriented: pgp_at(&errors.pgp_unoriented, 10.0),
        pgp10_oriented: pgp_at(&errors.pgp_oriented, 10.0),
        within_90: pgp_at(&errors.pgp_oriented, 90.0),
        orientation_flipped: Some(out.summary.orientation_flipped),
        mean_confidence: Some(out.summary.mean_confidence),
        weak_share: Some(out.summary.weak_share),
        weak_refit: Some(out.summary.weak_refit),
        weak_refit_kept: Some(out.summary.weak_refit_kept),
        kept_refit: out.summary.kept_refit,
        field_ambiguities: Some(out.summary.fields_fitted.iter().map(|f| f.winding_ambiguity).collect()),
        winding_ambiguity: out.summary.winding_ambiguity,
        ..ShapeResult::default()
    };
    if let (Some(mesh_dir), Some(mesh)) = (&args.meshes, &out.mesh) {
        let truth = read_mesh_ply(&mesh_dir.join(format!("{}.ply", mesh_name(shape))))?;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let (a, an) = sample_surface(mesh, 100_000, &mut rng);
        let (b, bn) = sample_surface(&truth, 100_000, &mut rng);
        let s = surface_errors(&a, &an, &b, &bn, args.f_score_tau * bounding_box_diagonal(&truth.vertices));
        result.chamfer_l1 = Some(s.chamfer_l1);
        result.normal_consistency = Some(s.normal_consistency);
        result.f_score = Some(s.f_score);
    }
    Ok(result)
}

/// Length of the diagonal of the axis-aligned bounding box of `points` (0 when empty).
fn bounding_box_diagonal(points: &[[f64; 3]]) -> f64 {
    bounding_box(points).map_or(0.0, |(lo, hi)| (0..3).map(|c| (hi[c] - lo[c]).powi(2)).sum::<f64>().sqrt())
}

fn evaluate_denoise(config: &FitConfig, init: Option<&StoredField>, dir: &Path, name: &str, clean: &Path, mesh: &Path) -> anyhow::Result<ShapeResult> {
    let noisy = read_pcpnet_points(&dir.join(format!("{name}.xyz")))?;
    let clean = read_pcpnet_points(clean)?;
    let truth = read_mesh_ply(mesh)?;
    let mut config = config.clone();
    config.tasks = vec![Task::Denoise];
    let cloud = PointCloud::from_positions(noisy);
    let start = Instant::now();
    let out = fit_from(&cloud, &config, init, &|_: &Progress| {}, &CancelToken::new()).with_context(|| format!("fitting {name}"))?;
    let seconds = start.elapsed().as_secs_f64();
    let denoised = out.denoised.expect("denoise task requested");
    let e = denoise_errors(&denoised.positions, &clean, &truth);
    let shape = name.split('_').next().unwrap_or(name).to_owned();
    Ok(ShapeResult {
        name: name.to_owned(),
        shape,
        variant: name.split_once('_').map_or("", |(_, v)| v).to_owned(),
        points: cloud.len(),
        seconds,
        steps_run: Some(out.summary.steps_run),
        stop_reason: Some(out.summary.stop_reason),
        noise_ratio: Some(out.summary.noise_ratio),
        noisy_profile: Some(out.summary.noisy_profile),
        denoise_chamfer: Some(e.chamfer),
        denoise_p2m: Some(e.point_to_mesh),
        ..ShapeResult::default()
    })
}

/// The denoising clouds in `dir`: NAME_{10k,50k}_{1,2,3}.xyz with NAME_{res}.clean.xyz and NAME.mesh.ply.
fn denoise_jobs(dir: &Path, shapes: &[String]) -> anyhow::Result<Vec<Job>> {
    let mut jobs = Vec::new();
    let mut entries: Vec<String> = std::fs::read_dir(dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .collect();
    entries.sort();
    for file in entries {
        let Some(stem) = file.strip_suffix(".xyz") else { continue };
        if stem.ends_with(".clean") {
            continue;
        }
        let mut parts = stem.rsplitn(3, '_');
        let (Some(_level), Some(res), Some(shape)) = (parts.next(), parts.next(), parts.next()) else { continue };
        if !selected(shapes, shape) {
            continue;
        }
        jobs.push(Job::Denoise {
            name: stem.to_owned(),
            clean: dir.join(format!("{shape}_{res}.clean.xyz")),
            mesh: dir.join(format!("{shape}.mesh.ply")),
        });
    }
    Ok(jobs)
}

/// Runs `lgsf eval`.
pub fn run(mut args: EvalArgs) -> anyhow::Result<()> {
    anyhow::ensure!(args.jobs >= 1, "--jobs must be at least 1");
    let mut tasks = vec![serde_json::json!("normals")];
    if args.meshes.is_some() {
        tasks.push(serde_json::json!("mesh"));
    }
    args.config.set_default("tasks", serde_json::Value::Array(tasks));
    let config = args.config.resolve()?;
    let init = match &args.init_from {
        Some(path) => {
            let field = read_field(path).with_context(|| format!("reading {}", path.display()))?;
            anyhow::ensure!(field.is_learned_init(), "{} is the field of one cloud, not a learned initialization (`lgsf meta-train`)", path.display());
            field.check_architecture(&config).with_context(|| format!("starting from {}", path.display()))?;
            Some(field)
        }
        None => None,
    };
    std::fs::create_dir_all(&args.output)?;
    let results_path = args.output.join("results.jsonl");
    let mut results: Vec<ShapeResult> = Vec::new();
    if args.resume && results_path.exists() {
        for line in std::fs::read_to_string(&results_path)?.lines().filter(|l| !l.trim().is_empty()) {
            results.push(serde_json::from_str(line).with_context(|| format!("parsing {}", results_path.display()))?);
        }
    } else {
        std::fs::write(&results_path, "")?;
    }
    let done: HashSet<String> = results.iter().map(|r| r.name.clone()).collect();

    let mut jobs: Vec<Job> = read_shape_list(&args.list)?
        .into_iter()
        .filter(|name| selected(&args.shapes, variant_of(name).0))
        .map(|name| Job::Normals { name })
        .collect();
    if let Some(dir) = &args.denoise_data {
        jobs.extend(denoise_jobs(dir, &args.shapes)?);
    }
    anyhow::ensure!(!jobs.is_empty(), "no cloud of {} matches --shapes {:?}", args.list.display(), args.shapes);
    jobs.retain(|job| match job {
        Job::Normals { name } | Job::Denoise { name, .. } => !done.contains(name),
    });
    let total = jobs.len();
    eprintln!("{total} clouds to evaluate ({} already done), {} at a time, {} threads each", done.len(), args.jobs, config.threads);

    let next = AtomicUsize::new(0);
    let sink = Mutex::new((std::fs::OpenOptions::new().append(true).open(&results_path)?, Vec::new()));
    let failure = Mutex::new(None);
    std::thread::scope(|scope| {
        for _ in 0..args.jobs {
            scope.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::SeqCst);
                if i >= total || failure.lock().expect("lock").is_some() {
                    return;
                }
                let result = match &jobs[i] {
                    Job::Normals { name } => evaluate_normals(&args, &config, init.as_ref(), name),
                    Job::Denoise { name, clean, mesh } => {
                        evaluate_denoise(&config, init.as_ref(), args.denoise_data.as_deref().expect("denoise dir"), name, clean, mesh)
                    }
                };
                match result {
                    Ok(r) => {
                        let mut guard = sink.lock().expect("lock");
                        let (file, list) = &mut *guard;
                        let line = serde_json::to_string(&r).expect("result serializes");
                        let write = writeln!(file, "{line}").and_then(|_| file.flush());
                        if let Err(e) = write {
                            *failure.lock().expect("lock") = Some(anyhow::Error::from(e));
                        }
                        eprintln!(
                            "[{}/{total}] {} {:.1}s U {} O {}",
                            list.len() + 1,
                            r.name,
                            r.seconds,
                            r.rmse_unoriented.map_or("-".into(), |v| format!("{v:.2}")),
                            r.rmse_oriented.map_or("-".into(), |v| format!("{v:.2}"))
                        );
                        list.push(r);
                    }
                    Err(e) => *failure.lock().expect("lock") = Some(e),
                }
            });
        }
    });
    if let Some(e) = failure.into_inner().expect("lock") {
        return Err(e);
    }
    results.extend(sink.into_inner().expect("lock").1);
    write_reports(&args.output, &config, &results)
}

#[derive(Debug, Default, Clone, Serialize)]
struct Mean {
    clouds: usize,
    rmse_unoriented: f64,
    rmse_oriented: f64,
    pgp10_unoriented: f64,
    pgp10_oriented: f64,
    within_90: f64,
    worst_within_90: f64,
    flipped_shapes: usize,
    seconds: f64,
    steps: f64,
    chamfer_l1: Option<f64>,
    normal_consistency: Option<f64>,
    f_score: Option<f64>,
}

fn mean_of(items: &[&ShapeResult], get: impl Fn(&ShapeResult) -> Option<f64>) -> Option<f64> {
    let values: Vec<f64> = items.iter().filter_map(|r| get(r)).collect();
    (!values.is_empty()).then(|| values.iter().sum::<f64>() / values.len() as f64)
}

fn summarize(items: &[&ShapeResult]) -> Mean {
    Mean {
        clouds: items.len(),
        rmse_unoriented: mean_of(items, |r| r.rmse_unoriented).unwrap_or(f64::NAN),
        rmse_oriented: mean_of(items, |r| r.rmse_oriented).unwrap_or(f64::NAN),
        pgp10_unoriented: mean_of(items, |r| r.pgp10_unoriented).unwrap_or(f64::NAN),
        pgp10_oriented: mean_of(items, |r| r.pgp10_oriented).unwrap_or(f64::NAN),
        within_90: mean_of(items, |r| r.within_90).unwrap_or(f64::NAN),
        worst_within_90: items.iter().filter_map(|r| r.within_90).reduce(f64::min).unwrap_or(f64::NAN),
        flipped_shapes: items.iter().filter(|r| r.flipped == Some(true)).count(),
        seconds: mean_of(items, |r| Some(r.seconds)).unwrap_or(f64::NAN),
        steps: mean_of(items, |r| r.steps_run.map(|s| s as f64)).unwrap_or(f64::NAN),
        chamfer_l1: mean_of(items, |r| r.chamfer_l1),
        normal_consistency: mean_of(items, |r| r.normal_consistency),
        f_score: mean_of(items, |r| r.f_score),
    }
}

fn write_reports(dir: &Path, config: &FitConfig, results: &[ShapeResult]) -> anyhow::Result<()> {
    let normals: Vec<&ShapeResult> = results.iter().filter(|r| r.rmse_unoriented.is_some()).collect();
    let mut per_variant = BTreeMap::new();
    for v in VARIANTS {
        let items: Vec<&ShapeResult> = normals.iter().copied().filter(|r| r.variant == v).collect();
        if !items.is_empty() {
            per_variant.insert(v.to_owned(), summarize(&items));
        }
    }
    // "all" averages the per-variant means, as the paper's Avg column does
    let present: Vec<&Mean> = VARIANTS.iter().filter_map(|v| per_variant.get(*v)).collect();
    let avg = |get: fn(&Mean) -> f64| present.iter().map(|m| get(m)).sum::<f64>() / present.len().max(1) as f64;
    let mut md = String::new();
    md.push_str("# lgsf eval report\n\n");
    md.push_str(&format!("Configuration: `{}`\n\n", serde_json::to_string(config)?));
    if !present.is_empty() {
        md.push_str("| metric |");
        let cols: Vec<&str> = VARIANTS.iter().copied().filter(|v| per_variant.contains_key(*v)).collect();
        for c in &cols {
            md.push_str(&format!(" {c} |"));
        }
        md.push_str(" all |\n|---|");
        md.push_str(&"---|".repeat(cols.len() + 1));
        md.push('\n');
        // (label, value, decimals, whether "all" is the minimum over variants instead of the mean)
        type Row = (&'static str, fn(&Mean) -> f64, usize, bool);
        let rows: [Row; 9] = [
            ("unoriented RMSE (deg)", |m| m.rmse_unoriented, 2, false),
            ("oriented RMSE (deg)", |m| m.rmse_oriented, 2, false),
            ("unoriented PGP(10) %", |m| m.pgp10_unoriented, 1, false),
            ("oriented PGP(10) %", |m| m.pgp10_oriented, 1, false),
            ("within 90 deg % (not inward)", |m| m.within_90, 1, false),
            ("worst cloud within 90 deg %", |m| m.worst_within_90, 1, true),
            ("flipped shapes", |m| m.flipped_shapes as f64, 0, false),
            ("seconds per cloud", |m| m.seconds, 1, false),
            ("training steps per cloud", |m| m.steps, 0, false),
        ];
        for (label, get, decimals, minimum) in rows {
            md.push_str(&format!("| {label} |"));
            for c in &cols {
                md.push_str(&format!(" {:.decimals$} |", get(&per_variant[*c])));
            }
            let all = if minimum { present.iter().map(|m| get(m)).fold(f64::INFINITY, f64::min) } else { avg(get) };
            md.push_str(&format!(" {all:.decimals$} |\n"));
        }
        md.push_str(&format!("\n{} clouds.\n", normals.len()));
    }
    let mesh_items: Vec<&ShapeResult> = normals.iter().copied().filter(|r| r.chamfer_l1.is_some()).collect();
    if !mesh_items.is_empty() {
        let m = summarize(&mesh_items);
        md.push_str(&format!(
            "\nMeshes ({} clouds): Chamfer-L1 {:.5}, normal consistency {:.4}, F-score {:.2}\n",
            mesh_items.len(),
            m.chamfer_l1.unwrap_or(f64::NAN),
            m.normal_consistency.unwrap_or(f64::NAN),
            m.f_score.unwrap_or(f64::NAN)
        ));
    }
    let denoise: Vec<&ShapeResult> = results.iter().filter(|r| r.denoise_chamfer.is_some()).collect();
    let mut denoise_groups = BTreeMap::new();
    for r in &denoise {
        denoise_groups.entry(r.variant.clone()).or_insert_with(Vec::new).push(*r);
    }
    if !denoise.is_empty() {
        md.push_str("\n| denoise set | clouds | CD x1e4 | P2M x1e4 | s per cloud |\n|---|---|---|---|---|\n");
        for (group, items) in &denoise_groups {
            md.push_str(&format!(
                "| {group} | {} | {:.3} | {:.3} | {:.1} |\n",
                items.len(),
                mean_of(items, |r| r.denoise_chamfer).unwrap_or(f64::NAN),
                mean_of(items, |r| r.denoise_p2m).unwrap_or(f64::NAN),
                mean_of(items, |r| Some(r.seconds)).unwrap_or(f64::NAN)
            ));
        }
    }
    std::fs::write(dir.join("report.md"), &md)?;
    let json = serde_json::json!({
        "config": config,
        "per_variant": per_variant,
        "all": if present.is_empty() {
            serde_json::Value::Null
        } else {
            serde_json::json!({
                "rmse_unoriented": avg(|m| m.rmse_unoriented),
                "rmse_oriented": avg(|m| m.rmse_oriented),
                "within_90": avg(|m| m.within_90),
                "seconds": avg(|m| m.seconds),
                "steps": avg(|m| m.steps),
            })
        },
        "shapes": results,
    });
    std::fs::write(dir.join("report.json"), serde_json::to_string_pretty(&json)?)?;
    print!("{md}");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_of_the_benchmark_layout() {
        assert_eq!(variant_of("bunny20k_noise_white_5.00e-02"), ("bunny20k", "med"));
        assert_eq!(variant_of("bunny20k_ddist_minmax_layers"), ("bunny20k", "stripe"));
        assert_eq!(variant_of("bunny20k_ddist_minmax"), ("bunny20k", "gradient"));
        assert_eq!(variant_of("bunny20k"), ("bunny20k", "none"));
        assert_eq!(mesh_name("bunny20k"), "bunny");
        assert_eq!(mesh_name("bunny"), "bunny");
        assert_eq!(mesh_name("20k"), "20k");
        assert!(selected(&["bunny20k".into()], "bunny"));
        assert!(!selected(&["bunny".into()], "buddha"));
    }

    #[test]
    fn bounding_box_diagonal_of_a_box_and_of_nothing() {
        let corners = [[1.0, -2.0, 0.5], [4.0, 2.0, 0.5], [2.0, 0.0, 12.5]];
        assert!((bounding_box_diagonal(&corners) - 13.0).abs() < 1e-12);
        assert_eq!(bounding_box_diagonal(&[]), 0.0);
    }
}
