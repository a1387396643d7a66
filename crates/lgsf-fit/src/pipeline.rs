//! One fit from input cloud to outputs: normalization, query sampling, training, normal
//! inference, denoising rounds and mesh extraction, with stage timings and progress.

use crate::convergence::{ConvergenceParams, ConvergenceWatch, StopReason, TrainingPlan};
use crate::inference::{aggregate_normals, project_points, sample_field, Aggregation, FieldSample, EVAL_CHUNK};
use crate::local_directions::{blend_jets, take_jets, take_resolved_planes, BlendCounts, BlendParams, LocalFitParams};
use crate::network::{Mlp, Workspace};
use crate::orientation::{check_orientation, face_viewpoints, turn_by_parity, turn_lone_signs, turn_stacked_layers, turn_to_zero_set_sides, turn_weak_field_signs, FieldCrossings, Neighbourhoods, OrientationCheck, OrientationParams, PointContext, ZeroSetSideParams};
use crate::train::{Schedule, Trainer, TrainingSet};
use crate::{CancelToken, FitConfig, Init, FieldFitted, FitError, FitOutput, FitSummary, LossTerms, OrientationSource, Progress, ProgressFn, SignEvidence, Stage, StoredField, Task, TrainingRound, WeakRefit};
use lgsf_geom::{bounding_box, build_query_set, extract_isosurface, adaptive_jets, find_outliers, local_planes, cloud_noise_ratio, noise_neighbours, winding_ambiguity, GridSpec, Normalization, OutlierRule, PointIndex, QuerySampling, WindingParams};
use lgsf_io::{PointCloud, TriangleMesh};
use rand::seq::index::sample;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

/// A field fitted to one (normalized) cloud, with what inference needs.
struct FittedField {
    net: Mlp,
    /// The points the field was fitted to.
    points: Vec<[f32; 3]>,
    /// One noisy copy of them (the first copy of Q).
    queries: Vec<[f32; 3]>,
    /// Size of the whole query set Q.
    query_set_size: usize,
    /// Loss terms averaged over the last steps.
    final_loss: LossTerms,
    /// How the training went.
    round: TrainingRound,
}

/// A fitted field with its configuration, what inference took from it at the points, their
/// oriented normals, and how well those normals' signs agree with one closed surface.
struct Candidate {
    config: FitConfig,
    field: FittedField,
    own: FieldSample,
    inward: Vec<[f32; 3]>,
    oriented: Oriented,
    /// `lgsf_geom::winding_ambiguity` of the oriented normals.
    winding_ambiguity: Option<f64>,
}

impl Candidate {
    /// Infers and orients the normals of `field` (fitted with `config`) at the normalized
    /// points `unit`, and scores their signs.
    fn of(field: FittedField, config: &FitConfig, unit: &[[f32; 3]], viewpoints: Option<&[[f32; 3]]>) -> Self {
        let (own, inward) = infer(&field, unit, config);
        let oriented = oriented_outward(unit, &inward, &own, viewpoints, config);
        // the same probes for every field of the cloud, drawn apart from the fit's own draws
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed ^ WINDING_SEED);
        let winding_ambiguity = winding_ambiguity(unit, &oriented.normals, &WindingParams::default(), &mut rng);
        Self { config: config.clone(), field, own, inward, oriented, winding_ambiguity }
    }
}

/// Stage timer that also reports stage boundaries.
struct Stages<'a> {
    progress: ProgressFn<'a>,
    seconds: Vec<(Stage, f64)>,
    /// Why the latest round of training ended, carried by every report after it.
    stop: Option<StopReason>,
}

impl Stages<'_> {
    fn run<T>(&mut self, stage: Stage, work: impl FnOnce(&mut Self) -> Result<T, FitError>) -> Result<T, FitError> {
        let start = Instant::now();
        let out = work(self)?;
        let secs = start.elapsed().as_secs_f64();
        match self.seconds.iter_mut().find(|(s, _)| *s == stage) {
            Some((_, total)) => *total += secs,
            None => self.seconds.push((stage, secs)),
        }
        Ok(out)
    }

    /// Seconds spent in `stage` so far.
    fn spent(&self, stage: Stage) -> f64 {
        self.seconds.iter().find(|(s, _)| *s == stage).map_or(0.0, |(_, secs)| *secs)
    }

    fn report(&self, stage: Stage, step: u64, total_steps: u64, loss: Option<f64>) {
        (self.progress)(&Progress { stage, step, total_steps, loss, stop_reason: self.stop });
    }
}

