//! lgsf-fit owns the method of the paper: the per-cloud MLP signed-distance field, its
//! hand-derived forward / spatial-gradient / reverse passes, the four loss terms, the Adam
//! training loop, normal aggregation (Eq. 12), denoising and mesh extraction.
//!
//! Threading: a fit runs on the calling thread and uses a private rayon pool of
//! `FitConfig::threads` threads for matrix products and per-point work; nothing is global,
//! so several fits can run side by side. Progress is reported through a callback and
//! cancellation is a shared flag checked every training step.

mod config;
mod convergence;
mod linalg;
mod meta;
pub mod bench;
mod inference;
mod local_directions;
pub mod losses;
pub mod network;
mod orientation;
mod pipeline;
mod progress;
pub mod train;
#[cfg(test)]
mod reference_tests;
mod stored_field;

pub use config::{ConfigError, FitConfig, Init, Preset, SignEvidence, Task, WeakRefit};
pub use convergence::{ProbeChange, StopReason};
pub use meta::{learned_init_to_bytes, meta_train, resume_from, shipped_init, MetaParams, MetaState, MetaStepReport, MetaTask};
pub use stored_field::{field_from_bytes, field_to_bytes, read_field, FieldError, StoredField, FIELD_FILE, FIELD_FORMAT, FIELD_VERSION, LEARNED_INIT_KIND};
pub use progress::{CancelToken, Progress, ProgressFn, Stage};

use lgsf_io::{PointCloud, TriangleMesh};
use serde::Serialize;

