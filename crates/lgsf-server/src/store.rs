//! The job store: one `jobs` table and one `job_attempts` table behind [`JobStore`], in
//! SQLite (WAL, `synchronous = FULL`: the embedded default, one process) or PostgreSQL
//! (shared by many API and worker hosts). One set of statements serves both engines: a
//! claim is one `UPDATE ... RETURNING` (on PostgreSQL its subquery takes the row with
//! `FOR UPDATE SKIP LOCKED`), every worker write is guarded by the job's claim token, and
//! timestamps are integer Unix milliseconds. PostgreSQL also announces changes
//! ([`JobStore::changes`]) and elects one host for maintenance ([`Lease`]).

use serde::Serialize;
use sqlx::postgres::{PgListener, PgPoolOptions};
use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePoolOptions, SqliteSynchronous};
use sqlx::{Connection as _, PgPool, SqlitePool};
use std::path::{Path, PathBuf};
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

/// Where the job store lives.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DatabaseUrl {
    /// A SQLite file (`sqlite:PATH`), owned by one process.
    Sqlite(PathBuf),
    /// A PostgreSQL server (`postgres://...`), shared by many hosts.
    Postgres(String),
}

impl FromStr for DatabaseUrl {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        if s.starts_with("postgres://") || s.starts_with("postgresql://") {
            return Ok(Self::Postgres(s.to_owned()));
        }
        match s.strip_prefix("sqlite://").or_else(|| s.strip_prefix("sqlite:")) {
            Some(path) if !path.is_empty() => Ok(Self::Sqlite(PathBuf::from(path))),
            _ => Err(format!("database URL `{s}` is neither sqlite:PATH nor postgres://...")),
        }
    }
}

impl<'de> serde::Deserialize<'de> for DatabaseUrl {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        String::deserialize(d)?.parse().map_err(serde::de::Error::custom)
    }
}

