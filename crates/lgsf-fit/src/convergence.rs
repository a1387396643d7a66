//! When a round of training may end: once more steps no longer change the answer
//! (`FitConfig::stop_on_convergence`), or when a wall-clock budget runs short
//! (`FitConfig::time_budget_s`).
//!
//! At a high learning rate every step moves the normals a little, so the field's normals
//! keep turning between checks until the rate decays, whether or not the fit is still
//! getting anywhere: on `bunny20k` the raw field's normals turn 5 degrees per 500 steps
//! halfway through 35,000, those of a moving average of its weights 3 degrees per 250 steps,
//! and even a torus's 2-3 degrees. What a user gets is the field after the final decay. So
//! at checkpoints spaced by a growing factor the fit is branched and the branch decayed
//! (a half cosine from the current rate to 0 over a share of the steps so far); when the
//! normals of two successive decayed branches agree on a fixed probe subset of the cloud,
//! more steps would not change the answer: the fit ends with the last branch as its field.

use crate::losses::normalize;
use crate::network::{Mlp, Workspace};
use crate::train::{scaled_warm_up, Schedule};
use crate::FitConfig;
use rand::seq::index::sample;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Why a round of training ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// It ran to `max_iter`.
    MaxIter,
    /// Two successive decayed branches agreed; the last one is the field.
    Converged,
    /// `time_budget_s` left no time for more steps.
    TimeBudget,
}

/// One convergence check: how far the normals of a decayed branch are from the previous
/// branch's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ProbeChange {
    /// Steps of the main line when the branch was taken.
    pub step: usize,
    /// Steps the branch decayed over.
    pub decay_steps: usize,
    /// Mean angle in degrees between each probe's unit gradient in this branch and in the
    /// previous one (none for the first branch).
    pub mean_deg: Option<f64>,
}

/// How convergence is judged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConvergenceParams {
    /// Steps of the main line at the first branch.
    pub first: usize,
    /// Each later branch is taken after this many times the steps of the previous one.
    pub growth: f64,
    /// A branch decays over this share of the main line's steps.
    pub decay_share: f64,
    /// Two branches agree when their probes differ by less than this (degrees, mean).
    pub threshold_deg: f64,
}

impl ConvergenceParams {
    /// The settings of `config`.
    pub fn of(config: &FitConfig) -> Self {
        Self {
            first: config.convergence_first.max(config.warm_up),
            growth: config.convergence_growth,
            decay_share: config.convergence_decay,
            threshold_deg: config.convergence_threshold_deg,
        }
    }
}

/// Takes the decayed branches' normals on a fixed subset of the fitted points and compares
/// them.
pub struct ConvergenceWatch {
    params: ConvergenceParams,
    probes: Vec<[f32; 3]>,
    ws: Workspace,
    f: Vec<f32>,
    gradients: Vec<[f32; 3]>,
    previous: Option<Vec<[f64; 3]>>,
    next: usize,
    /// Every branch taken, in order.
    pub history: Vec<ProbeChange>,
}

impl ConvergenceWatch {
    /// Probes `probes` of `points` (all of them when there are fewer), drawn with `rng`, for
    /// networks shaped like `net`.
    pub fn new(net: &Mlp, points: &[[f32; 3]], probes: usize, params: ConvergenceParams, rng: &mut ChaCha8Rng) -> Self {
        let mut idx = sample(rng, points.len(), probes.min(points.len())).into_vec();
        idx.sort_unstable();
        let probes: Vec<[f32; 3]> = idx.into_iter().map(|i| points[i]).collect();
        Self {
            params,
            ws: Workspace::new(net.architecture(), probes.len().max(1)),
            f: vec![0.0; probes.len()],
            gradients: vec![[0.0; 3]; probes.len()],
            probes,
            previous: None,
            next: params.first.max(1),
            history: Vec::new(),
        }
    }

    /// The decay length of a branch taken after `steps_done` steps of the main line, when one
    /// is due then.
    pub fn branch_due(&self, steps_done: usize) -> Option<usize> {
        (steps_done == self.next).then(|| ((self.params.decay_share * steps_done as f64).ceil() as usize).max(1))
    }

