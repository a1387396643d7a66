//! `ServerConfig`: every setting of the service in one plain struct, resolved once from
//! layers (flags > `LGSF_*` environment > TOML file > defaults) and passed down explicitly.

use crate::artifacts::StoreUrl;
use crate::store::DatabaseUrl;
use serde::Deserialize;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::time::Duration;

/// An invalid setting, with a message naming it.
#[derive(Debug, thiserror::Error)]
#[error("invalid configuration: {0}")]
pub struct ConfigError(pub String);

/// A duration written the human way: `500ms`, `30s`, `15m`, `12h`, `7d` (or plain seconds).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HumanDuration(pub Duration);

impl FromStr for HumanDuration {
    type Err = ConfigError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let s = s.trim();
        let split = s.find(|c: char| !c.is_ascii_digit()).unwrap_or(s.len());
        let (digits, unit) = s.split_at(split);
        let value: u64 = digits
            .parse()
            .map_err(|_| ConfigError(format!("`{s}` is not a duration (examples: 500ms, 30s, 15m, 12h, 7d)")))?;
        let millis = match unit.trim() {
            "ms" => 1,
            "" | "s" => 1_000,
            "m" => 60_000,
            "h" => 3_600_000,
            "d" => 86_400_000,
            other => return Err(ConfigError(format!("unknown duration unit `{other}` in `{s}` (ms, s, m, h, d)"))),
        };
        Ok(Self(Duration::from_millis(value.saturating_mul(millis))))
    }
}

impl<'de> Deserialize<'de> for HumanDuration {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

/// Log output format of the binary.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LogFormat {
    /// Human-readable lines.
    #[default]
    Text,
    /// One JSON object per line.
    Json,
}

impl FromStr for LogFormat {
    type Err = ConfigError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "text" => Ok(Self::Text),
            "json" => Ok(Self::Json),
            _ => Err(ConfigError(format!("log format must be text or json, got `{s}`"))),
        }
    }
}

/// What one `lgsf serve` process does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    /// The HTTP API and the workers (the default, one host).
    #[default]
    All,
    /// The HTTP API only: accepts, lists and serves jobs; runs no fits.
    Api,
    /// Fits only: claims jobs from the shared queue; serves `/health` and `/metrics`.
    Worker,
}

impl FromStr for Role {
    type Err = ConfigError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        [Self::All, Self::Api, Self::Worker]
            .into_iter()
            .find(|role| role.as_str() == s)
            .ok_or_else(|| ConfigError(format!("role must be api, worker or all, got `{s}`")))
    }
}

impl Role {
    /// The name used in flags, settings and logs.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::All => "all",
            Self::Api => "api",
            Self::Worker => "worker",
        }
    }

    /// True when this process serves the job API.
    pub fn serves_api(self) -> bool {
        self != Self::Worker
    }

    /// True when this process runs fits.
    pub fn runs_fits(self) -> bool {
        self != Self::Api
    }
}

/// One layer of settings, every field optional: the TOML file's schema, and what the CLI
/// (flags and environment) produces. Layers are merged with [`ConfigLayer::or`].
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConfigLayer {
    /// Address to listen on.
    pub listen: Option<SocketAddr>,
    /// Directory holding the SQLite database, uploads and artifacts.
    pub data_dir: Option<PathBuf>,
    /// What this process does.
    pub role: Option<Role>,
    /// The job store.
    pub database_url: Option<DatabaseUrl>,
    /// The artifact store.
    pub store_url: Option<StoreUrl>,
    /// Concurrent fits.
    pub workers: Option<usize>,
    /// Threads per fit (0: cores / workers).
    pub threads_per_job: Option<usize>,
    /// Largest accepted upload in bytes.
    pub max_upload_bytes: Option<u64>,
    /// Largest accepted cloud in points.
    pub max_points: Option<usize>,
    /// Longest pause in an upload's body before it is refused.
    pub upload_idle_timeout: Option<HumanDuration>,
    /// Most jobs waiting in the queue before uploads get 503.
    pub max_queued: Option<u64>,
    /// Attempts per job before it fails.
    pub max_attempts: Option<u32>,
    /// How often a running job heartbeats.
    pub heartbeat_interval: Option<HumanDuration>,
    /// A processing job whose heartbeat is older than this is re-queued.
    pub stale_after: Option<HumanDuration>,
    /// Minimum time between progress writes / SSE progress events of one job.
    pub progress_interval: Option<HumanDuration>,
    /// How long SIGTERM waits for running fits before re-queueing them.
    pub shutdown_timeout: Option<HumanDuration>,
    /// Purge finished jobs (rows and artifacts) this long after they finished.
    pub keep_results: Option<HumanDuration>,
    /// Training time of a job whose params set no `time_budget_s`.
    pub default_time_budget: Option<HumanDuration>,
    /// Accepted bearer tokens; empty means no authentication.
    pub api_tokens: Option<Vec<String>>,
    /// Allow binding a non-loopback address without tokens.
    pub insecure_public: Option<bool>,
    /// Log format (used by the binary).
    pub log_format: Option<LogFormat>,
}

