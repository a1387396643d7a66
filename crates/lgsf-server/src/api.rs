//! The HTTP API: routes, bearer-token auth, and the JSON shape of a job.

use crate::intake::{self, Upload};
use crate::problem::Problem;
use crate::store::{AttemptRow, Inserted, JobRow, JobStatus, NewJob};
use crate::{sse, AppState};
use axum::body::Body;
use axum::extract::multipart::MultipartRejection;
use axum::extract::{DefaultBodyLimit, Multipart, Path, Query, Request, State};
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use serde::Deserialize;
use serde_json::{json, Value};
use std::sync::Arc;

/// The OpenAPI 3.1 description of this API.
pub const OPENAPI_YAML: &str = include_str!("../../../openapi.yaml");

/// Slack allowed on top of `max_upload_bytes` for multipart framing and text fields.
const MULTIPART_SLACK: u64 = 256 * 1024;

/// All routes, with auth and tracing.
pub fn router(state: Arc<AppState>) -> Router {
    let body_limit = usize::try_from(state.config.max_upload_bytes.saturating_add(MULTIPART_SLACK)).unwrap_or(usize::MAX);
    let mut protected = Router::new().route("/metrics", get(metrics));
    // a worker host answers for its own health and fits, not for jobs
    if state.config.role.serves_api() {
        protected = protected
            .route("/jobs", post(create_job).get(list_jobs))
            .route("/jobs/{id}", get(get_job).delete(delete_job))
            .route("/jobs/{id}/cancel", post(cancel_job))
            .route("/jobs/{id}/events", get(sse::events))
            .route("/jobs/{id}/results/{name}", get(download));
    }
    let protected = protected.route_layer(middleware::from_fn_with_state(state.clone(), auth));
    let mut open = Router::new().route("/health", get(health)).route("/openapi.yaml", get(openapi));
    if state.config.role.serves_api() {
        // the dashboard's page and assets hold no job data; it reads jobs through `protected`
        open = open.merge(crate::ui::routes());
    }
    open.merge(protected)
        .fallback(|| async { Problem::new(StatusCode::NOT_FOUND, "not_found", "no such route") })
        .method_not_allowed_fallback(|| async {
            Problem::new(StatusCode::METHOD_NOT_ALLOWED, "method_not_allowed", "method not allowed on this route")
        })
        .layer(DefaultBodyLimit::max(body_limit))
        .layer(tower_http::trace::TraceLayer::new_for_http())
        .with_state(state)
}

async fn auth(State(state): State<Arc<AppState>>, request: Request, next: Next) -> Response {
    if state.config.api_tokens.is_empty() {
        return next.run(request).await;
    }
    let presented = request
        .headers()
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.strip_prefix("Bearer "))
        .map(str::trim);
    match presented {
        Some(token) if accepted(&state.config.api_tokens, token) => next.run(request).await,
        _ => Problem::new(StatusCode::UNAUTHORIZED, "unauthorized", "a valid `Authorization: Bearer <token>` is required")
            .into_response(),
    }
}

/// True when `presented` is one of `tokens`, in time that depends on neither: every token
/// is compared, as sha256 digests (fixed length), without early exit.
fn accepted(tokens: &[String], presented: &str) -> bool {
    use sha2::{Digest as _, Sha256};
    let presented = Sha256::digest(presented.as_bytes());
    tokens.iter().fold(false, |found, token| {
        let digest = Sha256::digest(token.as_bytes());
        let same = digest.iter().zip(presented.iter()).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0;
        found | same
    })
}

/// Milliseconds since the epoch as an RFC 3339 string, or null.
pub(crate) fn rfc3339(ms: Option<i64>) -> Value {
    ms.and_then(|ms| time::OffsetDateTime::from_unix_timestamp_nanos(i128::from(ms) * 1_000_000).ok())
        .and_then(|t| t.format(&time::format_description::well_known::Rfc3339).ok())
        .map_or(Value::Null, Value::String)
}

