-- The job store: one row per job, one row per finished attempt.
-- Portable SQL only (INTEGER unix-millisecond timestamps, TEXT ids and JSON), so a
-- PostgreSQL backend can reuse the same statements.

CREATE TABLE jobs (
    id               TEXT    PRIMARY KEY,          -- UUIDv7: sorts by creation time
    status           TEXT    NOT NULL
                     CHECK (status IN ('enqueued', 'processing', 'succeeded', 'failed', 'canceled')),
    params           TEXT    NOT NULL,             -- the submitted params JSON object
    input_name       TEXT    NOT NULL,             -- uploaded file name (format detection, messages)
    input_bytes      INTEGER NOT NULL,
    input_points     INTEGER NOT NULL,
    idempotency_key  TEXT    UNIQUE,
    request_hash     TEXT    NOT NULL,             -- sha256 of file, params and webhook
    webhook          TEXT,
    attempt          INTEGER NOT NULL DEFAULT 0,   -- attempts claimed so far
    max_attempts     INTEGER NOT NULL,
    claim_token      TEXT,                         -- set while processing; guards every worker write
    heartbeat_at     INTEGER,
    cancel_requested INTEGER NOT NULL DEFAULT 0,
    progress         TEXT,                         -- latest progress JSON
    error            TEXT,
    results          TEXT,                         -- JSON array of {name, bytes}
    event_seq        INTEGER NOT NULL DEFAULT 0,   -- bumped on every visible change; SSE ids
    enqueued_at      INTEGER NOT NULL,
    started_at       INTEGER,                      -- start of the latest attempt
    finished_at      INTEGER
);

CREATE INDEX jobs_claim ON jobs (status, enqueued_at, id);
CREATE INDEX jobs_finished ON jobs (status, finished_at);

-- One row per ended attempt; the primary key makes "an attempt ends twice" impossible.
CREATE TABLE job_attempts (
    job_id     TEXT    NOT NULL,
    attempt    INTEGER NOT NULL,
    outcome    TEXT    NOT NULL
               CHECK (outcome IN ('succeeded', 'failed', 'canceled', 'lost')),
    error      TEXT,
    started_at INTEGER,
    ended_at   INTEGER NOT NULL,
    PRIMARY KEY (job_id, attempt)
);