fn check(cancel: &CancelToken) -> Result<(), FitError> {
    if cancel.is_canceled() {
        Err(FitError::Canceled)
    } else {
        Ok(())
    }
}

/// Runs a whole fit on the current rayon pool.
pub(crate) fn run(cloud: &PointCloud, config: &FitConfig, init: Option<&StoredField>, progress: ProgressFn<'_>, cancel: &CancelToken) -> Result<FitOutput, FitError> {
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let mut stages = Stages { progress, seconds: Vec::new(), stop: None };
    let all = cloud;
    let outliers = stages.run(Stage::Sampling, |_| Ok(outliers_of(all, config)))?;
    let cloud = &all.select(&outliers.iter().map(|&o| !o).collect::<Vec<_>>());
    let own = Normalization::from_points(&cloud.positions);
    let init = init.or_else(|| (config.init == Init::Meta).then(crate::meta::shipped_init));
    let (norm, warm) = match init {
        Some(field) if !field.is_learned_init() => (field.frame_for(&own)?, true),
        _ => (own, false),
    };
    let init = init.map(|f| &f.net);
    let unit = norm.apply_all(&cloud.positions);
    let (orientation_source, viewpoints) = match viewpoints_of(all, config) {
        Some((source, all_views)) => (source, Some(all_views.iter().map(|&v| norm.to_unit(v)).collect::<Vec<_>>())),
        None => (OrientationSource::Field, None),
    };
    let split = |of_all: &[[f32; 3]], want_outliers: bool| -> Vec<[f32; 3]> {
        of_all.iter().zip(&outliers).filter(|(_, &o)| o == want_outliers).map(|(v, _)| *v).collect()
    };
    let inlier_views = viewpoints.as_ref().map(|v| split(v, false));
    // each refit (`weak_refits`) starts again from here, so that it is the fit it would have
    // been with its changes from the start (or from the first field, with its changes)
    let fresh_rng = rng.clone();
    let input = FitInput::new(&unit, config, &mut stages, &mut rng)?;
    // measured on the points the field is fitted to, so at the spacing the fit sees
    let noise_ratio = cloud_noise_ratio(&input.points, &input.index);
    let config = &config.adapted_to_noise(noise_ratio);
    let config = &if warm { config.warm_started() } else { config.clone() };
    let training_rounds = 1 + if config.wants(Task::Denoise) { config.denoise_rounds } else { 0 };
    let field = fit_field(input, config, init, training_rounds, &mut stages, cancel, &mut rng)?;
    let mut training = vec![field.round.clone()];
    let first = stages.run(Stage::Inference, |st| {
        st.report(Stage::Inference, 0, 1, None);
        Ok(Candidate::of(field, config, &unit, inlier_views.as_deref()))
    })?;
    let weak_share = share_below(&first.own.gradient_norm, config.weak_refit_floor);
    let mut fields_fitted = vec![FieldFitted { refit: None, from_first_field: false, weak_share, winding_ambiguity: first.winding_ambiguity }];
    // refits from the first field (`weak_refit_warm_steps`) first, where asked for; from the
    // start where none of them came out less ambiguous than the first field
    let first_net = config.weak_refit_warm_steps.map(|_| first.field.net.clone());
    let passes = if first_net.is_some() { &[true, false][..] } else { &[false][..] };
    let (mut chosen, mut kept_field) = (first, 0);
    for &from_first_field in passes {
        if kept_field > 0 {
            break;
        }
        let pass_begins = fields_fitted.len();
        for &refit in &config.weak_refits {
            // a field with the eikonal term does not say whether the field held (`weak_refits`)
            let mut this_pass = std::iter::once(&fields_fitted[0]).chain(&fields_fitted[pass_begins..]);
            if this_pass.any(|f| !f.refit.is_some_and(WeakRefit::has_term) && !config.refits_after(f.weak_share)) {
                break;
            }
            let refit_config = config.weak_refit(refit, from_first_field);
            rng = fresh_rng.clone();
            let input = FitInput::new(&unit, &refit_config, &mut stages, &mut rng)?;
            let start = if from_first_field { first_net.as_ref() } else { init };
            let field = fit_field(input, &refit_config, start, training_rounds, &mut stages, cancel, &mut rng)?;
            training.push(field.round.clone());
            let candidate = stages.run(Stage::Inference, |_| Ok(Candidate::of(field, &refit_config, &unit, inlier_views.as_deref())))?;
            let refit_weak_share = share_below(&candidate.own.gradient_norm, config.weak_refit_floor);
            fields_fitted.push(FieldFitted { refit: Some(refit), from_first_field, weak_share: refit_weak_share, winding_ambiguity: candidate.winding_ambiguity });
            // a refit can leave a field's signs worse (BENCHMARKS.md, "Which of the two fields
            // to keep"): it is kept where its signs agree better with one closed surface
            if keeps_second(chosen.winding_ambiguity, candidate.winding_ambiguity) {
                (chosen, kept_field) = (candidate, fields_fitted.len() - 1);
            }
        }
    }
    let kept_refit = fields_fitted[kept_field].refit;
    stages.report(Stage::Inference, 1, 1, None);
    let Candidate { config, field, own, inward, oriented, winding_ambiguity } = chosen;
    let config = &config;
    let weak_refit = fields_fitted.len() > 1;
    let query_points = field.query_set_size;
    let fit_points = field.points.len();
    let final_loss = field.final_loss;
    let stop_reason = field.round.stop_reason;

    let Oriented { normals: inlier_normals, check: orientation, local_fit_points, blended, stacked_layer_turns, parity_turns, lone_point_turns, weak_field_turns, zero_set_side_turns } = oriented;
    // Outliers take the field's normal at their place, turned as the cloud was (or to face
    // their viewpoint), and no evidence for its sign.
    let (normals, confidence) = stages.run(Stage::Inference, |_| {
        let away: Vec<[f32; 3]> = all.positions.iter().zip(&outliers).filter(|(_, &o)| o).map(|(p, _)| norm.to_unit(*p)).collect();
        let sign = if orientation.inverted { 1.0 } else { -1.0 };
        let mut away_normals: Vec<[f32; 3]> = if away.is_empty() { Vec::new() } else { infer(&field, &away, config).1.into_iter().map(|n| n.map(|v| sign * v)).collect() };
        if let Some(views) = &viewpoints {
            face_viewpoints(&away, &mut away_normals, &split(views, true));
        }
        let mut away_normals = away_normals.into_iter();
        let mut inlier_normals = inlier_normals.iter().copied();
        let mut inlier_confidence = orientation.confidence.iter().copied();
        Ok(outliers
            .iter()
            .map(|&o| if o { (away_normals.next().expect("one per outlier"), 0.5) } else { (inlier_normals.next().expect("one per inlier"), inlier_confidence.next().expect("one per inlier")) })
            .unzip::<_, _, Vec<[f32; 3]>, Vec<f32>>())
    })?;
    check(cancel)?;

    let denoised = if config.wants(Task::Denoise) {
        let rounds = config.denoise_rounds as u64 + 1;
        let mut points = project_points(&unit, &own.f, &inward);
        let mut current_normals = inlier_normals.clone();
        stages.report(Stage::Denoising, 1, rounds, None);
        for round in 1..rounds {
            let input = FitInput::new(&points, config, &mut stages, &mut rng)?;
            let refit = fit_field(input, config, init, training_rounds - round as usize, &mut stages, cancel, &mut rng)?;
            training.push(refit.round.clone());
            let (sample, n_in) = stages.run(Stage::Inference, |_| Ok(infer(&refit, &points, config)))?;
            points = project_points(&points, &sample.f, &n_in);
            current_normals = stages.run(Stage::Inference, |_| Ok(oriented_outward(&points, &n_in, &sample, inlier_views.as_deref(), config).normals))?;
            stages.report(Stage::Denoising, round + 1, rounds, None);
        }
        let mut out = cloud.clone();
        out.positions = points.iter().map(|&p| norm.from_unit(p)).collect();
        out.normals = Some(current_normals);
        Some(out)
    } else {
        None
    };
    check(cancel)?;

    let mesh = if config.wants(Task::Mesh) {
        Some(stages.run(Stage::Meshing, |st| {
            st.report(Stage::Meshing, 0, 1, None);
            let mesh = extract_mesh(&field.net, &cloud.positions, &norm, config);
            st.report(Stage::Meshing, 1, 1, None);
            Ok(mesh)
        })?)
    } else {
        None
    };

    let mean_confidence = confidence.iter().map(|&c| f64::from(c)).sum::<f64>() / confidence.len().max(1) as f64;
    let field = StoredField { net: field.net, normalization: norm, provenance: Default::default() };
    Ok(FitOutput {
        field,
        normals,
        confidence,
        outliers: outliers.clone(),
        denoised,
        mesh,
        summary: FitSummary {
            input_points: all.len(),
            outlier_points: outliers.iter().filter(|&&o| o).count(),
            fit_points,
            query_points,
            noise_ratio,
            noisy_profile: config.is_noisy(noise_ratio),
            orientation_source,
            orientation_inverted: orientation.inverted,
            orientation_flipped: orientation.flipped,
            local_fit_points,
            jet_points: blended.jet_points,
            blend_plane_points: blended.plane_points,
            stacked_layer_turns,
            parity_turns,
            lone_point_turns,
            weak_field_turns,
            zero_set_side_turns,
            weak_share,
            weak_refit,
            weak_refit_kept: kept_field > 0,
            kept_refit,
            kept_field,
            fields_fitted,
            winding_ambiguity,
            mean_confidence,
            steps_run: training.iter().map(|r| r.steps_run).sum(),
            stop_reason,
            rounds: training,
            config: config.clone(),
            stage_seconds: stages.seconds,
            final_loss,
        },
    })
}