/// The API's JSON for a job; `attempts` (ended attempts) only on `GET /jobs/{id}`.
pub fn job_json(row: &JobRow, attempts: Option<&[AttemptRow]>) -> Value {
    let parse = |text: Option<&str>| text.and_then(|t| serde_json::from_str::<Value>(t).ok());
    let (mut results, mut result_bytes) = (serde_json::Map::new(), serde_json::Map::new());
    if row.status() == JobStatus::Succeeded {
        for artifact in parse(row.results.as_deref()).and_then(|v| v.as_array().cloned()).unwrap_or_default() {
            if let Some(name) = artifact.get("name").and_then(Value::as_str) {
                let key = match name {
                    "mesh.obj" => "mesh_obj",
                    other => other.split('.').next().unwrap_or(other),
                };
                results.insert(key.to_owned(), json!(format!("/jobs/{}/results/{name}", row.id)));
                result_bytes.insert(key.to_owned(), artifact.get("bytes").cloned().unwrap_or(Value::Null));
            }
        }
    }
    let mut job = json!({
        "id": row.id,
        "status": row.status(),
        "attempt": row.attempt,
        "max_attempts": row.max_attempts,
        "params": parse(Some(&row.params)).unwrap_or_else(|| json!({})),
        "input": {"name": row.input_name, "bytes": row.input_bytes, "points": row.input_points},
        "progress": parse(row.progress.as_deref()).map(|mut p| {
            // rows written before progress had `stop_reason`
            if let Some(object) = p.as_object_mut() {
                object.entry("stop_reason").or_insert(Value::Null);
            }
            p
        }),
        "error": row.error,
        "cancel_requested": row.cancel_requested,
        "webhook": row.webhook,
        "enqueued_at": rfc3339(Some(row.enqueued_at)),
        "started_at": rfc3339(row.started_at),
        "finished_at": rfc3339(row.finished_at),
        "results": results,
        "result_bytes": result_bytes,
    });
    if let Some(attempts) = attempts {
        job["attempts"] = attempts
            .iter()
            .map(|a| {
                json!({"attempt": a.attempt, "outcome": a.outcome, "error": a.error,
                       "started_at": rfc3339(a.started_at), "ended_at": rfc3339(Some(a.ended_at))})
            })
            .collect();
    }
    job
}

fn job_response(status: StatusCode, row: &JobRow) -> Response {
    let mut response = (status, Json(job_json(row, None))).into_response();
    if let Ok(location) = HeaderValue::from_str(&format!("/jobs/{}", row.id)) {
        response.headers_mut().insert(header::LOCATION, location);
    }
    response
}

async fn create_job(
    State(state): State<Arc<AppState>>,
    headers: HeaderMap,
    multipart: Result<Multipart, MultipartRejection>,
) -> Result<Response, Problem> {
    let max_bytes = state.config.max_upload_bytes;
    let declared = headers.get(header::CONTENT_LENGTH).and_then(|v| v.to_str().ok()?.parse::<u64>().ok());
    if declared.is_some_and(|n| n > max_bytes.saturating_add(MULTIPART_SLACK)) {
        return Err(intake::too_large(max_bytes));
    }
    let mut multipart = multipart.map_err(|e| {
        Problem::new(StatusCode::UNSUPPORTED_MEDIA_TYPE, "multipart_required", format!("expected multipart/form-data: {e}"))
    })?;
    let (receiving, others) = state.intake.receive();
    let idempotency_key = match admit(&state, &headers, others).await {
        Ok(key) => key,
        Err(problem) => {
            // a refused upload is no longer one being received, however long it drains
            drop(receiving);
            intake::drain(&mut multipart, max_bytes.saturating_add(MULTIPART_SLACK), state.config.upload_idle_timeout).await;
            return Err(problem);
        }
    };
    let limits = intake::Limits { max_bytes, idle: state.config.upload_idle_timeout };
    let upload = intake::receive(multipart, state.artifacts.staging_path(), limits).await?;
    if let Some(key) = &idempotency_key {
        if let Some(existing) = state.store.by_idempotency_key(key).await? {
            return replay(&existing, &upload.hash);
        }
    }
    let (params, config, init_from) = check_params(&upload)?;
    let init = match &init_from {
        Some(source) => Some(initial_field(&state, source, &config).await?),
        None => None,
    };
    let webhook = check_webhook(upload.webhook.as_deref())?;
    let (staged, name, max_points) = (upload.staged.clone(), upload.file_name.clone(), state.config.max_points);
    // the turn travels with the check: a client that goes away does not free it early
    let turn = state.intake.check_turn().await;
    let checked = tokio::task::spawn_blocking(move || {
        let _turn = turn;
        let cloud = lgsf_io::read_point_cloud_named(&staged, &name)?;
        // a second capture must lie where the field's cloud lay
        let frame = init.as_ref().map(|(_, field)| field.check_cloud(&cloud.positions));
        Ok::<_, lgsf_io::IoError>(((cloud.len(), frame), init.map(|(bytes, _)| bytes)))
    })
    .await;
    let (cloud_check, init) = checked.map_err(Problem::internal)?.map_err(|e| intake::cloud_problem(&e))?;
    let (points, frame) = cloud_check;
    if let Some(Err(e)) = frame {
        return Err(Problem::unprocessable("init_from_unavailable", format!("init_from: {e}")));
    }
    if points > max_points {
        return Err(Problem::unprocessable(
            "too_many_points",
            format!("the cloud has {points} points; this server accepts at most {max_points}"),
        ));
    }
    let id = uuid::Uuid::now_v7().to_string();
    state.artifacts.commit_input(&upload.staged, &id, init).await?;
    let new = NewJob {
        id: id.clone(),
        params: params.to_string(),
        input_name: upload.file_name.clone(),
        input_bytes: i64::try_from(upload.bytes).unwrap_or(i64::MAX),
        input_points: i64::try_from(points).unwrap_or(i64::MAX),
        idempotency_key,
        request_hash: upload.hash.clone(),
        webhook,
        max_attempts: i64::from(state.config.max_attempts),
        enqueued_at: crate::store::now_ms(),
    };
    let inserted = state.store.insert(&new).await;
    upload.committed();
    match inserted {
        Ok(Inserted::Created(row)) => {
            tracing::info!(job_id = %row.id, points, "job enqueued");
            state.queue.notify_one();
            Ok(job_response(StatusCode::ACCEPTED, &row))
        }
        Ok(Inserted::Existing(existing)) => {
            let _ = state.artifacts.remove(&id).await;
            replay(&existing, &new.request_hash)
        }
        Err(e) => {
            let _ = state.artifacts.remove(&id).await;
            Err(e.into())
        }
    }
}

