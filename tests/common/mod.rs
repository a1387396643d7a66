//! Test context for the end-to-end tests: starts the real `lgsf serve` binary on a free
//! loopback port with its own data directory, on the default SQLite + local store or on a
//! PostgreSQL database and S3 bucket of the test's own ([`Backend`]), and offers small
//! helpers (sphere clouds, uploads, polling, SSE reading, OpenAPI response checks).
#![allow(dead_code)] // each test binary uses a different subset of the helpers

pub mod webdriver;

use serde_json::Value;
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{mpsc, Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// Tests of one binary run one at a time: each starts fits, and the machine has few cores.
static SERIAL: Mutex<()> = Mutex::new(());

/// Takes the per-binary test lock.
pub fn serial() -> MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// Where a test's servers keep their jobs.
#[derive(Debug, Clone)]
pub enum Backend {
    /// The default: SQLite and files under the data directory.
    Local,
    /// A PostgreSQL database and an S3 bucket created for this test alone.
    Shared {
        /// `postgres://...` of the test's database.
        database_url: String,
        /// The test's bucket.
        bucket: String,
        /// The S3 endpoint.
        endpoint: String,
    },
}

static SHARED_COUNT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

impl Backend {
    /// A fresh database and bucket on the servers named by `LGSF_TEST_POSTGRES` (an admin
    /// URL) and `LGSF_TEST_S3` (an endpoint), as `scripts/test-services.sh` starts them.
    /// Without them the test is skipped with a message, unless `LGSF_REQUIRE_BACKENDS` is
    /// set (as `.ci/run` does): then it fails.
    pub fn shared(test: &str) -> Option<Self> {
        let (Ok(admin), Ok(endpoint)) = (std::env::var("LGSF_TEST_POSTGRES"), std::env::var("LGSF_TEST_S3")) else {
            assert!(
                std::env::var_os("LGSF_REQUIRE_BACKENDS").is_none(),
                "LGSF_REQUIRE_BACKENDS is set but LGSF_TEST_POSTGRES / LGSF_TEST_S3 are not (source scripts/test-services.sh)"
            );
            eprintln!("SKIPPED {test} on PostgreSQL + S3: set LGSF_TEST_POSTGRES and LGSF_TEST_S3 (source scripts/test-services.sh)");
            return None;
        };
        let unique = format!(
            "t-{}-{}-{}",
            std::process::id(),
            SHARED_COUNT.fetch_add(1, std::sync::atomic::Ordering::Relaxed),
            std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_millis() % 1_000_000
        );
        let database = unique.replace('-', "_");
        let created = Command::new("psql").args([admin.as_str(), "-qc", &format!("CREATE DATABASE {database}")]).status().unwrap();
        assert!(created.success(), "creating database {database} on {admin}");
        // public-read: the tests look at the stored objects without signing requests
        let bucket = client().put(format!("{endpoint}/{unique}")).header("x-amz-acl", "public-read").send().unwrap();
        assert!(bucket.status().is_success(), "creating bucket {unique}: {}", bucket.status());
        let (base, _) = admin.rsplit_once('/').expect("LGSF_TEST_POSTGRES ends with /DATABASE");
        Some(Self::Shared { database_url: format!("{base}/{database}"), bucket: unique, endpoint })
    }

    /// The flags that select this backend.
    pub fn args(&self) -> Vec<String> {
        match self {
            Self::Local => Vec::new(),
            Self::Shared { database_url, bucket, .. } => {
                vec!["--database-url".into(), database_url.clone(), "--store-url".into(), format!("s3://{bucket}/lgsf")]
            }
        }
    }

    /// The environment the S3 client reads.
    pub fn env(&self) -> Vec<(String, String)> {
        match self {
            Self::Local => Vec::new(),
            Self::Shared { endpoint, .. } => [
                ("AWS_ENDPOINT_URL", endpoint.as_str()),
                ("AWS_ALLOW_HTTP", "true"),
                ("AWS_ACCESS_KEY_ID", "test"),
                ("AWS_SECRET_ACCESS_KEY", "test"),
                ("AWS_REGION", "us-east-1"),
            ]
            .map(|(k, v)| (k.to_owned(), v.to_owned()))
            .to_vec(),
        }
    }

    /// The stored object `key` (e.g. `jobs/<id>/input`) of servers on `data_dir`: a file
    /// there, or the object in the test's bucket.
    pub fn stored(&self, data_dir: &Path, key: &str) -> Vec<u8> {
        match self {
            Self::Local => std::fs::read(data_dir.join(key)).unwrap_or_else(|e| panic!("{key}: {e}")),
            Self::Shared { bucket, endpoint, .. } => {
                let response = client().get(format!("{endpoint}/{bucket}/lgsf/{key}")).send().unwrap();
                assert_eq!(response.status(), 200, "{key}");
                response.bytes().unwrap().to_vec()
            }
        }
    }

    /// True when servers on `data_dir` store anything under `prefix` (e.g. `jobs/<id>`).
    pub fn has_files(&self, data_dir: &Path, prefix: &str) -> bool {
        match self {
            Self::Local => data_dir.join(prefix).exists(),
            Self::Shared { bucket, endpoint, .. } => {
                let url = format!("{endpoint}/{bucket}?list-type=2&prefix=lgsf/{prefix}/");
                client().get(url).send().unwrap().text().unwrap().contains("<Key>")
            }
        }
    }

    /// Starts a server of this backend on `data_dir` with extra flags.
    pub fn start(&self, data_dir: &Path, args: &[&str]) -> TestServer {
        self.start_with(data_dir, args, &[])
    }

    /// Starts a server of this backend on `data_dir` with extra flags and environment.
    pub fn start_with(&self, data_dir: &Path, args: &[&str], env: &[(&str, &str)]) -> TestServer {
        let own = self.args();
        let mut all: Vec<&str> = own.iter().map(String::as_str).collect();
        all.extend_from_slice(args);
        let own_env = self.env();
        let mut all_env: Vec<(&str, &str)> = own_env.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect();
        all_env.extend_from_slice(env);
        TestServer::start_with(data_dir, &all, &all_env)
    }
}

/// Runs each named `fn(&Backend)` as two tests: `sqlite::NAME` on the default backend and
/// `postgres_s3::NAME` on PostgreSQL + S3 ([`Backend::shared`]).
#[macro_export]
macro_rules! on_every_backend {
    ($($name:ident),* $(,)?) => {
        mod sqlite {
            $( #[test] fn $name() { super::$name(&super::common::Backend::Local) } )*
        }
        mod postgres_s3 {
            $( #[test] fn $name() {
                if let Some(backend) = super::common::Backend::shared(stringify!($name)) { super::$name(&backend) }
            } )*
        }
    };
}

/// A running `lgsf serve`.
pub struct TestServer {
    child: Child,
    /// `http://127.0.0.1:PORT`.
    pub base: String,
    /// The data directory (kept across restarts).
    pub data_dir: PathBuf,
    logs: Arc<Mutex<String>>,
}

impl TestServer {
    /// Starts a server on `data_dir` with extra flags and environment.
    pub fn start_with(data_dir: &Path, args: &[&str], env: &[(&str, &str)]) -> Self {
        let mut command = Command::new(env!("CARGO_BIN_EXE_lgsf"));
        command
            .args(["serve", "--listen", "127.0.0.1:0", "--data-dir"])
            .arg(data_dir)
            .args(args)
            .env("LGSF_LOG", "info,tower_http=warn,sqlx=warn")
            .stdout(Stdio::null())
            .stderr(Stdio::piped());
        for (k, v) in env {
            command.env(k, v);
        }
        let mut child = command.spawn().expect("spawn lgsf serve");
        let stderr = child.stderr.take().unwrap();
        let logs = Arc::new(Mutex::new(String::new()));
        let (tx, rx) = mpsc::channel();
        let sink = logs.clone();
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                if line.contains("listening") {
                    if let Some(addr) = line.split("addr=").nth(1).and_then(|s| s.split_whitespace().next()) {
                        let _ = tx.send(addr.to_owned());
                    }
                }
                let mut logs = sink.lock().unwrap();
                logs.push_str(&line);
                logs.push('\n');
            }
        });
        let addr = match rx.recv_timeout(Duration::from_secs(30)) {
            Ok(addr) => addr,
            Err(_) => {
                let _ = child.kill();
                panic!("server did not start:\n{}", logs.lock().unwrap());
            }
        };
        Self { child, base: format!("http://{addr}"), data_dir: data_dir.to_owned(), logs }
    }

    /// Starts a server on `data_dir` with extra flags.
    pub fn start(data_dir: &Path, args: &[&str]) -> Self {
        Self::start_with(data_dir, args, &[])
    }

    /// `base` + `path`.
    pub fn url(&self, path: &str) -> String {
        format!("{}{path}", self.base)
    }

    /// The server's process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Everything the server logged so far.
    pub fn logs(&self) -> String {
        self.logs.lock().unwrap().clone()
    }

    /// SIGKILL, no cleanup.
    pub fn kill9(&mut self) {
        self.child.kill().unwrap();
        self.child.wait().unwrap();
    }

    /// SIGTERM, then waits (bounded) for the exit.
    pub fn sigterm(&mut self, timeout: Duration) -> ExitStatus {
        let status = Command::new("kill").args(["-TERM", &self.child.id().to_string()]).status().unwrap();
        assert!(status.success());
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(status) = self.child.try_wait().unwrap() {
                return status;
            }
            assert!(Instant::now() < deadline, "server did not exit after SIGTERM:\n{}", self.logs());
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

impl Drop for TestServer {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A blocking HTTP client with a bounded timeout.
pub fn client() -> reqwest::blocking::Client {
    reqwest::blocking::Client::builder().timeout(Duration::from_secs(60)).build().unwrap()
}

/// The response's `Content-Type`, empty when it has none.
pub fn content_type(response: &reqwest::blocking::Response) -> String {
    response.headers().get("content-type").map(|v| v.to_str().unwrap().to_owned()).unwrap_or_default()
}

/// An ASCII PLY of `n` points on a noisy unit sphere (deterministic in `seed`).
pub fn sphere_ply(n: usize, seed: u64) -> Vec<u8> {
    let mut state = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    let mut next = move || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((state >> 11) as f64) / ((1u64 << 53) as f64)
    };
    let mut out = format!(
        "ply\nformat ascii 1.0\ncomment noisy sphere\nelement vertex {n}\nproperty float x\nproperty float y\nproperty float z\nend_header\n"
    );
    for _ in 0..n {
        let z = 2.0 * next() - 1.0;
        let phi = std::f64::consts::TAU * next();
        let r = (1.0 - z * z).sqrt();
        let radius = 1.0 + 0.01 * (next() - 0.5);
        out.push_str(&format!("{:.6} {:.6} {:.6}\n", radius * r * phi.cos(), radius * r * phi.sin(), radius * z));
    }
    out.into_bytes()
}

/// Tiny-preset params: fast real fits.
pub fn tiny(max_iter: usize, tasks: &[&str]) -> String {
    serde_json::json!({"preset": "tiny", "max_iter": max_iter, "warm_up": max_iter.min(10), "tasks": tasks,
                       "progress_every": 1})
    .to_string()
}

/// A fit that runs until canceled.
pub fn endless() -> String {
    tiny(10_000_000, &["normals"])
}

/// POST /jobs with a file, optional params and headers.
pub fn submit(
    server: &TestServer,
    file: Vec<u8>,
    name: &str,
    params: Option<&str>,
    headers: &[(&str, &str)],
) -> reqwest::blocking::Response {
    let mut form = reqwest::blocking::multipart::Form::new()
        .part("file", reqwest::blocking::multipart::Part::bytes(file).file_name(name.to_owned()));
    if let Some(params) = params {
        form = form.text("params", params.to_owned());
    }
    let mut request = client().post(server.url("/jobs")).multipart(form);
    for (k, v) in headers {
        request = request.header(*k, *v);
    }
    request.send().unwrap()
}

/// Submits and expects 202; returns the job.
pub fn submit_ok(server: &TestServer, file: Vec<u8>, params: &str) -> Value {
    submit_ok_named(server, file, "scan.ply", params)
}

/// [`submit_ok`] with the upload's file name.
pub fn submit_ok_named(server: &TestServer, file: Vec<u8>, name: &str, params: &str) -> Value {
    let response = submit(server, file, name, Some(params), &[]);
    let status = response.status();
    let body: Value = response.json().unwrap();
    assert_eq!(status, 202, "{body}");
    body
}

/// GET /jobs/{id} as JSON.
pub fn get_job(server: &TestServer, id: &str) -> Value {
    client().get(server.url(&format!("/jobs/{id}"))).send().unwrap().json().unwrap()
}

/// Polls the job until `done(job)` or panics after `timeout`.
pub fn wait_for(server: &TestServer, id: &str, timeout: Duration, mut done: impl FnMut(&Value) -> bool) -> Value {
    let deadline = Instant::now() + timeout;
    loop {
        let job = get_job(server, id);
        if done(&job) {
            return job;
        }
        assert!(Instant::now() < deadline, "timed out waiting on job {id}: {job}\n{}", server.logs());
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// Waits until the job has the status.
pub fn wait_status(server: &TestServer, id: &str, status: &str, timeout: Duration) -> Value {
    wait_for(server, id, timeout, |job| job["status"] == status)
}

/// Waits until the job is processing with a progress report.
pub fn wait_running(server: &TestServer, id: &str) -> Value {
    wait_for(server, id, Duration::from_secs(60), |job| {
        job["status"] == "processing" && job["progress"]["stage"] == "fitting" && job["progress"]["step"].as_u64() > Some(0)
    })
}

/// One SSE event.
#[derive(Debug, Clone)]
pub struct SseEvent {
    /// `event:` name.
    pub event: String,
    /// `id:`.
    pub id: i64,
    /// Parsed `data:`.
    pub data: Value,
}

/// An open SSE stream.
pub struct SseStream {
    reader: BufReader<reqwest::blocking::Response>,
    /// HTTP status of the response.
    pub status: u16,
    /// Content type.
    pub content_type: String,
}

impl SseStream {
    /// Connects to /jobs/{id}/events, optionally resuming.
    pub fn open(server: &TestServer, id: &str, last_event_id: Option<i64>) -> Self {
        let mut request = client().get(server.url(&format!("/jobs/{id}/events")));
        if let Some(last) = last_event_id {
            request = request.header("Last-Event-ID", last.to_string());
        }
        let response = request.send().unwrap();
        let status = response.status().as_u16();
        let content_type = content_type(&response);
        Self { reader: BufReader::new(response), status, content_type }
    }

    /// The next event, or `None` at the end of the stream.
    pub fn next_event(&mut self) -> Option<SseEvent> {
        let (mut event, mut id, mut data) = (String::new(), -1, String::new());
        loop {
            let mut line = String::new();
            if self.reader.read_line(&mut line).unwrap_or(0) == 0 {
                return None;
            }
            let line = line.trim_end_matches(['\r', '\n']);
            if line.is_empty() {
                if !data.is_empty() {
                    return Some(SseEvent { event, id, data: serde_json::from_str(&data).unwrap() });
                }
                continue;
            }
            if let Some(v) = line.strip_prefix("event:") {
                event = v.trim().to_owned();
            } else if let Some(v) = line.strip_prefix("id:") {
                id = v.trim().parse().unwrap();
            } else if let Some(v) = line.strip_prefix("data:") {
                data.push_str(v.strip_prefix(' ').unwrap_or(v));
            }
        }
    }

    /// Reads every remaining event.
    pub fn rest(&mut self) -> Vec<SseEvent> {
        std::iter::from_fn(|| self.next_event()).collect()
    }

    /// Drains the raw body (for a closed stream check).
    pub fn into_remaining_text(mut self) -> String {
        let mut s = String::new();
        let _ = self.reader.read_to_string(&mut s);
        s
    }
}

/// The OpenAPI document and a small JSON-schema checker for its response schemas.
pub struct Spec {
    doc: Value,
}

impl Spec {
    /// Loads `openapi.yaml` from the repository root.
    pub fn load() -> Self {
        let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../openapi.yaml")).unwrap();
        let doc: Value = serde_yaml::from_str(&text).unwrap();
        assert_eq!(doc["openapi"], "3.1.0");
        Self { doc }
    }

    /// Every operation the document describes, as (method, path template).
    pub fn operations(&self) -> Vec<(String, String)> {
        let methods = ["get", "post", "put", "patch", "delete"];
        let paths = self.doc["paths"].as_object().expect("paths");
        paths
            .iter()
            .flat_map(|(path, item)| {
                methods.iter().filter(|m| item.get(**m).is_some()).map(move |m| ((*m).to_owned(), path.clone()))
            })
            .collect()
    }

    /// True when `method template` needs no token (its `security` is `[{}]`).
    pub fn is_public(&self, method: &str, template: &str) -> bool {
        self.doc["paths"][template][method]["security"] == serde_json::json!([{}])
    }

    fn resolve<'a>(&'a self, mut v: &'a Value) -> &'a Value {
        while let Some(r) = v.get("$ref").and_then(Value::as_str) {
            let mut target = &self.doc;
            for part in r.trim_start_matches("#/").split('/') {
                target = &target[part];
            }
            assert!(!target.is_null(), "dangling $ref {r}");
            v = target;
        }
        v
    }

    /// Asserts that the spec documents `status` for `method path` with `content_type`,
    /// and that `body` (JSON) validates against its schema.
    pub fn check(&self, method: &str, path: &str, status: u16, content_type: &str, body: Option<&Value>) {
        let op = &self.doc["paths"][path][method];
        assert!(op.is_object(), "{method} {path} is not in openapi.yaml");
        let response = self.resolve(&op["responses"][status.to_string()]);
        assert!(response.is_object(), "{method} {path} does not document status {status}");
        let media = content_type.split(';').next().unwrap().trim();
        if media.is_empty() {
            assert!(response.get("content").is_none(), "{method} {path} {status} should have a body");
            return;
        }
        let schema = &response["content"][media]["schema"];
        assert!(schema.is_object(), "{method} {path} {status} does not document content type {media}");
        if let Some(body) = body {
            let mut errors = Vec::new();
            self.validate(schema, body, "$", &mut errors);
            assert!(errors.is_empty(), "{method} {path} {status}: body does not match the schema: {errors:?}\n{body}");
        }
    }

    /// Checks a real response (reads the body) and returns it as JSON when it is JSON.
    pub fn check_response(&self, method: &str, path: &str, response: reqwest::blocking::Response) -> (u16, Value) {
        let status = response.status().as_u16();
        let content_type = content_type(&response);
        let text = response.text().unwrap();
        let body: Option<Value> = content_type.contains("json").then(|| serde_json::from_str(&text).unwrap());
        self.check(method, path, status, &content_type, body.as_ref());
        (status, body.unwrap_or(Value::String(text)))
    }

    fn validate(&self, schema: &Value, v: &Value, at: &str, errors: &mut Vec<String>) {
        let schema = self.resolve(schema);
        if let Some(options) = schema.get("oneOf").and_then(Value::as_array) {
            let matching = options
                .iter()
                .filter(|s| {
                    let mut e = Vec::new();
                    self.validate(s, v, at, &mut e);
                    e.is_empty()
                })
                .count();
            if matching != 1 {
                errors.push(format!("{at}: matches {matching} of oneOf"));
            }
            return;
        }
        if let Some(ty) = schema.get("type") {
            let types: Vec<&str> = match ty {
                Value::String(s) => vec![s.as_str()],
                Value::Array(a) => a.iter().filter_map(Value::as_str).collect(),
                _ => vec![],
            };
            let ok = types.iter().any(|t| match *t {
                "object" => v.is_object(),
                "array" => v.is_array(),
                "string" => v.is_string(),
                "integer" => v.is_i64() || v.is_u64(),
                "number" => v.is_number(),
                "boolean" => v.is_boolean(),
                "null" => v.is_null(),
                _ => false,
            });
            if !ok {
                errors.push(format!("{at}: expected {types:?}, got {v}"));
                return;
            }
        }
        if let Some(values) = schema.get("enum").and_then(Value::as_array) {
            if !values.contains(v) {
                errors.push(format!("{at}: {v} not in {values:?}"));
            }
        }
        if let (Some(min), Some(n)) = (schema.get("minimum").and_then(Value::as_f64), v.as_f64()) {
            if n < min {
                errors.push(format!("{at}: {n} < minimum {min}"));
            }
        }
        if let Some(obj) = v.as_object() {
            for key in schema.get("required").and_then(Value::as_array).into_iter().flatten() {
                if !obj.contains_key(key.as_str().unwrap()) {
                    errors.push(format!("{at}: missing required `{key}`"));
                }
            }
            let props = schema.get("properties").and_then(Value::as_object);
            for (key, value) in obj {
                match props.and_then(|p| p.get(key)) {
                    Some(s) => self.validate(s, value, &format!("{at}.{key}"), errors),
                    None => match schema.get("additionalProperties") {
                        Some(Value::Bool(false)) => errors.push(format!("{at}: unexpected property `{key}`")),
                        Some(extra) if extra.is_object() => self.validate(extra, value, &format!("{at}.{key}"), errors),
                        _ => {}
                    },
                }
            }
        }
        if let (Some(items), Some(array)) = (schema.get("items"), v.as_array()) {
            for (i, item) in array.iter().enumerate() {
                self.validate(items, item, &format!("{at}[{i}]"), errors);
            }
        }
    }
}