    /// Records the normals of `branch`, decayed over `decay_steps` from the main line after
    /// `steps_done` steps; true when they agree with the previous branch's.
    pub fn judge(&mut self, branch: &Mlp, steps_done: usize, decay_steps: usize) -> bool {
        branch.evaluate(&mut self.ws, &self.probes, &mut self.f, Some(&mut self.gradients));
        let now: Vec<[f64; 3]> = self.gradients.iter().map(|g| normalize(g.map(f64::from))).collect();
        let mean_deg = self.previous.as_deref().map(|before| mean_angle_deg(before, &now));
        self.history.push(ProbeChange { step: steps_done, decay_steps, mean_deg });
        self.previous = Some(now);
        self.next = ((steps_done as f64 * self.params.growth).ceil() as usize).max(steps_done + 1);
        mean_deg.is_some_and(|d| d < self.params.threshold_deg)
    }
}

/// Mean angle in degrees between corresponding unit vectors (0 for empty slices).
fn mean_angle_deg(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    if a.is_empty() {
        return 0.0;
    }
    let sum: f64 = a
        .iter()
        .zip(b)
        .map(|(u, v)| (u[0] * v[0] + u[1] * v[1] + u[2] * v[2]).clamp(-1.0, 1.0).acos())
        .sum();
    (sum / a.len() as f64).to_degrees()
}

/// Steps after which a budgeted round sets its cap from the measured pace (they always run).
const BUDGET_PACE_STEPS: usize = 20;
/// Steps between a budgeted round's checks that the rest still fits.
const BUDGET_CHECK_EVERY: usize = 50;

/// The main line's learning rates and where it ends: the schedule, brought forward when the
/// time budget runs short.
pub struct TrainingPlan {
    schedule: Schedule,
    base_rate: f64,
    warm_up: usize,
    budget: Option<TimeBudget>,
    reason: StopReason,
}

impl TrainingPlan {
    /// The schedule of `config`, with `budget_s` seconds for the round's steps when the fit
    /// has a budget.
    pub fn new(config: &FitConfig, budget_s: Option<f64>) -> Self {
        Self {
            schedule: Schedule::new(config.learning_rate, config.warm_up, config.max_iter),
            base_rate: config.learning_rate,
            warm_up: config.warm_up,
            budget: budget_s.map(TimeBudget::start),
            reason: StopReason::MaxIter,
        }
    }

    /// The learning rate of step `t`.
    pub fn rate(&self, t: usize) -> f64 {
        self.schedule.rate(t)
    }

    /// Steps the main line runs, as planned now.
    pub fn end(&self) -> usize {
        self.schedule.end()
    }

    /// Called after each step with the steps run so far: brings the end forward when the
    /// budget says so.
    pub fn after_step(&mut self, steps_done: usize) {
        let Some(budget) = &self.budget else { return };
        if steps_done == BUDGET_PACE_STEPS {
            // the cap the pace affords, warm-up scaled with it; only the first steps' rates change
            let cap = self.schedule.end();
            let affordable = steps_done.saturating_add(budget.steps_left(steps_done));
            if affordable < cap {
                self.schedule = Schedule::new(self.base_rate, scaled_warm_up(self.warm_up, cap, affordable), affordable);
                self.reason = StopReason::TimeBudget;
            }
        } else if steps_done > BUDGET_PACE_STEPS && steps_done % BUDGET_CHECK_EVERY == 0 && self.schedule.finish_after(steps_done, budget.steps_left(steps_done)) {
            self.reason = StopReason::TimeBudget;
        }
    }

    /// Whether a branch decaying over `len` steps from step `steps_done` still ends before
    /// the main line, and the budget affords it next to the rest of the main line.
    pub fn has_room_for(&self, steps_done: usize, len: usize) -> bool {
        let rest = self.schedule.end().saturating_sub(steps_done);
        let in_budget = self.budget.as_ref().is_none_or(|b| b.steps_left(steps_done) >= len.saturating_add(rest));
        len < rest && in_budget
    }