/// Why a fit did not produce output.
#[derive(Debug, thiserror::Error)]
pub enum FitError {
    /// The cloud cannot be fitted (too few points, degenerate); the message says why.
    #[error("invalid input: {0}")]
    InvalidInput(String),
    /// The configuration is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The cancel token was set.
    #[error("fit canceled")]
    Canceled,
    /// Writing artifacts failed.
    #[error("writing results: {0}")]
    Io(#[from] std::io::Error),
    /// The field to start from cannot be used for this fit (the message includes why, so the
    /// error is not also given as a source and printed twice).
    #[error("the initial field: {0}")]
    Init(FieldError),
}

impl From<FieldError> for FitError {
    fn from(e: FieldError) -> Self {
        Self::Init(e)
    }
}

/// Everything a fit produced, in the input's coordinates and order.
#[derive(Debug, Clone)]
pub struct FitOutput {
    /// Outward unit normals, one per input point.
    pub normals: Vec<[f32; 3]>,
    /// Confidence in the sign of each normal, in [0, 1] (0.5: no evidence either way; see
    /// `FitConfig::orient_by_visibility`), one per input point.
    pub confidence: Vec<f32>,
    /// Which input points were outliers, left out of the fit (`FitConfig::outlier_removal`),
    /// one per input point.
    pub outliers: Vec<bool>,
    /// The input cloud without its outliers, projected onto the fitted surface, with normals
    /// (task `denoise`).
    pub denoised: Option<PointCloud>,
    /// The zero level set (task `mesh`).
    pub mesh: Option<TriangleMesh>,
    /// The fitted field (of the first round, the one normals and mesh come from), written as
    /// `field.safetensors` for later fits to start from.
    pub field: StoredField,
    /// Sizes, configuration, timings and final losses.
    pub summary: FitSummary,
}

/// A short machine-readable record of a fit (written as `summary.json`).
#[derive(Debug, Clone, Serialize)]
pub struct FitSummary {
    /// Input points.
    pub input_points: usize,
    /// Input points left out of the fit as outliers (`FitConfig::outlier_removal`).
    pub outlier_points: usize,
    /// Points used for fitting (after subsampling).
    pub fit_points: usize,
    /// Size of the query set Q.
    pub query_points: usize,
    /// The input's noise ratio (`lgsf_geom::cloud_noise_ratio` of the normalized points the field
    /// is fitted to: all of them, or the `max_fit_points` subsample).
    pub noise_ratio: f64,
    /// Whether the noisy profile was applied (`FitConfig::noise_adaptive`).
    pub noisy_profile: bool,
    /// What gave the normals' signs: the field with the visibility check, a `viewpoint`, or
    /// the sensor positions the file holds.
    pub orientation_source: OrientationSource,
    /// Whether the visibility check turned the whole cloud outward (`FitConfig::orient_globally`).
    pub orientation_inverted: bool,
    /// Normals whose sign the visibility check flipped in the end (`FitConfig::orient_globally`,
    /// `FitConfig::orient_by_visibility`).
    pub orientation_flipped: usize,
    /// Mean of the per-point confidence in the normals' signs (`normals.ply`'s `confidence`).
    pub mean_confidence: f64,
    /// Normals whose direction came from a local plane fit instead of the field
    /// (`FitConfig::local_fit`); the other `input_points - local_fit_points` are the field's.
    /// Counted before the jets: with `jet_directions`, a jet's direction replaces a plane's.
    pub local_fit_points: usize,
    /// Normals whose final direction is their adaptive jet's (`FitConfig::jet_directions`), or
    /// with `FitConfig::jet_blend` more than half their jet's; the rest keep the field's
    /// (or a local plane's).
    pub jet_points: usize,
    /// Normals that took more than half of the direction of their local plane, the blend's
    /// third candidate (`FitConfig::jet_blend_plane_neighbours`).
    pub blend_plane_points: usize,
    /// Normals turned at the end because they pointed into a layer just in front of them that
    /// faces their way (`FitConfig::orient_stacked_layers`); not in `orientation_flipped`.
    pub stacked_layer_turns: usize,
    /// Normals turned then because the parity of the cloud's layers in front of them, seen
    /// from many directions, said they faced the wrong way (`FitConfig::orient_by_parity`);
    /// not in `orientation_flipped`.
    pub parity_turns: usize,
    /// Normals turned then because nearly all of their nearest points, about their tangent
    /// plane and trusted by the views, faced the other way (`FitConfig::orient_lone_points`);
    /// not in `orientation_flipped`.
    pub lone_point_turns: usize,
    /// Normals turned then where the field is weak (its gradient far below a signed
    /// distance's) because their layer, grown out from where it is strong, faces the other
    /// way (`FitConfig::orient_weak_field`); not in `orientation_flipped`.
    pub weak_field_turns: usize,
    /// Normals turned last because they faced the zero set of a field that merged a wall's
    /// two sides into one sheet (`FitConfig::orient_zero_set_sides`); not in
    /// `orientation_flipped`.
    pub zero_set_side_turns: usize,
    /// Share of the points (outliers left out) where the first field's |grad f| is below
    /// `FitConfig::weak_refit_floor`.
    pub weak_share: f64,
    /// Whether that share called for refits (`FitConfig::weak_refit_share`).
    pub weak_refit: bool,
    /// Whether a refit's field was kept and gave the outputs: its oriented normals'
    /// `winding_ambiguity` came out below every other field's.
    pub weak_refit_kept: bool,
    /// Which refit gave the outputs (`FitConfig::weak_refits`); `None` when the first field did.
    pub kept_refit: Option<WeakRefit>,
    /// Every field fitted, the first then each refit in order, with what chose among them.
    pub fields_fitted: Vec<FieldFitted>,
    /// Which of `fields_fitted` gave the outputs (0: the first field).
    pub kept_field: usize,
    /// How far the oriented cloud's winding number falls from a clear inside or outside, at
    /// probes away from the points (mean distance from the nearer of 0 and 1): near 0 where
    /// the signs agree with one closed surface, higher where regions face the wrong way; above
    /// 0 for an open surface even when right (`lgsf_geom::winding_ambiguity`). `None` when no
    /// probe lies clear of the points.
    pub winding_ambiguity: Option<f64>,
    /// Training steps run, all rounds together (the field, its refits, every denoising refit).
    pub steps_run: usize,
    /// Why the training of the field the outputs came from ended.
    pub stop_reason: StopReason,
    /// Each round of training: the field, its refits (`weak_refit`), then every denoising refit.
    pub rounds: Vec<TrainingRound>,
    /// The configuration used (after the noisy profile, if applied; with the changes of
    /// the kept refit when `weak_refit_kept`).
    pub config: FitConfig,
    /// Seconds per stage, in order.
    pub stage_seconds: Vec<(Stage, f64)>,
    /// Loss terms averaged over the last steps of the final round.
    pub final_loss: LossTerms,
}

/// One field a fit made of a cloud (`FitSummary::fields_fitted`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FieldFitted {
    /// The refit that made it; `None` for the first field.
    pub refit: Option<WeakRefit>,
    /// Whether the refit started from the first field (`FitConfig::weak_refit_warm_steps`)
    /// rather than from the first fit's start.
    pub from_first_field: bool,
    /// Share of the points where its |grad f| is below `FitConfig::weak_refit_floor`.
    pub weak_share: f64,
    /// `winding_ambiguity` of its oriented normals.
    pub winding_ambiguity: Option<f64>,
}

