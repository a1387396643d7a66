//! `lgsf bench step`: time one training step of the four reference network sizes.
//! `lgsf bench scale`: seconds and peak memory of every stage of a whole fit (parse, fit
//! stages, write) at growing cloud sizes, to show how each grows with the points.

use std::time::Instant;

use crate::config_flags::ConfigFlags;
use lgsf_fit::bench::{synthetic_scan, time_step};
use lgsf_fit::{CancelToken, Progress, Stage};

/// Arguments of `lgsf bench`.
#[derive(clap::Args)]
pub struct BenchArgs {
    #[command(subcommand)]
    what: BenchWhat,
}

#[derive(clap::Subcommand)]
enum BenchWhat {
    /// One training step (5,000 queries + 2,500 raw points, as ../shared/bench/torch_step.py).
    Step {
        /// Threads.
        #[arg(long, default_value_t = 2)]
        threads: usize,
        /// Timed steps per size (after 2 warm-up steps); the median is reported.
        #[arg(long, default_value_t = 5)]
        steps: usize,
        /// Queries per step.
        #[arg(long, default_value_t = 5_000)]
        queries: usize,
        /// Raw points per step.
        #[arg(long, default_value_t = 2_500)]
        points: usize,
        /// Also print the table as JSON lines.
        #[arg(long)]
        json: bool,
    },
    /// A whole fit of a synthetic scan (a noisy torus with an intensity per point) at each
    /// size: seconds and peak resident memory of parsing its binary PLY, every fit stage
    /// and writing the results. The fit configuration flags apply (default: the `fast`
    /// preset at 300 steps, tasks normals, denoise and mesh).
    Scale {
        /// Cloud sizes, comma-separated.
        #[arg(long, value_delimiter = ',', default_value = "100000,1000000")]
        points: Vec<usize>,
        /// Folder for the input PLY and the results (a temporary folder by default).
        #[arg(long)]
        work_dir: Option<std::path::PathBuf>,
        #[command(flatten)]
        config: ConfigFlags,
    },
}

/// Runs `lgsf bench`.
pub fn run(args: BenchArgs) -> anyhow::Result<()> {
    match args.what {
        BenchWhat::Step { threads, steps, queries, points, json } => step(threads, steps, queries, points, json),
        BenchWhat::Scale { points, work_dir, mut config } => {
            config.set_default("preset", "fast".into());
            config.set_default("max_iter", 300.into());
            config.set_default("tasks", serde_json::json!(["normals", "denoise", "mesh"]));
            scale(&points, work_dir, &config)
        }
    }
}

fn step(threads: usize, steps: usize, queries: usize, points: usize, json: bool) -> anyhow::Result<()> {
    anyhow::ensure!(steps >= 1, "--steps must be at least 1");
    println!("one LGSF training step, {queries} queries + {points} raw points, {threads} threads, median of {steps}");
    println!("| network | params | median ms | min ms | GFLOP/step | GFLOP/s |");
    println!("|---|---|---|---|---|---|");
    for (hidden, width) in [(8, 256), (8, 128), (4, 256), (4, 128)] {
        let t = time_step(hidden, width, queries, points, steps, threads);
        println!("| {hidden}x{width} | {} | {:.1} | {:.1} | {:.2} | {:.1} |", t.params, t.median_ms, t.min_ms, t.gflop, t.gflop / t.median_ms * 1e3);
        if json {
            println!("{}", serde_json::to_string(&t)?);
        }
    }
    Ok(())
}

/// The stages `lgsf bench scale` reports, in order.
const SCALE_STAGES: [&str; 7] = ["parse", "sampling", "fitting", "inference", "denoising", "meshing", "write"];

