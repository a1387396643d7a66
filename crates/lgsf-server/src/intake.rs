//! Receiving a job: the multipart upload is streamed to a staging file (hashed and counted
//! on the way, never held whole in memory), fsynced, then parsed and checked with lgsf-io
//! and `FitConfig` before any job row exists; the worker loads the cloud for a fit with the
//! same `lgsf_io::read_point_cloud_named`.

use crate::problem::Problem;
use axum::extract::multipart::{Field, Multipart};
use axum::http::StatusCode;
use lgsf_io::{ErrorKind, IoError};
use sha2::{Digest, Sha256};
use std::future::Future;
use std::path::{Path, PathBuf};
use std::time::Duration;
use tokio::io::AsyncWriteExt as _;

/// Most bytes of a rejected body read (and dropped) before answering.
const DRAIN_BYTES: u64 = 1 << 20;
/// Largest accepted `params` / `webhook` field.
const MAX_TEXT_FIELD: usize = 64 * 1024;
/// Longest accepted file name (bytes); longer ones are cut at a character boundary.
const MAX_FILE_NAME: usize = 255;

/// Awaits the next piece of a request body: 408 `upload_stalled` when none comes within
/// `idle`, so a client that stops sending (or trickles) cannot hold a connection and a
/// staging file for ever.
async fn within<T>(idle: Duration, next: impl Future<Output = T>) -> Result<T, Problem> {
    tokio::time::timeout(idle, next).await.map_err(|_| {
        Problem::new(
            StatusCode::REQUEST_TIMEOUT,
            "upload_stalled",
            format!("the request body stalled: nothing arrived for {} s", idle.as_secs_f64()),
        )
    })
}

/// A received, fsynced upload in the staging area (removed on drop unless committed).
#[derive(Debug)]
pub struct Upload {
    /// The staging file.
    pub staged: PathBuf,
    /// The client's file name, without directories.
    pub file_name: String,
    /// Size of the file.
    pub bytes: u64,
    /// The `params` field, if sent.
    pub params: Option<String>,
    /// The `webhook` field, if sent.
    pub webhook: Option<String>,
    /// sha256 over file, params and webhook (for `Idempotency-Key`).
    pub hash: String,
    committed: bool,
}

impl Upload {
    /// Marks the staged file as moved away, so drop does not delete it.
    pub fn committed(mut self) {
        self.committed = true;
    }
}

impl Drop for Upload {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_file(&self.staged);
        }
    }
}

/// The uploads this process is receiving and checking now: counted against the queue's room
/// (so that many uploads arriving at once cannot all pass an empty queue's check), and the
/// cloud checks, which parse whole files, limited to one per core (so that 50 of them at
/// once queue up instead of starving the server's other requests).
#[derive(Debug)]
pub struct Intake {
    receiving: std::sync::atomic::AtomicU64,
    checks: std::sync::Arc<tokio::sync::Semaphore>,
}

impl Default for Intake {
    fn default() -> Self {
        let cores = std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get);
        Self { receiving: std::sync::atomic::AtomicU64::new(0), checks: std::sync::Arc::new(tokio::sync::Semaphore::new(cores)) }
    }
}

/// One upload counted in [`Intake`] until dropped.
#[derive(Debug)]
pub struct Receiving<'a>(&'a Intake);

impl Drop for Receiving<'_> {
    fn drop(&mut self) {
        self.0.receiving.fetch_sub(1, std::sync::atomic::Ordering::Relaxed);
    }
}

impl Intake {
    /// Counts one more upload; returns it with how many others were already being received.
    pub fn receive(&self) -> (Receiving<'_>, u64) {
        let others = self.receiving.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        (Receiving(self), others)
    }

    /// Waits for a turn to check a cloud; the turn ends when the permit drops (move it into
    /// the blocking task that checks).
    pub async fn check_turn(&self) -> tokio::sync::OwnedSemaphorePermit {
        self.checks.clone().acquire_owned().await.expect("the check semaphore is never closed")
    }
}

/// How a body is read: at most `max_bytes` of file, and no pause longer than `idle`.
#[derive(Debug, Clone, Copy)]
pub struct Limits {
    /// Largest file.
    pub max_bytes: u64,
    /// Longest wait for the next piece of the body.
    pub idle: Duration,
}

/// Reads the multipart body: `file` goes to `staged` (at most `max_bytes`), `params` and
/// `webhook` are small text fields. Removes the partial file on any error.
pub async fn receive(mut multipart: Multipart, staged: PathBuf, limits: Limits) -> Result<Upload, Problem> {
    let result = receive_fields(&mut multipart, staged, limits).await;
    if result.is_err() {
        drain(&mut multipart, DRAIN_BYTES, limits.idle).await;
    }
    result
}

/// Reads and discards the rest of a request body (at most `budget` bytes, no pause longer
/// than `idle`), so that a client still sending gets the error answer rather than a reset
/// connection.
pub async fn drain(multipart: &mut Multipart, mut budget: u64, idle: Duration) {
    while let Ok(Ok(Some(field))) = within(idle, multipart.next_field()).await {
        budget = drain_field(field, budget, idle).await;
        if budget == 0 {
            return;
        }
    }
}

async fn drain_field(mut field: Field<'_>, mut budget: u64, idle: Duration) -> u64 {
    while let Ok(Ok(Some(chunk))) = within(idle, field.chunk()).await {
        budget = budget.saturating_sub(chunk.len() as u64);
        if budget == 0 {
            break;
        }
    }
    budget
}