impl DatabaseUrl {
    /// True for a database that several hosts share (PostgreSQL).
    pub fn is_shared(&self) -> bool {
        matches!(self, Self::Postgres(_))
    }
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
    /// Object-store prefix of the results of the attempt that succeeded (`None` on rows
    /// finished before attempts had their own prefix: `jobs/<id>/results`).
    pub results_prefix: Option<String>,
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
    /// With these artifacts (JSON), stored under `prefix`.
    Succeeded {
        /// `[{name, bytes}]`.
        results: String,
        /// Object-store prefix holding them.
        prefix: String,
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

static SQLITE_MIGRATIONS: sqlx::migrate::Migrator = sqlx::migrate!("../../migrations/sqlite");
static POSTGRES_MIGRATIONS: sqlx::migrate::Migrator = sqlx::migrate!("../../migrations/postgres");

const TERMINAL: &str = "('succeeded', 'failed', 'canceled')";

/// The claim: the oldest enqueued job, in one statement.
const CLAIM: &str = "UPDATE jobs SET status = 'processing', attempt = attempt + 1, claim_token = $1,
        heartbeat_at = $2, started_at = $2, event_seq = event_seq + 1
 WHERE id = (SELECT id FROM jobs WHERE status = 'enqueued' ORDER BY enqueued_at, id LIMIT 1 {LOCK})
   AND status = 'enqueued'
 RETURNING *";

/// The advisory lock key of the maintenance lease (`lgsf` in ASCII).
const LEASE_KEY: i64 = 0x6c67_7366;
/// How long the lease holder waits on its session's answer before giving the lease up.
const LEASE_CHECK: Duration = Duration::from_secs(5);
/// Settings of the lease's session: the server ends it (and frees the lock) when the
/// holder goes silent for about 30 s.
const LEASE_SESSION: &str = "SELECT set_config('tcp_keepalives_idle', '10', false), set_config('tcp_keepalives_interval', '5', false),
        set_config('tcp_keepalives_count', '3', false), set_config('tcp_user_timeout', '30000', false)";

/// PostgreSQL channel of claimable jobs.
const QUEUE_CHANNEL: &str = "lgsf_queue";
/// PostgreSQL channel of job changes.
const EVENTS_CHANNEL: &str = "lgsf_job_events";

#[derive(Debug, Clone)]
enum Db {
    Sqlite(SqlitePool),
    Postgres(PgPool),
}

/// Runs `$body` with `$pool` bound to the store's pool, whichever engine it is: the
/// statements are the same, the types differ.
macro_rules! on_db {
    ($store:expr, |$pool:ident| $body:expr) => {
        match &$store.db {
            Db::Sqlite($pool) => $body,
            Db::Postgres($pool) => $body,
        }
    };
}

/// Records one ended attempt inside the transaction `$tx`.
macro_rules! record_attempt {
    ($tx:expr, $row:expr, $outcome:expr, $error:expr, $now:expr) => {
        sqlx::query(
            "INSERT INTO job_attempts (job_id, attempt, outcome, error, started_at, ended_at)
             VALUES ($1, $2, $3, $4, $5, $6)",
        )
        .bind(&$row.id)
        .bind($row.attempt)
        .bind($outcome)
        .bind($error)
        .bind($row.started_at)
        .bind($now)
        .execute(&mut *$tx)
        .await
    };
}

/// The job table and its state machine.
#[derive(Debug, Clone)]
pub struct JobStore {
    db: Db,
}

impl JobStore {
    /// Connects and migrates. A SQLite file is created if needed, with WAL and
    /// `synchronous = FULL` (every commit, job rows included, is fsynced before it returns);
    /// PostgreSQL gets a pool of `connections` (its migrations run under sqlx's advisory
    /// lock, so hosts starting together migrate once).
    pub async fn connect(url: &DatabaseUrl, connections: u32) -> Result<Self> {
        match url {
            DatabaseUrl::Sqlite(path) => Self::open(path).await,
            DatabaseUrl::Postgres(url) => {
                let pool = PgPoolOptions::new()
                    .max_connections(connections.max(2))
                    .acquire_timeout(Duration::from_secs(10))
                    .connect(url)
                    .await?;
                POSTGRES_MIGRATIONS.run(&pool).await?;
                Ok(Self { db: Db::Postgres(pool) })
            }
        }
    }

    /// Opens (creating if needed) a SQLite database file and migrates.
    pub async fn open(path: &Path) -> Result<Self> {
        let options = SqliteConnectOptions::new()
            .filename(path)
            .create_if_missing(true)
            .journal_mode(SqliteJournalMode::Wal)
            .synchronous(SqliteSynchronous::Full)
            .busy_timeout(Duration::from_secs(10));
        let pool = SqlitePoolOptions::new().max_connections(4).connect_with(options).await?;
        SQLITE_MIGRATIONS.run(&pool).await?;
        Ok(Self { db: Db::Sqlite(pool) })
    }

    /// True when other processes share this store (PostgreSQL).
    pub fn is_shared(&self) -> bool {
        matches!(self.db, Db::Postgres(_))
    }

    /// Inserts a job; with an idempotency key that exists already, returns that job.
    pub async fn insert(&self, job: &NewJob) -> Result<Inserted> {
        let created: Option<JobRow> = on_db!(self, |pool| sqlx::query_as(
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
        .fetch_optional(pool)
        .await?);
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
        Ok(on_db!(self, |pool| sqlx::query_as("SELECT * FROM jobs WHERE id = $1").bind(id).fetch_optional(pool).await?))
    }

    /// The job created with this idempotency key.
    pub async fn by_idempotency_key(&self, key: &str) -> Result<Option<JobRow>> {
        Ok(on_db!(self, |pool| sqlx::query_as("SELECT * FROM jobs WHERE idempotency_key = $1")
            .bind(key)
            .fetch_optional(pool)
            .await?))
    }

    /// Up to `limit` jobs, newest first, starting at id `from` (inclusive), optionally of one status.
    pub async fn list(&self, status: Option<JobStatus>, from: Option<&str>, limit: i64) -> Result<Vec<JobRow>> {
        Ok(on_db!(self, |pool| sqlx::query_as(
            "SELECT * FROM jobs
             WHERE ($1 IS NULL OR status = $1) AND ($2 IS NULL OR id <= $2)
             ORDER BY id DESC LIMIT $3",
        )
        .bind(status.map(JobStatus::as_str))
        .bind(from)
        .bind(limit)
        .fetch_all(pool)
        .await?))
    }

    /// Number of jobs per status.
    pub async fn count_by_status(&self) -> Result<Vec<(String, i64)>> {
        Ok(on_db!(self, |pool| sqlx::query_as("SELECT status, COUNT(*) FROM jobs GROUP BY status").fetch_all(pool).await?))
    }

    /// Number of enqueued jobs.
    pub async fn queue_depth(&self) -> Result<i64> {
        Ok(on_db!(self, |pool| sqlx::query_scalar("SELECT COUNT(*) FROM jobs WHERE status = 'enqueued'")
            .fetch_one(pool)
            .await?))
    }

    /// Ended attempts of a job, in order.
    pub async fn attempts(&self, id: &str) -> Result<Vec<AttemptRow>> {
        Ok(on_db!(self, |pool| sqlx::query_as(
            "SELECT attempt, outcome, error, started_at, ended_at FROM job_attempts WHERE job_id = $1 ORDER BY attempt",
        )
        .bind(id)
        .fetch_all(pool)
        .await?))
    }

    /// Claims the oldest enqueued job for the holder of `token` (one `UPDATE ... RETURNING`;
    /// on PostgreSQL the subquery gets `FOR UPDATE SKIP LOCKED`, so claimers on many hosts
    /// never wait on each other nor take the same row; SQLite has one writer at a time).
    pub async fn claim(&self, token: &str, now: i64) -> Result<Option<JobRow>> {
        Ok(match &self.db {
            Db::Sqlite(pool) => {
                sqlx::query_as(&CLAIM.replace("{LOCK}", "")).bind(token).bind(now).fetch_optional(pool).await?
            }
            Db::Postgres(pool) => {
                sqlx::query_as(&CLAIM.replace("{LOCK}", "FOR UPDATE SKIP LOCKED"))
                    .bind(token)
                    .bind(now)
                    .fetch_optional(pool)
                    .await?
            }
        })
    }

    /// Records a heartbeat, and `progress` (JSON) when given. `None`: the claim is lost
    /// (the job was rescued or finished elsewhere); the worker must stop.
    pub async fn heartbeat(&self, id: &str, token: &str, progress: Option<&str>, now: i64) -> Result<Option<Beat>> {
        let row: Option<(i64, bool)> = on_db!(self, |pool| sqlx::query_as(
            "UPDATE jobs SET heartbeat_at = $1, progress = COALESCE($2, progress),
                    event_seq = event_seq + CASE WHEN $2 IS NULL THEN 0 ELSE 1 END
             WHERE id = $3 AND claim_token = $4 AND status = 'processing'
             RETURNING event_seq, cancel_requested",
        )
        .bind(now)
        .bind(progress)
        .bind(id)
        .bind(token)
        .fetch_optional(pool)
        .await?);
        Ok(row.map(|(event_seq, cancel_requested)| Beat { event_seq, cancel_requested }))
    }

    /// Ends the attempt held by `token`. `None` when the claim was lost: a job is never
    /// finished twice, and each attempt is recorded once (primary key).
    pub async fn finish(&self, id: &str, token: &str, outcome: &Finish, now: i64) -> Result<Option<JobRow>> {
        let (status, results, prefix, error) = match outcome {
            Finish::Succeeded { results, prefix } => ("succeeded", Some(results.as_str()), Some(prefix.as_str()), None),
            Finish::Failed { error } => ("failed", None, None, Some(error.as_str())),
            Finish::Canceled => ("canceled", None, None, None),
        };
        on_db!(self, |pool| {
            let mut tx = pool.begin().await?;
            let row: Option<JobRow> = sqlx::query_as(
                "UPDATE jobs SET status = $1, results = $2, results_prefix = $3, error = $4, finished_at = $5,
                        claim_token = NULL, heartbeat_at = NULL, event_seq = event_seq + 1
                 WHERE id = $6 AND claim_token = $7 AND status = 'processing'
                 RETURNING *",
            )
            .bind(status)
            .bind(results)
            .bind(prefix)
            .bind(error)
            .bind(now)
            .bind(id)
            .bind(token)
            .fetch_optional(&mut *tx)
            .await?;
            if let Some(row) = &row {
                record_attempt!(tx, row, status, error, now)?;
            }
            tx.commit().await?;
            Ok(row)
        })
    }

    /// Puts a job back in the queue without spending its attempt (graceful shutdown).
    pub async fn release(&self, id: &str, token: &str) -> Result<Option<JobRow>> {
        Ok(on_db!(self, |pool| sqlx::query_as(
            "UPDATE jobs SET status = 'enqueued', attempt = attempt - 1, claim_token = NULL,
                    heartbeat_at = NULL, progress = NULL, event_seq = event_seq + 1
             WHERE id = $1 AND claim_token = $2 AND status = 'processing'
             RETURNING *",
        )
        .bind(id)
        .bind(token)
        .fetch_optional(pool)
        .await?))
    }

    /// Requests cancellation: an enqueued job becomes canceled at once, a processing one is
    /// flagged for its worker. `None` when the job is missing or already terminal.
    pub async fn request_cancel(&self, id: &str, now: i64) -> Result<Option<JobRow>> {
        Ok(on_db!(self, |pool| sqlx::query_as(
            "UPDATE jobs SET status = CASE WHEN status = 'enqueued' THEN 'canceled' ELSE status END,
                    finished_at = CASE WHEN status = 'enqueued' THEN $1 ELSE finished_at END,
                    cancel_requested = TRUE, event_seq = event_seq + 1
             WHERE id = $2 AND status IN ('enqueued', 'processing')
             RETURNING *",
        )
        .bind(now)
        .bind(id)
        .fetch_optional(pool)
        .await?))
    }

    /// Rescues processing jobs whose heartbeat is older than `stale_before` (all of them
    /// with `i64::MAX`, at start-up): back to the queue, or failed once `max_attempts` are
    /// spent, or canceled if that was asked. Returns the rescued rows.
    pub async fn rescue(&self, stale_before: i64, now: i64) -> Result<Vec<JobRow>> {
        on_db!(self, |pool| {
            let mut tx = pool.begin().await?;
            let rows: Vec<JobRow> = sqlx::query_as(
                "UPDATE jobs SET
                    status = CASE WHEN cancel_requested THEN 'canceled'
                                  WHEN attempt >= max_attempts THEN 'failed' ELSE 'enqueued' END,
                    error = CASE WHEN NOT cancel_requested AND attempt >= max_attempts
                                 THEN 'worker lost ' || attempt || ' times (no heartbeat); giving up' ELSE error END,
                    finished_at = CASE WHEN cancel_requested OR attempt >= max_attempts THEN $1 ELSE NULL END,
                    claim_token = NULL, heartbeat_at = NULL, event_seq = event_seq + 1
                 WHERE status = 'processing' AND heartbeat_at < $2
                 RETURNING *",
            )
            .bind(now)
            .bind(stale_before)
            .fetch_all(&mut *tx)
            .await?;
            for row in &rows {
                record_attempt!(tx, row, "lost", Some("worker stopped heartbeating"), now)?;
            }
            tx.commit().await?;
            Ok(rows)
        })
    }

    /// Deletes a terminal job. `Ok(false)` when it is missing or not terminal.
    pub async fn delete_terminal(&self, id: &str) -> Result<bool> {
        on_db!(self, |pool| {
            let mut tx = pool.begin().await?;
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
        })
    }

    /// Deletes terminal jobs that finished before `cutoff`; returns their ids.
    pub async fn purge_finished_before(&self, cutoff: i64) -> Result<Vec<String>> {
        on_db!(self, |pool| {
            let mut tx = pool.begin().await?;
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
        })
    }

    /// True when a row with this id exists.
    pub async fn exists(&self, id: &str) -> Result<bool> {
        Ok(self.get(id).await?.is_some())
    }

    /// The changes other processes make to a shared store, as the database announces them
    /// (LISTEN on one of the pool's connections): claimable jobs when `queue` (a host that
    /// runs fits), job changes when `events` (a host that serves event streams). `None` for
    /// SQLite, which no other process writes.
    pub async fn changes(&self, queue: bool, events: bool) -> Result<Option<Changes>> {
        match &self.db {
            Db::Sqlite(_) => Ok(None),
            Db::Postgres(pool) => {
                let channels: Vec<&str> = [(queue, QUEUE_CHANNEL), (events, EVENTS_CHANNEL)]
                    .into_iter()
                    .filter_map(|(wanted, channel)| wanted.then_some(channel))
                    .collect();
                if channels.is_empty() {
                    return Ok(None);
                }
                let mut listener = PgListener::connect_with(pool).await?;
                listener.listen_all(channels).await?;
                Ok(Some(Changes { listener }))
            }
        }
    }

    /// Takes or keeps the maintenance lease; true while this process holds it. On
    /// PostgreSQL the lease is a session advisory lock, taken on a pooled connection that
    /// is then kept out of the pool, so it passes to another host as soon as the holder's
    /// session ends: at once when the holder's process dies, and within about 30 s when its
    /// machine or network does (the session's TCP keepalives and `tcp_user_timeout`). A
    /// SQLite store has one process: always true.
    pub async fn hold_lease(&self, lease: &mut Lease) -> bool {
        let Db::Postgres(pool) = &self.db else { return true };
        if let Some(connection) = lease.held.as_mut() {
            if matches!(tokio::time::timeout(LEASE_CHECK, connection.ping()).await, Ok(Ok(()))) {
                return true;
            }
            lease.held = None;
        }
        match take_lease(pool).await {
            Ok(Some(connection)) => {
                lease.held = Some(connection);
                true
            }
            Ok(None) => false,
            Err(e) => {
                tracing::warn!(error = %e, "taking the maintenance lease failed");
                false
            }
        }
    }
}

/// Tries the lease's lock on a pooled connection; the session that got it, out of the pool.
async fn take_lease(pool: &PgPool) -> std::result::Result<Option<sqlx::PgConnection>, sqlx::Error> {
    let mut connection = pool.acquire().await?;
    let locked: bool = sqlx::query_scalar("SELECT pg_try_advisory_lock($1)").bind(LEASE_KEY).fetch_one(&mut *connection).await?;
    if !locked {
        return Ok(None);
    }
    // out of the pool at once: no other query may run on the lock's session
    let mut connection = connection.detach();
    sqlx::query(LEASE_SESSION).execute(&mut connection).await?;
    Ok(Some(connection))
}

/// The maintenance lease of one process (see [`JobStore::hold_lease`]).
#[derive(Debug, Default)]
pub struct Lease {
    held: Option<sqlx::PgConnection>,
}

/// One change announced by a shared store.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Change {
    /// A job became claimable.
    Enqueued,
    /// Job `id` reached event `seq`; `progress_only` when only its progress moved.
    Job {
        /// The job.
        id: String,
        /// Its `event_seq` after the change.
        seq: i64,
        /// Only the progress changed (else the status or the cancel flag).
        progress_only: bool,
    },
    /// The connection to the database dropped and was made again: changes may be missed.
    Missed,
}

/// The announcement stream of [`JobStore::changes`].
#[derive(Debug)]
pub struct Changes {
    listener: PgListener,
}

#[derive(serde::Deserialize)]
struct JobNotice {
    id: String,
    seq: i64,
    kind: String,
}

impl Changes {
    /// The next change; reconnects after a dropped connection (reporting [`Change::Missed`]).
    pub async fn next(&mut self) -> Result<Change> {
        loop {
            let Some(notice) = self.listener.try_recv().await? else { return Ok(Change::Missed) };
            if notice.channel() == QUEUE_CHANNEL {
                return Ok(Change::Enqueued);
            }
            match serde_json::from_str::<JobNotice>(notice.payload()) {
                Ok(job) => return Ok(Change::Job { id: job.id, seq: job.seq, progress_only: job.kind == "progress" }),
                Err(e) => tracing::warn!(payload = notice.payload(), error = %e, "ignoring a malformed job notice"),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    async fn sqlite() -> (Option<tempfile::TempDir>, JobStore) {
        let dir = tempfile::tempdir().unwrap();
        let store = JobStore::open(&dir.path().join("jobs.db")).await.unwrap();
        (Some(dir), store)
    }

    /// A fresh database on the server `LGSF_TEST_POSTGRES` names (an admin URL); `None`
    /// (the test is skipped, with a message) without it, unless `LGSF_REQUIRE_BACKENDS`.
    async fn postgres_url(test: &str) -> Option<DatabaseUrl> {
        let Ok(admin) = std::env::var("LGSF_TEST_POSTGRES") else {
            assert!(std::env::var_os("LGSF_REQUIRE_BACKENDS").is_none(), "LGSF_REQUIRE_BACKENDS is set but LGSF_TEST_POSTGRES is not");
            eprintln!("SKIPPED {test} on PostgreSQL: LGSF_TEST_POSTGRES is not set (source scripts/test-services.sh)");
            return None;
        };
        let name = format!("store_{}", uuid::Uuid::new_v4().simple());
        let mut connection = sqlx::PgConnection::connect(&admin).await.unwrap();
        sqlx::query(&format!("CREATE DATABASE {name}")).execute(&mut connection).await.unwrap();
        let (base, _) = admin.rsplit_once('/').unwrap();
        Some(DatabaseUrl::Postgres(format!("{base}/{name}")))
    }

    async fn postgres(test: &str) -> Option<(Option<tempfile::TempDir>, JobStore)> {
        let url = postgres_url(test).await?;
        Some((None, JobStore::connect(&url, 8).await.unwrap()))
    }

    /// Runs each `async fn(JobStore)` on SQLite (`NAME`) and on PostgreSQL (`NAME_on_postgres`).
    macro_rules! on_both_engines {
        ($($name:ident => $pg:ident),* $(,)?) => {$(
            #[tokio::test(flavor = "multi_thread", worker_threads = 4)]
            async fn $name() {
                let (_dir, store) = sqlite().await;
                checks::$name(store).await;
            }
            #[tokio::test(flavor = "multi_thread", worker_threads = 4)]
            async fn $pg() {
                if let Some((_dir, store)) = postgres(stringify!($pg)).await {
                    checks::$name(store).await;
                }
            }
        )*};
    }

    on_both_engines!(
        claim_is_exclusive_and_finish_is_guarded => claim_is_exclusive_and_finish_is_guarded_on_postgres,
        rescue_requeues_stale_jobs_then_fails_them_with_history => rescue_requeues_stale_jobs_then_fails_them_with_history_on_postgres,
        cancel_release_delete_and_idempotency => cancel_release_delete_and_idempotency_on_postgres,
        concurrent_claimers_take_each_job_once => concurrent_claimers_take_each_job_once_on_postgres,
    );

    #[test]
    fn database_urls_parse() {
        assert_eq!("sqlite:a/b.db".parse::<DatabaseUrl>(), Ok(DatabaseUrl::Sqlite("a/b.db".into())));
        assert_eq!("sqlite:///abs.db".parse::<DatabaseUrl>(), Ok(DatabaseUrl::Sqlite("/abs.db".into())));
        assert!("postgresql://u@h/d".parse::<DatabaseUrl>().unwrap().is_shared());
        assert!("sqlite:".parse::<DatabaseUrl>().is_err());
        assert!("mysql://h/d".parse::<DatabaseUrl>().is_err());
    }

    #[tokio::test]
    async fn postgres_announces_changes_and_passes_the_lease_on() {
        let Some(url) = postgres_url("postgres_announces_changes_and_passes_the_lease_on").await else { return };
        let (first, second) = (JobStore::connect(&url, 4).await.unwrap(), JobStore::connect(&url, 4).await.unwrap());
        let mut changes = second.changes(true, true).await.unwrap().expect("PostgreSQL announces changes");
        async fn next(changes: &mut Changes) -> Change {
            tokio::time::timeout(Duration::from_secs(10), changes.next()).await.expect("an announcement").unwrap()
        }
        first.insert(&new_job("j1", None, 3)).await.unwrap();
        assert_eq!(next(&mut changes).await, Change::Enqueued);
        let claimed = first.claim("t", 10).await.unwrap().unwrap();
        assert_eq!(next(&mut changes).await, Change::Job { id: "j1".into(), seq: claimed.event_seq, progress_only: false });
        let beat = first.heartbeat("j1", "t", Some("{\"step\":1}"), 20).await.unwrap().unwrap();
        assert_eq!(next(&mut changes).await, Change::Job { id: "j1".into(), seq: beat.event_seq, progress_only: true });
        first.heartbeat("j1", "t", None, 30).await.unwrap().unwrap();
        let canceled = first.request_cancel("j1", 40).await.unwrap().unwrap();
        assert_eq!(next(&mut changes).await, Change::Job { id: "j1".into(), seq: canceled.event_seq, progress_only: false },
                   "a bare heartbeat is no event");

        let (mut lease_a, mut lease_b) = (Lease::default(), Lease::default());
        assert!(first.hold_lease(&mut lease_a).await);
        assert!(first.hold_lease(&mut lease_a).await, "kept while held");
        assert!(!second.hold_lease(&mut lease_b).await, "one holder at a time");
        drop(lease_a);
        let deadline = std::time::Instant::now() + Duration::from_secs(10);
        while !second.hold_lease(&mut lease_b).await {
            assert!(std::time::Instant::now() < deadline, "the lease never passed on");
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        assert!(sqlite().await.1.changes(true, true).await.unwrap().is_none(), "SQLite has no other writers");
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

    /// The checks run on both engines.
    mod checks {
        use super::*;

        pub async fn claim_is_exclusive_and_finish_is_guarded(store: JobStore) {
            store.insert(&new_job("j1", None, 3)).await.unwrap();
            let claimed = store.claim("t1", 10).await.unwrap().unwrap();
            assert_eq!((claimed.status(), claimed.attempt), (JobStatus::Processing, 1));
            assert!(store.claim("t2", 10).await.unwrap().is_none(), "one job, one claim");
            assert!(store.finish("j1", "wrong", &Finish::Canceled, 20).await.unwrap().is_none());
            let done = store.finish("j1", "t1", &Finish::Succeeded { results: "[]".into(), prefix: "p".into() }, 20).await.unwrap();
            assert_eq!(done.unwrap().status(), JobStatus::Succeeded);
            assert!(store.finish("j1", "t1", &Finish::Canceled, 30).await.unwrap().is_none(), "finished once");
            let attempts = store.attempts("j1").await.unwrap();
            assert_eq!(attempts.len(), 1);
            assert_eq!(attempts[0].outcome, "succeeded");
        }

        pub async fn rescue_requeues_stale_jobs_then_fails_them_with_history(store: JobStore) {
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

        pub async fn cancel_release_delete_and_idempotency(store: JobStore) {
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

        /// 8 concurrent claimers, 40 jobs: every job is claimed exactly once.
        pub async fn concurrent_claimers_take_each_job_once(store: JobStore) {
            for i in 0..40 {
                store.insert(&new_job(&format!("j{i:02}"), None, 3)).await.unwrap();
            }
            let claimers = (0..8).map(|c| {
                let store = store.clone();
                tokio::spawn(async move {
                    let mut mine = Vec::new();
                    while let Some(row) = store.claim(&format!("t{c}"), 10).await.unwrap() {
                        mine.push(row.id);
                    }
                    mine
                })
            });
            let mut claimed: Vec<String> = Vec::new();
            for claimer in claimers {
                claimed.extend(claimer.await.unwrap());
            }
            claimed.sort();
            let expected: Vec<String> = (0..40).map(|i| format!("j{i:02}")).collect();
            assert_eq!(claimed, expected, "each job claimed once");
            assert_eq!(store.queue_depth().await.unwrap(), 0);
        }
    }
}
