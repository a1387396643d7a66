//! Several hosts on one PostgreSQL database and one S3 bucket: API and worker processes
//! with separate local directories, as on separate machines. Skipped (with a message)
//! where no PostgreSQL + S3 is configured; `.ci/run` requires them.

mod common;

use common::*;
use serde_json::Value;
use std::time::{Duration, Instant};

/// Worker flags: one fit at a time, quick heartbeats so a dead host is noticed in seconds.
const WORKER: [&str; 10] =
    ["--role", "worker", "--workers", "1", "--threads-per-job", "1", "--heartbeat-interval", "1s", "--stale-after", "4s"];

fn health(server: &TestServer) -> Value {
    client().get(server.url("/health")).send().unwrap().json().unwrap()
}

fn metrics(server: &TestServer) -> String {
    client().get(server.url("/metrics")).send().unwrap().text().unwrap()
}

/// The value of an unlabelled metric line `name value`.
fn metric(text: &str, name: &str) -> f64 {
    text.lines()
        .find_map(|line| line.strip_prefix(name).and_then(|rest| rest.strip_prefix(' ')))
        .unwrap_or_else(|| panic!("no {name} in\n{text}"))
        .parse()
        .unwrap()
}

#[test]
fn a_worker_host_killed_mid_fit_loses_no_job_and_finishes_none_twice() {
    let _serial = serial();
    let Some(backend) = Backend::shared("a_worker_host_killed_mid_fit_loses_no_job_and_finishes_none_twice") else { return };
    let dirs: Vec<_> = (0..3).map(|_| tempfile::tempdir().unwrap()).collect();
    let api = backend.start(dirs[0].path(), &["--role", "api", "--heartbeat-interval", "1s", "--stale-after", "4s"]);
    let mut doomed = backend.start(dirs[1].path(), &WORKER);
    let survivor = backend.start(dirs[2].path(), &WORKER);
    assert_eq!(health(&api)["workers"], 0, "the API host runs no fits");
    let not_here = client().get(doomed.url("/jobs")).send().unwrap();
    assert_eq!(not_here.status(), 404, "a worker host answers for no jobs");

    let ids: Vec<String> = (0..6)
        .map(|i| submit_ok(&api, sphere_ply(1500, 300 + i), &tiny(300, &["normals", "mesh"]))["id"].as_str().unwrap().to_owned())
        .collect();
    // Kill the first worker host while it runs a fit.
    let deadline = Instant::now() + Duration::from_secs(60);
    while health(&doomed)["busy_workers"] != 1 {
        assert!(Instant::now() < deadline, "the worker host never claimed:\n{}", doomed.logs());
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_millis(500));
    doomed.kill9();

    let jobs: Vec<Value> = ids.iter().map(|id| wait_status(&api, id, "succeeded", Duration::from_secs(240))).collect();
    let mut rescued = 0;
    for job in &jobs {
        let outcomes: Vec<&str> = job["attempts"].as_array().unwrap().iter().map(|a| a["outcome"].as_str().unwrap()).collect();
        assert_eq!(outcomes.iter().filter(|o| **o == "succeeded").count(), 1, "finished exactly once: {job}");
        assert!(outcomes.iter().all(|o| matches!(*o, "succeeded" | "lost")), "{job}");
        rescued += usize::from(outcomes == ["lost", "succeeded"]);
        let normals = client().get(api.url(&format!("/jobs/{}/results/normals.ply", job["id"].as_str().unwrap()))).send().unwrap();
        assert_eq!(normals.status(), 200, "results download through the API host");
        let path = dirs[0].path().join("normals.ply");
        std::fs::write(&path, normals.bytes().unwrap()).unwrap();
        assert_eq!(lgsf_io::read_point_cloud(&path).unwrap().len(), 1500);
    }
    assert_eq!(rescued, 1, "the dead host's job was finished by the other: {jobs:?}");
    let fits = metric(&metrics(&survivor), "lgsf_fit_duration_seconds_count");
    assert!((5.0..=6.0).contains(&fits), "the surviving host reports its own fits ({fits})");
    assert!(metrics(&api).contains("lgsf_jobs{status=\"succeeded\"} 6"), "jobs by status come from the shared store");
}

#[test]
fn upload_to_one_api_host_and_follow_and_cancel_from_another() {
    let _serial = serial();
    let Some(backend) = Backend::shared("upload_to_one_api_host_and_follow_and_cancel_from_another") else { return };
    let dirs: Vec<_> = (0..3).map(|_| tempfile::tempdir().unwrap()).collect();
    let first = backend.start(dirs[0].path(), &["--role", "api"]);
    let second = backend.start(dirs[1].path(), &["--role", "api"]);
    let _worker = backend.start(dirs[2].path(), &["--role", "worker", "--workers", "1", "--progress-interval", "100ms"]);

    let id = submit_ok(&first, sphere_ply(2000, 400), &tiny(150, &["normals"]))["id"].as_str().unwrap().to_owned();
    let mut events = SseStream::open(&second, &id, None);
    assert_eq!(events.status, 200);
    let all = events.rest();
    let names: Vec<&str> = all.iter().map(|e| e.event.as_str()).collect();
    assert_eq!(names[0], "snapshot", "{names:?}");
    assert_eq!(*names.last().unwrap(), "completed", "{names:?}");
    assert!(names.contains(&"progress"), "progress from the worker host reaches the other API host: {names:?}");
    assert!(all.windows(2).all(|w| w[0].id < w[1].id), "ids increase: {all:?}");
    assert_eq!(get_job(&first, &id)["status"], "succeeded");

    let running = submit_ok(&first, sphere_ply(1000, 401), &endless())["id"].as_str().unwrap().to_owned();
    wait_running(&second, &running);
    let canceled = client().post(second.url(&format!("/jobs/{running}/cancel"))).send().unwrap();
    assert_eq!(canceled.status(), 202, "the fit runs on another host: cancellation is requested");
    let job = wait_status(&first, &running, "canceled", Duration::from_secs(30));
    assert_eq!(job["attempts"][0]["outcome"], "canceled", "{job}");
}