impl ConfigLayer {
    /// Reads a TOML file of this schema.
    pub fn from_toml_file(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| ConfigError(format!("reading {}: {e}", path.display())))?;
        toml::from_str(&text).map_err(|e| ConfigError(format!("{}: {e}", path.display())))
    }

    /// Every field of `self`, falling back to `lower` where `self` has none.
    pub fn or(self, lower: Self) -> Self {
        Self {
            listen: self.listen.or(lower.listen),
            data_dir: self.data_dir.or(lower.data_dir),
            role: self.role.or(lower.role),
            database_url: self.database_url.or(lower.database_url),
            store_url: self.store_url.or(lower.store_url),
            workers: self.workers.or(lower.workers),
            threads_per_job: self.threads_per_job.or(lower.threads_per_job),
            max_upload_bytes: self.max_upload_bytes.or(lower.max_upload_bytes),
            max_points: self.max_points.or(lower.max_points),
            upload_idle_timeout: self.upload_idle_timeout.or(lower.upload_idle_timeout),
            max_queued: self.max_queued.or(lower.max_queued),
            max_attempts: self.max_attempts.or(lower.max_attempts),
            heartbeat_interval: self.heartbeat_interval.or(lower.heartbeat_interval),
            stale_after: self.stale_after.or(lower.stale_after),
            progress_interval: self.progress_interval.or(lower.progress_interval),
            shutdown_timeout: self.shutdown_timeout.or(lower.shutdown_timeout),
            keep_results: self.keep_results.or(lower.keep_results),
            default_time_budget: self.default_time_budget.or(lower.default_time_budget),
            api_tokens: self.api_tokens.or(lower.api_tokens),
            insecure_public: self.insecure_public.or(lower.insecure_public),
            log_format: self.log_format.or(lower.log_format),
        }
    }
}

/// The resolved settings of the service.
#[derive(Debug, Clone)]
pub struct ServerConfig {
    /// Address to listen on (default `127.0.0.1:8080`).
    pub listen: SocketAddr,
    /// Data directory (default `./lgsf-data`): the default database and store, and local
    /// working space (uploads being received, a remote store's files during a fit).
    pub data_dir: PathBuf,
    /// What this process does (default `all`).
    pub role: Role,
    /// The job store (default `sqlite:<data_dir>/lgsf.db`).
    pub database: DatabaseUrl,
    /// The artifact store (default the data directory).
    pub store: StoreUrl,
    /// Concurrent fits (default 1).
    pub workers: usize,
    /// `FitConfig::threads` of every fit (default: available cores / workers, at least 1).
    pub threads_per_job: usize,
    /// Largest accepted upload in bytes (default 256 MiB).
    pub max_upload_bytes: u64,
    /// Largest accepted cloud in points (default 5,000,000).
    pub max_points: usize,
    /// Longest pause in an upload's body before it gets 408 (default 30 s).
    pub upload_idle_timeout: Duration,
    /// Queue length at which uploads get 503 (default 1,000).
    pub max_queued: u64,
    /// Attempts per job (default 3).
    pub max_attempts: u32,
    /// Heartbeat period of a running job (default 5 s).
    pub heartbeat_interval: Duration,
    /// Heartbeat age after which a job is rescued (default 30 s).
    pub stale_after: Duration,
    /// Progress write / SSE throttle (default 500 ms).
    pub progress_interval: Duration,
    /// Grace period for running fits on SIGTERM (default 30 s).
    pub shutdown_timeout: Duration,
    /// Retention of finished jobs (default: forever).
    pub keep_results: Option<Duration>,
    /// `FitConfig::time_budget_s` of jobs whose params set none (default: no budget).
    pub default_time_budget: Option<Duration>,
    /// Accepted bearer tokens (default none: no authentication).
    pub api_tokens: Vec<String>,
    /// Allow a non-loopback listen address without tokens (default false).
    pub insecure_public: bool,
}

