//! The data directory runs out of space, then turns read-only: the real `lgsf serve` on a
//! small tmpfs of its own (read-only: a read-only bind mount over the directory). Uploads get 507 `insufficient_storage` (or, read-only, 503
//! `storage_read_only`), both with `Retry-After`, never a truncated file taken as a cloud or
//! a bare 500; nothing is left in `staging/`; fits that cannot write their results fail with
//! the reason; and once space returns (or the directory is writable again) jobs run as before.
//! Mounting needs root: elsewhere the test is skipped (as root under `LGSF_REQUIRE_BACKENDS`, a
//! mount that fails is a failure).

mod common;

use common::{client, serial, sphere_ply, submit, tiny, wait_for, wait_status, Spec, TestServer};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

const MINUTE: Duration = Duration::from_secs(60);

/// A tmpfs mounted for the test, unmounted when dropped.
struct Tmpfs(PathBuf);

impl Tmpfs {
    fn mount(at: &Path, size: &str) -> Option<Self> {
        std::fs::create_dir_all(at).unwrap();
        let mounted = Command::new("mount").args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"]).arg(at).status();
        if mounted.is_ok_and(|s| s.success()) {
            return Some(Self(at.to_owned()));
        }
        // as root (CI) a mount that fails is a failure; elsewhere the test cannot run
        let root = std::fs::read_to_string("/proc/self/status")
            .is_ok_and(|status| status.lines().any(|l| l.starts_with("Uid:") && l.split_whitespace().nth(1) == Some("0")));
        assert!(!root || std::env::var_os("LGSF_REQUIRE_BACKENDS").is_none(), "running as root but a tmpfs cannot be mounted at {}", at.display());
        eprintln!("SKIPPED the disk-full test: mounting a tmpfs needs root");
        None
    }

}

/// A directory made read-only while a server uses it: a read-only bind mount over itself.
/// New files fail with EROFS; files already open (the SQLite database) stay writable, as
/// when an operator or a failing disk turns the directory read-only under a live process.
struct ReadOnly(PathBuf);

impl ReadOnly {
    fn over(dir: &Path) -> Self {
        for args in [vec!["--bind"], vec!["-o", "remount,bind,ro"]] {
            let status = Command::new("mount").args(&args).arg(dir).arg(dir).status().unwrap();
            assert!(status.success(), "mount {args:?}");
        }
        Self(dir.to_owned())
    }
}

impl Drop for ReadOnly {
    fn drop(&mut self) {
        let unmounted = Command::new("umount").arg("-l").arg(&self.0).status();
        assert!(unmounted.is_ok_and(|s| s.success()) || std::thread::panicking(), "the read-only bind mount stays");
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg("-l").arg(&self.0).status();
    }
}

/// A 40,000-point XYZ cloud, about 1.1 MB.
fn big_cloud() -> Vec<u8> {
    let ply = String::from_utf8(sphere_ply(40_000, 9)).unwrap();
    ply.split("end_header\n").nth(1).unwrap().as_bytes().to_vec()
}

fn staging_is_empty(data: &Path) -> bool {
    std::fs::read_dir(data.join("staging")).map(|d| d.count() == 0).unwrap_or(true)
}

/// Checks a refusal for lack of storage: its status, code and Retry-After.
fn refused(response: reqwest::blocking::Response, status: u16, code: &str) {
    assert!(response.headers().get("retry-after").is_some(), "no Retry-After");
    let (got, body) = Spec::load().check_response("post", "/jobs", response);
    assert_eq!((got, body["code"].as_str()), (status, Some(code)), "{body}");
}

#[test]
fn a_full_then_read_only_data_directory_fails_clearly_and_recovers() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let Some(disk) = Tmpfs::mount(&dir.path().join("disk"), "6m") else { return };
    let data = disk.0.join("data");
    // a fit whose result the full database could not record is rescued and re-run quickly
    let server = TestServer::start(&data, &["--workers", "1", "--heartbeat-interval", "500ms", "--stale-after", "5s"]);
    let params = tiny(30, &["normals", "denoise", "mesh"]);

    // Fill it: every upload is accepted whole or refused with 507, never cut short.
    let (mut accepted, mut full) = (Vec::new(), false);
    for _ in 0..10 {
        let response = submit(&server, big_cloud(), "big.xyz", Some(&params), &[]);
        if response.status() == 202 {
            let job: Value = response.json().unwrap();
            assert_eq!(job["input"]["points"], 40_000, "an accepted upload is the whole cloud");
            accepted.push(job["id"].as_str().unwrap().to_owned());
        } else {
            refused(response, 507, "insufficient_storage");
            full = true;
            break;
        }
    }
    assert!(full, "6 MB never filled up");
    assert!(staging_is_empty(&data), "a refused upload left a file in staging/");
    // Fits that cannot store their results fail, saying why.
    for id in &accepted {
        let job = wait_for(&server, id, 2 * MINUTE, |j| matches!(j["status"].as_str(), Some("succeeded" | "failed")));
        if job["status"] == "failed" {
            // the fit's own failure, or, when the full database could not record it either,
            // the rescuer's after its attempts
            let error = job["error"].as_str().unwrap();
            assert!(error.contains("No space left on device") || error.contains("giving up"), "{job}");
        }
    }
    assert_eq!(client().get(server.url("/health")).send().unwrap().status(), 200, "the server answers while full");

    // Space returns: a new job runs.
    for id in &accepted {
        assert_eq!(client().delete(server.url(&format!("/jobs/{id}"))).send().unwrap().status(), 204);
    }
    let small = tiny(30, &["normals"]);
    let response = submit(&server, sphere_ply(2000, 4), "small.ply", Some(&small), &[]);
    assert_eq!(response.status(), 202, "after space returned: {}", response.text().unwrap());
    let id = response.json::<Value>().unwrap()["id"].as_str().unwrap().to_owned();
    wait_status(&server, &id, "succeeded", 2 * MINUTE);

    // Read-only: uploads are refused with 503 and nothing is kept; writable again, they run.
    let read_only = ReadOnly::over(&data);
    let response = submit(&server, sphere_ply(2000, 5), "small.ply", Some(&small), &[]);
    refused(response, 503, "storage_read_only");
    assert_eq!(client().get(server.url("/health")).send().unwrap().status(), 200, "the server answers while read-only");
    drop(read_only);
    assert!(staging_is_empty(&data), "a refused upload left a file in staging/");
    let response = submit(&server, sphere_ply(2000, 6), "small.ply", Some(&small), &[]);
    assert_eq!(response.status(), 202, "writable again: {}", response.text().unwrap());
    let id = response.json::<Value>().unwrap()["id"].as_str().unwrap().to_owned();
    wait_status(&server, &id, "succeeded", 2 * MINUTE);
    drop(server);
}
