//! Progress reporting and cooperative cancellation for a running fit.

use crate::StopReason;
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// The stage a fit is in, in the order they run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    /// Normalizing the cloud, building the kd-tree and the query set Q.
    Sampling,
    /// Training the network.
    Fitting,
    /// Evaluating the field and aggregating normals (Eq. 12).
    Inference,
    /// Projecting points onto the surface (and refitting for extra rounds).
    Denoising,
    /// Extracting the zero level set.
    Meshing,
}

/// One progress report: stage, step within the stage, the latest total loss while fitting
/// and, once training ended, why.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Progress {
    /// Current stage.
    pub stage: Stage,
    /// Steps done in this stage.
    pub step: u64,
    /// Steps this stage will take.
    pub total_steps: u64,
    /// Latest total training loss (fitting stage only).
    pub loss: Option<f64>,
    /// Set once a round of training has ended, on its last fitting report and every later
    /// report: `converged` or `time_budget` when it stopped before `total_steps`.
    #[serde(default)]
    pub stop_reason: Option<StopReason>,
}

/// A callback receiving progress reports; called from the fitting thread.
pub type ProgressFn<'a> = &'a (dyn Fn(&Progress) + Sync);

/// A shared flag that asks a running fit to stop at its next check (every training step).
#[derive(Debug, Clone, Default)]
pub struct CancelToken(Arc<AtomicBool>);

impl CancelToken {
    /// A token that is not canceled.
    pub fn new() -> Self {
        Self::default()
    }

    /// Asks the fit to stop.
    pub fn cancel(&self) {
        self.0.store(true, Ordering::Relaxed);
    }

    /// True once `cancel` was called on any clone.
    pub fn is_canceled(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
}
