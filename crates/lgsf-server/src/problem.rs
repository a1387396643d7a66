//! RFC 9457 problem details: every error response is `application/problem+json` with a
//! stable machine-readable `code`.

use axum::http::{header, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use serde::Serialize;

/// An error answer of the API.
#[derive(Debug, Clone)]
pub struct Problem {
    /// HTTP status.
    pub status: StatusCode,
    /// Stable identifier of the error kind (`job_not_found`, `upload_too_large`, ...).
    pub code: &'static str,
    /// Human-readable explanation of this occurrence.
    pub detail: String,
    /// Seconds to put in `Retry-After`, for 503.
    pub retry_after: Option<u64>,
}

#[derive(Serialize)]
struct Body<'a> {
    #[serde(rename = "type")]
    kind: String,
    title: &'a str,
    status: u16,
    detail: &'a str,
    code: &'a str,
}

impl Problem {
    /// A problem with `status`, `code` and `detail`.
    pub fn new(status: StatusCode, code: &'static str, detail: impl Into<String>) -> Self {
        Self { status, code, detail: detail.into(), retry_after: None }
    }

    /// 400 `bad_request`-style errors in the request's shape.
    pub fn bad_request(code: &'static str, detail: impl Into<String>) -> Self {
        Self::new(StatusCode::BAD_REQUEST, code, detail)
    }

    /// 422 errors about the request's content.
    pub fn unprocessable(code: &'static str, detail: impl Into<String>) -> Self {
        Self::new(StatusCode::UNPROCESSABLE_ENTITY, code, detail)
    }

    /// 404 `job_not_found`.
    pub fn job_not_found(id: &str) -> Self {
        Self::new(StatusCode::NOT_FOUND, "job_not_found", format!("no job with id `{id}`"))
    }

    /// 409 conflicts with the job's state.
    pub fn conflict(code: &'static str, detail: impl Into<String>) -> Self {
        Self::new(StatusCode::CONFLICT, code, detail)
    }

    /// 500 `internal_error`; the cause is logged, not sent.
    pub fn internal(cause: impl std::fmt::Display) -> Self {
        tracing::error!(%cause, "internal error");
        Self::new(StatusCode::INTERNAL_SERVER_ERROR, "internal_error", "internal error; see the server log")
    }
}

impl IntoResponse for Problem {
    fn into_response(self) -> Response {
        let title = self.status.canonical_reason().unwrap_or("Error");
        let body = Body {
            kind: format!("https://lgsf.invalid/problems/{}", self.code),
            title,
            status: self.status.as_u16(),
            detail: &self.detail,
            code: self.code,
        };
        let json = serde_json::to_vec(&body).expect("problem serializes");
        let mut response = (self.status, json).into_response();
        let headers = response.headers_mut();
        headers.insert(header::CONTENT_TYPE, HeaderValue::from_static("application/problem+json"));
        if let Some(seconds) = self.retry_after {
            headers.insert(header::RETRY_AFTER, HeaderValue::from(seconds));
        }
        if self.status == StatusCode::UNAUTHORIZED {
            headers.insert(header::WWW_AUTHENTICATE, HeaderValue::from_static("Bearer"));
        }
        response
    }
}

/// What a storage error says about the disk: full, read-only, or neither.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Storage {
    Full,
    ReadOnly,
}

impl Storage {
    /// Of an operating-system error: ENOSPC / EDQUOT, EROFS (Linux numbers).
    fn of_io(e: &std::io::Error) -> Option<Self> {
        match (e.kind(), e.raw_os_error()) {
            (std::io::ErrorKind::StorageFull, _) | (_, Some(28 | 122)) => Some(Self::Full),
            (std::io::ErrorKind::ReadOnlyFilesystem, _) | (_, Some(30)) => Some(Self::ReadOnly),
            _ => None,
        }
    }

    /// Of a store error: SQLite's FULL (13) and READONLY (8) result codes, extended or not;
    /// PostgreSQL's SQLSTATE 53100 `disk_full` and 25006 `read_only_sql_transaction`.
    fn of_store(e: &crate::store::StoreError) -> Option<Self> {
        match e {
            crate::store::StoreError::Db(sqlx::Error::Database(db)) => {
                let code = db.code();
                if db.try_downcast_ref::<sqlx::sqlite::SqliteError>().is_some() {
                    match code.and_then(|c| c.parse::<i32>().ok()).map(|c| c & 0xff) {
                        Some(13) => Some(Self::Full),
                        Some(8) => Some(Self::ReadOnly),
                        _ => None,
                    }
                } else {
                    match code.as_deref() {
                        Some("53100") => Some(Self::Full),
                        Some("25006") => Some(Self::ReadOnly),
                        _ => None,
                    }
                }
            }
            crate::store::StoreError::Db(sqlx::Error::Io(io)) => Self::of_io(io),
            _ => None,
        }
    }

    /// 507 `insufficient_storage` or 503 `storage_read_only`, with `Retry-After`: nothing of
    /// the request was kept. The cause is logged.
    fn problem(self, cause: impl std::fmt::Display) -> Problem {
        let (status, code, detail) = match self {
            Self::Full => (StatusCode::INSUFFICIENT_STORAGE, "insufficient_storage", "the server is out of disk space"),
            Self::ReadOnly => (StatusCode::SERVICE_UNAVAILABLE, "storage_read_only", "the server's storage is read-only"),
        };
        tracing::error!(%cause, code, "storage refused a write");
        let mut problem = Problem::new(status, code, format!("{detail}; nothing was kept, retry later"));
        problem.retry_after = Some(60);
        problem
    }
}

impl From<crate::store::StoreError> for Problem {
    fn from(e: crate::store::StoreError) -> Self {
        match Storage::of_store(&e) {
            Some(storage) => storage.problem(e),
            None => Self::internal(e),
        }
    }
}

impl From<std::io::Error> for Problem {
    fn from(e: std::io::Error) -> Self {
        match Storage::of_io(&e) {
            Some(storage) => storage.problem(e),
            None => Self::internal(e),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Storage;

    #[test]
    fn full_and_read_only_disks_are_told_apart_from_other_failures() {
        let os = std::io::Error::from_raw_os_error;
        assert_eq!(Storage::of_io(&os(28)), Some(Storage::Full), "ENOSPC");
        assert_eq!(Storage::of_io(&os(122)), Some(Storage::Full), "EDQUOT");
        assert_eq!(Storage::of_io(&os(30)), Some(Storage::ReadOnly), "EROFS");
        assert_eq!(Storage::of_io(&os(2)), None, "ENOENT");
        assert_eq!(Storage::of_io(&std::io::Error::other("boom")), None);
        let full = Storage::Full.problem("test").status;
        let read_only = Storage::ReadOnly.problem("test");
        assert_eq!((full.as_u16(), read_only.status.as_u16(), read_only.retry_after), (507, 503, Some(60)));
    }
}
