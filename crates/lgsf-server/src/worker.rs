//! Workers and maintenance. Each of `workers` tokio tasks claims a job, fetches its files
//! from the artifact store, runs the fit on a blocking thread (`FitConfig::threads =
//! threads_per_job`) and, while it runs, writes the latest progress and a heartbeat at most
//! every `progress_interval` (heartbeat alone every `heartbeat_interval`), relays
//! cancellation, stores the results under the attempt's prefix and finishes the job with
//! its claim token. Maintenance (rescuing jobs with stale heartbeats, purging expired
//! results, removing files without a row) runs on the one host holding the store's lease.

use crate::artifacts::Workspace;
use crate::sse::JobEvent;
use crate::store::{now_ms, Finish, JobRow, Lease};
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
/// On a shared store, files of a job without a row are removed once the job's id (a
/// UUIDv7, stamped when the upload was accepted) is this old: younger ones may be uploads
/// whose row another API host is about to insert.
const ORPHAN_AGE: Duration = Duration::from_secs(3600);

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

/// What a fit needs, resolved and fetched before it starts.
struct JobFiles {
    workspace: Workspace,
    /// The job's fit configuration, from its params.
    config: lgsf_fit::FitConfig,
    /// The stored field the job starts from, with the job it came from.
    init: Option<(String, bytes::Bytes)>,
}

/// Resolves the params of the attempt `row` holds and fetches its input and, when the
/// params ask for one, its initial field.
async fn fetch(state: &AppState, row: &JobRow) -> Result<JobFiles, String> {
    let params: serde_json::Value = serde_json::from_str(&row.params).map_err(|e| e.to_string())?;
    let (config, init_from) = crate::api::job_config(&params)?;
    let workspace = state.artifacts.workspace(&row.id, row.attempt).await.map_err(|e| format!("reading the job's input: {e}"))?;
    let init = match init_from {
        Some(source) => {
            let stored = state.artifacts.init_field(&row.id).await.map_err(|e| format!("reading the job's initial field: {e}"))?;
            let bytes = stored.ok_or_else(|| {
                format!("the field this job starts from (of job {source}) cannot be read: it was not stored with the job")
            })?;
            Some((source, bytes))
        }
        None => None,
    };
    Ok(JobFiles { workspace, config, init })
}

