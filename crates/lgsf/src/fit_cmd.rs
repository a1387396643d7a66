//! `lgsf fit`: one cloud in, normals / denoised cloud / mesh and a summary out.

use crate::config_flags::ConfigFlags;
use anyhow::Context as _;
use indicatif::{ProgressBar, ProgressStyle};
use lgsf_fit::{fit_from, read_field, write_artifacts, CancelToken, Progress, Stage, FIELD_FILE};
use std::path::PathBuf;
use std::sync::Mutex;

/// Arguments of `lgsf fit`.
#[derive(clap::Args)]
pub struct FitArgs {
    /// Input point cloud (.ply, .xyz, .txt, .pts).
    input: PathBuf,
    /// Output directory (created; existing result files are replaced).
    #[arg(short, long)]
    output: PathBuf,
    /// Print no progress.
    #[arg(short, long)]
    quiet: bool,
    /// Start from the field of an earlier fit (its `field.safetensors`, or the output
    /// directory that holds it; the cloud must lie where that fit's cloud lay) or from a
    /// learned initialization (`lgsf meta-train`'s output, used in the cloud's own frame).
    /// The configuration must have the field's architecture.
    #[arg(long, value_name = "FIELD")]
    init_from: Option<PathBuf>,
    #[command(flatten)]
    config: ConfigFlags,
}

/// A progress bar for the fitting steps and a message line for the other stages.
pub struct ProgressDisplay {
    bar: Mutex<Option<(Stage, ProgressBar)>>,
    quiet: bool,
}

impl ProgressDisplay {
    /// A display on stderr (hidden when `quiet`).
    pub fn new(quiet: bool) -> Self {
        Self { bar: Mutex::new(None), quiet }
    }

    /// Shows one report.
    pub fn update(&self, p: &Progress) {
        if self.quiet {
            return;
        }
        let mut slot = self.bar.lock().expect("progress lock");
        if slot.as_ref().is_none_or(|(stage, _)| *stage != p.stage) {
            if let Some((_, old)) = slot.take() {
                old.finish();
            }
            let bar = ProgressBar::new(p.total_steps.max(1));
            let template = "{prefix:>10} [{bar:30}] {pos}/{len} {msg} ({elapsed}, eta {eta})";
            bar.set_style(ProgressStyle::with_template(template).expect("template").progress_chars("=> "));
            bar.set_prefix(format!("{:?}", p.stage).to_lowercase());
            *slot = Some((p.stage, bar));
        }
        let (_, bar) = slot.as_ref().expect("bar set");
        bar.set_length(p.total_steps.max(1));
        bar.set_position(p.step);
        if let Some(loss) = p.loss {
            bar.set_message(format!("loss {loss:.5}"));
        }
    }

    /// Closes the last bar.
    pub fn finish(&self) {
        if let Some((_, bar)) = self.bar.lock().expect("progress lock").take() {
            bar.finish();
        }
    }
}

/// Runs `lgsf fit`.
pub fn run(args: FitArgs) -> anyhow::Result<()> {
    let config = args.config.resolve()?;
    // read and validate before touching the output directory
    let cloud = lgsf_io::read_point_cloud(&args.input)?;
    let init = match &args.init_from {
        Some(path) => {
            let path = if path.is_dir() { path.join(FIELD_FILE) } else { path.clone() };
            // `fit_from` checks its architecture before anything runs
            Some(read_field(&path).with_context(|| format!("reading the initial field {}", path.display()))?)
        }
        None => None,
    };
    let display = ProgressDisplay::new(args.quiet);
    let output = fit_from(&cloud, &config, init.as_ref(), &|p: &Progress| display.update(p), &CancelToken::new());
    display.finish();
    let output = output.with_context(|| format!("fitting {}", args.input.display()))?;
    let written = write_artifacts(&cloud, &output, &args.input.display().to_string(), &args.output).with_context(|| format!("writing {}", args.output.display()))?;
    if !args.quiet {
        for artifact in written {
            eprintln!("wrote {} ({} bytes)", args.output.join(&artifact.name).display(), artifact.bytes);
        }
    }
    Ok(())
}
