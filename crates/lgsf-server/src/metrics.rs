//! Prometheus text-format metrics: jobs by status (read from the store at scrape time),
//! fit durations, queue waits, finished attempts and rescues, busy workers.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::Duration;

/// A histogram with fixed upper bounds (seconds).
#[derive(Debug)]
struct Histogram {
    bounds: &'static [f64],
    state: Mutex<(Vec<u64>, f64, u64)>,
}

impl Histogram {
    fn new(bounds: &'static [f64]) -> Self {
        Self { bounds, state: Mutex::new((vec![0; bounds.len()], 0.0, 0)) }
    }

    fn observe(&self, seconds: f64) {
        let mut state = self.state.lock().expect("metrics lock");
        for (count, bound) in state.0.iter_mut().zip(self.bounds) {
            if seconds <= *bound {
                *count += 1;
            }
        }
        state.1 += seconds;
        state.2 += 1;
    }

    fn render(&self, out: &mut String, name: &str, help: &str) {
        let state = self.state.lock().expect("metrics lock");
        let _ = writeln!(out, "# HELP {name} {help}\n# TYPE {name} histogram");
        for (count, bound) in state.0.iter().zip(self.bounds) {
            let _ = writeln!(out, "{name}_bucket{{le=\"{bound}\"}} {count}");
        }
        let _ = writeln!(out, "{name}_bucket{{le=\"+Inf\"}} {}", state.2);
        let _ = writeln!(out, "{name}_sum {}\n{name}_count {}", state.1, state.2);
    }
}

const FIT_BOUNDS: &[f64] = &[0.5, 1.0, 2.0, 5.0, 10.0, 30.0, 60.0, 120.0, 300.0, 600.0, 1800.0, 3600.0];
const WAIT_BOUNDS: &[f64] = &[0.01, 0.1, 0.5, 1.0, 5.0, 10.0, 30.0, 60.0, 300.0, 900.0, 3600.0];

/// Counters and histograms of one server process.
#[derive(Debug)]
pub struct Metrics {
    fit_seconds: Histogram,
    queue_wait_seconds: Histogram,
    attempts: Mutex<BTreeMap<&'static str, u64>>,
    rescued: AtomicU64,
    busy_workers: AtomicU64,
}

impl Default for Metrics {
    fn default() -> Self {
        Self {
            fit_seconds: Histogram::new(FIT_BOUNDS),
            queue_wait_seconds: Histogram::new(WAIT_BOUNDS),
            attempts: Mutex::new(BTreeMap::new()),
            rescued: AtomicU64::new(0),
            busy_workers: AtomicU64::new(0),
        }
    }
}

impl Metrics {
    /// A worker started a job that waited `wait` in the queue.
    pub fn job_started(&self, wait: Duration) {
        self.busy_workers.fetch_add(1, Ordering::Relaxed);
        self.queue_wait_seconds.observe(wait.as_secs_f64());
    }

    /// A worker ended an attempt (`outcome`: succeeded, failed, canceled, released, lost) after `took`.
    pub fn job_ended(&self, outcome: &'static str, took: Duration) {
        self.busy_workers.fetch_sub(1, Ordering::Relaxed);
        self.fit_seconds.observe(took.as_secs_f64());
        *self.attempts.lock().expect("metrics lock").entry(outcome).or_default() += 1;
    }

    /// The rescuer re-queued or failed `n` jobs of dead workers.
    pub fn rescued(&self, n: usize) {
        self.rescued.fetch_add(n as u64, Ordering::Relaxed);
    }

    /// Workers running a fit now.
    pub fn busy_workers(&self) -> u64 {
        self.busy_workers.load(Ordering::Relaxed)
    }

    /// The exposition text; `jobs` are the per-status row counts.
    pub fn render(&self, jobs: &[(String, i64)], workers: usize) -> String {
        let mut out = String::new();
        out.push_str("# HELP lgsf_jobs Jobs in the store by status.\n# TYPE lgsf_jobs gauge\n");
        for status in crate::store::JobStatus::ALL {
            let n = jobs.iter().find(|(s, _)| s == status.as_str()).map_or(0, |(_, n)| *n);
            let _ = writeln!(out, "lgsf_jobs{{status=\"{}\"}} {n}", status.as_str());
        }
        let _ = writeln!(out, "# HELP lgsf_workers Configured workers.\n# TYPE lgsf_workers gauge\nlgsf_workers {workers}");
        let _ = writeln!(
            out,
            "# HELP lgsf_workers_busy Workers running a fit.\n# TYPE lgsf_workers_busy gauge\nlgsf_workers_busy {}",
            self.busy_workers()
        );
        out.push_str("# HELP lgsf_attempts_total Attempts ended by this process, by outcome.\n# TYPE lgsf_attempts_total counter\n");
        for (outcome, n) in self.attempts.lock().expect("metrics lock").iter() {
            let _ = writeln!(out, "lgsf_attempts_total{{outcome=\"{outcome}\"}} {n}");
        }
        let _ = writeln!(
            out,
            "# HELP lgsf_rescued_total Jobs of dead workers rescued.\n# TYPE lgsf_rescued_total counter\nlgsf_rescued_total {}",
            self.rescued.load(Ordering::Relaxed)
        );
        self.fit_seconds.render(&mut out, "lgsf_fit_duration_seconds", "Wall time of fit attempts.");
        self.queue_wait_seconds.render(&mut out, "lgsf_queue_wait_seconds", "Time from enqueue to claim.");
        out
    }
}
