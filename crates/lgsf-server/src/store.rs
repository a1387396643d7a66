//! The job store: one `jobs` table and one `job_attempts` table in SQLite (WAL,
//! `synchronous = FULL`), behind [`JobStore`]. The SQL is portable on purpose: a claim is
//! one `UPDATE ... RETURNING`, every worker write is guarded by the job's claim token,
//! timestamps are integer Unix milliseconds, so a PostgreSQL store is an addition.

use serde::Serialize;
use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePoolOptions, SqliteSynchronous};
use sqlx::SqlitePool;
use std::path::Path;
use std::str::FromStr;
use std::time::Duration;

/// A failure of the database.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// The database answered with an error.
    #[error("job store: {0}")]
    Db(#[from] sqlx::Error),
    /// Applying the migrations failed.
    #[error("job store migration: {0}")]
    Migrate(#[from] sqlx::migrate::MigrateError),
}

type Result<T> = std::result::Result<T, StoreError>;

/// The state of a job.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum JobStatus {
    /// Waiting for a worker.
    Enqueued,
    /// Claimed by a worker.
    Processing,
    /// Finished with results.
    Succeeded,
    /// Finished without results; `error` says why.
    Failed,
    /// Canceled on request.
    Canceled,
}

impl JobStatus {
    /// Every status, in lifecycle order.
    pub const ALL: [Self; 5] = [Self::Enqueued, Self::Processing, Self::Succeeded, Self::Failed, Self::Canceled];

    /// The name used in SQL and JSON.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Enqueued => "enqueued",
            Self::Processing => "processing",
            Self::Succeeded => "succeeded",
            Self::Failed => "failed",
            Self::Canceled => "canceled",
        }
    }

    /// True for succeeded, failed and canceled.
    pub fn is_terminal(self) -> bool {
        matches!(self, Self::Succeeded | Self::Failed | Self::Canceled)
    }
}

impl FromStr for JobStatus {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|status| status.as_str() == s)
            .ok_or_else(|| format!("unknown status `{s}` (enqueued, processing, succeeded, failed, canceled)"))
    }
}

/// One row of `jobs`.
#[derive(Debug, Clone, sqlx::FromRow)]
pub struct JobRow {
    /// UUIDv7 text.
    pub id: String,
    /// Status name (see [`JobRow::status`]).
    #[sqlx(rename = "status")]
    pub status_text: String,
    /// Submitted params JSON.
    pub params: String,
    /// Uploaded file name.
    pub input_name: String,
    /// Upload size.
    pub input_bytes: i64,
    /// Points in the upload.
    pub input_points: i64,
    /// `Idempotency-Key` of the creating request.
    pub idempotency_key: Option<String>,
    /// sha256 of the creating request's content.
    pub request_hash: String,
    /// Webhook URL.
    pub webhook: Option<String>,
    /// Attempts claimed so far.
    pub attempt: i64,
    /// Attempts allowed.
    pub max_attempts: i64,
    /// Claim token of the current attempt.
    pub claim_token: Option<String>,
    /// Last heartbeat (ms).
    pub heartbeat_at: Option<i64>,
    /// Cancellation was requested.
    pub cancel_requested: bool,
    /// Latest progress JSON.
    pub progress: Option<String>,
    /// Error message of a failed job.
    pub error: Option<String>,
    /// Artifacts JSON (`[{name, bytes}]`).
    pub results: Option<String>,
    /// Event sequence number (SSE ids).
    pub event_seq: i64,
    /// Creation time (ms).
    pub enqueued_at: i64,
    /// Start of the latest attempt (ms).
    pub started_at: Option<i64>,
    /// End time (ms).
    pub finished_at: Option<i64>,
}

impl JobRow {
    /// The parsed status (the CHECK constraint keeps the column valid).
    pub fn status(&self) -> JobStatus {
        self.status_text.parse().unwrap_or(JobStatus::Failed)
    }
}

