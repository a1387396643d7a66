//! Many concurrent uploads against two workers: all succeed, none lost, none run twice.

mod common;

use common::*;
use serde_json::Value;
use std::collections::HashSet;
use std::time::Duration;

on_every_backend!(twenty_concurrent_uploads_with_two_workers);

fn twenty_concurrent_uploads_with_two_workers(backend: &Backend) {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let server = backend.start(dir.path(), &["--workers", "2", "--threads-per-job", "1"]);
    let ids: Vec<String> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..20)
            .map(|i| {
                let server = &server;
                scope.spawn(move || submit_ok(server, sphere_ply(1000, 100 + i), &tiny(30, &["normals"]))["id"].as_str().unwrap().to_owned())
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    assert_eq!(ids.iter().collect::<HashSet<_>>().len(), 20, "20 distinct jobs");

    let mut max_busy = 0;
    for id in &ids {
        let job = wait_for(&server, id, Duration::from_secs(240), |job| {
            if let Ok(health) = client().get(server.url("/health")).send().and_then(|r| r.json::<Value>()) {
                max_busy = max_busy.max(health["busy_workers"].as_u64().unwrap_or(0));
            }
            job["status"] != "enqueued" && job["status"] != "processing"
        });
        assert_eq!(job["status"], "succeeded", "{job}");
        assert_eq!(job["attempt"], 1, "{job}");
        let attempts = job["attempts"].as_array().unwrap();
        assert_eq!(attempts.len(), 1, "ran once: {job}");
        assert_eq!(attempts[0]["outcome"], "succeeded");
    }
    assert!(max_busy <= 2, "at most --workers fits at once, saw {max_busy}");
    let metrics = client().get(server.url("/metrics")).send().unwrap().text().unwrap();
    assert!(metrics.contains("lgsf_attempts_total{outcome=\"succeeded\"} 20"), "{metrics}");
    assert!(metrics.contains("lgsf_jobs{status=\"succeeded\"} 20"), "{metrics}");
    assert!(metrics.contains("lgsf_fit_duration_seconds_count 20"), "{metrics}");
    let list: Value = client().get(server.url("/jobs?status=succeeded&limit=100")).send().unwrap().json().unwrap();
    assert_eq!(list["jobs"].as_array().unwrap().len(), 20);
}