/// Which of `cloud`'s points are outliers (`config.outlier_removal`), found in the frame of
/// the whole cloud; none when removal is off or would leave too few points to fit.
fn outliers_of(cloud: &PointCloud, config: &FitConfig) -> Vec<bool> {
    if !config.outlier_removal {
        return vec![false; cloud.len()];
    }
    let unit = Normalization::from_points(&cloud.positions).apply_all(&cloud.positions);
    let rule = OutlierRule {
        neighbours: config.outlier_neighbours,
        global_ratio: config.outlier_global_ratio,
        local_ratio: config.outlier_local_ratio,
        plane_ratio: config.outlier_plane_ratio,
    };
    let outliers = find_outliers(&unit, &PointIndex::new(&unit), &rule);
    if outliers.iter().filter(|&&o| !o).count() < lgsf_io::MIN_POINTS {
        return vec![false; cloud.len()];
    }
    outliers
}

/// Where each of `cloud`'s points was seen from (input coordinates) and what said so: the
/// configuration's `viewpoint`, else with `orient_to_sensors` the file's sensor positions;
/// `None` when neither is known.
fn viewpoints_of(cloud: &PointCloud, config: &FitConfig) -> Option<(OrientationSource, Vec<[f64; 3]>)> {
    if let Some(v) = config.viewpoint {
        return Some((OrientationSource::Viewpoint, vec![v; cloud.len()]));
    }
    let sensors = cloud.sensors.as_ref().filter(|_| config.orient_to_sensors)?;
    Some((OrientationSource::Sensors, (0..cloud.len()).map(|i| sensors.origin_of(i)).collect()))
}

