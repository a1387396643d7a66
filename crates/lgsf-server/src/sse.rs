//! Live job events: a [`Hub`] of per-job tokio broadcast channels fed by the workers and
//! the API, and the `GET /jobs/{id}/events` Server-Sent-Events stream (snapshot on connect,
//! `status` / `progress` / final event, ids from the job's `event_seq`, `Last-Event-ID`).
//! On a shared store the hub is fed by other hosts too (`relay`), and a stream that heard
//! nothing for [`RESYNC_AFTER`] re-reads its job's row, in case an announcement was missed.

use crate::api::job_json;
use crate::problem::Problem;
use crate::store::{JobRow, JobStatus};
use crate::AppState;
use axum::extract::{Path, State};
use axum::http::{HeaderMap, StatusCode};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use std::collections::HashMap;
use std::convert::Infallible;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::sync::{broadcast, mpsc};
use tokio_stream::wrappers::ReceiverStream;
use tokio_stream::StreamExt as _;

/// Quiet time after which a stream on a shared store re-reads its job's row.
const RESYNC_AFTER: Duration = Duration::from_secs(5);

/// One event of a job, as sent to subscribers.
#[derive(Debug, Clone)]
pub struct JobEvent {
    /// The job's `event_seq` after the change (the SSE id).
    pub seq: i64,
    /// SSE event name: `snapshot`, `status`, `progress`, `completed`, `failed`, `canceled`.
    pub name: &'static str,
    /// JSON payload.
    pub data: serde_json::Value,
}

impl JobEvent {
    /// The event announcing `row`'s current state: the final event for a terminal job,
    /// else a `status` event.
    pub fn for_row(row: &JobRow) -> Self {
        let status = row.status();
        let name = match status {
            JobStatus::Succeeded => "completed",
            JobStatus::Failed => "failed",
            JobStatus::Canceled => "canceled",
            JobStatus::Enqueued | JobStatus::Processing => "status",
        };
        let data = if status.is_terminal() {
            job_json(row, None)
        } else {
            let time = crate::api::rfc3339;
            serde_json::json!({"id": row.id, "status": status, "attempt": row.attempt,
                               "cancel_requested": row.cancel_requested, "started_at": time(row.started_at),
                               "error": row.error})
        };
        Self { seq: row.event_seq, name, data }
    }

    /// A progress event.
    pub fn progress(seq: i64, progress: &serde_json::Value) -> Self {
        Self { seq, name: "progress", data: progress.clone() }
    }

    fn is_final(&self) -> bool {
        matches!(self.name, "completed" | "failed" | "canceled")
    }

    fn to_sse(&self) -> Event {
        Event::default().event(self.name).id(self.seq.to_string()).data(self.data.to_string())
    }
}

/// Per-job broadcast channels; a channel exists while someone listens.
#[derive(Debug, Default)]
pub struct Hub {
    channels: Mutex<HashMap<String, broadcast::Sender<JobEvent>>>,
}

impl Hub {
    fn subscribe(&self, id: &str) -> broadcast::Receiver<JobEvent> {
        let mut channels = self.channels.lock().expect("hub lock");
        channels.entry(id.to_owned()).or_insert_with(|| broadcast::channel(64).0).subscribe()
    }

    /// Sends `event` to the job's subscribers, if any.
    pub fn publish(&self, id: &str, event: JobEvent) {
        if let Some(sender) = self.channels.lock().expect("hub lock").get(id) {
            let _ = sender.send(event);
        }
    }

    /// True when someone on this host listens to job `id`.
    pub fn has_subscribers(&self, id: &str) -> bool {
        self.channels.lock().expect("hub lock").get(id).is_some_and(|s| s.receiver_count() > 0)
    }

    fn release(&self, id: &str) {
        let mut channels = self.channels.lock().expect("hub lock");
        if channels.get(id).is_some_and(|s| s.receiver_count() == 0) {
            channels.remove(id);
        }
    }
}

/// `GET /jobs/{id}/events`.
pub async fn events(State(state): State<Arc<AppState>>, Path(id): Path<String>, headers: HeaderMap) -> Result<Response, Problem> {
    let last_seen: i64 = headers
        .get("last-event-id")
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or(-1);
    let rx = state.hub.subscribe(&id);
    let row = match state.store.get(&id).await {
        Ok(Some(row)) => row,
        other => {
            drop(rx);
            state.hub.release(&id);
            return Err(other.map_or_else(Problem::from, |_| Problem::job_not_found(&id)));
        }
    };
    if row.status().is_terminal() && last_seen >= row.event_seq {
        drop(rx);
        state.hub.release(&id);
        // 204 tells an EventSource that the stream is over and not to reconnect.
        return Ok(StatusCode::NO_CONTENT.into_response());
    }
    let (tx, out) = mpsc::channel(16);
    tokio::spawn(pump(state, row, last_seen, rx, tx));
    let stream = ReceiverStream::new(out).map(|e: JobEvent| Ok::<_, Infallible>(e.to_sse()));
    Ok(Sse::new(stream).keep_alive(KeepAlive::new().interval(Duration::from_secs(15))).into_response())
}

/// Feeds one subscriber: snapshot, then live events newer than what it has seen.
async fn pump(
    state: Arc<AppState>,
    row: JobRow,
    mut seen: i64,
    mut rx: broadcast::Receiver<JobEvent>,
    tx: mpsc::Sender<JobEvent>,
) {
    let id = row.id.clone();
    let mut shutdown = state.shutdown.clone();
    let mut next = Some(snapshot(&row));
    let shared = state.store.is_shared();
    loop {
        if let Some(event) = next.take() {
            if event.seq > seen || event.is_final() {
                seen = seen.max(event.seq);
                let last = event.is_final();
                if tx.send(event).await.is_err() || last {
                    break;
                }
            }
        }
        tokio::select! {
            received = rx.recv() => match received {
                Ok(event) => next = Some(event),
                Err(_) => match state.store.get(&id).await {
                    // Lagged or closed: resynchronise from the row.
                    Ok(Some(row)) => next = Some(snapshot(&row)),
                    _ => break,
                },
            },
            () = tokio::time::sleep(RESYNC_AFTER), if shared => match state.store.get(&id).await {
                Ok(Some(row)) => next = Some(snapshot(&row)),
                Ok(None) => break,
                Err(e) => tracing::warn!(job_id = %id, error = %e, "re-reading a job for its event stream failed"),
            },
            _ = shutdown.changed() => break,
            () = tx.closed() => break,
        }
    }
    drop(rx);
    state.hub.release(&id);
}

/// The first event of a stream: the final event of a terminal job, else the whole job.
fn snapshot(row: &JobRow) -> JobEvent {
    if row.status().is_terminal() {
        JobEvent::for_row(row)
    } else {
        JobEvent { seq: row.event_seq, name: "snapshot", data: job_json(row, None) }
    }
}
