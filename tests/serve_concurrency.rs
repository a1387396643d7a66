//! Many concurrent uploads against two workers: all succeed, none lost, none run twice; and
//! uploads arriving at once cannot overrun `--max-queued` between them.

mod common;

use common::*;
use serde_json::Value;
use std::collections::HashSet;
use std::time::Duration;

on_every_backend!(twenty_concurrent_uploads_with_two_workers, uploads_arriving_at_once_respect_the_queue_cap);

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

fn uploads_arriving_at_once_respect_the_queue_cap(backend: &Backend) {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    // no fit starts while they arrive: every accepted job stays queued
    let server = backend.start(dir.path(), &["--workers", "1", "--max-queued", "3"]);
    let blocker = submit_ok(&server, sphere_ply(1000, 1), &endless())["id"].as_str().unwrap().to_owned();
    wait_running(&server, &blocker);
    let cloud = sphere_ply(60_000, 2);
    let answers: Vec<(u16, bool)> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..12)
            .map(|_| {
                let (server, cloud) = (&server, cloud.clone());
                scope.spawn(move || {
                    let response = submit(server, cloud, "scan.ply", Some(&tiny(30, &["normals"])), &[]);
                    (response.status().as_u16(), response.headers().contains_key("retry-after"))
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let accepted = answers.iter().filter(|(s, _)| *s == 202).count();
    assert!((1..=3).contains(&accepted), "{accepted} accepted with --max-queued 3: {answers:?}");
    assert!(answers.iter().all(|&(s, retry)| s == 202 || (s == 503 && retry)), "{answers:?}");
    let queued: Value = client().get(server.url("/jobs?status=enqueued")).send().unwrap().json().unwrap();
    assert_eq!(queued["jobs"].as_array().unwrap().len(), accepted);
    client().post(server.url(&format!("/jobs/{blocker}/cancel"))).send().unwrap();
}