/// What gave a fit's normals their signs (`summary.json`'s `orientation_source`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum OrientationSource {
    /// The field's sign, checked against the cloud's visibility.
    Field,
    /// `FitConfig::viewpoint`: every normal faces it.
    Viewpoint,
    /// The sensor positions of the file (`FitConfig::orient_to_sensors`): every normal
    /// faces the sensor that recorded its point.
    Sensors,
}

/// One round of training: the steps it ran, its cap, why it ended and its convergence checks.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrainingRound {
    /// Steps run.
    pub steps_run: usize,
    /// The cap (`max_iter`, after the noisy profile).
    pub max_iter: usize,
    /// Why it ended.
    pub stop_reason: StopReason,
    /// The convergence checks (`FitConfig::stop_on_convergence`), in order.
    pub probe_changes: Vec<ProbeChange>,
}

/// The loss terms of one step (or their average over several).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct LossTerms {
    /// L_sd.
    pub sd: f64,
    /// L_v (multi-scale).
    pub v: f64,
    /// L_d (before lambda1).
    pub d: f64,
    /// L_n (before lambda2).
    pub n: f64,
    /// Mean |f(p)| over the batch's raw points: NeuralGF's point-distance term on them
    /// (||p' - p|| = |f(p)|), before its weight `raw_distance_weight`.
    pub raw_distance: f64,
    /// Mean (|grad f| - 1)^2 over the batch's queries and raw points, the eikonal term, before
    /// its weight `eikonal_weight`.
    pub eikonal: f64,
    /// L = L_sd + L_v + lambda1 L_d + lambda2 L_n (+ the weighted raw-point distance and
    /// eikonal term).
    pub total: f64,
}

/// Fits the field to `cloud` and produces what `config.tasks` asks for.
pub fn fit(
    cloud: &PointCloud,
    config: &FitConfig,
    progress: ProgressFn<'_>,
    cancel: &CancelToken,
) -> Result<FitOutput, FitError> {
    fit_from(cloud, config, None, progress, cancel)
}

/// [`fit`], with every round of training starting from `init` (of the configuration's
/// architecture) instead of the initial sphere. A field of an earlier fit runs its own
/// schedule ([`FitConfig::warm_started`]) in the field's frame, so the cloud must lie where
/// the field's cloud lay ([`StoredField::frame_for`]); a learned initialization
/// ([`StoredField::is_learned_init`]) runs the configured schedule in the cloud's own frame.
pub fn fit_from(
    cloud: &PointCloud,
    config: &FitConfig,
    init: Option<&StoredField>,
    progress: ProgressFn<'_>,
    cancel: &CancelToken,
) -> Result<FitOutput, FitError> {
    config.validate()?;
    if let Some(init) = init {
        init.check_architecture(config)?;
    }
    lgsf_io::validate_cloud(cloud, "input").map_err(|e| FitError::InvalidInput(e.to_string()))?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(config.thread_count())
        .thread_name(|i| format!("lgsf-fit-{i}"))
        .build()
        .map_err(|e| FitError::Io(std::io::Error::other(e)))?;
    pool.install(|| pipeline::run(cloud, config, init, progress, cancel))
}

/// Name of the `normals.ply` vertex property that holds [`FitOutput::confidence`] (an input
/// property of that name is replaced).
pub const CONFIDENCE_PROPERTY: &str = "confidence";