/// Checks made before the body is read: the `Idempotency-Key` header and queue room, the
/// `receiving` uploads this process is taking in now counted as queued.
async fn admit(state: &AppState, headers: &HeaderMap, receiving: u64) -> Result<Option<String>, Problem> {
    let key = match headers.get("idempotency-key") {
        None => None,
        Some(v) => match v.to_str() {
            Ok(k) if !k.is_empty() && k.len() <= 255 => Some(k.to_owned()),
            _ => return Err(Problem::bad_request("invalid_idempotency_key", "Idempotency-Key must be 1-255 visible ASCII characters")),
        },
    };
    let queued = state.store.queue_depth().await?.saturating_add(i64::try_from(receiving).unwrap_or(i64::MAX));
    if queued >= i64::try_from(state.config.max_queued).unwrap_or(i64::MAX) {
        let mut problem = Problem::new(StatusCode::SERVICE_UNAVAILABLE, "queue_full", "the job queue is full; retry later");
        problem.retry_after = Some(30);
        return Err(problem);
    }
    Ok(key)
}

/// The answer to a request whose `Idempotency-Key` already made `existing`: that job again
/// when the request content (`request_hash`) is the same, else 422.
fn replay(existing: &JobRow, request_hash: &str) -> Result<Response, Problem> {
    if existing.request_hash == request_hash {
        Ok(job_response(StatusCode::ACCEPTED, existing))
    } else {
        Err(Problem::unprocessable(
            "idempotency_key_reused",
            "this Idempotency-Key was used with a different request body",
        ))
    }
}

/// The submitted params, checked: the fit configuration they resolve to, and the field the fit
/// starts from when they name a job in `init_from`.
fn check_params(upload: &Upload) -> Result<(Value, lgsf_fit::FitConfig, Option<String>), Problem> {
    let params: Value = match upload.params.as_deref().map(str::trim) {
        None | Some("") => json!({}),
        Some(text) => serde_json::from_str(text)
            .map_err(|e| Problem::unprocessable("invalid_params", format!("params is not JSON: {e}")))?,
    };
    let (config, init_from) = job_config(&params).map_err(|e| Problem::unprocessable("invalid_params", e))?;
    Ok((params, config, init_from))
}

