//! `lgsf meta-train`: a learned initialization of the field from a corpus of clouds
//! (Reptile, `lgsf_fit::meta_train`), written as a safetensors file and resumable from it.

use crate::config_flags::ConfigFlags;
use anyhow::Context as _;
use lgsf_fit::{learned_init_to_bytes, meta_train, read_field, resume_from, CancelToken, FitError, Init, MetaParams, MetaState, MetaTask};
use std::collections::BTreeMap;
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// Arguments of `lgsf meta-train`.
#[derive(clap::Args)]
pub struct MetaTrainArgs {
    /// Folders of corpus clouds (.ply, .xyz, .txt, .pts, .xyzn, .asc; other files are
    /// skipped), or single clouds; every cloud of them, in name order. Base names must be
    /// unique.
    #[arg(long, required = true, num_args = 1..)]
    corpus: Vec<PathBuf>,
    /// Only the clouds whose base names this file lists (one per line), in its order.
    #[arg(long)]
    list: Option<PathBuf>,
    /// The learned initialization (written every `--checkpoint-every` outer steps and at the end).
    #[arg(short, long)]
    output: PathBuf,
    /// Continue the run that `--output` holds (same corpus, settings and configuration).
    #[arg(long)]
    resume: bool,
    /// Outer steps.
    #[arg(long, default_value_t = MetaParams::default().outer_steps)]
    outer_steps: usize,
    /// Clouds fitted per outer step.
    #[arg(long, default_value_t = MetaParams::default().clouds_per_step)]
    clouds_per_step: usize,
    /// Reptile's first step size (decreasing linearly to 0).
    #[arg(long, default_value_t = MetaParams::default().meta_step)]
    meta_step: f64,
    /// Queries kept per corpus cloud (`--query-pool` is the fits' own).
    #[arg(long, default_value_t = MetaParams::default().query_pool)]
    meta_query_pool: usize,
    /// Inner fits run at a time, one thread each (0: all cores).
    #[arg(long, default_value_t = 0)]
    workers: usize,
    /// Outer steps between checkpoints.
    #[arg(long, default_value_t = 10)]
    checkpoint_every: usize,
    /// Append one JSON line per outer step to this file.
    #[arg(long)]
    log: Option<PathBuf>,
    /// The inner fits' configuration: the preset's network, batch, loss and training with
    /// `--max-iter` steps (the noisy profile applied per cloud, as in a fit), seeded by
    /// `--seed`; the settings of a fit's outputs (tasks, orientation, meshing) do not apply.
    #[command(flatten)]
    config: ConfigFlags,
}

/// The corpus clouds' files, by base name.
fn corpus_files(args: &MetaTrainArgs) -> anyhow::Result<Vec<(String, PathBuf)>> {
    let mut files = Vec::new();
    for path in &args.corpus {
        if path.is_dir() {
            let mut found: Vec<PathBuf> = std::fs::read_dir(path)
                .with_context(|| format!("reading {}", path.display()))?
                .map(|e| e.map(|e| e.path()))
                .collect::<Result<_, _>>()?;
            found.retain(|p| p.extension().and_then(|e| e.to_str()).and_then(lgsf_io::Format::from_extension).is_some());
            found.sort();
            files.extend(found);
        } else {
            files.push(path.clone());
        }
    }
    let mut named: Vec<(String, PathBuf)> = files.into_iter().map(|p| (p.file_stem().map_or(String::new(), |s| s.to_string_lossy().into_owned()), p)).collect();
    // before a list picks among them: a listed name must mean one cloud
    let mut seen = std::collections::HashSet::new();
    if let Some((name, _)) = named.iter().find(|(n, _)| !seen.insert(n.clone())) {
        anyhow::bail!("two corpus clouds are called `{name}`: base names must be unique");
    }
    if let Some(list) = &args.list {
        let wanted = lgsf_io::read_shape_list(list)?;
        let mut picked = Vec::with_capacity(wanted.len());
        for name in wanted {
            let found = named.iter().position(|(n, _)| *n == name).with_context(|| format!("{} lists `{name}`, which no corpus folder holds", list.display()))?;
            picked.push(named.swap_remove(found));
        }
        named = picked;
    }
    anyhow::ensure!(!named.is_empty(), "the corpus holds no clouds");
    Ok(named)
}

