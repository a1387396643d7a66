//! `lgsf serve`: flags (each also an `LGSF_*` environment variable) and an optional TOML
//! file, resolved once into a `ServerConfig` (flags > environment > file > defaults).

use anyhow::Context as _;
use lgsf_server::{ConfigLayer, DatabaseUrl, HumanDuration, LogFormat, Role, Server, ServerConfig, StoreUrl};
use std::net::SocketAddr;
use std::path::PathBuf;

/// Flags of `lgsf serve`.
#[derive(clap::Args, Debug)]
pub struct ServeArgs {
    /// TOML file with any of the settings below (keys in snake_case).
    #[arg(long, env = "LGSF_CONFIG")]
    config: Option<PathBuf>,
    /// Address to listen on [default: 127.0.0.1:8080].
    #[arg(long, env = "LGSF_LISTEN")]
    listen: Option<SocketAddr>,
    /// Directory for the SQLite database, uploads and results [default: ./lgsf-data].
    #[arg(long, env = "LGSF_DATA_DIR")]
    data_dir: Option<PathBuf>,
    /// What this process does: api, worker or all [default: all].
    #[arg(long, env = "LGSF_ROLE")]
    role: Option<Role>,
    /// Job store: sqlite:PATH or postgres://user@host/db [default: sqlite:<data-dir>/lgsf.db].
    #[arg(long, env = "LGSF_DATABASE_URL", hide_env_values = true)]
    database_url: Option<DatabaseUrl>,
    /// Artifact store: a directory or s3://bucket/prefix (AWS_* variables) [default: <data-dir>].
    #[arg(long, env = "LGSF_STORE_URL")]
    store_url: Option<StoreUrl>,
    /// Fits running at once [default: 1].
    #[arg(long, env = "LGSF_WORKERS")]
    workers: Option<usize>,
    /// Threads per fit; 0 = cores / workers [default: 0].
    #[arg(long, env = "LGSF_THREADS_PER_JOB")]
    threads_per_job: Option<usize>,
    /// Largest upload in bytes [default: 268435456].
    #[arg(long, env = "LGSF_MAX_UPLOAD_BYTES")]
    max_upload_bytes: Option<u64>,
    /// Largest cloud in points [default: 5000000].
    #[arg(long, env = "LGSF_MAX_POINTS")]
    max_points: Option<usize>,
    /// Longest pause in an upload's body before it gets 408, e.g. 30s [default: 30s].
    #[arg(long, env = "LGSF_UPLOAD_IDLE_TIMEOUT")]
    upload_idle_timeout: Option<HumanDuration>,
    /// Enqueued jobs at which uploads get 503 [default: 1000].
    #[arg(long, env = "LGSF_MAX_QUEUED")]
    max_queued: Option<u64>,
    /// Attempts per job before it fails [default: 3].
    #[arg(long, env = "LGSF_MAX_ATTEMPTS")]
    max_attempts: Option<u32>,
    /// Heartbeat period of running jobs, e.g. 5s [default: 5s].
    #[arg(long, env = "LGSF_HEARTBEAT_INTERVAL")]
    heartbeat_interval: Option<HumanDuration>,
    /// Re-queue processing jobs whose heartbeat is older than this [default: 30s].
    #[arg(long, env = "LGSF_STALE_AFTER")]
    stale_after: Option<HumanDuration>,
    /// Minimum time between progress writes and SSE progress events [default: 500ms].
    #[arg(long, env = "LGSF_PROGRESS_INTERVAL")]
    progress_interval: Option<HumanDuration>,
    /// On SIGTERM, wait this long for running fits before re-queueing them [default: 30s].
    #[arg(long, env = "LGSF_SHUTDOWN_TIMEOUT")]
    shutdown_timeout: Option<HumanDuration>,
    /// Purge finished jobs and their results after this long, e.g. 7d, 12h [default: keep].
    #[arg(long, env = "LGSF_KEEP_RESULTS")]
    keep_results: Option<HumanDuration>,
    /// Training time of a job whose params set no time_budget_s, e.g. 10m [default: none].
    #[arg(long, env = "LGSF_DEFAULT_TIME_BUDGET")]
    default_time_budget: Option<HumanDuration>,
    /// Accepted bearer tokens, comma-separated [default: none, no auth].
    #[arg(long, env = "LGSF_API_TOKENS", value_delimiter = ',', hide_env_values = true)]
    api_tokens: Option<Vec<String>>,
    /// Allow a non-loopback --listen without API tokens.
    #[arg(long, env = "LGSF_INSECURE_PUBLIC", num_args = 0..=1, default_missing_value = "true")]
    insecure_public: Option<bool>,
    /// Log format: text or json [default: text].
    #[arg(long, env = "LGSF_LOG_FORMAT")]
    log_format: Option<LogFormat>,
}

impl ServeArgs {
    fn layer(self) -> (Option<PathBuf>, ConfigLayer) {
        let layer = ConfigLayer {
            listen: self.listen,
            data_dir: self.data_dir,
            role: self.role,
            database_url: self.database_url,
            store_url: self.store_url,
            workers: self.workers,
            threads_per_job: self.threads_per_job,
            max_upload_bytes: self.max_upload_bytes,
            max_points: self.max_points,
            upload_idle_timeout: self.upload_idle_timeout,
            max_queued: self.max_queued,
            max_attempts: self.max_attempts,
            heartbeat_interval: self.heartbeat_interval,
            stale_after: self.stale_after,
            progress_interval: self.progress_interval,
            shutdown_timeout: self.shutdown_timeout,
            keep_results: self.keep_results,
            default_time_budget: self.default_time_budget,
            api_tokens: self.api_tokens,
            insecure_public: self.insecure_public,
            log_format: self.log_format,
        };
        (self.config, layer)
    }
}

/// Runs the service until SIGTERM / Ctrl-C.
pub fn run(args: ServeArgs) -> anyhow::Result<()> {
    let (file, cli) = args.layer();
    let file_layer = match &file {
        Some(path) => ConfigLayer::from_toml_file(path)?,
        None => ConfigLayer::default(),
    };
    let layer = cli.or(file_layer);
    init_logging(layer.log_format.unwrap_or_default());
    let config = ServerConfig::resolve(layer)?;
    let runtime = tokio::runtime::Builder::new_multi_thread().enable_all().build().context("starting tokio")?;
    let result = runtime.block_on(async {
        let server = Server::bind(config).await?;
        server.run(shutdown_signal()).await?;
        anyhow::Ok(())
    });
    // Fits interrupted by shutdown stop at their next step; don't wait on them forever.
    runtime.shutdown_timeout(std::time::Duration::from_secs(10));
    result
}

fn init_logging(format: LogFormat) {
    let filter = tracing_subscriber::EnvFilter::try_from_env("LGSF_LOG")
        .or_else(|_| tracing_subscriber::EnvFilter::try_from_default_env())
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let ansi = std::io::IsTerminal::is_terminal(&std::io::stderr());
    let builder = tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).with_ansi(ansi);
    match format {
        LogFormat::Text => builder.init(),
        LogFormat::Json => builder.json().init(),
    }
}

async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut signal) => {
                signal.recv().await;
            }
            Err(_) => std::future::pending().await,
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        () = ctrl_c => {}
        () = term => {}
    }
}
