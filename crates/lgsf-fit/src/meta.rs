//! A learned initialization of the field (`lgsf meta-train`): first-order meta-learning by
//! Reptile (Nichol, Achiam and Schulman, 2018). Each outer step fits the current
//! initialization to a few clouds of a corpus with the fit's own training (LGSF's
//! unsupervised loss, Adam, the configured schedule), then moves the initialization toward
//! the mean of the fitted weights by a step that shrinks linearly to 0 over the run.
//!
//! Deterministic for a seed: the clouds of each outer step and the batches of each inner fit
//! are drawn from streams seeded by (seed, step, slot), and every inner fit runs on one
//! thread of its own, so the result does not depend on the thread count either; a run
//! resumed from a checkpoint continues exactly where it stopped.

use crate::network::Mlp;
use crate::pipeline::{query_sampling, subsample};
use crate::train::{Schedule, Trainer, TrainingSet};
use crate::{field_to_bytes, CancelToken, FieldError, FitConfig, FitError, StoredField, LEARNED_INIT_KIND};
use lgsf_geom::{build_query_set, cloud_noise_ratio, Normalization, PointIndex, QuerySampling, QuerySet};
use lgsf_io::PointCloud;
use rand::seq::index::sample;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::collections::BTreeMap;

/// The learned initialization that ships with lgsf (`FitConfig::init` `meta`), read once.
pub fn shipped_init() -> &'static StoredField {
    static SHIPPED: std::sync::OnceLock<StoredField> = std::sync::OnceLock::new();
    SHIPPED.get_or_init(|| crate::field_from_bytes(SHIPPED_INIT).expect("the shipped initialization is a valid field file"))
}

/// The bytes of `assets/meta-init.safetensors` (made by `lgsf meta-train`; its metadata
/// records the command, corpus and commit).
const SHIPPED_INIT: &[u8] = include_bytes!("../assets/meta-init.safetensors");

/// The settings of a meta-training run (the inner fits' own settings are a [`FitConfig`]:
/// its `max_iter`, warm-up and learning rate are the inner loop's schedule).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MetaParams {
    /// Outer steps: moves of the initialization.
    pub outer_steps: usize,
    /// Clouds fitted per outer step (at most the corpus size); their fitted weights are
    /// averaged into one move.
    pub clouds_per_step: usize,
    /// Reptile's step size at the first outer step, in (0, 1]; it decreases linearly to 0.
    pub meta_step: f64,
    /// Queries kept per cloud (Q of the fit, smaller: an inner fit of a few thousand steps
    /// draws only a few hundred thousand).
    pub query_pool: usize,
    /// Seed of the clouds' choice and of every inner fit.
    pub seed: u64,
}

impl Default for MetaParams {
    fn default() -> Self {
        Self { outer_steps: 400, clouds_per_step: 2, meta_step: 0.5, query_pool: 200_000, seed: 0 }
    }
}

impl MetaParams {
    /// Checks the ranges against a corpus of `corpus` clouds.
    pub fn validate(&self, corpus: usize) -> Result<(), FitError> {
        let fail = |msg: String| Err(FitError::InvalidInput(msg));
        if corpus == 0 {
            return fail("the corpus is empty".into());
        }
        if self.outer_steps < 1 {
            return fail("outer_steps must be at least 1".into());
        }
        if !(1..=corpus).contains(&self.clouds_per_step) {
            return fail(format!("clouds_per_step must be in 1..={corpus} (the corpus size)"));
        }
        if !(self.meta_step > 0.0 && self.meta_step <= 1.0) {
            return fail("meta_step must be in (0, 1]".into());
        }
        if self.query_pool < 1 {
            return fail("query_pool must be at least 1".into());
        }
        Ok(())
    }

    /// Reptile's step size at outer step `i`.
    fn step_size(&self, i: usize) -> f64 {
        self.meta_step * (1.0 - i as f64 / self.outer_steps as f64)
    }
}

/// One cloud of the corpus, prepared once: normalized in its own frame, subsampled and with
/// its query set, and the configuration its inner fits run with (the noisy profile applied
/// by its noise ratio, as in a fit).
pub struct MetaTask {
    name: String,
    points: Vec<[f32; 3]>,
    queries: QuerySet,
    config: FitConfig,
    noisy: bool,
}