/// One ended attempt.
#[derive(Debug, Clone, sqlx::FromRow)]
pub struct AttemptRow {
    /// Attempt number, from 1.
    pub attempt: i64,
    /// `succeeded`, `failed`, `canceled` or `lost` (worker died).
    pub outcome: String,
    /// Error message.
    pub error: Option<String>,
    /// Start (ms).
    pub started_at: Option<i64>,
    /// End (ms).
    pub ended_at: i64,
}

/// What a new job row holds.
#[derive(Debug, Clone)]
pub struct NewJob {
    /// UUIDv7 text.
    pub id: String,
    /// Submitted params JSON.
    pub params: String,
    /// Uploaded file name.
    pub input_name: String,
    /// Upload size.
    pub input_bytes: i64,
    /// Points in the upload.
    pub input_points: i64,
    /// `Idempotency-Key`.
    pub idempotency_key: Option<String>,
    /// sha256 of the request content.
    pub request_hash: String,
    /// Webhook URL.
    pub webhook: Option<String>,
    /// Attempts allowed.
    pub max_attempts: i64,
    /// Now (ms).
    pub enqueued_at: i64,
}

/// Result of [`JobStore::insert`].
#[derive(Debug)]
pub enum Inserted {
    /// The row was created.
    Created(JobRow),
    /// A row with the same idempotency key already existed.
    Existing(JobRow),
}

/// How an attempt ended, for [`JobStore::finish`].
#[derive(Debug, Clone)]
pub enum Finish {
    /// With these artifacts (JSON).
    Succeeded {
        /// `[{name, bytes}]`.
        results: String,
    },
    /// With this error.
    Failed {
        /// Message.
        error: String,
    },
    /// On request.
    Canceled,
}

/// What a cheap heartbeat learned.
#[derive(Debug, Clone, Copy)]
pub struct Beat {
    /// The job's event sequence after the write.
    pub event_seq: i64,
    /// Cancellation was requested (possibly by another process).
    pub cancel_requested: bool,
}

/// Milliseconds since the Unix epoch.
pub fn now_ms() -> i64 {
    let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
    i64::try_from(now.as_millis()).unwrap_or(i64::MAX)
}

static MIGRATOR: sqlx::migrate::Migrator = sqlx::migrate!("../../migrations");

const TERMINAL: &str = "('succeeded', 'failed', 'canceled')";

/// The job table and its state machine.
#[derive(Debug, Clone)]
pub struct JobStore {
    pool: SqlitePool,
}

impl JobStore {
    /// Opens (creating if needed) the database file, sets WAL and `synchronous = FULL`
    /// (every commit, job rows included, is fsynced before it returns) and migrates.
    pub async fn open(path: &Path) -> Result<Self> {
        let options = SqliteConnectOptions::new()
            .filename(path)
            .create_if_missing(true)
            .journal_mode(SqliteJournalMode::Wal)
            .synchronous(SqliteSynchronous::Full)
            .busy_timeout(Duration::from_secs(10));
        let pool = SqlitePoolOptions::new().max_connections(4).connect_with(options).await?;
        MIGRATOR.run(&pool).await?;
        Ok(Self { pool })
    }