/// A job's params resolved: the fit configuration, and the `init_from` job id if any.
pub fn job_config(params: &Value) -> Result<(lgsf_fit::FitConfig, Option<String>), String> {
    let mut config = params.clone();
    let init = match config.as_object_mut().and_then(|o| o.remove("init_from")) {
        None | Some(Value::Null) => None,
        Some(Value::String(id)) => Some(id),
        Some(other) => return Err(format!("init_from must be a job id, got {other}")),
    };
    let config = lgsf_fit::FitConfig::from_params(&config).map_err(|e| e.to_string())?;
    Ok((config, init))
}

/// The stored field of job `source` (its file's bytes, and read), checked against `config`:
/// 422 `init_from_unavailable` when there is no such job, it has not succeeded, or its field
/// does not fit.
async fn initial_field(state: &AppState, source: &str, config: &lgsf_fit::FitConfig) -> Result<(Vec<u8>, lgsf_fit::StoredField), Problem> {
    let unavailable = |detail: String| Problem::unprocessable("init_from_unavailable", detail);
    let row = state.store.get(source).await?.ok_or_else(|| unavailable(format!("init_from: there is no job {source}")))?;
    if row.status() != JobStatus::Succeeded {
        return Err(unavailable(format!("init_from: job {source} has not succeeded (it is {})", row.status().as_str())));
    }
    let bytes = match state.artifacts.result_bytes(source, row.results_prefix.as_deref(), lgsf_fit::FIELD_FILE).await {
        Ok(Some(bytes)) => bytes.to_vec(),
        Ok(None) => return Err(unavailable(format!("init_from: job {source} has no stored field"))),
        Err(e) => return Err(Problem::internal(e)),
    };
    let (bytes, field) = tokio::task::spawn_blocking(move || lgsf_fit::field_from_bytes(&bytes).map(|field| (bytes, field)))
        .await
        .map_err(Problem::internal)?
        .map_err(|e| unavailable(format!("init_from: job {source}: {e}")))?;
    field.check_architecture(config).map_err(|e| unavailable(format!("init_from: job {source}: {e}")))?;
    Ok((bytes, field))
}

fn check_webhook(webhook: Option<&str>) -> Result<Option<String>, Problem> {
    match webhook.map(str::trim).filter(|w| !w.is_empty()) {
        None => Ok(None),
        Some(url) => match reqwest::Url::parse(url) {
            Ok(parsed) if parsed.scheme() == "http" => Ok(Some(url.to_owned())),
            _ => Err(Problem::unprocessable("invalid_webhook", "webhook must be an absolute http:// URL")),
        },
    }
}

#[derive(Deserialize)]
struct ListQuery {
    status: Option<String>,
    limit: Option<i64>,
    from: Option<String>,
}

async fn list_jobs(
    State(state): State<Arc<AppState>>,
    query: Result<Query<ListQuery>, axum::extract::rejection::QueryRejection>,
) -> Result<Response, Problem> {
    let Query(query) = query.map_err(|e| Problem::bad_request("invalid_query", e.body_text()))?;
    let status = query
        .status
        .map(|s| s.parse::<JobStatus>())
        .transpose()
        .map_err(|e| Problem::bad_request("invalid_query", e))?;
    let limit = query.limit.unwrap_or(20);
    if !(1..=1000).contains(&limit) {
        return Err(Problem::bad_request("invalid_query", "limit must be in 1..=1000"));
    }
    let mut rows = state.store.list(status, query.from.as_deref(), limit + 1).await?;
    let next = (rows.len() > usize::try_from(limit).unwrap_or(usize::MAX)).then(|| rows.pop().map(|r| r.id)).flatten();
    let jobs: Vec<Value> = rows.iter().map(|r| job_json(r, None)).collect();
    Ok(Json(json!({"jobs": jobs, "limit": limit, "next": next})).into_response())
}

/// The job with this id, or 404 `job_not_found`.
async fn find_job(state: &AppState, id: &str) -> Result<JobRow, Problem> {
    state.store.get(id).await?.ok_or_else(|| Problem::job_not_found(id))
}

async fn get_job(State(state): State<Arc<AppState>>, Path(id): Path<String>) -> Result<Response, Problem> {
    let row = find_job(&state, &id).await?;
    let attempts = state.store.attempts(&id).await?;
    Ok(Json(job_json(&row, Some(&attempts))).into_response())
}

