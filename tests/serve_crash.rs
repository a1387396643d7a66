//! Crash safety with the real binary: kill -9 during a fit and restart; SIGTERM drains; one
//! process per data directory.

mod common;

use common::*;
use std::time::Duration;

#[test]
fn kill_9_during_a_fit_then_restart_completes_the_job() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let mut server = TestServer::start(dir.path(), &["--workers", "1", "--progress-interval", "100ms"]);
    let id = submit_ok(&server, sphere_ply(1500, 50), &tiny(400, &["normals", "mesh"]))["id"].as_str().unwrap().to_owned();
    let running = wait_running(&server, &id);
    assert_eq!(running["attempt"], 1);
    server.kill9();

    let server = TestServer::start(dir.path(), &["--workers", "1"]);
    assert!(server.logs().contains("re-queued jobs left processing"), "{}", server.logs());
    let job = wait_status(&server, &id, "succeeded", Duration::from_secs(120));
    assert_eq!(job["attempt"], 2, "{job}");
    let outcomes: Vec<&str> = job["attempts"].as_array().unwrap().iter().map(|a| a["outcome"].as_str().unwrap()).collect();
    assert_eq!(outcomes, ["lost", "succeeded"], "finished exactly once");
    let normals = client().get(server.url(&format!("/jobs/{id}/results/normals.ply"))).send().unwrap();
    assert_eq!(normals.status(), 200);
    let path = dir.path().join("normals.ply");
    std::fs::write(&path, normals.bytes().unwrap()).unwrap();
    assert_eq!(lgsf_io::read_point_cloud(&path).unwrap().len(), 1500);
}

#[test]
fn jobs_of_a_dying_worker_fail_after_max_attempts_with_their_history() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let args = ["--workers", "1", "--max-attempts", "2"];
    let mut server = TestServer::start(dir.path(), &args);
    let id = submit_ok(&server, sphere_ply(1000, 51), &endless())["id"].as_str().unwrap().to_owned();
    wait_running(&server, &id);
    server.kill9();
    let mut server = TestServer::start(dir.path(), &args);
    let job = wait_running(&server, &id);
    assert_eq!(job["attempt"], 2);
    server.kill9();
    let server = TestServer::start(dir.path(), &args);
    let job = get_job(&server, &id);
    assert_eq!(job["status"], "failed", "{job}");
    assert!(job["error"].as_str().unwrap().contains("2 times"), "{job}");
    assert_eq!(job["attempts"].as_array().unwrap().len(), 2);
    assert!(job["attempts"].as_array().unwrap().iter().all(|a| a["outcome"] == "lost"));
}

#[test]
fn sigterm_stops_claiming_and_requeues_a_fit_that_outlives_the_timeout() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let args = ["--workers", "1", "--shutdown-timeout", "1s"];
    let mut server = TestServer::start(dir.path(), &args);
    let id = submit_ok(&server, sphere_ply(1000, 52), &endless())["id"].as_str().unwrap().to_owned();
    wait_running(&server, &id);
    let status = server.sigterm(Duration::from_secs(20));
    assert!(status.success(), "{status:?}\n{}", server.logs());
    assert!(server.logs().contains("job re-queued"), "{}", server.logs());

    let server = TestServer::start(dir.path(), &args);
    assert!(!server.logs().contains("re-queued jobs left processing"), "nothing was left processing");
    let job = wait_running(&server, &id);
    assert_eq!(job["attempt"], 1, "a graceful re-queue spends no attempt: {job}");
    client().post(server.url(&format!("/jobs/{id}/cancel"))).send().unwrap();
    wait_status(&server, &id, "canceled", Duration::from_secs(60));
}

#[test]
fn a_second_server_on_the_same_data_directory_is_refused() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let mut first = TestServer::start(dir.path(), &[]);
    let second = std::process::Command::new(env!("CARGO_BIN_EXE_lgsf"))
        .args(["serve", "--listen", "127.0.0.1:0", "--data-dir"])
        .arg(dir.path())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&second.stderr);
    assert!(!second.status.success(), "{stderr}");
    assert!(stderr.contains("in use by another lgsf serve (pid "), "{stderr}");
    assert_eq!(client().get(first.url("/health")).send().unwrap().status(), 200, "the owner is untouched");
    // The lock dies with its process, however it ends.
    first.kill9();
    let again = TestServer::start(dir.path(), &[]);
    assert_eq!(client().get(again.url("/health")).send().unwrap().status(), 200);
}