impl MetaTask {
    /// Prepares `cloud` (called `name`) for inner fits with `config`, its queries drawn from
    /// `seed`.
    pub fn new(name: &str, cloud: &PointCloud, config: &FitConfig, params: &MetaParams, seed: u64) -> Result<Self, FitError> {
        config.validate()?;
        lgsf_io::validate_cloud(cloud, name).map_err(|e| FitError::InvalidInput(e.to_string()))?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let unit = Normalization::from_points(&cloud.positions).apply_all(&cloud.positions);
        let points = subsample(&unit, config.max_fit_points, &mut rng);
        let index = PointIndex::new(&points);
        let ratio = cloud_noise_ratio(&points, &index);
        let (noisy, config) = (config.is_noisy(ratio), config.adapted_to_noise(ratio));
        let sampling = QuerySampling { pool: params.query_pool, ..query_sampling(&config) };
        let queries = build_query_set(&points, &index, &sampling, &mut rng);
        Ok(Self { name: name.to_owned(), points, queries, config, noisy })
    }

    /// The cloud's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// What the run records of this cloud: its name, the points its fits see and an FNV-1a
    /// hash of them, so that a resumed run can tell another cloud of the same name.
    pub fn record(&self) -> String {
        let hash = self.points.iter().flatten().fold(0xcbf2_9ce4_8422_2325u64, |h, v| {
            v.to_bits().to_le_bytes().iter().fold(h, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3))
        });
        format!("{} {} {hash:016x}", self.name, self.points.len())
    }

    /// Whether its inner fits run with the noisy profile.
    pub fn is_noisy(&self) -> bool {
        self.noisy
    }

    /// Fits `init` to this cloud with its configuration's training; the fitted parameters and
    /// the mean loss of the last tenth of the steps, or `None` when the fit diverged.
    fn adapt(&self, init: &Mlp, rng: &mut ChaCha8Rng) -> Option<(Vec<f32>, f64)> {
        let c = &self.config;
        let set = TrainingSet { points: &self.points, queries: &self.queries.queries, knn: &self.queries.knn, knn_k: self.queries.knn_k };
        let mut trainer = Trainer::new(c, rng);
        trainer.net.params.copy_from_slice(&init.params);
        let schedule = Schedule::new(c.learning_rate, c.warm_up, c.max_iter);
        let tail = (c.max_iter / 10).max(1);
        let mut tail_loss = 0.0;
        for t in 0..c.max_iter {
            let total = trainer.step(&set, schedule.rate(t), rng).total;
            if !total.is_finite() {
                return None;
            }
            if t + tail >= c.max_iter {
                tail_loss += total / tail as f64;
            }
        }
        Some((trainer.net.params, tail_loss))
    }
}

/// Where a meta-training run stands: the initialization and the outer steps done.
#[derive(Debug, Clone, PartialEq)]
pub struct MetaState {
    /// The initialization so far.
    pub net: Mlp,
    /// Outer steps done.
    pub outer_done: usize,
}

impl MetaState {
    /// The start of a run: the fit's initial sphere for `config` (its architecture,
    /// `init_radius`) drawn from `seed`.
    pub fn initial(config: &FitConfig, seed: u64) -> Self {
        Self { net: Mlp::new(config.architecture(), config.init_radius, &mut ChaCha8Rng::seed_from_u64(seed)), outer_done: 0 }
    }
}

/// What one outer step did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MetaStepReport {
    /// The outer step (0-based).
    pub step: usize,
    /// The clouds fitted, by name.
    pub clouds: Vec<String>,
    /// The mean final loss of their inner fits that did not diverge (NaN when none).
    pub mean_loss: f64,
    /// Inner fits that diverged and were left out of the move.
    pub diverged: usize,
    /// Reptile's step size used.
    pub step_size: f64,
    /// Mean absolute change of a parameter.
    pub mean_move: f64,
}