/// Runs `lgsf meta-train`.
pub fn run(args: MetaTrainArgs) -> anyhow::Result<()> {
    // one inner fit per thread; the thread count is not part of the run
    // a preset's learned initialization gives way to the sphere; an explicit `--init meta` is refused
    let mut flags = args.config.clone();
    flags.set_default("init", serde_json::json!("sphere"));
    let config = lgsf_fit::FitConfig { threads: 1, ..flags.resolve()? };
    anyhow::ensure!(config.init == Init::Sphere, "meta-train starts from the sphere: --init meta does not apply");
    anyhow::ensure!(
        config.time_budget_s.is_none() && !config.stop_on_convergence,
        "the inner fits run their whole schedule: --time-budget-s and --stop-on-convergence do not apply"
    );
    // the run's seed is the configuration's (`--seed`)
    let params = MetaParams { outer_steps: args.outer_steps, clouds_per_step: args.clouds_per_step, meta_step: args.meta_step, query_pool: args.meta_query_pool, seed: config.seed };
    let files = corpus_files(&args)?;
    params.validate(files.len())?;
    let folder = args.output.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    anyhow::ensure!(folder.is_dir(), "the folder of {} does not exist", args.output.display());
    eprintln!("preparing {} corpus clouds", files.len());
    let tasks: Vec<MetaTask> = files
        .iter()
        .enumerate()
        .map(|(i, (name, path))| {
            let cloud = lgsf_io::read_point_cloud(path)?;
            MetaTask::new(name, &cloud, &config, &params, params.seed ^ i as u64).with_context(|| format!("preparing {}", path.display()))
        })
        .collect::<anyhow::Result<_>>()?;
    let corpus: Vec<String> = tasks.iter().map(MetaTask::record).collect();
    let state = if args.resume && args.output.exists() {
        let field = read_field(&args.output).with_context(|| format!("resuming from {}", args.output.display()))?;
        resume_from(&field, &params, &config, &corpus).map_err(|why| anyhow::anyhow!("cannot resume from {}: {why}", args.output.display()))?
    } else {
        MetaState::initial(&config, params.seed)
    };
    let noisy = tasks.iter().filter(|t| t.is_noisy()).count();
    eprintln!("{} clouds ({noisy} with the noisy profile), outer steps {} to {}", tasks.len(), state.outer_done, params.outer_steps);
    let provenance = BTreeMap::from([
        ("source".to_owned(), "lgsf meta-train".to_owned()),
        ("command".to_owned(), std::env::args_os().map(|a| a.to_string_lossy().into_owned()).collect::<Vec<_>>().join(" ")),
        ("commit".to_owned(), env!("LGSF_COMMIT").to_owned()),
        ("created_by".to_owned(), format!("lgsf {}", env!("CARGO_PKG_VERSION"))),
    ]);
    let save = |state: &MetaState| -> Result<(), FitError> {
        let bytes = learned_init_to_bytes(state, &params, &config, &corpus, &provenance).map_err(|e| FitError::Io(std::io::Error::other(e)))?;
        lgsf_io::write_atomically(&args.output, |w| w.write_all(&bytes)).map_err(|e| FitError::Io(std::io::Error::new(e.kind(), format!("{}: {e}", args.output.display()))))
    };
    let mut log = match &args.log {
        Some(path) => Some(std::fs::OpenOptions::new().create(true).append(true).open(path).with_context(|| format!("opening {}", path.display()))?),
        None => None,
    };
    let workers = if args.workers == 0 { std::thread::available_parallelism().map_or(1, |n| n.get()) } else { args.workers };
    let every = args.checkpoint_every.max(1);
    let started = std::time::Instant::now();
    let state = meta_train(
        &tasks,
        &params,
        state,
        workers,
        &mut |state, report| {
            eprintln!(
                "outer step {}/{}: loss {:.5}, {} diverged, mean move {:.2e}, step size {:.3}, {} ({:.0} s)",
                report.step + 1,
                params.outer_steps,
                report.mean_loss,
                report.diverged,
                report.mean_move,
                report.step_size,
                report.clouds.join(", "),
                started.elapsed().as_secs_f64()
            );
            if let Some(log) = log.as_mut() {
                writeln!(log, "{}", serde_json::to_string(report).map_err(std::io::Error::other)?)?;
            }
            if state.outer_done % every == 0 || state.outer_done == params.outer_steps {
                save(state)?;
            }
            Ok(())
        },
        &CancelToken::new(),
    )?;
    // the last step wrote the file (a run resumed when it was complete writes nothing)
    eprintln!("{}: {} outer steps", args.output.display(), state.outer_done);
    Ok(())
}
