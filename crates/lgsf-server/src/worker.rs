//! Workers and the rescuer. Each of `workers` tokio tasks claims a job, runs the fit on a
//! blocking thread (`FitConfig::threads = threads_per_job`) and, while it runs, writes the
//! latest progress and a heartbeat at most every `progress_interval` (heartbeat alone every
//! `heartbeat_interval`), relays cancellation, and finishes the job with its claim token.
//! The rescuer re-queues jobs with stale heartbeats and purges expired results.

use crate::sse::JobEvent;
use crate::store::{now_ms, Finish, JobRow};
use crate::AppState;
use lgsf_fit::{CancelToken, FitError, Progress};
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tracing::Instrument as _;

/// How long an idle worker sleeps before polling the queue again (new jobs also wake it).
const IDLE_POLL: Duration = Duration::from_secs(1);
/// How long an interrupted fit may take to notice its cancel token at shutdown.
const CANCEL_GRACE: Duration = Duration::from_secs(5);

/// The cancel handles of the fits running in this process.
#[derive(Debug, Default)]
pub struct Running {
    jobs: Mutex<HashMap<String, RunningJob>>,
}

#[derive(Debug, Clone)]
struct RunningJob {
    token: CancelToken,
    user_canceled: Arc<AtomicBool>,
}

impl Running {
    fn register(&self, id: &str) -> RunningJob {
        let job = RunningJob { token: CancelToken::new(), user_canceled: Arc::default() };
        self.jobs.lock().expect("running lock").insert(id.to_owned(), job.clone());
        job
    }

    fn unregister(&self, id: &str) {
        self.jobs.lock().expect("running lock").remove(id);
    }

    /// Cancels the fit of job `id` if it runs here (the fit stops at its next step).
    pub fn cancel(&self, id: &str) {
        if let Some(job) = self.jobs.lock().expect("running lock").get(id) {
            job.user_canceled.store(true, Ordering::Relaxed);
            job.token.cancel();
        }
    }
}

/// Runs one worker until shutdown.
pub async fn worker_loop(state: Arc<AppState>, index: usize) {
    let mut shutdown = state.shutdown.clone();
    while !*shutdown.borrow() {
        let token = uuid::Uuid::new_v4().to_string();
        match state.store.claim(&token, now_ms()).await {
            Ok(Some(row)) => {
                let span = tracing::info_span!("job", job_id = %row.id, attempt = row.attempt, worker = index);
                run_job(&state, row, &token).instrument(span).await;
            }
            Ok(None) => {
                tokio::select! {
                    () = state.queue.notified() => {}
                    () = tokio::time::sleep(IDLE_POLL) => {}
                    _ = shutdown.changed() => {}
                }
            }
            Err(e) => {
                tracing::error!(error = %e, "claiming a job failed");
                tokio::time::sleep(IDLE_POLL).await;
            }
        }
    }
    tracing::debug!(worker = index, "worker stopped");
}

/// Why a fit thread returned without results.
enum RunError {
    Canceled,
    Failed(String),
}

/// Loads the cloud, fits it and writes the artifacts (blocking).
fn execute(
    state: &AppState,
    row: &JobRow,
    progress: &(dyn Fn(&Progress) + Sync),
    cancel: &CancelToken,
) -> Result<Vec<lgsf_fit::Artifact>, RunError> {
    let params: serde_json::Value = serde_json::from_str(&row.params).map_err(|e| RunError::Failed(e.to_string()))?;
    let (mut config, init_from) = crate::api::job_config(&params).map_err(RunError::Failed)?;
    let init = match init_from {
        Some(source) => Some(lgsf_fit::read_field(&state.artifacts.init_path(&row.id)).map_err(|e| {
            // the message names no server path
            let why = match e {
                lgsf_fit::FieldError::Io { error, .. } => error.to_string(),
                other => other.to_string(),
            };
            RunError::Failed(format!("the field this job starts from (of job {source}) cannot be read: {why}"))
        })?),
        None => None,
    };
    config.threads = state.config.threads_per_job;
    if config.time_budget_s.is_none() {
        config.time_budget_s = state.config.default_time_budget.map(|d| d.as_secs_f64());
    }
    let cloud = lgsf_io::read_point_cloud_named(&state.artifacts.input_path(&row.id), &row.input_name)
        .map_err(|e| RunError::Failed(e.to_string()))?;
    // An earlier attempt that died may have left some files; start from an empty folder.
    let results = state.artifacts.results_dir(&row.id);
    match std::fs::remove_dir_all(&results) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(RunError::Failed(format!("clearing results: {e}"))),
        _ => {}
    }
    let output = lgsf_fit::fit_from(&cloud, &config, init.as_ref(), progress, cancel).map_err(|e| match e {
        FitError::Canceled => RunError::Canceled,
        other => RunError::Failed(other.to_string()),
    })?;
    lgsf_fit::write_artifacts(&cloud, &output, &format!("job {}", row.id), &results)
        .map_err(|e| RunError::Failed(format!("writing results: {e}")))
}