/// The points a field is fitted to (at most `max_fit_points` of the cloud) and their index.
struct FitInput {
    points: Vec<[f32; 3]>,
    index: PointIndex,
}

impl FitInput {
    /// Subsamples `points` (normalized) when there are more than `config.max_fit_points`.
    fn new(points: &[[f32; 3]], config: &FitConfig, stages: &mut Stages<'_>, rng: &mut ChaCha8Rng) -> Result<Self, FitError> {
        stages.run(Stage::Sampling, |st| {
            st.report(Stage::Sampling, 0, 1, None);
            let points = subsample(points, config.max_fit_points, rng);
            let index = PointIndex::new(&points);
            Ok(Self { points, index })
        })
    }
}

/// At most `max` of `points`, drawn without replacement and kept in their order.
pub(crate) fn subsample(points: &[[f32; 3]], max: usize, rng: &mut ChaCha8Rng) -> Vec<[f32; 3]> {
    if points.len() <= max {
        return points.to_vec();
    }
    let mut idx = sample(rng, points.len(), max).into_vec();
    idx.sort_unstable();
    idx.into_iter().map(|i| points[i]).collect()
}

/// How `config` samples the query set Q.
pub(crate) fn query_sampling(config: &FitConfig) -> QuerySampling {
    QuerySampling { dis_k: config.dis_k, scale_base: config.query_scale, pool: config.query_pool, knn_k: config.knn_k }
}

