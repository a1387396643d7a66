//! lgsf-server owns the job service: the axum HTTP API (`api`), the job store on SQLite or
//! PostgreSQL (`store`), the artifact store on a local directory or S3 (`artifacts`), the
//! worker pool and the maintenance loop (`worker`), live events (`sse`), the browser
//! dashboard (`ui`) and the 3D previews it loads (`preview`), the relay of
//! changes made by other hosts (`relay`), metrics and RFC 9457 errors. It drives the engine
//! through one call, `lgsf_fit::fit_from`, and knows nothing of the method itself.
//!
//! One process runs the API, the workers or both ([`Role`]). With the default SQLite file
//! and local directory it is the only process on its data; with PostgreSQL and S3 any
//! number of API and worker hosts share one queue and one store.
//!
//! Threading: HTTP, SSE, the store and the worker/rescuer loops run as tasks on the
//! caller's tokio runtime; each running fit gets one blocking thread (`spawn_blocking`),
//! which uses a private pool of `threads_per_job` threads inside `lgsf_fit`, so the async
//! side stays responsive while every worker is busy. At most `workers` fits run at once.
//! Memory: an upload is streamed to disk, never held whole; checking it and fitting it
//! read the file into memory once (at most `max_upload_bytes`) and hold the cloud (at most
//! `max_points`) plus what `lgsf_fit` needs for a cloud of that size and the chosen preset,
//! so the peak is about `workers` times the largest accepted job.

mod api;
mod artifacts;
pub mod config;
mod intake;
mod metrics;
mod ownership;
mod preview;
mod problem;
mod relay;
mod sse;
pub mod store;
mod ui;
mod worker;

pub use artifacts::StoreUrl;
pub use config::{ConfigError, ConfigLayer, HumanDuration, LogFormat, Role, ServerConfig};
pub use store::DatabaseUrl;

use artifacts::ArtifactStore;
use metrics::Metrics;
use sse::{Hub, JobEvent};
use std::future::Future;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;
use store::{JobRow, JobStore};
use tokio::sync::{watch, Notify};