fn scale(sizes: &[usize], work_dir: Option<std::path::PathBuf>, flags: &ConfigFlags) -> anyhow::Result<()> {
    let config = flags.resolve()?;
    let temp = tempfile::tempdir()?;
    let dir = work_dir.unwrap_or_else(|| temp.path().to_owned());
    std::fs::create_dir_all(&dir)?;
    println!("a whole fit of a synthetic scan, {} steps, tasks {:?}, {} threads; seconds (peak resident MiB) per stage", config.max_iter, config.tasks, config.thread_count());
    println!("| points | {} | total s | peak MiB |", SCALE_STAGES.join(" | "));
    println!("|---|{}---|---|", "---|".repeat(SCALE_STAGES.len()));
    for &n in sizes {
        let input = dir.join(format!("scan-{n}.ply"));
        lgsf_io::write_atomically(&input, |w| lgsf_io::write_point_cloud_ply(w, &synthetic_scan(n, 1), lgsf_io::PlyEncoding::BinaryLittleEndian))?;
        let mut meter = StageMeter::new();
        let cloud = lgsf_io::read_point_cloud(&input)?;
        meter.enter("sampling");
        let output = {
            let meter = std::sync::Mutex::new(&mut meter);
            let progress = |p: &Progress| meter.lock().expect("meter").enter(stage_name(p.stage));
            lgsf_fit::fit(&cloud, &config, &progress, &CancelToken::new())?
        };
        meter.enter("write");
        lgsf_fit::write_artifacts(&cloud, &output, "bench", &dir.join(format!("out-{n}")))?;
        meter.enter("");
        let cells: Vec<String> = SCALE_STAGES.iter().map(|s| meter.cell(s)).collect();
        println!("| {n} | {} | {:.1} | {:.0} |", cells.join(" | "), meter.total_seconds(), meter.peak_mib());
        std::fs::remove_file(&input)?;
    }
    Ok(())
}

fn stage_name(stage: Stage) -> &'static str {
    match stage {
        Stage::Sampling => "sampling",
        Stage::Fitting => "fitting",
        Stage::Inference => "inference",
        Stage::Denoising => "denoising",
        Stage::Meshing => "meshing",
    }
}

/// Wall time and peak resident memory per stage: on every change of stage the time since
/// the last change and the peak since then (Linux `VmHWM`, reset through `clear_refs`) go
/// to the stage that ended. A stage entered twice (inference during denoising) adds up.
struct StageMeter {
    current: &'static str,
    since: Instant,
    seconds: std::collections::BTreeMap<&'static str, f64>,
    peak_kib: std::collections::BTreeMap<&'static str, u64>,
}

impl StageMeter {
    fn new() -> Self {
        reset_peak();
        Self { current: "parse", since: Instant::now(), seconds: Default::default(), peak_kib: Default::default() }
    }

    fn enter(&mut self, stage: &'static str) {
        if stage == self.current {
            return;
        }
        *self.seconds.entry(self.current).or_default() += self.since.elapsed().as_secs_f64();
        let peak = self.peak_kib.entry(self.current).or_default();
        *peak = (*peak).max(peak_resident_kib());
        reset_peak();
        self.current = stage;
        self.since = Instant::now();
    }

    fn cell(&self, stage: &str) -> String {
        match (self.seconds.get(stage), self.peak_kib.get(stage)) {
            (Some(s), Some(kib)) => format!("{s:.1} ({:.0})", *kib as f64 / 1024.0),
            _ => "-".to_owned(),
        }
    }

    fn total_seconds(&self) -> f64 {
        self.seconds.values().sum()
    }

    fn peak_mib(&self) -> f64 {
        self.peak_kib.values().copied().max().unwrap_or(0) as f64 / 1024.0
    }
}

/// The process's peak resident set since the last [`reset_peak`], in KiB (0 where
/// `/proc/self/status` has no `VmHWM`).
fn peak_resident_kib() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|status| status.lines().find_map(|l| l.strip_prefix("VmHWM:").map(|v| v.trim().trim_end_matches("kB").trim().parse().ok())).flatten())
        .unwrap_or(0)
}

/// Starts a new peak-resident-memory window (Linux: writing 5 to `/proc/self/clear_refs`).
fn reset_peak() {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}