/// Builds Q and trains a network on `input` (the Sampling stage began in [`FitInput::new`]),
/// from `init` when given, else from the initial sphere; `rounds_left` counts this round and
/// those after it, which share what is left of `config.time_budget_s`.
fn fit_field(
    input: FitInput,
    config: &FitConfig,
    init: Option<&Mlp>,
    rounds_left: usize,
    stages: &mut Stages<'_>,
    cancel: &CancelToken,
    rng: &mut ChaCha8Rng,
) -> Result<FittedField, FitError> {
    let FitInput { points: fit_points, index } = input;
    let queries = stages.run(Stage::Sampling, |st| {
        let queries = build_query_set(&fit_points, &index, &query_sampling(config), rng);
        st.report(Stage::Sampling, 1, 1, None);
        Ok(queries)
    })?;
    check(cancel)?;
    let budget = config.time_budget_s.map(|total| (total - stages.spent(Stage::Fitting)).max(0.0) / rounds_left.max(1) as f64);
    stages.stop = None;
    stages.run(Stage::Fitting, move |st| {
        let set = TrainingSet { points: &fit_points, queries: &queries.queries, knn: &queries.knn, knn_k: queries.knn_k };
        let mut trainer = Trainer::new(config, rng);
        if let Some(init) = init {
            trainer.net.params.copy_from_slice(&init.params);
        }
        let mut plan = TrainingPlan::new(config, budget);
        // probes and branches draw from their own streams, so the main line's steps are the
        // same with or without them
        let mut side_rng = ChaCha8Rng::seed_from_u64(config.seed ^ SIDE_SEED);
        let mut watch = config
            .stop_on_convergence
            .then(|| ConvergenceWatch::new(&trainer.net, &fit_points, config.convergence_probes, ConvergenceParams::of(config), &mut side_rng));
        let total = config.max_iter as u64;
        let tail = (config.max_iter / 10).clamp(1, 100);
        let mut recent = RecentLosses::new(tail);
        st.report(Stage::Fitting, 0, total, None);
        let (mut t, mut branch_steps, mut converged) = (0, 0, false);
        while t < plan.end() && !converged {
            check(cancel)?;
            let terms = checked(trainer.step(&set, plan.rate(t), rng), t)?;
            recent.push(terms);
            t += 1;
            plan.after_step(t);
            if let Some((watch, len)) = watch.as_mut().and_then(|w| w.branch_due(t).map(|len| (w, len))) {
                if plan.has_room_for(t, len) {
                    // a copy of the fit, decayed from the current rate to 0 over `len` steps; one
                    // that diverges is dropped and the main line goes on
                    let (mut branch, mut branch_recent) = (trainer.clone(), RecentLosses::new(tail));
                    let decay = Schedule::new(plan.rate(t), 0, len);
                    let mut diverged = false;
                    for i in 0..len {
                        check(cancel)?;
                        let terms = branch.step(&set, decay.rate(i), &mut side_rng);
                        diverged = !terms.total.is_finite();
                        if diverged {
                            break;
                        }
                        branch_recent.push(terms);
                    }
                    branch_steps += len;
                    if !diverged && watch.judge(&branch.net, t, len) {
                        (trainer, recent, converged) = (branch, branch_recent, true);
                    }
                }
            }
            if t % config.progress_every == 0 && t < plan.end() && !converged {
                st.report(Stage::Fitting, (t + branch_steps) as u64, total, Some(terms.total));
            }
        }
        let stop_reason = if converged { StopReason::Converged } else { plan.reason() };
        let steps_run = t + branch_steps;
        st.stop = Some(stop_reason);
        st.report(Stage::Fitting, steps_run as u64, total, recent.last().map(|l| l.total));
        let final_loss = recent.mean();
        let query_set_size = queries.queries.len();
        let mut first_copy = queries.queries;
        first_copy.truncate(fit_points.len());
        let probe_changes = watch.map(|w| w.history).unwrap_or_default();
        let round = TrainingRound { steps_run, max_iter: config.max_iter, stop_reason, probe_changes };
        Ok(FittedField { net: trainer.net, points: fit_points, queries: first_copy, query_set_size, final_loss, round })
    })
}