async fn cancel_job(State(state): State<Arc<AppState>>, Path(id): Path<String>) -> Result<Response, Problem> {
    match state.store.request_cancel(&id, crate::store::now_ms()).await? {
        Some(row) => {
            state.running.cancel(&id);
            state.job_changed(&row);
            let status = if row.status().is_terminal() { StatusCode::OK } else { StatusCode::ACCEPTED };
            Ok(job_response(status, &row))
        }
        None => {
            let row = find_job(&state, &id).await?;
            if row.status() == JobStatus::Canceled {
                Ok(job_response(StatusCode::OK, &row))
            } else {
                Err(Problem::conflict("job_finished", format!("job `{id}` already {}", row.status().as_str())))
            }
        }
    }
}

async fn delete_job(State(state): State<Arc<AppState>>, Path(id): Path<String>) -> Result<Response, Problem> {
    if state.store.delete_terminal(&id).await? {
        state.artifacts.remove(&id).await?;
        tracing::info!(job_id = %id, "job deleted");
        return Ok(StatusCode::NO_CONTENT.into_response());
    }
    let row = find_job(&state, &id).await?;
    Err(Problem::conflict(
        "job_not_finished",
        format!("job `{id}` is {}; cancel it first or wait until it ends", row.status().as_str()),
    ))
}

async fn download(State(state): State<Arc<AppState>>, Path((id, name)): Path<(String, String)>) -> Result<Response, Problem> {
    let row = find_job(&state, &id).await?;
    if !crate::artifacts::RESULT_FILES.contains(&name.as_str()) {
        return Err(Problem::new(StatusCode::NOT_FOUND, "result_not_found", format!("`{name}` is not a result file")));
    }
    match row.status() {
        JobStatus::Succeeded => {}
        JobStatus::Enqueued | JobStatus::Processing => {
            return Err(Problem::conflict("job_not_finished", format!("job `{id}` is {}", row.status().as_str())))
        }
        other => return Err(Problem::conflict("job_not_succeeded", format!("job `{id}` {} without results", other.as_str()))),
    }
    // only what the finishing attempt wrote, never a file another attempt left
    let listed = row.results.as_deref().and_then(|r| serde_json::from_str::<Vec<Value>>(r).ok()).unwrap_or_default();
    let written = listed.iter().any(|artifact| artifact["name"] == name.as_str());
    let file = if written { state.artifacts.open_result(&id, row.results_prefix.as_deref(), &name).await? } else { None };
    let Some(file) = file else {
        return Err(Problem::new(StatusCode::NOT_FOUND, "result_not_found", format!("job `{id}` has no `{name}`")));
    };
    let content_type = match name.rsplit('.').next() {
        Some("json") => "application/json",
        Some("obj") => "model/obj",
        _ => "application/octet-stream",
    };
    Ok((
        [
            (header::CONTENT_TYPE, content_type.to_owned()),
            (header::CONTENT_LENGTH, file.size.to_string()),
            (header::CONTENT_DISPOSITION, format!("attachment; filename=\"{name}\"")),
        ],
        Body::from_stream(file.chunks),
    )
        .into_response())
}

async fn health(State(state): State<Arc<AppState>>) -> Result<Response, Problem> {
    let queue_depth = state.store.queue_depth().await?;
    Ok(Json(json!({
        "status": "ok",
        "queue_depth": queue_depth,
        "workers": state.workers(),
        "busy_workers": state.metrics.busy_workers(),
        "version": env!("CARGO_PKG_VERSION"),
    }))
    .into_response())
}

async fn metrics(State(state): State<Arc<AppState>>) -> Result<Response, Problem> {
    let counts = state.store.count_by_status().await?;
    let text = state.metrics.render(&counts, state.workers());
    Ok(([(header::CONTENT_TYPE, "text/plain; version=0.0.4; charset=utf-8")], text).into_response())
}

async fn openapi() -> Response {
    ([(header::CONTENT_TYPE, "application/yaml")], OPENAPI_YAML).into_response()
}

#[cfg(test)]
mod tests {
    use super::accepted;

    #[test]
    fn tokens_match_whole_and_only_whole() {
        let tokens = ["alpha".to_owned(), "beta".to_owned()];
        assert!(accepted(&tokens, "alpha") && accepted(&tokens, "beta"));
        for wrong in ["alph", "alphaa", "", "Alpha", "gamma"] {
            assert!(!accepted(&tokens, wrong), "{wrong}");
        }
        assert!(!accepted(&[], "alpha"));
    }
}
