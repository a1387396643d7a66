//! Changes made by other hosts of a shared store, as the database announces them: a job
//! that became claimable wakes one idle worker of this host, and a job's change reaches
//! this host's SSE subscribers of that job (read back from its row). Announcements can be
//! missed (a dropped connection); workers then fall back to polling the queue and event
//! streams to re-reading their job's row (`sse`).

use crate::sse::JobEvent;
use crate::store::{Change, Changes, JobStatus};
use crate::AppState;
use std::sync::Arc;
use std::time::Duration;

/// Pause after a failed read of the announcements before trying again.
const RETRY: Duration = Duration::from_secs(1);

/// Relays announcements until shutdown.
pub async fn relay_loop(state: Arc<AppState>, mut changes: Changes) {
    let mut shutdown = state.shutdown.clone();
    loop {
        let change = tokio::select! {
            change = changes.next() => change,
            _ = shutdown.changed() => return,
        };
        match change {
            Ok(Change::Enqueued) => state.queue.notify_one(),
            Ok(Change::Job { id, seq, progress_only }) => relay_job(&state, &id, seq, progress_only).await,
            Ok(Change::Missed) => tracing::warn!("the database connection for announcements dropped; reconnecting"),
            Err(e) => {
                tracing::warn!(error = %e, "reading announcements failed; retrying");
                tokio::time::sleep(RETRY).await;
            }
        }
    }
}

/// Publishes job `id`'s change to this host's subscribers, if it has any.
async fn relay_job(state: &AppState, id: &str, seq: i64, progress_only: bool) {
    if !state.hub.has_subscribers(id) {
        return;
    }
    let row = match state.store.get(id).await {
        Ok(Some(row)) if row.event_seq >= seq => row,
        Ok(_) => return,
        Err(e) => return tracing::warn!(job_id = %id, error = %e, "reading a changed job failed"),
    };
    let progress = row.progress.as_deref().and_then(|p| serde_json::from_str::<serde_json::Value>(p).ok());
    let event = match progress {
        Some(progress) if progress_only && row.status() == JobStatus::Processing => JobEvent::progress(row.event_seq, &progress),
        _ => JobEvent::for_row(&row),
    };
    state.hub.publish(id, event);
}