async fn run_job(state: &Arc<AppState>, row: JobRow, token: &str) {
    let id = row.id.clone();
    let started = Instant::now();
    let wait = Duration::from_millis(u64::try_from(now_ms() - row.enqueued_at).unwrap_or(0));
    state.metrics.job_started(wait);
    state.job_changed(&row);
    tracing::info!(queue_wait_ms = wait.as_millis() as u64, "fit started");

    let handle = state.running.register(&id);
    let latest: Arc<Mutex<Option<Progress>>> = Arc::default();
    let fit = {
        let (state, row, latest, cancel) = (state.clone(), row.clone(), latest.clone(), handle.token.clone());
        let span = tracing::Span::current();
        tokio::task::spawn_blocking(move || {
            let _entered = span.enter();
            let report = |p: &Progress| *latest.lock().expect("progress lock") = Some(p.clone());
            execute(&state, &row, &report, &cancel)
        })
    };
    tokio::pin!(fit);

    let mut ticker = tokio::time::interval(state.config.progress_interval);
    ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut shutdown = state.shutdown.clone();
    let mut deadline: Option<tokio::time::Instant> = None;
    let mut pulse = Pulse { written: None, last_beat: Instant::now() };
    let (mut lost, mut interrupted) = (false, false);
    let result = loop {
        tokio::select! {
            result = &mut fit => break result,
            _ = ticker.tick() => {
                if !lost && !pulse.tick(state, &id, token, &latest, &handle).await {
                    tracing::warn!("claim lost (job rescued or finished elsewhere); stopping the fit");
                    lost = true;
                    handle.token.cancel();
                }
            }
            _ = shutdown.changed(), if deadline.is_none() => {
                deadline = Some(tokio::time::Instant::now() + state.config.shutdown_timeout);
                tracing::info!(timeout = ?state.config.shutdown_timeout, "shutting down; waiting for the running fit");
            }
            () = sleep_until(deadline), if deadline.is_some() => {
                if interrupted {
                    tracing::warn!("the fit ignores cancellation; re-queueing it anyway");
                    break Ok(Err(RunError::Canceled));
                }
                tracing::warn!("shutdown timeout; interrupting the fit to re-queue it");
                interrupted = true;
                handle.token.cancel();
                deadline = Some(tokio::time::Instant::now() + CANCEL_GRACE);
            }
        }
    };
    state.running.unregister(&id);
    let took = started.elapsed();

    let user_canceled = handle.user_canceled.load(Ordering::Relaxed);
    let finish = match result {
        _ if lost => {
            state.metrics.job_ended("lost", took);
            return;
        }
        Ok(Ok(artifacts)) => Finish::Succeeded { results: serde_json::to_string(&artifacts).expect("artifacts serialize") },
        Ok(Err(RunError::Canceled)) if interrupted && !user_canceled => {
            state.metrics.job_ended("released", took);
            match state.store.release(&id, token).await {
                Ok(Some(row)) => {
                    tracing::info!("fit interrupted by shutdown; job re-queued");
                    state.job_changed(&row);
                }
                Ok(None) => tracing::warn!("claim lost before re-queueing"),
                Err(e) => tracing::error!(error = %e, "re-queueing failed; the rescuer will pick the job up"),
            }
            return;
        }
        Ok(Err(RunError::Canceled)) => Finish::Canceled,
        Ok(Err(RunError::Failed(error))) => Finish::Failed { error },
        Err(join) => Finish::Failed { error: format!("the fit panicked: {}", panic_message(join)) },
    };
    let outcome = match &finish {
        Finish::Succeeded { .. } => "succeeded",
        Finish::Failed { .. } => "failed",
        Finish::Canceled => "canceled",
    };
    state.metrics.job_ended(outcome, took);
    match state.store.finish(&id, token, &finish, now_ms()).await {
        Ok(Some(row)) => {
            tracing::info!(outcome, seconds = took.as_secs_f64(), error = row.error.as_deref(), "fit ended");
            state.job_changed(&row);
        }
        Ok(None) => tracing::warn!(outcome, "claim lost; result discarded"),
        Err(e) => tracing::error!(error = %e, "recording the result failed; the rescuer will retry the job"),
    }
}