/// The share of `values` below `threshold` (0 when there are none).
fn share_below(values: &[f32], threshold: f32) -> f64 {
    values.iter().filter(|&&v| v < threshold).count() as f64 / values.len().max(1) as f64
}

/// The loss terms of the last few steps of a line of training.
struct RecentLosses {
    terms: std::collections::VecDeque<LossTerms>,
    keep: usize,
}

impl RecentLosses {
    /// Keeps the last `keep` (at least 1).
    fn new(keep: usize) -> Self {
        Self { terms: std::collections::VecDeque::with_capacity(keep.max(1)), keep: keep.max(1) }
    }

    fn push(&mut self, terms: LossTerms) {
        if self.terms.len() == self.keep {
            self.terms.pop_front();
        }
        self.terms.push_back(terms);
    }

    fn last(&self) -> Option<&LossTerms> {
        self.terms.back()
    }

    /// Their mean, summed in order (zero terms when none were kept).
    fn mean(&self) -> LossTerms {
        let w = 1.0 / self.terms.len().max(1) as f64;
        self.terms.iter().fold(LossTerms::default(), |acc, &l| add_terms(acc, l, w))
    }
}

/// The loss terms of step `t`, or why training cannot go on.
fn checked(terms: LossTerms, t: usize) -> Result<LossTerms, FitError> {
    if terms.total.is_finite() {
        Ok(terms)
    } else {
        Err(FitError::InvalidInput(format!("training diverged at step {t} (loss {})", terms.total)))
    }
}

/// Mixed into the seed for the random stream of the convergence probes and branches.
const SIDE_SEED: u64 = 0x5052_4f42_4553;

/// Whether the second field replaces the first: only on the evidence of a lower winding
/// ambiguity for both.
fn keeps_second(first: Option<f64>, second: Option<f64>) -> bool {
    matches!((first, second), (Some(a), Some(b)) if b < a)
}

/// Mixed into the seed for the winding-number probes, so that drawing them leaves the fit's
/// own random draws as they were.
const WINDING_SEED: u64 = 0x5749_4e44_494e_47;

fn add_terms(a: LossTerms, b: LossTerms, w: f64) -> LossTerms {
    LossTerms { sd: a.sd + w * b.sd, v: a.v + w * b.v, d: a.d + w * b.d, n: a.n + w * b.n, raw_distance: a.raw_distance + w * b.raw_distance, eikonal: a.eikonal + w * b.eikonal, total: a.total + w * b.total }
}

/// The field samples at `targets` and their Eq.-12 normals (inward) from `field`.
fn infer(field: &FittedField, targets: &[[f32; 3]], config: &FitConfig) -> (FieldSample, Vec<[f32; 3]>) {
    let mut ws = Workspace::new(field.net.architecture(), EVAL_CHUNK);
    let support_points: Vec<[f32; 3]> = field.points.iter().chain(&field.queries).copied().collect();
    let support = sample_field(&field.net, &mut ws, &support_points);
    // the targets are usually the fitted points themselves, the first part of the support
    let own = if targets == field.points.as_slice() {
        let n = targets.len();
        FieldSample { f: support.f[..n].to_vec(), gradient_norm: support.gradient_norm[..n].to_vec(), nbar: support.nbar[..n].to_vec() }
    } else {
        sample_field(&field.net, &mut ws, targets)
    };
    let index = PointIndex::new(&support_points);
    let params = Aggregation { kappa: config.kappa, theta: config.theta_deg.to_radians() };
    let normals = aggregate_normals(targets, &own, &support_points, &index, &support, params);
    (own, normals)
}