async fn receive_fields(multipart: &mut Multipart, staged: PathBuf, limits: Limits) -> Result<Upload, Problem> {
    let mut upload = Upload {
        staged,
        file_name: String::new(),
        bytes: 0,
        params: None,
        webhook: None,
        hash: String::new(),
        committed: false,
    };
    let mut file_hash = None;
    while let Some(field) = within(limits.idle, multipart.next_field()).await?.map_err(multipart_problem)? {
        match field.name().unwrap_or_default() {
            "file" if file_hash.is_none() => {
                upload.file_name = field.file_name().map_or_else(|| "upload".to_owned(), clean_file_name);
                let (bytes, hash) = stream_file(field, &upload.staged, limits).await?;
                upload.bytes = bytes;
                file_hash = Some(hash);
            }
            "file" => return Err(Problem::bad_request("duplicate_field", "more than one `file` field")),
            "params" => upload.params = Some(text_field(field, "params", limits.idle).await?),
            "webhook" => upload.webhook = Some(text_field(field, "webhook", limits.idle).await?),
            other => {
                return Err(Problem::bad_request(
                    "unknown_field",
                    format!("unknown multipart field `{other}` (expected file, params, webhook)"),
                ))
            }
        }
    }
    let Some(file_hash) = file_hash else {
        return Err(Problem::bad_request("missing_file", "the multipart field `file` is required"));
    };
    let mut hasher = Sha256::new();
    for part in [Some(file_hash.as_slice()), upload.params.as_deref().map(str::as_bytes), upload.webhook.as_deref().map(str::as_bytes)] {
        let part = part.unwrap_or(b"\0none");
        hasher.update((part.len() as u64).to_le_bytes());
        hasher.update(part);
    }
    upload.hash = hex(&hasher.finalize());
    Ok(upload)
}

/// The client's file name as a name, not a path: its last component, control characters
/// replaced by `_`, at most [`MAX_FILE_NAME`] bytes; `upload` when nothing is left.
fn clean_file_name(name: &str) -> String {
    let last = name.rsplit(['/', '\\']).next().unwrap_or_default();
    let mut clean: String = last.chars().map(|c| if c.is_control() { '_' } else { c }).collect();
    while clean.len() > MAX_FILE_NAME {
        clean.pop();
    }
    match clean.as_str() {
        "" | "." | ".." => "upload".to_owned(),
        _ => clean,
    }
}

async fn stream_file(mut field: Field<'_>, path: &Path, limits: Limits) -> Result<(u64, Vec<u8>), Problem> {
    let mut file = tokio::fs::File::create(path).await?;
    let mut hasher = Sha256::new();
    let mut bytes = 0u64;
    while let Some(chunk) = within(limits.idle, field.chunk()).await?.map_err(multipart_problem)? {
        bytes += chunk.len() as u64;
        if bytes > limits.max_bytes {
            drain_field(field, DRAIN_BYTES, limits.idle).await;
            return Err(too_large(limits.max_bytes));
        }
        hasher.update(&chunk);
        file.write_all(&chunk).await?;
    }
    // tokio's File writes in the background: flush reports a failed write (a full disk),
    // which sync_all alone would drop, leaving a silently truncated upload
    file.flush().await?;
    file.sync_all().await?;
    Ok((bytes, hasher.finalize().to_vec()))
}

async fn text_field(mut field: Field<'_>, name: &str, idle: Duration) -> Result<String, Problem> {
    let mut text = Vec::new();
    while let Some(chunk) = within(idle, field.chunk()).await?.map_err(multipart_problem)? {
        if text.len() + chunk.len() > MAX_TEXT_FIELD {
            return Err(Problem::new(
                StatusCode::PAYLOAD_TOO_LARGE,
                "field_too_large",
                format!("`{name}` is longer than {MAX_TEXT_FIELD} bytes"),
            ));
        }
        text.extend_from_slice(&chunk);
    }
    String::from_utf8(text).map_err(|_| Problem::bad_request("invalid_field", format!("`{name}` is not UTF-8")))
}

/// 413 `upload_too_large`.
pub fn too_large(max_bytes: u64) -> Problem {
    Problem::new(StatusCode::PAYLOAD_TOO_LARGE, "upload_too_large", format!("the upload exceeds {max_bytes} bytes"))
}

fn multipart_problem(e: axum::extract::multipart::MultipartError) -> Problem {
    if e.status() == StatusCode::PAYLOAD_TOO_LARGE {
        Problem::new(StatusCode::PAYLOAD_TOO_LARGE, "upload_too_large", e.body_text())
    } else {
        Problem::bad_request("invalid_multipart", e.body_text())
    }
}

/// The API answer for a cloud lgsf-io rejected: 415 unknown format, 422 unreadable or degenerate.
pub fn cloud_problem(e: &IoError) -> Problem {
    match e.kind() {
        ErrorKind::UnknownFormat => Problem::new(StatusCode::UNSUPPORTED_MEDIA_TYPE, "unsupported_format", e.to_string()),
        ErrorKind::Malformed => Problem::unprocessable("malformed_cloud", e.to_string()),
        ErrorKind::Degenerate => Problem::unprocessable("degenerate_cloud", e.to_string()),
        ErrorKind::Io => Problem::internal(e),
    }
}

/// Bytes as lowercase hexadecimal.
pub(crate) fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

#[cfg(test)]
mod tests {
    use super::clean_file_name;

    #[test]
    fn file_names_are_names_not_paths() {
        assert_eq!(clean_file_name("../../etc/passwd"), "passwd");
        assert_eq!(clean_file_name("C:\\scans\\a.ply"), "a.ply");
        assert_eq!(clean_file_name("a\u{7}b\nc.ply"), "a_b_c.ply");
        assert_eq!(clean_file_name("dir/.."), "upload");
        assert_eq!(clean_file_name(""), "upload");
        let long = "é".repeat(200);
        let cut = clean_file_name(&long);
        assert!(cut.len() <= 255 && cut.chars().all(|c| c == 'é'));
    }
}
