-- The job store on PostgreSQL: the same tables and columns as the SQLite schema
-- (migrations/sqlite), with BIGINT timestamps and counters and a BOOLEAN flag, so the
-- store's statements are the same on both engines. On top: a trigger that announces every
-- visible change, so that every host learns of it without polling.

CREATE TABLE jobs (
    id               TEXT    PRIMARY KEY,          -- UUIDv7: sorts by creation time
    status           TEXT    NOT NULL
                     CHECK (status IN ('enqueued', 'processing', 'succeeded', 'failed', 'canceled')),
    params           TEXT    NOT NULL,
    input_name       TEXT    NOT NULL,
    input_bytes      BIGINT  NOT NULL,
    input_points     BIGINT  NOT NULL,
    idempotency_key  TEXT    UNIQUE,
    request_hash     TEXT    NOT NULL,
    webhook          TEXT,
    attempt          BIGINT  NOT NULL DEFAULT 0,
    max_attempts     BIGINT  NOT NULL,
    claim_token      TEXT,
    heartbeat_at     BIGINT,
    cancel_requested BOOLEAN NOT NULL DEFAULT FALSE,
    progress         TEXT,
    error            TEXT,
    results          TEXT,
    results_prefix   TEXT,
    event_seq        BIGINT  NOT NULL DEFAULT 0,
    enqueued_at      BIGINT  NOT NULL,
    started_at       BIGINT,
    finished_at      BIGINT
);

-- The claim reads the oldest enqueued row; a partial index keeps it to the queue itself,
-- however many finished rows the table holds.
CREATE INDEX jobs_queue ON jobs (enqueued_at, id) WHERE status = 'enqueued';
-- The rescuer scans processing rows by heartbeat.
CREATE INDEX jobs_processing ON jobs (heartbeat_at) WHERE status = 'processing';
-- Retention purge and listing by status.
CREATE INDEX jobs_finished ON jobs (status, finished_at);

CREATE TABLE job_attempts (
    job_id     TEXT    NOT NULL,
    attempt    BIGINT  NOT NULL,
    outcome    TEXT    NOT NULL
               CHECK (outcome IN ('succeeded', 'failed', 'canceled', 'lost')),
    error      TEXT,
    started_at BIGINT,
    ended_at   BIGINT  NOT NULL,
    PRIMARY KEY (job_id, attempt)
);

-- `lgsf_queue` wakes idle workers when a job becomes claimable; `lgsf_job_events` carries
-- {id, seq, kind} of every change of `event_seq` to the API hosts' SSE streams (`kind`:
-- `progress` when only the progress moved, else `status`). Notifications are sent at commit.
CREATE FUNCTION lgsf_job_changed() RETURNS trigger LANGUAGE plpgsql AS $$
BEGIN
    IF NEW.status = 'enqueued' AND (TG_OP = 'INSERT' OR OLD.status <> 'enqueued') THEN
        PERFORM pg_notify('lgsf_queue', NEW.id);
    END IF;
    IF TG_OP = 'UPDATE' AND NEW.event_seq <> OLD.event_seq THEN
        PERFORM pg_notify('lgsf_job_events', json_build_object(
            'id', NEW.id,
            'seq', NEW.event_seq,
            'kind', CASE WHEN NEW.status = OLD.status AND NEW.cancel_requested = OLD.cancel_requested
                         THEN 'progress' ELSE 'status' END)::text);
    END IF;
    RETURN NULL;
END $$;

CREATE TRIGGER jobs_changed AFTER INSERT OR UPDATE ON jobs
    FOR EACH ROW EXECUTE FUNCTION lgsf_job_changed();