impl ServerConfig {
    /// Applies defaults to a merged layer and checks the result.
    pub fn resolve(layer: ConfigLayer) -> Result<Self, ConfigError> {
        let workers = layer.workers.unwrap_or(1);
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let threads_per_job = match layer.threads_per_job {
            None | Some(0) => (cores / workers.max(1)).max(1),
            Some(n) => n,
        };
        let data_dir = layer.data_dir.unwrap_or_else(|| PathBuf::from("lgsf-data"));
        let config = Self {
            listen: layer.listen.unwrap_or_else(|| SocketAddr::from(([127, 0, 0, 1], 8080))),
            role: layer.role.unwrap_or_default(),
            database: layer.database_url.unwrap_or_else(|| DatabaseUrl::Sqlite(data_dir.join("lgsf.db"))),
            store: layer.store_url.unwrap_or_else(|| StoreUrl::Local(data_dir.clone())),
            data_dir,
            workers,
            threads_per_job,
            max_upload_bytes: layer.max_upload_bytes.unwrap_or(256 << 20),
            max_points: layer.max_points.unwrap_or(5_000_000),
            upload_idle_timeout: layer.upload_idle_timeout.map_or(Duration::from_secs(30), |d| d.0),
            max_queued: layer.max_queued.unwrap_or(1_000),
            max_attempts: layer.max_attempts.unwrap_or(3),
            heartbeat_interval: layer.heartbeat_interval.map_or(Duration::from_secs(5), |d| d.0),
            stale_after: layer.stale_after.map_or(Duration::from_secs(30), |d| d.0),
            progress_interval: layer.progress_interval.map_or(Duration::from_millis(500), |d| d.0),
            shutdown_timeout: layer.shutdown_timeout.map_or(Duration::from_secs(30), |d| d.0),
            keep_results: layer.keep_results.map(|d| d.0),
            default_time_budget: layer.default_time_budget.map(|d| d.0),
            api_tokens: layer.api_tokens.unwrap_or_default().into_iter().filter(|t| !t.is_empty()).collect(),
            insecure_public: layer.insecure_public.unwrap_or(false),
        };
        config.check()?;
        Ok(config)
    }