/// Why the server could not start or stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum ServerError {
    /// Invalid settings.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The job store failed.
    #[error(transparent)]
    Store(#[from] store::StoreError),
    /// Filesystem or socket failure.
    #[error("{0}")]
    Io(#[from] std::io::Error),
    /// The data directory belongs to another process.
    #[error(transparent)]
    Ownership(#[from] ownership::OwnershipError),
}

/// Shared state of the handlers and workers.
struct AppState {
    config: ServerConfig,
    store: JobStore,
    artifacts: ArtifactStore,
    hub: Hub,
    metrics: Metrics,
    running: worker::Running,
    /// Wakes an idle worker when a job is enqueued.
    queue: Notify,
    /// Uploads being received and checked.
    intake: intake::Intake,
    /// Flips to true on shutdown.
    shutdown: watch::Receiver<bool>,
    webhooks: reqwest::Client,
}

impl AppState {
    /// Fits this process runs at once (none for the API role).
    fn workers(&self) -> usize {
        if self.config.role.runs_fits() {
            self.config.workers
        } else {
            0
        }
    }

    /// Announces a job's new state to its SSE subscribers and, once terminal, its webhook.
    fn job_changed(&self, row: &JobRow) {
        self.hub.publish(&row.id, JobEvent::for_row(row));
        if let (true, Some(url)) = (row.status().is_terminal(), row.webhook.clone()) {
            let (client, body, job_id) = (self.webhooks.clone(), api::job_json(row, None), row.id.clone());
            tokio::spawn(async move {
                for delay in [0, 1, 5] {
                    tokio::time::sleep(Duration::from_secs(delay)).await;
                    match client.post(&url).json(&body).send().await {
                        Ok(r) if r.status().is_success() => return,
                        Ok(r) => tracing::warn!(%job_id, status = %r.status(), "webhook refused"),
                        Err(e) => tracing::warn!(%job_id, error = %e, "webhook failed"),
                    }
                }
            });
        }
    }
}

/// A bound, initialised server; [`Server::run`] serves until the shutdown future resolves.
pub struct Server {
    state: Arc<AppState>,
    listener: tokio::net::TcpListener,
    shutdown: watch::Sender<bool>,
    /// The locks of the directories this server owns, held while it lives.
    _owned: Vec<ownership::DirLock>,
}

impl Server {
    /// Opens the data directory, the job store and the artifact store, recovers jobs of a
    /// dead process (on a store of its own) and binds.
    pub async fn bind(config: ServerConfig) -> Result<Self, ServerError> {
        std::fs::create_dir_all(&config.data_dir)?;
        let mut owned = vec![ownership::DirLock::acquire(&config.data_dir)?];
        if let StoreUrl::Local(root) = &config.store {
            std::fs::create_dir_all(root)?;
            if std::fs::canonicalize(root)? != std::fs::canonicalize(&config.data_dir)? {
                owned.push(ownership::DirLock::acquire(root)?);
            }
        }
        // Queries take milliseconds: a worker host's fits share a few connections; an API
        // host gets more for concurrent requests.
        let connections = match config.role {
            Role::Worker => config.workers.div_ceil(4) + 4,
            Role::Api | Role::All => 16,
        };
        let connections = u32::try_from(connections).unwrap_or(u32::MAX);
        let store = JobStore::connect(&config.database, connections).await?;
        let artifacts = ArtifactStore::open(&config.store, &config.data_dir)?;
        let listener = tokio::net::TcpListener::bind(config.listen).await?;
        let (shutdown, shutdown_rx) = watch::channel(false);
        let webhooks = reqwest::Client::builder().timeout(Duration::from_secs(10)).build().map_err(std::io::Error::other)?;
        let state = Arc::new(AppState {
            config,
            store,
            artifacts,
            hub: Hub::default(),
            metrics: Metrics::default(),
            running: worker::Running::default(),
            queue: Notify::new(),
            intake: intake::Intake::default(),
            shutdown: shutdown_rx,
            webhooks,
        });
        if !state.store.is_shared() {
            worker::startup_recovery(&state).await?;
        }
        Ok(Self { state, listener, shutdown, _owned: owned })
    }

    /// The address actually bound (useful with port 0).
    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.listener.local_addr()
    }

    /// Serves HTTP and runs the workers until `signal` resolves; then stops claiming, closes
    /// the listener and event streams, and waits for running fits (they finish, or are
    /// re-queued after `shutdown_timeout`).
    pub async fn run(self, signal: impl Future<Output = ()> + Send + 'static) -> Result<(), ServerError> {
        let Self { state, listener, shutdown, _owned } = self;
        let mut tasks = tokio::task::JoinSet::new();
        for index in 0..state.workers() {
            tasks.spawn(worker::worker_loop(state.clone(), index));
        }
        tasks.spawn(worker::maintenance_loop(state.clone()));
        if let Some(changes) = state.store.changes(state.workers() > 0, state.config.role.serves_api()).await? {
            tasks.spawn(relay::relay_loop(state.clone(), changes));
        }
        tracing::info!(
            addr = %listener.local_addr()?,
            role = state.config.role.as_str(),
            workers = state.workers(),
            threads_per_job = state.config.threads_per_job,
            data_dir = %state.config.data_dir.display(),
            "listening"
        );
        let mut stopped = shutdown.subscribe();
        let app = api::router(state.clone());
        let http = axum::serve(listener, app).with_graceful_shutdown(async move {
            let _ = stopped.wait_for(|s| *s).await;
        });
        let http = tokio::spawn(async move { http.await });
        signal.await;
        tracing::info!("shutdown requested: no new jobs are claimed");
        let _ = shutdown.send(true);
        while tasks.join_next().await.is_some() {}
        match tokio::time::timeout(Duration::from_secs(5), http).await {
            Ok(Ok(result)) => result?,
            Ok(Err(join)) => tracing::error!(error = %join, "HTTP task failed"),
            Err(_) => tracing::warn!("HTTP connections still open after shutdown; closing"),
        }
        tracing::info!("stopped");
        Ok(())
    }
}