/// Runs the outer steps from `state.outer_done` to `params.outer_steps` over `tasks` with
/// `workers` inner fits at a time, calling `after_step` after each (to report and to write
/// checkpoints; an error from it ends the run). The tasks must have been prepared with the
/// same configuration, whose architecture `state.net` has.
pub fn meta_train(
    tasks: &[MetaTask],
    params: &MetaParams,
    mut state: MetaState,
    workers: usize,
    after_step: &mut dyn FnMut(&MetaState, &MetaStepReport) -> Result<(), FitError>,
    cancel: &CancelToken,
) -> Result<MetaState, FitError> {
    params.validate(tasks.len())?;
    let pools: Vec<rayon::ThreadPool> = (0..workers.max(1).min(params.clouds_per_step))
        .map(|i| rayon::ThreadPoolBuilder::new().num_threads(1).thread_name(move |_| format!("lgsf-meta-{i}")).build())
        .collect::<Result<_, _>>()
        .map_err(|e| FitError::Io(std::io::Error::other(e)))?;
    while state.outer_done < params.outer_steps {
        if cancel.is_canceled() {
            return Err(FitError::Canceled);
        }
        let step = state.outer_done;
        let mut rng = ChaCha8Rng::seed_from_u64(stream_seed(params.seed, step, usize::MAX));
        let chosen = sample(&mut rng, tasks.len(), params.clouds_per_step).into_vec();
        let init = &state.net;
        // slot s runs on worker s % workers; each inner fit is single-threaded and seeded by
        // its slot, so the results do not depend on how the slots are spread
        let workers = pools.len();
        let results: Vec<Option<(Vec<f32>, f64)>> = std::thread::scope(|scope| {
            let handles: Vec<_> = pools
                .iter()
                .enumerate()
                .map(|(w, pool)| {
                    let chosen = &chosen;
                    scope.spawn(move || {
                        pool.install(|| {
                            (w..chosen.len())
                                .step_by(workers)
                                .map(|slot| (slot, tasks[chosen[slot]].adapt(init, &mut ChaCha8Rng::seed_from_u64(stream_seed(params.seed, step, slot)))))
                                .collect::<Vec<_>>()
                        })
                    })
                })
                .collect();
            let mut out = vec![None; chosen.len()];
            for handle in handles {
                for (slot, result) in handle.join().expect("an inner fit panicked") {
                    out[slot] = result;
                }
            }
            out
        });
        let fitted: Vec<&(Vec<f32>, f64)> = results.iter().flatten().collect();
        let step_size = params.step_size(step);
        let mut mean_move = 0.0;
        if !fitted.is_empty() {
            let w = step_size / fitted.len() as f64;
            for (i, p) in state.net.params.iter_mut().enumerate() {
                let pull: f64 = fitted.iter().map(|(q, _)| f64::from(q[i]) - f64::from(*p)).sum();
                let delta = w * pull;
                *p += delta as f32;
                mean_move += delta.abs();
            }
            mean_move /= state.net.params.len() as f64;
        }
        state.outer_done += 1;
        let report = MetaStepReport {
            step,
            clouds: chosen.iter().map(|&i| tasks[i].name.clone()).collect(),
            mean_loss: if fitted.is_empty() { f64::NAN } else { fitted.iter().map(|(_, l)| l).sum::<f64>() / fitted.len() as f64 },
            diverged: results.len() - fitted.len(),
            step_size,
            mean_move,
        };
        after_step(&state, &report)?;
    }
    Ok(state)
}