    /// Why the main line ended when it ran to its end.
    pub fn reason(&self) -> StopReason {
        self.reason
    }
}

/// Steps a wall-clock budget still affords.
pub struct TimeBudget {
    start: Instant,
    seconds: f64,
}

impl TimeBudget {
    /// A budget of `seconds` starting now.
    pub fn start(seconds: f64) -> Self {
        Self { start: Instant::now(), seconds }
    }

    /// Further steps that fit in the budget at the pace of the `steps_done` steps so far
    /// (`usize::MAX` before any step).
    pub fn steps_left(&self, steps_done: usize) -> usize {
        if steps_done == 0 {
            return usize::MAX;
        }
        let elapsed = self.start.elapsed().as_secs_f64();
        let per_step = elapsed / steps_done as f64;
        ((self.seconds - elapsed).max(0.0) / per_step.max(1e-9)).floor() as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::network::Architecture;
    use rand::SeedableRng;

    #[test]
    fn mean_angle_of_hand_made_pairs() {
        let x = [1.0, 0.0, 0.0];
        let y = [0.0, 1.0, 0.0];
        let minus_x = [-1.0, 0.0, 0.0];
        assert_eq!(mean_angle_deg(&[x, x], &[x, x]), 0.0);
        // 90 and 180 degrees: mean 135
        assert!((mean_angle_deg(&[x, x], &[y, minus_x]) - 135.0).abs() < 1e-9);
        assert_eq!(mean_angle_deg(&[], &[]), 0.0);
    }

    #[test]
    fn branches_are_taken_at_growing_steps_and_agree_when_the_field_is_unchanged() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let arch = Architecture { hidden: 2, width: 16, skip: 0 };
        let mut net = Mlp::new(arch, 0.5, &mut rng);
        let points: Vec<[f32; 3]> = (0..50).map(|i| [i as f32 / 50.0 - 0.5, 0.1, -0.2]).collect();
        let params = ConvergenceParams { first: 100, growth: 1.5, decay_share: 0.2, threshold_deg: 0.5 };
        let mut watch = ConvergenceWatch::new(&net, &points, 20, params, &mut rng);
        assert_eq!(watch.probes.len(), 20);
        assert_eq!((watch.branch_due(99), watch.branch_due(100)), (None, Some(20)));
        assert!(!watch.judge(&net, 100, 20), "the first branch has nothing to agree with");
        assert_eq!((watch.branch_due(100), watch.branch_due(150)), (None, Some(30)));
        // a changed field disagrees
        for p in &mut net.params {
            *p = -*p;
        }
        assert!(!watch.judge(&net, 150, 30));
        assert!(watch.history[1].mean_deg.unwrap() > 1.0, "{:?}", watch.history);
        // the same field again agrees
        assert_eq!(watch.branch_due(225), Some(45));
        assert!(watch.judge(&net, 225, 45));
        assert_eq!(watch.history.iter().map(|c| (c.step, c.decay_steps)).collect::<Vec<_>>(), vec![(100, 20), (150, 30), (225, 45)]);
        assert!(watch.history[0].mean_deg.is_none() && watch.history[2].mean_deg.unwrap() < 1e-3);
    }

    #[test]
    fn a_spent_budget_affords_no_steps() {
        let budget = TimeBudget::start(0.0);
        assert_eq!(budget.steps_left(0), usize::MAX);
        assert_eq!(budget.steps_left(10), 0);
        let roomy = TimeBudget::start(1e6);
        assert!(roomy.steps_left(1) > 1_000);
    }

    #[test]
    fn branches_need_room_before_the_end() {
        let config = FitConfig { max_iter: 1_000, warm_up: 100, ..FitConfig::preset(crate::Preset::Tiny) };
        let plan = TrainingPlan::new(&config, None);
        assert!(plan.has_room_for(500, 400) && !plan.has_room_for(500, 500));
        assert_eq!((plan.end(), plan.reason()), (1_000, StopReason::MaxIter));
    }
}