/// The normals a fit reports, with what the direction and sign checks did to them.
struct Oriented {
    /// Outward unit normals, one per point.
    normals: Vec<[f32; 3]>,
    /// The visibility check's result.
    check: OrientationCheck,
    /// Normals whose direction a local plane fit gave.
    local_fit_points: usize,
    /// Normals whose direction an adaptive jet gave, and (in the blend) a plane.
    blended: BlendCounts,
    /// Normals turned at the end because they pointed into a same-facing layer.
    stacked_layer_turns: usize,
    /// Normals turned then because the parity of the layers in front of them said so.
    parity_turns: usize,
    /// Normals turned then because their sign stood alone against their neighbours'.
    lone_point_turns: usize,
    /// Normals turned then where the field is weak, to the sign of their layer.
    weak_field_turns: usize,
    /// Normals turned last to face away from the zero set through a merged wall.
    zero_set_side_turns: usize,
}

/// Outward normals from the field's inward ones at `points` (normalized), whose sides of the
/// zero set the signs of `field.f` give (`field` the field sampled there, or where the points
/// lay before a projection onto the zero set): directions from
/// local plane fits where they resolve the surface (`config.local_fit`), signs turned to face
/// `viewpoints` (one per point) when they are known, else checked against the cloud's
/// visibility (all flipped when it contradicts the cloud as a whole and
/// `config.orient_globally`; flipped where it contradicts them when
/// `config.orient_by_visibility`) and rated, then the directions of adaptive jets on the
/// checked sides, taken or weighed against the field's (`config.jet_directions`,
/// `config.jet_blend`); last, with the visibility check flipping, the layers that point into a
/// same-facing layer in front of them are turned (`config.orient_stacked_layers`), then those
/// the parity of the layers in front of them contradicts (`config.orient_by_parity`), then the
/// points whose sign stands alone against their trusted neighbours' (`config.orient_lone_points`),
/// then the points where the field is weak take their layer's sign (`config.orient_weak_field`),
/// then the two sides of a wall the field merged face away from its zero set
/// (`config.orient_zero_set_sides`).
fn oriented_outward(points: &[[f32; 3]], inward: &[[f32; 3]], field: &FieldSample, viewpoints: Option<&[[f32; 3]]>, config: &FitConfig) -> Oriented {
    let f = field.f.as_slice();
    let mut normals: Vec<[f32; 3]> = inward.iter().map(|n| n.map(|v| -v)).collect();
    let index = PointIndex::new(points);
    let needs_planes = config.local_fit || config.orientation_evidence == SignEvidence::Sheets;
    let planes = needs_planes.then(|| local_planes(points, &index, config.local_fit_neighbours));
    let local_fit_points = match (&planes, config.local_fit) {
        (Some(planes), true) => {
            let params = LocalFitParams { max_variation: config.local_fit_max_variation, min_disagreement_deg: config.local_fit_min_disagreement_deg };
            take_resolved_planes(&mut normals, planes, params)
        }
        _ => 0,
    };
    let params = OrientationParams {
        views: config.orientation_views,
        evidence: config.orientation_evidence,
        global_sign: config.orient_globally,
        flip_threshold: config.orient_by_visibility.then_some(config.orientation_threshold),
        drop_far_side_votes: config.drop_far_side_votes,
    };
    // the final sign rules run where the visibility check flips (not where the signs faced
    // known viewpoints), on one set of neighbourhoods, which the check's sheets share
    let checked = viewpoints.is_none() && config.orient_by_visibility;
    let any_rule = config.orient_stacked_layers || config.orient_by_parity || config.orient_lone_points || config.orient_weak_field || config.orient_zero_set_sides;
    let near = (checked && any_rule).then(|| Neighbourhoods::new(points, &index));
    let mut check = match viewpoints {
        Some(views) => face_viewpoints(points, &mut normals, views),
        None => {
            let context = PointContext { planes: planes.as_deref(), field: Some(f), near: near.as_ref() };
            check_orientation(points, &mut normals, &index, params, context)
        }
    };
    let blended = if config.jet_directions {
        // each point's jet among the points on its side: the two sides of a thin wall apart
        let jets = adaptive_jets(points, Some(&normals), &index, config.jet_noise_factor);
        if config.jet_blend {
            // the plane covers the area of a few neighbours at the reference density, as the
            // noise ratio's covariances do, and never fewer points than configured
            // (the sign check's planes when they are the same size)
            let plane_neighbours = config.jet_blend_plane_neighbours.max(noise_neighbours(points.len()));
            let own_planes;
            let blend_planes = match &planes {
                _ if config.jet_blend_plane_neighbours == 0 => None,
                Some(planes) if plane_neighbours == config.local_fit_neighbours => Some(planes.as_slice()),
                _ => {
                    own_planes = local_planes(points, &index, plane_neighbours);
                    Some(own_planes.as_slice())
                }
            };
            let params = BlendParams { bias_factor: config.jet_bias_factor, field_excess: config.jet_bias_field_excess };
            blend_jets(points, &mut normals, &jets, blend_planes, &index, params, f)
        } else {
            BlendCounts { jet_points: take_jets(&mut normals, &jets), plane_points: 0 }
        }
    } else {
        BlendCounts::default()
    };
    let stacked_layer_turns = match &near {
        Some(near) if config.orient_stacked_layers => {
            let field = FieldCrossings { values: f, max_share: config.stacked_layer_field_share as f32 };
            turn_stacked_layers(points, &mut normals, near, field, &mut check.confidence)
        }
        _ => 0,
    };
    let parity_turns = match &near {
        Some(near) if config.orient_by_parity => turn_by_parity(points, &mut normals, near, config.orientation_views, &mut check.confidence),
        _ => 0,
    };
    let lone_point_turns = match &near {
        Some(near) if config.orient_lone_points => turn_lone_signs(points, &mut normals, near, &mut check.confidence),
        _ => 0,
    };
    let weak_field_turns = match &near {
        Some(near) if config.orient_weak_field => turn_weak_field_signs(points, &mut normals, near, &field.gradient_norm, &mut check.confidence),
        _ => 0,
    };
    let zero_set_side_turns = match &near {
        Some(near) if config.orient_zero_set_sides => {
            let directions: Vec<[f32; 3]> = field.nbar.iter().map(|d| d.map(|v| v as f32)).collect();
            let params = ZeroSetSideParams { gap_share: config.zero_set_side_gap_share as f32, region_kurtosis: config.zero_set_side_region_kurtosis.map(|k| k as f32) };
            turn_to_zero_set_sides(points, &mut normals, &index, near, (f, &directions), params, &mut check.confidence)
        }
        _ => 0,
    };
    Oriented { normals, check, local_fit_points, blended, stacked_layer_turns, parity_turns, lone_point_turns, weak_field_turns, zero_set_side_turns }
}