/// The seed of the random stream of `slot` in outer step `step` (`usize::MAX`: the step's
/// choice of clouds), mixed by SplitMix64 so that neighbouring streams are unrelated.
fn stream_seed(seed: u64, step: usize, slot: usize) -> u64 {
    let mut z = seed ^ (step as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (slot as u64).rotate_left(32);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The metadata that identifies a run: its parameters, the inner fits' configuration and
/// the corpus, as JSON.
fn run_record(params: &MetaParams, config: &FitConfig, corpus: &[String]) -> serde_json::Result<[(&'static str, String); 3]> {
    Ok([
        ("meta_params", serde_json::to_string(params)?),
        ("fit_config", serde_json::to_string(config)?),
        ("corpus", serde_json::to_string(corpus)?),
    ])
}

/// The safetensors bytes of a learned initialization: `state`'s network as a field of kind
/// [`LEARNED_INIT_KIND`], its metadata recording the run (`meta_params`, `fit_config`, the
/// `corpus` names, `outer_done`) next to `provenance` (the command, the commit).
pub fn learned_init_to_bytes(
    state: &MetaState,
    params: &MetaParams,
    config: &FitConfig,
    corpus: &[String],
    provenance: &BTreeMap<String, String>,
) -> Result<Vec<u8>, FieldError> {
    let mut metadata = provenance.clone();
    metadata.insert("kind".into(), LEARNED_INIT_KIND.into());
    for (key, value) in run_record(params, config, corpus).map_err(|e| FieldError::Encode(e.to_string()))? {
        metadata.insert(key.into(), value);
    }
    metadata.insert("outer_done".into(), state.outer_done.to_string());
    field_to_bytes(&state.net, &Normalization { center: [0.0; 3], scale: 1.0 }, &metadata)
}

/// Where a run written by [`learned_init_to_bytes`] stopped, when it was a run of these
/// `params`, `config` and `corpus`; otherwise what differs.
pub fn resume_from(field: &StoredField, params: &MetaParams, config: &FitConfig, corpus: &[String]) -> Result<MetaState, String> {
    if !field.is_learned_init() {
        return Err("it is not a learned initialization".into());
    }
    let recorded = |key: &str| field.provenance.get(key).map(String::as_str).unwrap_or("");
    for (key, value) in run_record(params, config, corpus).map_err(|e| e.to_string())? {
        if value != recorded(key) {
            return Err(format!("its `{key}` differs from this run's"));
        }
    }
    // `outer_steps` is part of `meta_params`, so a matching file never ran more
    let outer_done: usize = recorded("outer_done").parse().map_err(|_| "its `outer_done` is not a count".to_owned())?;
    Ok(MetaState { net: field.net.clone(), outer_done })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Preset;

    /// `n` points on a sphere (`box_like`: pushed out toward a cube) of radius 2 around (1, 2, 3).
    fn cloud(n: usize, box_like: bool) -> PointCloud {
        let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
        PointCloud::from_positions(
            (0..n)
                .map(|i| {
                    let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
                    let r = (1.0 - z * z).sqrt();
                    let mut p = [r * (golden * i as f64).cos(), r * (golden * i as f64).sin(), z];
                    if box_like {
                        let m = p.iter().fold(0.0f64, |a, v| a.max(v.abs()));
                        p = p.map(|v| v / m);
                    }
                    [1.0 + 2.0 * p[0], 2.0 + 2.0 * p[1], 3.0 + 2.0 * p[2]]
                })
                .collect(),
        )
    }

    fn config() -> FitConfig {
        FitConfig { max_iter: 30, warm_up: 3, ..FitConfig::preset(Preset::Tiny) }
    }

    fn params(outer_steps: usize) -> MetaParams {
        MetaParams { outer_steps, clouds_per_step: 2, meta_step: 0.5, query_pool: 4_000, seed: 3 }
    }

    fn corpus(config: &FitConfig, params: &MetaParams) -> Vec<MetaTask> {
        [("ball", false), ("cube", true), ("ball2", false)]
            .iter()
            .enumerate()
            .map(|(i, &(name, box_like))| MetaTask::new(name, &cloud(400 + 50 * i, box_like), config, params, i as u64).unwrap())
            .collect()
    }

    fn run(tasks: &[MetaTask], params: &MetaParams, state: MetaState, workers: usize) -> (MetaState, Vec<MetaStepReport>) {
        let mut reports = Vec::new();
        let state = meta_train(tasks, params, state, workers, &mut |_, r| {
            reports.push(r.clone());
            Ok(())
        }, &CancelToken::new()).unwrap();
        (state, reports)
    }

    #[test]
    fn a_run_is_the_same_for_a_seed_whatever_the_workers_and_when_resumed() {
        let (config, params) = (config(), params(4));
        let tasks = corpus(&config, &params);
        let start = MetaState::initial(&config, 0);
        let (one, reports) = run(&tasks, &params, start.clone(), 1);
        let (two, _) = run(&tasks, &params, start.clone(), 2);
        assert_eq!(one, two, "one worker or two");
        assert_eq!(one.outer_done, 4);
        assert_eq!(reports.len(), 4);
        assert!(reports.iter().all(|r| r.clouds.len() == 2 && r.diverged == 0 && r.mean_loss.is_finite() && r.mean_move > 0.0));
        assert!((reports[0].step_size - 0.5).abs() < 1e-12 && (reports[3].step_size - 0.125).abs() < 1e-12, "linear decrease");
        // stopped after two steps and resumed from the file
        let mut halfway = None;
        let halted = meta_train(
            &tasks,
            &params,
            start,
            2,
            &mut |s, _| {
                halfway = Some(s.clone());
                if s.outer_done == 2 { Err(FitError::Canceled) } else { Ok(()) }
            },
            &CancelToken::new(),
        );
        assert!(matches!(halted, Err(FitError::Canceled)));
        let names: Vec<String> = tasks.iter().map(|t| t.name().to_owned()).collect();
        let bytes = learned_init_to_bytes(&halfway.unwrap(), &params, &config, &names, &BTreeMap::new()).unwrap();
        let resumed = resume_from(&crate::field_from_bytes(&bytes).unwrap(), &params, &config, &names).unwrap();
        assert_eq!(resumed.outer_done, 2);
        assert_eq!(run(&tasks, &params, resumed, 1).0, one, "a resumed run ends where the whole run ends");
        let other_seed = MetaParams { seed: 4, ..params.clone() };
        assert_ne!(run(&tasks, &other_seed, MetaState::initial(&config, 0), 2).0, one);
    }

    #[test]
    fn one_cloud_at_full_step_moves_the_init_onto_its_fit() {
        let config = config();
        let params = MetaParams { outer_steps: 1, clouds_per_step: 1, meta_step: 1.0, ..params(1) };
        let all = corpus(&config, &params);
        let tasks = &all[..1];
        let start = MetaState::initial(&config, 0);
        let (after, _) = run(tasks, &params, start.clone(), 1);
        let (fitted, _) = tasks[0].adapt(&start.net, &mut ChaCha8Rng::seed_from_u64(stream_seed(params.seed, 0, 0))).unwrap();
        let off = after.net.params.iter().zip(&fitted).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
        assert!(off < 1e-6, "the init is the fitted weights (largest difference {off})");
    }

    #[test]
    fn the_learned_init_fits_its_corpus_in_fewer_steps_than_the_sphere() {
        // one cloud, many outer steps: the init moves toward what 30 steps reach, so 30 steps
        // from it get further than 30 from the sphere
        let config = config();
        let params = MetaParams { outer_steps: 12, clouds_per_step: 1, meta_step: 1.0, ..params(12) };
        let all = corpus(&config, &params);
        let tasks = &all[1..2];
        let start = MetaState::initial(&config, 0);
        let (learned, _) = run(tasks, &params, start.clone(), 1);
        let loss_from = |init: &Mlp| tasks[0].adapt(init, &mut ChaCha8Rng::seed_from_u64(99)).unwrap().1;
        let (sphere, meta) = (loss_from(&start.net), loss_from(&learned.net));
        assert!(meta < 0.7 * sphere, "final loss from the learned init {meta}, from the sphere {sphere}");
    }

    #[test]
    fn a_file_of_another_run_is_not_resumed() {
        let (config, params) = (config(), params(4));
        let names = vec!["a".to_owned(), "b".to_owned()];
        let state = MetaState { outer_done: 3, ..MetaState::initial(&config, 0) };
        let field = crate::field_from_bytes(&learned_init_to_bytes(&state, &params, &config, &names, &BTreeMap::new()).unwrap()).unwrap();
        assert!(field.is_learned_init());
        assert_eq!(resume_from(&field, &params, &config, &names).unwrap(), state);
        let refusal = |p: &MetaParams, c: &FitConfig, n: &[String]| resume_from(&field, p, c, n).unwrap_err();
        assert!(refusal(&MetaParams { meta_step: 0.25, ..params.clone() }, &config, &names).contains("`meta_params`"));
        assert!(refusal(&params, &FitConfig { max_iter: 31, ..config.clone() }, &names).contains("`fit_config`"));
        assert!(refusal(&params, &config, &names[..1]).contains("`corpus`"));
        assert!(refusal(&MetaParams { outer_steps: 2, ..params.clone() }, &config, &names).contains("`meta_params`"));
        let plain = StoredField { provenance: BTreeMap::new(), ..field.clone() };
        assert!(resume_from(&plain, &params, &config, &names).unwrap_err().contains("not a learned initialization"));
    }

    #[test]
    fn bad_settings_and_bad_clouds_are_refused() {
        let config = config();
        assert!(params(4).validate(0).is_err());
        assert!(MetaParams { clouds_per_step: 3, ..params(4) }.validate(2).is_err());
        assert!(MetaParams { meta_step: 0.0, ..params(4) }.validate(2).is_err());
        assert!(MetaParams { meta_step: 1.5, ..params(4) }.validate(2).is_err());
        assert!(MetaParams { outer_steps: 0, ..params(4) }.validate(2).is_err());
        let mut nan = cloud(400, false);
        nan.positions[7][1] = f64::NAN;
        let Err(err) = MetaTask::new("broken", &nan, &config, &params(4), 0) else { panic!("a cloud with NaN was accepted") };
        let err = err.to_string();
        assert!(err.contains("broken"), "{err}");
    }

    #[test]
    fn the_shipped_init_is_a_learned_init_for_the_default_network() {
        let shipped = shipped_init();
        assert!(shipped.is_learned_init());
        shipped.check_architecture(&FitConfig::preset(Preset::Default)).unwrap();
        shipped.check_architecture(&FitConfig::preset(Preset::Fast)).unwrap();
        for key in ["command", "commit", "corpus", "meta_params", "fit_config", "outer_done"] {
            assert!(shipped.provenance.get(key).is_some_and(|v| !v.is_empty()), "its metadata records `{key}`");
        }
    }
}