    fn check(&self) -> Result<(), ConfigError> {
        let fail = |msg: String| Err(ConfigError(msg));
        if self.workers < 1 {
            return fail("workers must be at least 1".into());
        }
        if self.role != Role::All && !self.database.is_shared() {
            let role = self.role.as_str();
            return fail(format!(
                "role {role} shares the queue with other processes: it needs a postgres:// database_url (SQLite serves one process, role all)"
            ));
        }
        if self.database.is_shared() && !self.store.is_shared() {
            return fail("a shared (postgres://) database needs a shared store: set store_url to s3://bucket/prefix".into());
        }
        if self.default_time_budget.is_some_and(|d| d.is_zero()) {
            return fail("default_time_budget must be positive".into());
        }
        if self.max_attempts < 1 {
            return fail("max_attempts must be at least 1".into());
        }
        if self.upload_idle_timeout.is_zero() {
            return fail("upload_idle_timeout must be positive".into());
        }
        if self.heartbeat_interval.is_zero() || self.progress_interval.is_zero() {
            return fail("heartbeat_interval and progress_interval must be positive".into());
        }
        // Heartbeats are written on the progress ticker, so the slower of the two sets their pace.
        if self.stale_after <= self.heartbeat_interval.max(self.progress_interval) {
            return fail(format!(
                "stale_after ({:?}) must exceed heartbeat_interval ({:?}) and progress_interval ({:?})",
                self.stale_after, self.heartbeat_interval, self.progress_interval
            ));
        }
        if self.api_tokens.is_empty() && !self.listen.ip().is_loopback() && !self.insecure_public {
            return fail(format!(
                "refusing to listen on non-loopback {} without API tokens; set LGSF_API_TOKENS or pass --insecure-public",
                self.listen
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_parse_with_units() {
        let d = |s: &str| s.parse::<HumanDuration>().unwrap().0;
        assert_eq!(d("7d"), Duration::from_secs(7 * 86_400));
        assert_eq!(d("12h"), Duration::from_secs(12 * 3_600));
        assert_eq!(d("500ms"), Duration::from_millis(500));
        assert_eq!(d("45"), Duration::from_secs(45));
        assert!("7w".parse::<HumanDuration>().is_err());
        assert!("d".parse::<HumanDuration>().is_err());
    }

    #[test]
    fn layers_merge_by_precedence_and_defaults_apply() {
        let file: ConfigLayer = toml::from_str("workers = 3\nmax_points = 10\nkeep_results = \"12h\"").unwrap();
        let env = ConfigLayer { workers: Some(2), ..Default::default() };
        let config = ServerConfig::resolve(env.or(file)).unwrap();
        assert_eq!(config.workers, 2);
        assert_eq!(config.max_points, 10);
        assert_eq!(config.keep_results, Some(Duration::from_secs(12 * 3_600)));
        assert_eq!(config.listen.port(), 8080);
        assert!(toml::from_str::<ConfigLayer>("wrokers = 3").is_err());
    }

    #[test]
    fn shipped_example_config_and_compose_file_parse() {
        let example: ConfigLayer = toml::from_str(include_str!("../../../deploy/lgsf.toml")).unwrap();
        let config = ServerConfig::resolve(example).unwrap();
        assert_eq!(config.keep_results, Some(Duration::from_secs(7 * 86_400)));
        let mut compose: serde_yaml::Value = serde_yaml::from_str(include_str!("../../../docker-compose.yml")).unwrap();
        compose.apply_merge().unwrap();
        let service = &compose["services"]["lgsf"];
        assert!(service["healthcheck"]["test"].is_sequence());
        assert_eq!(service["volumes"][0].as_str(), Some("lgsf-data:/var/lib/lgsf"));
        // the cluster profile: one API and N workers on the same PostgreSQL and bucket, settings that resolve
        for (name, role) in [("lgsf-api", Role::Api), ("lgsf-worker", Role::Worker)] {
            let env = &compose["services"][name]["environment"];
            assert_eq!(compose["services"][name]["profiles"][0].as_str(), Some("cluster"));
            let setting = |key: &str| env[key].as_str().unwrap_or_else(|| panic!("{name} sets no {key}")).to_owned();
            let layer = ConfigLayer {
                role: Some(setting("LGSF_ROLE").parse().unwrap()),
                database_url: Some(setting("LGSF_DATABASE_URL").replace("${LGSF_DB_PASSWORD:-lgsf}", "pw").parse().unwrap()),
                store_url: Some(setting("LGSF_STORE_URL").parse().unwrap()),
                api_tokens: Some(vec!["t".into()]),
                listen: Some("0.0.0.0:8080".parse().unwrap()),
                ..Default::default()
            };
            assert_eq!(ServerConfig::resolve(layer).unwrap().role, role);
        }
    }

    #[test]
    fn roles_and_backends_resolve_and_mismatches_are_refused() {
        let config = ServerConfig::resolve(ConfigLayer { data_dir: Some("d".into()), ..Default::default() }).unwrap();
        assert_eq!(config.role, Role::All);
        assert_eq!(config.database, DatabaseUrl::Sqlite(PathBuf::from("d/lgsf.db")));
        assert_eq!(config.store, StoreUrl::Local(PathBuf::from("d")));
        let file: ConfigLayer =
            toml::from_str("role = \"worker\"\ndatabase_url = \"postgres://lgsf@db/lgsf\"\nstore_url = \"s3://jobs/prod\"").unwrap();
        let config = ServerConfig::resolve(file.clone()).unwrap();
        assert_eq!((config.role, config.database.is_shared()), (Role::Worker, true));
        assert_eq!(config.store, StoreUrl::S3 { bucket: "jobs".into(), prefix: "prod".into() });
        let worker_on_sqlite = ConfigLayer { role: Some(Role::Worker), ..Default::default() };
        assert!(ServerConfig::resolve(worker_on_sqlite).unwrap_err().0.contains("postgres://"));
        let local_store = ConfigLayer { store_url: Some("/srv/lgsf".parse().unwrap()), ..Default::default() };
        assert!(ServerConfig::resolve(local_store.or(file)).unwrap_err().0.contains("shared store"));
        assert!(toml::from_str::<ConfigLayer>("database_url = \"mysql://x\"").is_err());
        assert!("boss".parse::<Role>().is_err());
    }

    #[test]
    fn public_bind_needs_tokens_or_opt_in() {
        let public = ConfigLayer { listen: Some("0.0.0.0:8080".parse().unwrap()), ..Default::default() };
        let err = ServerConfig::resolve(public.clone()).unwrap_err();
        assert!(err.0.contains("non-loopback"), "{err}");
        let tokens = ConfigLayer { api_tokens: Some(vec!["s3cret".into()]), ..Default::default() };
        ServerConfig::resolve(tokens.or(public.clone())).unwrap();
        let opt_in = ConfigLayer { insecure_public: Some(true), ..Default::default() };
        ServerConfig::resolve(opt_in.or(public)).unwrap();
    }
}