/// Name of the `normals.ply` vertex property (`uchar`, 1 for an outlier) that holds
/// [`FitOutput::outliers`] when `FitConfig::outlier_removal` is on (an input property of
/// that name is replaced).
pub const OUTLIER_PROPERTY: &str = "outlier";

/// One file a fit wrote into its output directory.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Artifact {
    /// File name inside the directory (`normals.ply`, `denoised.ply`, `mesh.ply`, `mesh.obj`, `summary.json`).
    pub name: String,
    /// Size in bytes.
    pub bytes: u64,
}

/// Writes the results of a fit into `dir` (created if missing): `normals.ply` (the input
/// cloud with its other properties, the fitted normals, their `confidence` and, with
/// outlier removal, `outlier`),
/// `denoised.ply`, `mesh.ply` (+ `mesh.obj` when `config.mesh_obj`) for the requested tasks,
/// `field.safetensors` (the fitted field; its metadata names `source`, e.g. the input file or
/// the job, this build and the steps run) and `summary.json`.
/// Each file is written to a temporary name, fsynced and renamed into place.
pub fn write_artifacts(
    input: &PointCloud,
    output: &FitOutput,
    source: &str,
    dir: &std::path::Path,
) -> std::io::Result<Vec<Artifact>> {
    std::fs::create_dir_all(dir)?;
    let mut written = Vec::new();
    let mut write = |name: &str, body: &dyn Fn(&mut std::io::BufWriter<std::fs::File>) -> std::io::Result<()>| -> std::io::Result<()> {
        let path = dir.join(name);
        lgsf_io::write_atomically(&path, |w| body(w))?;
        written.push(Artifact { name: name.to_owned(), bytes: std::fs::metadata(&path)?.len() });
        Ok(())
    };
    let config = &output.summary.config;
    if config.wants(Task::Normals) {
        let mut with_normals = input.clone();
        with_normals.normals = Some(output.normals.clone());
        with_normals.extra.retain(|p| p.name != CONFIDENCE_PROPERTY && !(config.outlier_removal && p.name == OUTLIER_PROPERTY));
        with_normals.extra.push(lgsf_io::VertexProperty {
            name: CONFIDENCE_PROPERTY.to_owned(),
            values: lgsf_io::PropertyValues::F32(output.confidence.clone()),
        });
        if config.outlier_removal {
            with_normals.extra.push(lgsf_io::VertexProperty {
                name: OUTLIER_PROPERTY.to_owned(),
                values: lgsf_io::PropertyValues::U8(output.outliers.iter().map(|&o| u8::from(o)).collect()),
            });
        }
        write("normals.ply", &|w| lgsf_io::write_point_cloud_ply(w, &with_normals, lgsf_io::PlyEncoding::BinaryLittleEndian))?;
    }
    if let Some(denoised) = &output.denoised {
        write("denoised.ply", &|w| lgsf_io::write_point_cloud_ply(w, denoised, lgsf_io::PlyEncoding::BinaryLittleEndian))?;
    }
    if let Some(mesh) = &output.mesh {
        write("mesh.ply", &|w| lgsf_io::write_mesh_ply(w, mesh))?;
        if config.mesh_obj {
            write("mesh.obj", &|w| lgsf_io::write_mesh_obj(w, mesh))?;
        }
    }
    let provenance = std::collections::BTreeMap::from([
        ("source".to_owned(), source.to_owned()),
        ("created_by".to_owned(), format!("lgsf {}", env!("CARGO_PKG_VERSION"))),
        ("steps_run".to_owned(), output.summary.rounds.first().map_or(0, |r| r.steps_run).to_string()),
        ("input_points".to_owned(), output.summary.input_points.to_string()),
    ]);
    let field = field_to_bytes(&output.field.net, &output.field.normalization, &provenance).map_err(std::io::Error::other)?;
    write(FIELD_FILE, &|w| std::io::Write::write_all(w, &field))?;
    write("summary.json", &|w| {
        serde_json::to_writer_pretty(&mut *w, &output.summary)?;
        std::io::Write::write_all(w, b"\n")
    })?;
    Ok(written)
}