/// Marching over the cloud's normalized bounding box padded by `mesh_padding`, mapped back.
fn extract_mesh(net: &Mlp, positions: &[[f64; 3]], norm: &Normalization, config: &FitConfig) -> TriangleMesh {
    let (lo, hi) = bounding_box(positions).map_or(([0.0; 3], [0.0; 3]), |(lo, hi)| (norm.to_unit(lo), norm.to_unit(hi)));
    let pad = config.mesh_padding as f32;
    let grid = GridSpec { min: lo.map(|v| v - pad), max: hi.map(|v| v + pad), resolution: config.mesh_resolution };
    let mut ws = Workspace::new(net.architecture(), EVAL_CHUNK);
    let mut field = |points: &[[f32; 3]], values: &mut [f32]| net.evaluate(&mut ws, points, values, None);
    let mut mesh = extract_isosurface(&grid, &mut field);
    for v in &mut mesh.vertices {
        *v = norm.from_unit(v.map(|c| c as f32));
    }
    mesh
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_second_field_is_kept_only_on_a_lower_ambiguity_for_both() {
        assert!(keeps_second(Some(0.05), Some(0.01)));
        assert!(!keeps_second(Some(0.05), Some(0.05)), "a tie keeps the first");
        assert!(!keeps_second(Some(0.01), Some(0.05)));
        assert!(!keeps_second(None, Some(0.01)) && !keeps_second(Some(0.05), None) && !keeps_second(None, None), "no probes, no evidence");
    }
}