/// The heartbeat / progress writer of one running job.
struct Pulse {
    /// The progress last written to the row.
    written: Option<Progress>,
    last_beat: Instant,
}

impl Pulse {
    /// Writes the latest progress if it changed (else a bare heartbeat once
    /// `heartbeat_interval` passed), publishes it, and relays a cancel request from the
    /// row to the fit. Returns false when the claim is lost.
    async fn tick(&mut self, state: &AppState, id: &str, token: &str, latest: &Mutex<Option<Progress>>, handle: &RunningJob) -> bool {
        let current = latest.lock().expect("progress lock").clone();
        let changed = current.is_some() && current != self.written;
        if !changed && self.last_beat.elapsed() < state.config.heartbeat_interval {
            return true;
        }
        let progress = current.as_ref().filter(|_| changed).map(|p| serde_json::to_value(p).expect("progress serializes"));
        let text = progress.as_ref().map(serde_json::Value::to_string);
        match state.store.heartbeat(id, token, text.as_deref(), now_ms()).await {
            Ok(Some(beat)) => {
                self.last_beat = Instant::now();
                if let Some(progress) = &progress {
                    state.hub.publish(id, JobEvent::progress(beat.event_seq, progress));
                    self.written = current;
                }
                if beat.cancel_requested && !handle.user_canceled.swap(true, Ordering::Relaxed) {
                    handle.token.cancel();
                }
                true
            }
            Ok(None) => false,
            Err(e) => {
                // The rescuer decides after `stale_after`; keep fitting meanwhile.
                tracing::error!(error = %e, "heartbeat failed");
                true
            }
        }
    }
}

async fn sleep_until(deadline: Option<tokio::time::Instant>) {
    match deadline {
        Some(at) => tokio::time::sleep_until(at).await,
        None => std::future::pending().await,
    }
}

fn panic_message(join: tokio::task::JoinError) -> String {
    match join.try_into_panic() {
        Ok(payload) => payload
            .downcast_ref::<&str>()
            .map(|s| (*s).to_owned())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown panic".into()),
        Err(join) => join.to_string(),
    }
}

/// Re-queues processing jobs left by a dead process (all of them: run once at start-up,
/// before any worker claims) and removes job folders that have no row.
pub async fn startup_recovery(state: &AppState) -> Result<(), crate::ServerError> {
    let rescued = state.store.rescue(i64::MAX, now_ms()).await?;
    if !rescued.is_empty() {
        tracing::warn!(count = rescued.len(), "re-queued jobs left processing by a previous process");
        state.metrics.rescued(rescued.len());
    }
    for id in state.artifacts.job_ids()? {
        if !state.store.exists(&id).await? {
            tracing::info!(job_id = %id, "removing job folder without a job row");
            state.artifacts.remove(&id)?;
        }
    }
    Ok(())
}

/// Every `heartbeat_interval`: rescue jobs whose heartbeat is older than `stale_after`,
/// and purge finished jobs older than `keep_results`.
pub async fn rescuer_loop(state: Arc<AppState>) {
    let mut shutdown = state.shutdown.clone();
    let mut ticker = tokio::time::interval(state.config.heartbeat_interval);
    loop {
        tokio::select! {
            _ = ticker.tick() => {}
            _ = shutdown.changed() => return,
        }
        let now = now_ms();
        let stale_ms = i64::try_from(state.config.stale_after.as_millis()).unwrap_or(i64::MAX);
        match state.store.rescue(now - stale_ms, now).await {
            Ok(rows) => {
                for row in &rows {
                    tracing::warn!(job_id = %row.id, status = row.status().as_str(), "rescued a job with a stale heartbeat");
                    state.job_changed(row);
                }
                state.metrics.rescued(rows.len());
            }
            Err(e) => tracing::error!(error = %e, "rescue failed"),
        }
        if let Some(keep) = state.config.keep_results {
            let cutoff = now - i64::try_from(keep.as_millis()).unwrap_or(i64::MAX);
            match state.store.purge_finished_before(cutoff).await {
                Ok(ids) => {
                    for id in ids {
                        tracing::info!(job_id = %id, "purged expired job");
                        if let Err(e) = state.artifacts.remove(&id) {
                            tracing::error!(job_id = %id, error = %e, "removing artifacts failed");
                        }
                    }
                }
                Err(e) => tracing::error!(error = %e, "purge failed"),
            }
        }
    }
}
