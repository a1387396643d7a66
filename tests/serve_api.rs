//! End-to-end tests of the HTTP API against the real `lgsf serve` binary and real fits
//! (tiny preset). Every response is also checked against `openapi.yaml`.

mod common;

use common::*;
use serde_json::Value;
use std::path::Path;
use std::time::{Duration, Instant};

const MINUTE: Duration = Duration::from_secs(60);

on_every_backend!(
    upload_poll_events_and_download_every_result,
    a_job_starts_from_another_jobs_field,
    the_operators_default_time_budget_ends_a_fit_without_its_own,
    invalid_uploads_are_rejected_before_queueing,
    scanner_formats_are_taken_by_content_and_broken_ones_are_422,
    outliers_are_marked_and_a_viewpoint_orients_through_the_api,
    full_queue_is_503_and_unfinished_results_are_409,
    idempotency_key_returns_the_same_job_or_422,
    cancel_queued_and_running_then_delete,
    list_is_newest_first_paginated_and_filtered,
    sse_resumes_with_last_event_id_and_serves_several_subscribers,
    health_answers_fast_while_all_workers_are_busy,
    webhook_receives_the_finished_job_and_results_expire,
);

fn upload_poll_events_and_download_every_result(backend: &Backend) {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let server = backend.start(dir.path(), &["--progress-interval", "100ms"]);
    let spec = Spec::load();
    let client = client();

    let params = tiny(60, &["normals", "denoise", "mesh"]);
    let form = reqwest::blocking::multipart::Form::new()
        .part("file", reqwest::blocking::multipart::Part::bytes(sphere_ply(2000, 1)).file_name("scan.ply"))
        .text("params", params.clone());
    let response = client.post(server.url("/jobs")).multipart(form).send().unwrap();
    let location = response.headers()["location"].to_str().unwrap().to_owned();
    let (status, job) = spec.check_response("post", "/jobs", response);
    assert_eq!(status, 202);
    let id = job["id"].as_str().unwrap().to_owned();
    assert_eq!(location, format!("/jobs/{id}"));
    assert_eq!(job["status"], "enqueued");
    assert_eq!(job["input"]["points"], 2000);
    assert_eq!(job["params"], serde_json::from_str::<Value>(&params).unwrap());

    // Follow the events from the start; the stream ends after the final event.
    let mut events = SseStream::open(&server, &id, None);
    assert_eq!(events.status, 200);
    spec.check("get", "/jobs/{id}/events", 200, &events.content_type, None);
    let all = events.rest();
    let names: Vec<&str> = all.iter().map(|e| e.event.as_str()).collect();
    assert!(matches!(names[0], "snapshot" | "completed"), "{names:?}");
    assert_eq!(*names.last().unwrap(), "completed", "{names:?}");
    assert!(all.windows(2).all(|w| w[0].id < w[1].id), "ids increase: {all:?}");
    if names[0] == "snapshot" {
        assert!(names.contains(&"progress"), "{names:?}");
        if all[0].data["status"] == "enqueued" {
            let status = all.iter().find(|e| e.event == "status").expect("a status event on the claim");
            assert_eq!(status.data["status"], "processing");
        }
        let progress = all.iter().find(|e| e.event == "progress").unwrap();
        assert!(progress.data["stage"].is_string() && progress.data["total_steps"].as_u64() > Some(0), "{progress:?}");
    }

    let (status, job) = spec.check_response("get", "/jobs/{id}", client.get(server.url(&location)).send().unwrap());
    assert_eq!(status, 200);
    assert_eq!(job["status"], "succeeded", "{job}");
    assert_eq!(job["attempt"], 1);
    assert_eq!(job["attempts"].as_array().unwrap().len(), 1);
    assert!(job["finished_at"].is_string() && job["started_at"].is_string());

    let fetch = |key: &str| {
        let url = job["results"][key].as_str().unwrap_or_else(|| panic!("no {key} in {job}"));
        let response = client.get(server.url(url)).send().unwrap();
        assert_eq!(response.status(), 200);
        let content_type = response.headers()["content-type"].to_str().unwrap().to_owned();
        spec.check("get", "/jobs/{id}/results/{name}", 200, &content_type, None);
        let path = dir.path().join(format!("download-{}", url.rsplit('/').next().unwrap()));
        std::fs::write(&path, response.bytes().unwrap()).unwrap();
        path
    };
    let normals = lgsf_io::read_point_cloud(&fetch("normals")).unwrap();
    assert_eq!(normals.len(), 2000);
    let n = normals.normals.as_ref().expect("normals.ply has normals");
    assert!(n.iter().all(|v| ((v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt() - 1.0).abs() < 1e-3));
    let denoised = lgsf_io::read_point_cloud(&fetch("denoised")).unwrap();
    assert_eq!(denoised.len(), 2000);
    let mesh = lgsf_io::read_mesh_ply(&fetch("mesh")).unwrap();
    assert!(!mesh.faces.is_empty());
    let preview_path = fetch("preview");
    let header = String::from_utf8_lossy(&std::fs::read(&preview_path).unwrap()[..300]).into_owned();
    let offset: Vec<f64> = header
        .lines()
        .find_map(|l| l.strip_prefix("comment offset "))
        .expect("preview.ply records its offset")
        .split(' ')
        .map(|v| v.parse().unwrap())
        .collect();
    let preview = lgsf_io::read_point_cloud(&preview_path).unwrap();
    let layer = preview.extra.iter().find(|p| p.name == "layer").expect("preview.ply has a layer property");
    let lgsf_io::PropertyValues::U8(layer) = &layer.values else { panic!("layer is uchar") };
    assert_eq!((layer.iter().filter(|&&l| l == 0).count(), layer.iter().filter(|&&l| l == 1).count()), (2000, 2000));
    let moved = preview.positions[..2000].iter().zip(&normals.positions).all(|(p, q)| (0..3).all(|a| (p[a] + offset[a] - q[a]).abs() < 1e-5));
    assert!(moved, "the input layer is the input cloud, moved by minus the offset {offset:?}");
    assert!(preview.normals.as_ref().unwrap()[..2000] == n[..], "with its normals");
    let summary: Value = serde_json::from_slice(&std::fs::read(fetch("summary")).unwrap()).unwrap();
    assert_eq!(summary["input_points"], 2000);
    assert_eq!((summary["steps_run"].as_u64(), summary["stop_reason"].as_str()), (Some(60), Some("max_iter")));
    let field = lgsf_fit::read_field(&fetch("field")).unwrap();
    assert_eq!(field.provenance["source"], format!("job {id}"));

    let (status, body) =
        spec.check_response("get", "/jobs/{id}/results/{name}", client.get(server.url(&format!("/jobs/{id}/results/mesh.obj"))).send().unwrap());
    assert_eq!((status, body["code"].as_str()), (404, Some("result_not_found")));

    let (status, _) = spec.check_response("get", "/health", client.get(server.url("/health")).send().unwrap());
    assert_eq!(status, 200);
    let (status, text) = spec.check_response("get", "/metrics", client.get(server.url("/metrics")).send().unwrap());
    assert_eq!(status, 200);
    let text = text.as_str().unwrap();
    assert!(text.contains("lgsf_jobs{status=\"succeeded\"} 1"), "{text}");
    assert!(text.contains("lgsf_fit_duration_seconds_count 1"), "{text}");
    assert!(text.contains("lgsf_queue_wait_seconds_bucket"), "{text}");
    let served = client.get(server.url("/openapi.yaml")).send().unwrap().text().unwrap();
    assert_eq!(served, std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../openapi.yaml")).unwrap());
    let (status, body) = spec.check_response("get", "/jobs/{id}", client.get(server.url("/jobs/nope")).send().unwrap());
    assert_eq!((status, body["code"].as_str()), (404, Some("job_not_found")));
}

fn a_job_starts_from_another_jobs_field(backend: &Backend) {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let server = backend.start(dir.path(), &[]);
    let spec = Spec::load();
    let first = submit_ok(&server, sphere_ply(2000, 1), &tiny(60, &["normals"]));
    let first_id = first["id"].as_str().unwrap().to_owned();
    wait_status(&server, &first_id, "succeeded", Duration::from_secs(120));
    let warm_params = |source: &str| {
        let mut params: Value = serde_json::from_str(&tiny(20, &["normals"])).unwrap();
        params["init_from"] = source.into();
        params.to_string()
    };
    // a second capture starts from the first job's field, copied when the job is accepted
    let second = submit_ok(&server, sphere_ply(2000, 2), &warm_params(&first_id));
    let second_id = second["id"].as_str().unwrap().to_owned();
    assert_eq!(second["params"]["init_from"], first_id.as_str());
    let field = client().get(server.url(&format!("/jobs/{first_id}/results/field.safetensors"))).send().unwrap().bytes().unwrap();
    assert_eq!(backend.stored(dir.path(), &format!("jobs/{second_id}/init.safetensors")), field);
    assert_eq!(backend.stored(dir.path(), &format!("jobs/{first_id}/results/1/field.safetensors")), field);
    let done = wait_status(&server, &second_id, "succeeded", Duration::from_secs(120));
    assert!(done["results"]["field"].is_string(), "{done}");

    // what cannot be started from is a clear 422, and nothing is queued
    let refused = |params: String, code: &str, words: &str| {
        let response = submit(&server, sphere_ply(500, 3), "scan.ply", Some(&params), &[]);
        let (status, body) = spec.check_response("post", "/jobs", response);
        assert_eq!((status, body["code"].as_str()), (422, Some(code)), "{body}");
        assert!(body["detail"].as_str().unwrap().contains(words), "{body}");
    };
    refused(warm_params("0190a6a4-0000-7000-8000-000000000000"), "init_from_unavailable", "there is no job");
    let canceled = submit_ok(&server, sphere_ply(500, 4), &endless());
    let canceled_id = canceled["id"].as_str().unwrap().to_owned();
    wait_running(&server, &canceled_id);
    client().post(server.url(&format!("/jobs/{canceled_id}/cancel"))).send().unwrap();
    wait_status(&server, &canceled_id, "canceled", Duration::from_secs(60));
    refused(warm_params(&canceled_id), "init_from_unavailable", "has not succeeded (it is canceled)");
    let mut other_shape: Value = serde_json::from_str(&warm_params(&first_id)).unwrap();
    other_shape["hidden_width"] = 32.into();
    refused(other_shape.to_string(), "init_from_unavailable", "configuration asks for 4x32");
    refused(r#"{"preset": "tiny", "init_from": 7}"#.to_owned(), "invalid_params", "init_from must be a job id");
    // a capture somewhere else than the field's cloud is refused at the door
    let far: String = (0..500).map(|i| { let a = i as f64 * 0.7; format!("{} {} {}\n", 100.0 + a.cos(), 100.0 + a.sin(), (i % 7) as f64 * 0.1) }).collect();
    let response = submit(&server, far.into_bytes(), "far.xyz", Some(&warm_params(&first_id)), &[]);
    let (status, body) = spec.check_response("post", "/jobs", response);
    assert_eq!((status, body["code"].as_str()), (422, Some("init_from_unavailable")), "{body}");
    assert!(body["detail"].as_str().unwrap().contains("does not lie where"), "{body}");
    let listed: Value = client().get(server.url("/jobs")).send().unwrap().json().unwrap();
    assert_eq!(listed["jobs"].as_array().unwrap().len(), 3, "{listed}");
}

fn the_operators_default_time_budget_ends_a_fit_without_its_own(backend: &Backend) {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let server = backend.start(dir.path(), &["--default-time-budget", "1s"]);
    let job = submit_ok(&server, sphere_ply(2000, 5), &endless());
    let id = job["id"].as_str().unwrap().to_owned();
    wait_status(&server, &id, "succeeded", Duration::from_secs(60));
    let summary: Value = client().get(server.url(&format!("/jobs/{id}/results/summary.json"))).send().unwrap().json().unwrap();
    assert_eq!((summary["stop_reason"].as_str(), summary["config"]["time_budget_s"].as_f64()), (Some("time_budget"), Some(1.0)));
    assert!(summary["steps_run"].as_u64().unwrap() < 10_000_000, "{summary}");
}

fn invalid_uploads_are_rejected_before_queueing(backend: &Backend) {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let server = backend.start(dir.path(), &["--max-upload-bytes", "100000", "--max-points", "1500"]);
    let spec = Spec::load();
    let check = |response: reqwest::blocking::Response, status: u16, code: &str| -> Value {
        let (got, body) = spec.check_response("post", "/jobs", response);
        assert_eq!((got, body["code"].as_str()), (status, Some(code)), "{body}");
        body
    };

    // Over --max-upload-bytes: 413, and the partial file is gone.
    check(submit(&server, sphere_ply(4000, 2), "big.ply", None, &[]), 413, "upload_too_large");
    assert_eq!(std::fs::read_dir(dir.path().join("staging")).unwrap().count(), 0, "partial upload removed");
    // Unknown format: 415.
    check(submit(&server, vec![0u8, 159, 146, 150, 1, 2, 3], "scan.bin", None, &[]), 415, "unsupported_format");
    // Unreadable: 422 with the parser's message (file name and line).
    let mut bad = String::from_utf8(sphere_ply(100, 3)).unwrap();
    bad = bad.replacen("\n0", "\nnot-a-number", 1).replacen("\n-0", "\nnot-a-number", 1);
    let body = check(submit(&server, bad.into_bytes(), "bad.ply", None, &[]), 422, "malformed_cloud");
    assert!(body["detail"].as_str().unwrap().starts_with("bad.ply: line"), "{body}");
    // Degenerate (collinear, and too few points): 422.
    let line: String = (0..100).map(|i| format!("{i} {} {}\n", 2 * i, 3 * i)).collect();
    check(submit(&server, line.into_bytes(), "line.xyz", None, &[]), 422, "degenerate_cloud");
    check(submit(&server, sphere_ply(10, 4), "few.ply", None, &[]), 422, "degenerate_cloud");
    // Over --max-points: 422.
    let body = check(submit(&server, sphere_ply(2000, 5), "many.ply", None, &[]), 422, "too_many_points");
    assert!(body["detail"].as_str().unwrap().contains("1500"), "{body}");
    // Bad params: 422.
    check(submit(&server, sphere_ply(500, 6), "scan.ply", Some(r#"{"max_iters": 5}"#), &[]), 422, "invalid_params");
    check(submit(&server, sphere_ply(500, 6), "scan.ply", Some("{not json"), &[]), 422, "invalid_params");
    // Shape errors: 400.
    let form = reqwest::blocking::multipart::Form::new().text("params", "{}");
    check(client().post(server.url("/jobs")).multipart(form).send().unwrap(), 400, "missing_file");
    check(client().post(server.url("/jobs")).body("x").send().unwrap(), 415, "multipart_required");

    // None of them became a job.
    let list: Value = client().get(server.url("/jobs")).send().unwrap().json().unwrap();
    assert_eq!(list["jobs"].as_array().unwrap().len(), 0, "{list}");
    // Problems everywhere, unknown routes included.
    let response = client().get(server.url("/nope")).send().unwrap();
    assert_eq!(response.status(), 404);
    assert_eq!(response.headers()["content-type"], "application/problem+json");
}

fn scanner_formats_are_taken_by_content_and_broken_ones_are_422(backend: &Backend) {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let server = backend.start(dir.path(), &[]);
    let spec = Spec::load();
    let fixture = |name: &str| std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("../lgsf-io/tests/data/formats").join(name)).unwrap();
    // A LAZ capture under a name that says nothing: recognized by its content.
    let laz = fixture("georef.laz");
    let response = submit(&server, laz.clone(), "capture-0001", Some(&tiny(20, &["normals"])), &[]);
    let (status, job) = spec.check_response("post", "/jobs", response);
    assert_eq!(status, 202, "{job}");
    let id = job["id"].as_str().unwrap();
    wait_status(&server, id, "succeeded", Duration::from_secs(60));
    let bytes = client().get(server.url(&format!("/jobs/{id}/results/normals.ply"))).send().unwrap().bytes().unwrap();
    let normals = lgsf_io::parse_point_cloud(&bytes, lgsf_io::Format::Ply, "normals.ply").unwrap();
    let input = lgsf_io::parse_point_cloud(&laz, lgsf_io::Format::Las, "georef.laz").unwrap();
    assert!(normals.positions == input.positions, "georeferenced coordinates come back bit for bit");
    assert!(normals.extra.iter().any(|p| p.name == "gps_time"), "the scanner's attributes are carried");
    // Truncated or corrupt scanner files: 422 naming the place.
    let las = fixture("georef.las");
    let e57 = fixture("two_scans.e57");
    let mut pcd = fixture("open3d_compressed.pcd");
    let at = pcd.windows(23).position(|w| w == b"DATA binary_compressed\n").unwrap() + 27;
    pcd[at..at + 4].copy_from_slice(&u32::MAX.to_le_bytes());
    for (name, body, expected) in [
        ("cut.las", las[..las.len() - 100].to_vec(), "cut.las: point record 297: truncated"),
        ("cut.e57", e57[..5000].to_vec(), "cut.e57: byte 5000: truncated"),
        ("bad.pcd", pcd, "bad.pcd: byte"),
    ] {
        let (status, body) = spec.check_response("post", "/jobs", submit(&server, body, name, None, &[]));
        assert_eq!((status, body["code"].as_str()), (422, Some("malformed_cloud")), "{body}");
        assert!(body["detail"].as_str().unwrap().starts_with(expected), "{body}");
    }
    assert_eq!(std::fs::read_dir(dir.path().join("staging")).unwrap().count(), 0, "rejected uploads removed");
}

fn outliers_are_marked_and_a_viewpoint_orients_through_the_api(backend: &Backend) {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let server = backend.start(dir.path(), &[]);
    let ply = String::from_utf8(sphere_ply(1500, 11)).unwrap();
    let mut xyz: String = ply.split("end_header\n").nth(1).unwrap().to_owned();
    for i in 0..5 {
        xyz.push_str(&format!("{} 40 0\n", 40 + 10 * i));
    }
    let params = serde_json::json!({"preset": "tiny", "max_iter": 20, "tasks": ["normals"], "viewpoint": [0.0, 0.0, 10.0]}).to_string();
    let job = submit_ok_named(&server, xyz.into_bytes(), "capture.xyz", &params);
    let id = job["id"].as_str().unwrap();
    wait_status(&server, id, "succeeded", Duration::from_secs(60));
    let summary: Value = client().get(server.url(&format!("/jobs/{id}/results/summary.json"))).send().unwrap().json().unwrap();
    assert_eq!(summary["orientation_source"], "viewpoint", "{summary}");
    assert!(summary["outlier_points"].as_u64().unwrap() >= 5, "{summary}");
    let bytes = client().get(server.url(&format!("/jobs/{id}/results/normals.ply"))).send().unwrap().bytes().unwrap();
    let normals = lgsf_io::parse_point_cloud(&bytes, lgsf_io::Format::Ply, "normals.ply").unwrap();
    let outlier = normals.extra.iter().find(|p| p.name == "outlier").expect("the outlier marks");
    assert!((1500..1505).all(|i| outlier.values.get_f64(i) == Some(1.0)), "the flying points are marked");
    for (p, n) in normals.positions.iter().zip(normals.normals.as_ref().unwrap()) {
        let toward = (0.0 - p[0]) * f64::from(n[0]) + (0.0 - p[1]) * f64::from(n[1]) + (10.0 - p[2]) * f64::from(n[2]);
        assert!(toward >= 0.0, "a normal at {p:?} faces away from the sensor");
    }
}

fn full_queue_is_503_and_unfinished_results_are_409(backend: &Backend) {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let server = backend.start(dir.path(), &["--workers", "1", "--max-queued", "1"]);
    let spec = Spec::load();
    let running = submit_ok(&server, sphere_ply(1000, 7), &endless());
    let running_id = running["id"].as_str().unwrap();
    wait_running(&server, running_id);
    let queued = submit_ok(&server, sphere_ply(1000, 8), &endless());
    let queued_id = queued["id"].as_str().unwrap();

    let response = submit(&server, sphere_ply(1000, 9), "scan.ply", Some(&endless()), &[]);
    assert_eq!(response.headers()["retry-after"], "30");
    let (status, body) = spec.check_response("post", "/jobs", response);
    assert_eq!((status, body["code"].as_str()), (503, Some("queue_full")));

    for id in [running_id, queued_id] {
        let url = server.url(&format!("/jobs/{id}/results/normals.ply"));
        let (status, body) = spec.check_response("get", "/jobs/{id}/results/{name}", client().get(url).send().unwrap());
        assert_eq!((status, body["code"].as_str()), (409, Some("job_not_finished")));
    }
    for id in [queued_id, running_id] {
        client().post(server.url(&format!("/jobs/{id}/cancel"))).send().unwrap();
        wait_status(&server, id, "canceled", MINUTE);
    }
}

fn idempotency_key_returns_the_same_job_or_422(backend: &Backend) {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let server = backend.start(dir.path(), &["--workers", "1"]);
    let spec = Spec::load();
    let file = sphere_ply(1000, 10);
    let params = tiny(20, &["normals"]);
    let key = [("Idempotency-Key", "abc-123")];
    let first = submit(&server, file.clone(), "scan.ply", Some(&params), &key);
    let (status, first) = spec.check_response("post", "/jobs", first);
    assert_eq!(status, 202);
    let again = submit(&server, file.clone(), "scan.ply", Some(&params), &key);
    let (status, again) = spec.check_response("post", "/jobs", again);
    assert_eq!(status, 202);
    assert_eq!(first["id"], again["id"], "same key + same body = same job");

    let other_params = tiny(21, &["normals"]);
    let other = submit(&server, file.clone(), "scan.ply", Some(&other_params), &key);
    let (status, body) = spec.check_response("post", "/jobs", other);
    assert_eq!((status, body["code"].as_str()), (422, Some("idempotency_key_reused")));
    let other_file = submit(&server, sphere_ply(1000, 11), "scan.ply", Some(&params), &key);
    assert_eq!(other_file.status(), 422);

    let fresh = submit(&server, file.clone(), "scan.ply", Some(&params), &[("Idempotency-Key", "other")]);
    let (status, fresh) = spec.check_response("post", "/jobs", fresh);
    assert_eq!(status, 202);
    assert_ne!(fresh["id"], first["id"]);
    let plain = submit_ok(&server, file, &params);
    assert_ne!(plain["id"], first["id"], "no key, new job");

    let list: Value = client().get(server.url("/jobs")).send().unwrap().json().unwrap();
    assert_eq!(list["jobs"].as_array().unwrap().len(), 3, "{list}");
    for job in list["jobs"].as_array().unwrap() {
        wait_status(&server, job["id"].as_str().unwrap(), "succeeded", MINUTE);
    }
}

fn cancel_queued_and_running_then_delete(backend: &Backend) {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let server = backend.start(dir.path(), &["--workers", "1"]);
    let spec = Spec::load();
    let client = client();
    let running = submit_ok(&server, sphere_ply(1000, 12), &endless())["id"].as_str().unwrap().to_owned();
    wait_running(&server, &running);
    let queued = submit_ok(&server, sphere_ply(1000, 13), &endless())["id"].as_str().unwrap().to_owned();

    // Deleting a live job is refused.
    let (status, body) = spec.check_response("delete", "/jobs/{id}", client.delete(server.url(&format!("/jobs/{running}"))).send().unwrap());
    assert_eq!((status, body["code"].as_str()), (409, Some("job_not_finished")));

    // Queued: canceled at once.
    let (status, job) = spec.check_response("post", "/jobs/{id}/cancel", client.post(server.url(&format!("/jobs/{queued}/cancel"))).send().unwrap());
    assert_eq!((status, job["status"].as_str()), (200, Some("canceled")));

    // Running: asked to stop, stops at its next step.
    let asked = Instant::now();
    let (status, job) = spec.check_response("post", "/jobs/{id}/cancel", client.post(server.url(&format!("/jobs/{running}/cancel"))).send().unwrap());
    assert_eq!((status, job["cancel_requested"].as_bool()), (202, Some(true)));
    let job = wait_status(&server, &running, "canceled", MINUTE);
    assert!(asked.elapsed() < Duration::from_secs(5), "cancel took {:?}", asked.elapsed());
    assert_eq!(job["attempts"][0]["outcome"], "canceled");
    let url = server.url(&format!("/jobs/{running}/results/normals.ply"));
    let (status, body) = spec.check_response("get", "/jobs/{id}/results/{name}", client.get(url).send().unwrap());
    assert_eq!((status, body["code"].as_str()), (409, Some("job_not_succeeded")));

    // Canceling again is fine; deleting removes the row and the files.
    let again = client.post(server.url(&format!("/jobs/{running}/cancel"))).send().unwrap();
    assert_eq!(again.status(), 200);
    for id in [&running, &queued] {
        let response = client.delete(server.url(&format!("/jobs/{id}"))).send().unwrap();
        let (status, _) = spec.check_response("delete", "/jobs/{id}", response);
        assert_eq!(status, 204);
        assert!(!backend.has_files(dir.path(), &format!("jobs/{id}")), "artifacts removed");
        let (status, _) = spec.check_response("get", "/jobs/{id}", client.get(server.url(&format!("/jobs/{id}"))).send().unwrap());
        assert_eq!(status, 404);
    }
    let (status, _) = spec.check_response("delete", "/jobs/{id}", client.delete(server.url("/jobs/unknown")).send().unwrap());
    assert_eq!(status, 404);
}

fn list_is_newest_first_paginated_and_filtered(backend: &Backend) {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let server = backend.start(dir.path(), &["--workers", "1"]);
    let spec = Spec::load();
    let running = submit_ok(&server, sphere_ply(1000, 14), &endless())["id"].as_str().unwrap().to_owned();
    wait_running(&server, &running);
    let mut ids = vec![running.clone()];
    for seed in 0..4 {
        ids.push(submit_ok(&server, sphere_ply(500, 20 + seed), &endless())["id"].as_str().unwrap().to_owned());
    }
    let mut seen = Vec::new();
    let mut from: Option<String> = None;
    for _page in 0..10 {
        let mut url = server.url("/jobs?limit=2");
        if let Some(from) = &from {
            url.push_str(&format!("&from={from}"));
        }
        let (status, page) = spec.check_response("get", "/jobs", client().get(url).send().unwrap());
        assert_eq!(status, 200);
        let jobs = page["jobs"].as_array().unwrap();
        assert!(jobs.len() <= 2);
        seen.extend(jobs.iter().map(|j| j["id"].as_str().unwrap().to_owned()));
        match page["next"].as_str() {
            Some(next) => from = Some(next.to_owned()),
            None => break,
        }
    }
    let newest_first: Vec<String> = ids.iter().rev().cloned().collect();
    assert_eq!(seen, newest_first);

    let (_, enqueued) = spec.check_response("get", "/jobs", client().get(server.url("/jobs?status=enqueued")).send().unwrap());
    assert_eq!(enqueued["jobs"].as_array().unwrap().len(), 4);
    let (_, processing) = spec.check_response("get", "/jobs", client().get(server.url("/jobs?status=processing")).send().unwrap());
    assert_eq!(processing["jobs"][0]["id"], running.as_str());
    let (status, body) = spec.check_response("get", "/jobs", client().get(server.url("/jobs?status=sleeping")).send().unwrap());
    assert_eq!((status, body["code"].as_str()), (400, Some("invalid_query")));
    let (status, _) = spec.check_response("get", "/jobs", client().get(server.url("/jobs?limit=0")).send().unwrap());
    assert_eq!(status, 400);
    for id in ids.iter().rev() {
        client().post(server.url(&format!("/jobs/{id}/cancel"))).send().unwrap();
    }
    wait_status(&server, &running, "canceled", MINUTE);
}

fn sse_resumes_with_last_event_id_and_serves_several_subscribers(backend: &Backend) {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let server = backend.start(dir.path(), &["--workers", "1", "--progress-interval", "100ms"]);
    let id = submit_ok(&server, sphere_ply(1000, 30), &endless())["id"].as_str().unwrap().to_owned();
    wait_running(&server, &id);

    let mut first = SseStream::open(&server, &id, None);
    let snapshot = first.next_event().unwrap();
    assert_eq!(snapshot.event, "snapshot");
    assert_eq!(snapshot.data["status"], "processing");
    let mut last = snapshot.id;
    for _ in 0..3 {
        let event = first.next_event().unwrap();
        assert_eq!(event.event, "progress");
        assert!(event.id > last);
        last = event.id;
    }
    drop(first);

    // A second, concurrent subscriber.
    let mut other = SseStream::open(&server, &id, None);
    assert_eq!(other.next_event().unwrap().event, "snapshot");

    // Resume: nothing at or before `last` again; the job moved on, so a fresh snapshot comes first.
    let mut resumed = SseStream::open(&server, &id, Some(last));
    let event = resumed.next_event().unwrap();
    assert!(event.id > last, "{event:?} after {last}");
    let next = resumed.next_event().unwrap();
    assert!(next.id > event.id);

    client().post(server.url(&format!("/jobs/{id}/cancel"))).send().unwrap();
    let tail = resumed.rest();
    assert_eq!(tail.last().unwrap().event, "canceled", "{tail:?}");
    let final_id = tail.last().unwrap().id;
    let other_tail = other.rest();
    assert_eq!(other_tail.last().unwrap().event, "canceled");
    assert_eq!(other_tail.last().unwrap().id, final_id);

    // After the final event: a late subscriber gets it at once; a caught-up one gets 204.
    let mut late = SseStream::open(&server, &id, None);
    let events = late.rest();
    assert_eq!(events.len(), 1);
    assert_eq!(events[0].event, "canceled");
    let done = SseStream::open(&server, &id, Some(final_id));
    assert_eq!(done.status, 204);
    Spec::load().check("get", "/jobs/{id}/events", 204, "", None);
}

fn health_answers_fast_while_all_workers_are_busy(backend: &Backend) {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let server = backend.start(dir.path(), &["--workers", "2", "--threads-per-job", "1"]);
    let ids: Vec<String> =
        (0..2).map(|s| submit_ok(&server, sphere_ply(2000, 40 + s), &endless())["id"].as_str().unwrap().to_owned()).collect();
    for id in &ids {
        wait_running(&server, id);
    }
    let mut worst = Duration::ZERO;
    for _ in 0..20 {
        let started = Instant::now();
        let health: Value = client().get(server.url("/health")).send().unwrap().json().unwrap();
        worst = worst.max(started.elapsed());
        assert_eq!(health["busy_workers"], 2, "{health}");
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(worst < Duration::from_secs(1), "slowest /health took {worst:?}");
    let metrics = client().get(server.url("/metrics")).send().unwrap().text().unwrap();
    assert!(metrics.contains("lgsf_jobs{status=\"processing\"} 2"), "{metrics}");
    assert!(metrics.contains("lgsf_workers_busy 2"), "{metrics}");
    for id in &ids {
        client().post(server.url(&format!("/jobs/{id}/cancel"))).send().unwrap();
    }
    for id in &ids {
        wait_status(&server, id, "canceled", MINUTE);
    }
}

#[test]
fn tokens_public_bind_and_config_precedence() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let server = TestServer::start_with(dir.path(), &[], &[("LGSF_API_TOKENS", "alpha,beta")]);
    let spec = Spec::load();
    let (status, body) = spec.check_response("get", "/jobs", client().get(server.url("/jobs")).send().unwrap());
    assert_eq!((status, body["code"].as_str()), (401, Some("unauthorized")));
    // Every route of the contract: without a token, with wrong ones (another, a prefix, a
    // longer one, another scheme) and with a right one; only /health, /openapi.yaml and the
    // dashboard's page and assets (no job data in them) are open.
    let operations = spec.operations();
    assert!(operations.len() >= 9, "{operations:?}");
    for (method, template) in &operations {
        let path = template
            .replace("{id}", "01a28723-aea3-7696-80b5-35f873d3b186")
            .replace("{name}", "normals.ply")
            .replace("{version}", "0")
            .replace("{file}", "main.js");
        let request = |token: Option<&str>| {
            let mut request = client().request(method.to_uppercase().parse().unwrap(), server.url(&path));
            if let Some(token) = token {
                request = request.header("authorization", token);
            }
            request.send().unwrap().status().as_u16()
        };
        let open = spec.is_public(method, template);
        assert_eq!(
            open,
            matches!(template.as_str(), "/health" | "/openapi.yaml" | "/" | "/ui/jobs/{id}" | "/ui/{version}/{file}"),
            "{method} {template}: only health, the contract and the dashboard's job-free page and assets are public"
        );
        for wrong in [None, Some("Bearer gamma"), Some("Bearer alph"), Some("Bearer alphaa"), Some("Basic alpha"), Some("Bearer ")] {
            let status = request(wrong);
            assert_eq!(status == 401, !open, "{method} {template} with {wrong:?}: {status}");
        }
        let status = request(Some("Bearer beta"));
        assert_ne!(status, 401, "{method} {template} with a right token");
    }
    drop(server);

    // No tokens, public address: refused unless --insecure-public.
    let refused = std::process::Command::new(env!("CARGO_BIN_EXE_lgsf"))
        .args(["serve", "--listen", "0.0.0.0:0", "--data-dir"])
        .arg(dir.path())
        .env_remove("LGSF_API_TOKENS")
        .output()
        .unwrap();
    assert!(!refused.status.success());
    assert!(String::from_utf8_lossy(&refused.stderr).contains("non-loopback"), "{refused:?}");

    // flags > environment > file > defaults.
    let file = dir.path().join("lgsf.toml");
    std::fs::write(&file, "workers = 3\nmax_points = 1234\n").unwrap();
    let file_arg = file.to_str().unwrap();
    let workers = |args: &[&str], env: &[(&str, &str)]| -> Value {
        let server = TestServer::start_with(dir.path(), args, env);
        client().get(server.url("/health")).send().unwrap().json::<Value>().unwrap()["workers"].clone()
    };
    assert_eq!(workers(&["--config", file_arg], &[]), 3);
    assert_eq!(workers(&["--config", file_arg], &[("LGSF_WORKERS", "2")]), 2);
    assert_eq!(workers(&["--config", file_arg, "--workers", "1"], &[("LGSF_WORKERS", "2")]), 1);
    assert_eq!(workers(&[], &[("LGSF_CONFIG", file_arg)]), 3);
}

fn webhook_receives_the_finished_job_and_results_expire(backend: &Backend) {
    let _serial = serial();
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let hook = format!("http://{}/done", listener.local_addr().unwrap());
    let dir = tempfile::tempdir().unwrap();
    let server = backend.start(
        dir.path(),
        &["--keep-results", "2s", "--heartbeat-interval", "200ms", "--stale-after", "10s"],
    );
    let form = reqwest::blocking::multipart::Form::new()
        .part("file", reqwest::blocking::multipart::Part::bytes(sphere_ply(1000, 60)).file_name("scan.ply"))
        .text("params", tiny(20, &["normals"]))
        .text("webhook", hook);
    let job: Value = client().post(server.url("/jobs")).multipart(form).send().unwrap().json().unwrap();
    let id = job["id"].as_str().unwrap().to_owned();

    // The webhook POSTs the terminal job as JSON.
    listener.set_nonblocking(false).unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        use std::io::{Read, Write};
        let (mut socket, _) = listener.accept().unwrap();
        socket.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
        let mut request = Vec::new();
        let mut buf = [0u8; 8192];
        while let Ok(n) = socket.read(&mut buf) {
            if n == 0 {
                break;
            }
            request.extend_from_slice(&buf[..n]);
            let text = String::from_utf8_lossy(&request);
            if let Some((head, body)) = text.split_once("\r\n\r\n") {
                let length = head
                    .lines()
                    .find_map(|l| l.to_ascii_lowercase().strip_prefix("content-length:").map(|v| v.trim().parse::<usize>().unwrap()))
                    .unwrap_or(0);
                if body.len() >= length {
                    let _ = socket.write_all(b"HTTP/1.1 204 No Content\r\nconnection: close\r\n\r\n");
                    let _ = tx.send((head.to_owned(), body.to_owned()));
                    return;
                }
            }
        }
    });
    let (head, body) = rx.recv_timeout(MINUTE).expect("webhook delivered");
    assert!(head.starts_with("POST /done"), "{head}");
    let delivered: Value = serde_json::from_str(&body).unwrap();
    assert_eq!((delivered["id"].as_str(), delivered["status"].as_str()), (Some(id.as_str()), Some("succeeded")));

    // --keep-results: the row and the files go away.
    assert!(backend.has_files(dir.path(), &format!("jobs/{id}")));
    let deadline = Instant::now() + Duration::from_secs(20);
    while client().get(server.url(&format!("/jobs/{id}"))).send().unwrap().status() != 404
        || backend.has_files(dir.path(), &format!("jobs/{id}"))
    {
        assert!(Instant::now() < deadline, "job not purged");
        std::thread::sleep(Duration::from_millis(200));
    }
    let form = reqwest::blocking::multipart::Form::new()
        .part("file", reqwest::blocking::multipart::Part::bytes(sphere_ply(100, 62)).file_name("scan.ply"))
        .text("webhook", "ftp://example.invalid/x");
    let response = client().post(server.url("/jobs")).multipart(form).send().unwrap();
    let body: Value = response.json().unwrap();
    assert_eq!(body["code"], "invalid_webhook");
}

#[test]
fn the_dashboard_page_is_hardened_and_its_assets_are_versioned_and_cached() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let server = TestServer::start(dir.path(), &[]);
    let client = client();
    for page in ["/", "/ui/jobs/01a28723-aea3-7696-80b5-35f873d3b186"] {
        let response = client.get(server.url(page)).send().unwrap();
        assert_eq!(response.status(), 200);
        let header = |name: &str| response.headers().get(name).map(|v| v.to_str().unwrap().to_owned()).unwrap_or_default();
        assert!(header("content-type").starts_with("text/html"), "{page}");
        assert_eq!(header("cache-control"), "no-cache");
        let csp = header("content-security-policy");
        assert!(csp.contains("script-src 'self' 'sha256-") && csp.contains("frame-ancestors 'none'") && !csp.contains("unsafe"), "{csp}");
        assert_eq!(header("x-content-type-options"), "nosniff");
    }
    let page = client.get(server.url("/")).send().unwrap().text().unwrap();
    let module = page.split("src=\"").nth(1).and_then(|s| s.split('"').next()).expect("a module script").to_owned();
    assert!(module.starts_with("/ui/") && module.ends_with("/main.js"), "{module}");
    let version = module.split('/').nth(2).unwrap().to_owned();

    let asset = client.get(server.url(&format!("/ui/{version}/three.module.js"))).send().unwrap();
    assert_eq!(asset.status(), 200);
    assert_eq!(asset.headers()["content-type"], "text/javascript; charset=utf-8");
    assert_eq!(asset.headers()["cache-control"], "public, max-age=31536000, immutable");
    let etag = asset.headers()["etag"].to_str().unwrap().to_owned();
    assert!(asset.text().unwrap().contains("three.core.js"));
    let again = client.get(server.url(&format!("/ui/{version}/three.module.js"))).header("if-none-match", &etag).send().unwrap();
    assert_eq!(again.status(), 304);
    let zipped = client.get(server.url(&format!("/ui/{version}/three.core.js"))).header("accept-encoding", "gzip").send().unwrap();
    assert_eq!(zipped.headers()["content-encoding"], "gzip");
    let length = zipped.bytes().unwrap().len();
    assert!(length < 600_000, "three.core.js gzipped is {length} bytes");
    // a page from before an upgrade asks for an old version: today's file, revalidated
    let old = client.get(server.url("/ui/0123456789abcdef/main.js")).send().unwrap();
    assert_eq!((old.status().as_u16(), old.headers()["cache-control"].to_str().unwrap()), (200, "no-cache"));
    let missing = client.get(server.url(&format!("/ui/{version}/nope.js"))).send().unwrap();
    assert_eq!(missing.status(), 404);
    let license = client.get(server.url(&format!("/ui/{version}/LICENSE"))).send().unwrap().text().unwrap();
    assert!(license.contains("three.js authors"), "the vendored license is served");
}