/// Loads the cloud, fits it and writes the artifacts (blocking).
fn execute(
    state: &AppState,
    row: &JobRow,
    files: &JobFiles,
    progress: &(dyn Fn(&Progress) + Sync),
    cancel: &CancelToken,
) -> Result<Vec<lgsf_fit::Artifact>, RunError> {
    let init = match &files.init {
        Some((source, bytes)) => Some(lgsf_fit::field_from_bytes(bytes).map_err(|e| {
            RunError::Failed(format!("the field this job starts from (of job {source}) cannot be read: {e}"))
        })?),
        None => None,
    };
    let mut config = files.config.clone();
    config.threads = state.config.threads_per_job;
    if config.time_budget_s.is_none() {
        config.time_budget_s = state.config.default_time_budget.map(|d| d.as_secs_f64());
    }
    let cloud = lgsf_io::read_point_cloud_named(&files.workspace.input, &row.input_name)
        .map_err(|e| RunError::Failed(e.to_string()))?;
    let output = lgsf_fit::fit_from(&cloud, &config, init.as_ref(), progress, cancel).map_err(|e| match e {
        FitError::Canceled => RunError::Canceled,
        other => RunError::Failed(other.to_string()),
    })?;
    let results = &files.workspace.results;
    let mut written = lgsf_fit::write_artifacts(&cloud, &output, &format!("job {}", row.id), results)
        .map_err(|e| RunError::Failed(format!("writing results: {e}")))?;
    // the preview serves the dashboard only: without it the job still has its results
    match crate::preview::write_preview(&cloud, &output, results) {
        Ok(preview) => written.push(preview),
        Err(e) => tracing::warn!(error = %e, "writing the dashboard preview failed; the job has none"),
    }
    Ok(written)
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
    // Fetching, fitting and storing all run under the heartbeat below: a large upload or
    // download never makes the job look abandoned.
    let fit = {
        let (state, row, latest, cancel) = (state.clone(), row.clone(), latest.clone(), handle.token.clone());
        let span = tracing::Span::current();
        async move {
            let files = Arc::new(fetch(&state, &row).await.map_err(RunError::Failed)?);
            let fitted = {
                let (state, files) = (state.clone(), files.clone());
                tokio::task::spawn_blocking(move || {
                    let _entered = span.enter();
                    let report = |p: &Progress| *latest.lock().expect("progress lock") = Some(p.clone());
                    execute(&state, &row, &files, &report, &cancel)
                })
            };
            let artifacts = fitted.await.map_err(|join| RunError::Failed(format!("the fit panicked: {}", panic_message(join))))??;
            state.artifacts.publish(&files.workspace).await.map_err(|e| RunError::Failed(format!("storing results: {e}")))?;
            Ok((artifacts, files.workspace.prefix.clone()))
        }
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
                    break Err(RunError::Canceled);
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
        Ok((artifacts, prefix)) => {
            Finish::Succeeded { results: serde_json::to_string(&artifacts).expect("artifacts serialize"), prefix }
        }
        Err(RunError::Canceled) if interrupted && !user_canceled => {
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
        Err(RunError::Canceled) => Finish::Canceled,
        Err(RunError::Failed(error)) => Finish::Failed { error },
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

/// Re-queues processing jobs left by a dead process and removes job files that have no
/// row. Only for a store this process owns alone (SQLite), run once at start-up before any
/// worker claims or upload arrives: on a shared store the other hosts' jobs are live.
pub async fn startup_recovery(state: &AppState) -> Result<(), crate::ServerError> {
    let rescued = state.store.rescue(i64::MAX, now_ms()).await?;
    if !rescued.is_empty() {
        tracing::warn!(count = rescued.len(), "re-queued jobs left processing by a previous process");
        state.metrics.rescued(rescued.len());
    }
    remove_orphans(state, None).await?;
    Ok(())
}

/// Removes the files of jobs that have no row (older than `min_age` by their id, if given).
async fn remove_orphans(state: &AppState, min_age: Option<Duration>) -> Result<(), crate::ServerError> {
    let cutoff = min_age.map(|age| std::time::SystemTime::now() - age);
    for id in state.artifacts.job_ids().await? {
        let created = uuid::Uuid::parse_str(&id).ok().and_then(|u| u.get_timestamp()).map(|t| {
            let (secs, nanos) = t.to_unix();
            std::time::UNIX_EPOCH + Duration::new(secs, nanos)
        });
        if cutoff.is_some_and(|cutoff| created.is_none_or(|at| at > cutoff)) {
            continue;
        }
        if !state.store.exists(&id).await? {
            tracing::info!(job_id = %id, "removing job files without a job row");
            state.artifacts.remove(&id).await?;
        }
    }
    Ok(())
}

/// Every `heartbeat_interval`, on the host holding the store's lease: rescue jobs whose
/// heartbeat is older than `stale_after` and purge finished jobs older than
/// `keep_results`; on a shared store, also sweep files without a row, in a task of its
/// own, when this host takes the lease and every [`ORPHAN_AGE`] while it holds it.
pub async fn maintenance_loop(state: Arc<AppState>) {
    let mut shutdown = state.shutdown.clone();
    let mut ticker = tokio::time::interval(state.config.heartbeat_interval);
    let (mut lease, mut leading) = (Lease::default(), false);
    let mut swept: Option<Instant> = None;
    let sweeping = Arc::new(AtomicBool::new(false));
    loop {
        tokio::select! {
            _ = ticker.tick() => {}
            _ = shutdown.changed() => return,
        }
        let held = tokio::select! {
            held = state.store.hold_lease(&mut lease) => held,
            _ = shutdown.changed() => return,
        };
        if std::mem::replace(&mut leading, held) != held {
            tracing::info!(leading = held, "maintenance lease changed hands");
        }
        if !leading {
            continue;
        }
        if state.store.is_shared() && swept.is_none_or(|at| at.elapsed() >= ORPHAN_AGE) && !sweeping.swap(true, Ordering::AcqRel) {
            swept = Some(Instant::now());
            let (state, sweeping) = (state.clone(), sweeping.clone());
            tokio::spawn(async move {
                if let Err(e) = remove_orphans(&state, Some(ORPHAN_AGE)).await {
                    tracing::error!(error = %e, "removing job files without a row failed");
                }
                sweeping.store(false, Ordering::Release);
            });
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
                        if let Err(e) = state.artifacts.remove(&id).await {
                            tracing::error!(job_id = %id, error = %e, "removing artifacts failed");
                        }
                    }
                }
                Err(e) => tracing::error!(error = %e, "purge failed"),
            }
        }
    }
}