    /// Inserts a job; with an idempotency key that exists already, returns that job.
    pub async fn insert(&self, job: &NewJob) -> Result<Inserted> {
        let created = sqlx::query_as::<_, JobRow>(
            "INSERT INTO jobs (id, status, params, input_name, input_bytes, input_points, idempotency_key,
                               request_hash, webhook, max_attempts, enqueued_at, event_seq)
             VALUES ($1, 'enqueued', $2, $3, $4, $5, $6, $7, $8, $9, $10, 1)
             ON CONFLICT (idempotency_key) DO NOTHING
             RETURNING *",
        )
        .bind(&job.id)
        .bind(&job.params)
        .bind(&job.input_name)
        .bind(job.input_bytes)
        .bind(job.input_points)
        .bind(&job.idempotency_key)
        .bind(&job.request_hash)
        .bind(&job.webhook)
        .bind(job.max_attempts)
        .bind(job.enqueued_at)
        .fetch_optional(&self.pool)
        .await?;
        if let Some(row) = created {
            return Ok(Inserted::Created(row));
        }
        let key = job.idempotency_key.as_deref().unwrap_or_default();
        match self.by_idempotency_key(key).await? {
            Some(row) => Ok(Inserted::Existing(row)),
            None => Err(StoreError::Db(sqlx::Error::RowNotFound)),
        }
    }

    /// The job with this id.
    pub async fn get(&self, id: &str) -> Result<Option<JobRow>> {
        Ok(sqlx::query_as("SELECT * FROM jobs WHERE id = $1").bind(id).fetch_optional(&self.pool).await?)
    }

    /// The job created with this idempotency key.
    pub async fn by_idempotency_key(&self, key: &str) -> Result<Option<JobRow>> {
        Ok(sqlx::query_as("SELECT * FROM jobs WHERE idempotency_key = $1")
            .bind(key)
            .fetch_optional(&self.pool)
            .await?)
    }

    /// Up to `limit` jobs, newest first, starting at id `from` (inclusive), optionally of one status.
    pub async fn list(&self, status: Option<JobStatus>, from: Option<&str>, limit: i64) -> Result<Vec<JobRow>> {
        Ok(sqlx::query_as(
            "SELECT * FROM jobs
             WHERE ($1 IS NULL OR status = $1) AND ($2 IS NULL OR id <= $2)
             ORDER BY id DESC LIMIT $3",
        )
        .bind(status.map(JobStatus::as_str))
        .bind(from)
        .bind(limit)
        .fetch_all(&self.pool)
        .await?)
    }

    /// Number of jobs per status.
    pub async fn count_by_status(&self) -> Result<Vec<(String, i64)>> {
        Ok(sqlx::query_as("SELECT status, COUNT(*) FROM jobs GROUP BY status").fetch_all(&self.pool).await?)
    }

    /// Number of enqueued jobs.
    pub async fn queue_depth(&self) -> Result<i64> {
        Ok(sqlx::query_scalar("SELECT COUNT(*) FROM jobs WHERE status = 'enqueued'").fetch_one(&self.pool).await?)
    }

    /// Ended attempts of a job, in order.
    pub async fn attempts(&self, id: &str) -> Result<Vec<AttemptRow>> {
        Ok(sqlx::query_as(
            "SELECT attempt, outcome, error, started_at, ended_at FROM job_attempts WHERE job_id = $1 ORDER BY attempt",
        )
        .bind(id)
        .fetch_all(&self.pool)
        .await?)
    }

    /// Claims the oldest enqueued job for the holder of `token` (one `UPDATE ... RETURNING`;
    /// on PostgreSQL the subquery gets `FOR UPDATE SKIP LOCKED`).
    pub async fn claim(&self, token: &str, now: i64) -> Result<Option<JobRow>> {
        Ok(sqlx::query_as(
            "UPDATE jobs SET status = 'processing', attempt = attempt + 1, claim_token = $1,
                    heartbeat_at = $2, started_at = $2, event_seq = event_seq + 1
             WHERE id = (SELECT id FROM jobs WHERE status = 'enqueued' ORDER BY enqueued_at, id LIMIT 1)
               AND status = 'enqueued'
             RETURNING *",
        )
        .bind(token)
        .bind(now)
        .fetch_optional(&self.pool)
        .await?)
    }

    /// Records a heartbeat, and `progress` (JSON) when given. `None`: the claim is lost
    /// (the job was rescued or finished elsewhere); the worker must stop.
    pub async fn heartbeat(&self, id: &str, token: &str, progress: Option<&str>, now: i64) -> Result<Option<Beat>> {
        let row: Option<(i64, bool)> = sqlx::query_as(
            "UPDATE jobs SET heartbeat_at = $1, progress = COALESCE($2, progress),
                    event_seq = event_seq + CASE WHEN $2 IS NULL THEN 0 ELSE 1 END
             WHERE id = $3 AND claim_token = $4 AND status = 'processing'
             RETURNING event_seq, cancel_requested",
        )
        .bind(now)
        .bind(progress)
        .bind(id)
        .bind(token)
        .fetch_optional(&self.pool)
        .await?;
        Ok(row.map(|(event_seq, cancel_requested)| Beat { event_seq, cancel_requested }))
    }

    /// Ends the attempt held by `token`. `None` when the claim was lost: a job is never
    /// finished twice, and each attempt is recorded once (primary key).
    pub async fn finish(&self, id: &str, token: &str, outcome: &Finish, now: i64) -> Result<Option<JobRow>> {
        let (status, results, error) = match outcome {
            Finish::Succeeded { results } => ("succeeded", Some(results.as_str()), None),
            Finish::Failed { error } => ("failed", None, Some(error.as_str())),
            Finish::Canceled => ("canceled", None, None),
        };
        let mut tx = self.pool.begin().await?;
        let row: Option<JobRow> = sqlx::query_as(
            "UPDATE jobs SET status = $1, results = $2, error = $3, finished_at = $4,
                    claim_token = NULL, heartbeat_at = NULL, event_seq = event_seq + 1
             WHERE id = $5 AND claim_token = $6 AND status = 'processing'
             RETURNING *",
        )
        .bind(status)
        .bind(results)
        .bind(error)
        .bind(now)
        .bind(id)
        .bind(token)
        .fetch_optional(&mut *tx)
        .await?;
        if let Some(row) = &row {
            record_attempt(&mut tx, row, status, error, now).await?;
        }
        tx.commit().await?;
        Ok(row)
    }

    /// Puts a job back in the queue without spending its attempt (graceful shutdown).
    pub async fn release(&self, id: &str, token: &str) -> Result<Option<JobRow>> {
        Ok(sqlx::query_as(
            "UPDATE jobs SET status = 'enqueued', attempt = attempt - 1, claim_token = NULL,
                    heartbeat_at = NULL, progress = NULL, event_seq = event_seq + 1
             WHERE id = $1 AND claim_token = $2 AND status = 'processing'
             RETURNING *",
        )
        .bind(id)
        .bind(token)
        .fetch_optional(&self.pool)
        .await?)
    }

    /// Requests cancellation: an enqueued job becomes canceled at once, a processing one is
    /// flagged for its worker. `None` when the job is missing or already terminal.
    pub async fn request_cancel(&self, id: &str, now: i64) -> Result<Option<JobRow>> {
        Ok(sqlx::query_as(
            "UPDATE jobs SET status = CASE WHEN status = 'enqueued' THEN 'canceled' ELSE status END,
                    finished_at = CASE WHEN status = 'enqueued' THEN $1 ELSE finished_at END,
                    cancel_requested = 1, event_seq = event_seq + 1
             WHERE id = $2 AND status IN ('enqueued', 'processing')
             RETURNING *",
        )
        .bind(now)
        .bind(id)
        .fetch_optional(&self.pool)
        .await?)
    }

    /// Rescues processing jobs whose heartbeat is older than `stale_before` (all of them
    /// with `i64::MAX`, at start-up): back to the queue, or failed once `max_attempts` are
    /// spent, or canceled if that was asked. Returns the rescued rows.
    pub async fn rescue(&self, stale_before: i64, now: i64) -> Result<Vec<JobRow>> {
        let mut tx = self.pool.begin().await?;
        let rows: Vec<JobRow> = sqlx::query_as(
            "UPDATE jobs SET
                status = CASE WHEN cancel_requested = 1 THEN 'canceled'
                              WHEN attempt >= max_attempts THEN 'failed' ELSE 'enqueued' END,
                error = CASE WHEN cancel_requested = 0 AND attempt >= max_attempts
                             THEN 'worker lost ' || attempt || ' times (no heartbeat); giving up' ELSE error END,
                finished_at = CASE WHEN cancel_requested = 1 OR attempt >= max_attempts THEN $1 ELSE NULL END,
                claim_token = NULL, heartbeat_at = NULL, event_seq = event_seq + 1
             WHERE status = 'processing' AND heartbeat_at < $2
             RETURNING *",
        )
        .bind(now)
        .bind(stale_before)
        .fetch_all(&mut *tx)
        .await?;
        for row in &rows {
            record_attempt(&mut tx, row, "lost", Some("worker stopped heartbeating"), now).await?;
        }
        tx.commit().await?;
        Ok(rows)
    }

    /// Deletes a terminal job. `Ok(false)` when it is missing or not terminal.
    pub async fn delete_terminal(&self, id: &str) -> Result<bool> {
        let mut tx = self.pool.begin().await?;
        let deleted = sqlx::query(&format!("DELETE FROM jobs WHERE id = $1 AND status IN {TERMINAL}"))
            .bind(id)
            .execute(&mut *tx)
            .await?
            .rows_affected();
        if deleted > 0 {
            sqlx::query("DELETE FROM job_attempts WHERE job_id = $1").bind(id).execute(&mut *tx).await?;
        }
        tx.commit().await?;
        Ok(deleted > 0)
    }

    /// Deletes terminal jobs that finished before `cutoff`; returns their ids.
    pub async fn purge_finished_before(&self, cutoff: i64) -> Result<Vec<String>> {
        let mut tx = self.pool.begin().await?;
        let ids: Vec<String> = sqlx::query_scalar(&format!(
            "DELETE FROM jobs WHERE status IN {TERMINAL} AND finished_at < $1 RETURNING id"
        ))
        .bind(cutoff)
        .fetch_all(&mut *tx)
        .await?;
        for id in &ids {
            sqlx::query("DELETE FROM job_attempts WHERE job_id = $1").bind(id).execute(&mut *tx).await?;
        }
        tx.commit().await?;
        Ok(ids)
    }

    /// True when a row with this id exists.
    pub async fn exists(&self, id: &str) -> Result<bool> {
        Ok(self.get(id).await?.is_some())
    }
}

async fn record_attempt(
    tx: &mut sqlx::Transaction<'_, sqlx::Sqlite>,
    row: &JobRow,
    outcome: &str,
    error: Option<&str>,
    now: i64,
) -> Result<()> {
    sqlx::query(
        "INSERT INTO job_attempts (job_id, attempt, outcome, error, started_at, ended_at)
         VALUES ($1, $2, $3, $4, $5, $6)",
    )
    .bind(&row.id)
    .bind(row.attempt)
    .bind(outcome)
    .bind(error)
    .bind(row.started_at)
    .bind(now)
    .execute(&mut **tx)
    .await?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    async fn store() -> (tempfile::TempDir, JobStore) {
        let dir = tempfile::tempdir().unwrap();
        let store = JobStore::open(&dir.path().join("jobs.db")).await.unwrap();
        (dir, store)
    }

    fn new_job(id: &str, key: Option<&str>, max_attempts: i64) -> NewJob {
        NewJob {
            id: id.into(),
            params: "{}".into(),
            input_name: "a.ply".into(),
            input_bytes: 10,
            input_points: 100,
            idempotency_key: key.map(Into::into),
            request_hash: "h".into(),
            webhook: None,
            max_attempts,
            enqueued_at: 1,
        }
    }

    #[tokio::test]
    async fn claim_is_exclusive_and_finish_is_guarded() {
        let (_dir, store) = store().await;
        store.insert(&new_job("j1", None, 3)).await.unwrap();
        let claimed = store.claim("t1", 10).await.unwrap().unwrap();
        assert_eq!((claimed.status(), claimed.attempt), (JobStatus::Processing, 1));
        assert!(store.claim("t2", 10).await.unwrap().is_none(), "one job, one claim");
        assert!(store.finish("j1", "wrong", &Finish::Canceled, 20).await.unwrap().is_none());
        let done = store.finish("j1", "t1", &Finish::Succeeded { results: "[]".into() }, 20).await.unwrap();
        assert_eq!(done.unwrap().status(), JobStatus::Succeeded);
        assert!(store.finish("j1", "t1", &Finish::Canceled, 30).await.unwrap().is_none(), "finished once");
        let attempts = store.attempts("j1").await.unwrap();
        assert_eq!(attempts.len(), 1);
        assert_eq!(attempts[0].outcome, "succeeded");
    }

    #[tokio::test]
    async fn rescue_requeues_stale_jobs_then_fails_them_with_history() {
        let (_dir, store) = store().await;
        store.insert(&new_job("j1", None, 2)).await.unwrap();
        store.claim("t1", 100).await.unwrap().unwrap();
        assert!(store.rescue(50, 200).await.unwrap().is_empty(), "fresh heartbeat is kept");
        let rescued = store.rescue(150, 200).await.unwrap();
        assert_eq!(rescued[0].status(), JobStatus::Enqueued);
        assert!(store.heartbeat("j1", "t1", None, 210).await.unwrap().is_none(), "zombie loses its claim");
        assert!(store.finish("j1", "t1", &Finish::Canceled, 210).await.unwrap().is_none());
        store.claim("t2", 300).await.unwrap().unwrap();
        let beat = store.heartbeat("j1", "t2", Some("{}"), 310).await.unwrap().unwrap();
        assert!(!beat.cancel_requested);
        let rescued = store.rescue(i64::MAX, 400).await.unwrap();
        assert_eq!(rescued[0].status(), JobStatus::Failed);
        assert!(rescued[0].error.as_deref().unwrap().contains("2 times"));
        let attempts = store.attempts("j1").await.unwrap();
        assert_eq!(attempts.iter().map(|a| a.outcome.as_str()).collect::<Vec<_>>(), ["lost", "lost"]);
    }

    #[tokio::test]
    async fn cancel_release_delete_and_idempotency() {
        let (_dir, store) = store().await;
        store.insert(&new_job("j1", Some("k"), 3)).await.unwrap();
        assert!(matches!(store.insert(&new_job("j2", Some("k"), 3)).await.unwrap(), Inserted::Existing(r) if r.id == "j1"));
        assert!(!store.delete_terminal("j1").await.unwrap(), "enqueued jobs are not deleted");
        let canceled = store.request_cancel("j1", 5).await.unwrap().unwrap();
        assert_eq!(canceled.status(), JobStatus::Canceled);
        assert!(store.request_cancel("j1", 6).await.unwrap().is_none());
        assert!(store.delete_terminal("j1").await.unwrap());
        assert!(!store.exists("j1").await.unwrap());

        store.insert(&new_job("j3", None, 3)).await.unwrap();
        store.claim("t", 10).await.unwrap().unwrap();
        let released = store.release("j3", "t").await.unwrap().unwrap();
        assert_eq!((released.status(), released.attempt), (JobStatus::Enqueued, 0));
        store.claim("t2", 20).await.unwrap().unwrap();
        let flagged = store.request_cancel("j3", 25).await.unwrap().unwrap();
        assert_eq!(flagged.status(), JobStatus::Processing);
        assert!(store.heartbeat("j3", "t2", None, 26).await.unwrap().unwrap().cancel_requested);
        store.finish("j3", "t2", &Finish::Canceled, 30).await.unwrap().unwrap();
        assert_eq!(store.purge_finished_before(31).await.unwrap(), ["j3"]);
    }
}
