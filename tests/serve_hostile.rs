//! Hostile uploads through HTTP against the real binary: each gets its documented status
//! and problem code, nothing is left in `staging/`, memory stays bounded, and `/health`
//! keeps answering meanwhile.

mod common;

use common::*;
use serde_json::Value;
use std::io::{Read as _, Write as _};
use std::net::TcpStream;
use std::time::{Duration, Instant};

const BOUNDARY: &str = "lgsf-hostile";

/// A multipart body of `(field, file name, content)` parts.
fn multipart(parts: &[(&str, Option<&str>, &[u8])]) -> Vec<u8> {
    let mut body = Vec::new();
    for (name, file_name, content) in parts {
        body.extend_from_slice(format!("--{BOUNDARY}\r\nContent-Disposition: form-data; name=\"{name}\"").as_bytes());
        if let Some(file_name) = file_name {
            body.extend_from_slice(format!("; filename=\"{file_name}\"").as_bytes());
        }
        body.extend_from_slice(b"\r\n\r\n");
        body.extend_from_slice(content);
        body.extend_from_slice(b"\r\n");
    }
    body.extend_from_slice(format!("--{BOUNDARY}--\r\n").as_bytes());
    body
}

/// Opens a connection and sends the head of `POST /jobs` for a body of `length` bytes.
fn post_head(server: &TestServer, length: usize) -> TcpStream {
    let mut stream = TcpStream::connect(server.base.trim_start_matches("http://")).unwrap();
    stream.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    let head = format!(
        "POST /jobs HTTP/1.1\r\nHost: lgsf\r\nConnection: close\r\nContent-Type: multipart/form-data; boundary={BOUNDARY}\r\nContent-Length: {length}\r\n\r\n"
    );
    stream.write_all(head.as_bytes()).unwrap();
    stream
}

/// The status and problem `code` of the response on `stream`.
fn answer(mut stream: TcpStream) -> (u16, Value) {
    let mut text = String::new();
    let _ = stream.read_to_string(&mut text);
    let status = text.split_whitespace().nth(1).and_then(|s| s.parse().ok()).unwrap_or_else(|| panic!("no response: {text:?}"));
    let body = text.split_once("\r\n\r\n").map_or("", |(_, b)| b);
    (status, serde_json::from_str(body).unwrap_or(Value::Null))
}

fn send(server: &TestServer, body: &[u8]) -> (u16, Value) {
    let mut stream = post_head(server, body.len());
    stream.write_all(body).unwrap();
    answer(stream)
}

fn staging_is_empty(dir: &std::path::Path) -> bool {
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        if std::fs::read_dir(dir.join("staging")).unwrap().count() == 0 {
            return true;
        }
        if Instant::now() > deadline {
            return false;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// The server's peak resident memory (`VmHWM`) in MiB.
fn peak_mib(server: &TestServer) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{}/status", server.pid())).unwrap();
    let line = status.lines().find(|l| l.starts_with("VmHWM:")).unwrap().to_owned();
    line.split_whitespace().nth(1).unwrap().parse::<u64>().unwrap() / 1024
}

#[test]
fn hostile_uploads_get_their_problem_and_leave_nothing_behind() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let server = TestServer::start(dir.path(), &["--upload-idle-timeout", "2s"]);
    let spec = Spec::load();
    let expect = |(status, body): (u16, Value), want: u16, code: &str| {
        assert_eq!((status, body["code"].as_str()), (want, Some(code)), "{body}");
        spec.check("post", "/jobs", status, "application/problem+json", Some(&body));
    };

    // A header claiming 2^31 vertices in a 1 KB file: refused without allocating for them.
    let mut liar = b"ply\nformat binary_little_endian 1.0\nelement vertex 2147483648\nproperty float x\nproperty float y\nproperty float z\nend_header\n".to_vec();
    liar.resize(1024, 7);
    expect(send(&server, &multipart(&[("file", Some("liar.ply"), &liar)])), 422, "malformed_cloud");
    let ascii_liar = b"ply\nformat ascii 1.0\nelement vertex 2147483648\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n";
    expect(send(&server, &multipart(&[("file", Some("liar2.ply"), ascii_liar)])), 422, "malformed_cloud");
    let peak = peak_mib(&server);
    eprintln!("server peak after the lying headers: {peak} MiB");
    assert!(peak < 400, "memory stayed bounded: peak {peak} MiB");

    // No file part; two file parts; an unknown part.
    expect(send(&server, &multipart(&[("params", None, b"{}")])), 400, "missing_file");
    let cloud = sphere_ply(500, 70);
    expect(send(&server, &multipart(&[("file", Some("a.ply"), &cloud), ("file", Some("b.ply"), &cloud)])), 400, "duplicate_field");
    expect(send(&server, &multipart(&[("file", Some("a.ply"), &cloud), ("extra", None, b"x")])), 400, "unknown_field");

    // A 10 MB params field: 413, read no further than the field limit.
    let huge = vec![b' '; 10 << 20];
    expect(send(&server, &multipart(&[("params", None, &huge), ("file", Some("a.ply"), &cloud)])), 413, "field_too_large");

    // A file name with `../` and a control character the header syntax allows (a tab) is
    // taken as a name only; other control characters do not make a valid part header.
    expect(send(&server, &multipart(&[("file", Some("sc\u{7}an.ply"), &cloud)])), 400, "invalid_multipart");
    let (status, job) = send(&server, &multipart(&[("file", Some("../../etc/sc\tan.ply"), &cloud), ("params", None, tiny(5, &["normals"]).as_bytes())]));
    assert_eq!(status, 202, "{job}");
    assert_eq!(job["input"]["name"], "sc_an.ply");
    let id = job["id"].as_str().unwrap().to_owned();

    // A body that stops mid-stream (the client goes away): no job, no staging file.
    let body = multipart(&[("file", Some("cut.ply"), &sphere_ply(5000, 71))]);
    let mut stream = post_head(&server, body.len());
    stream.write_all(&body[..body.len() / 2]).unwrap();
    drop(stream);
    assert!(staging_is_empty(dir.path()), "the cut upload's staging file is removed");

    // A client that trickles bytes and then stalls: 408 after the idle timeout, while
    // /health answers throughout.
    let mut stream = post_head(&server, body.len());
    let started = Instant::now();
    for chunk in body[..200].chunks(20) {
        stream.write_all(chunk).unwrap();
        std::thread::sleep(Duration::from_millis(300));
        let health = client().get(server.url("/health")).timeout(Duration::from_secs(2)).send().unwrap();
        assert_eq!(health.status(), 200);
    }
    expect(answer(stream), 408, "upload_stalled");
    assert!(started.elapsed() < Duration::from_secs(15), "stalled for {:?}", started.elapsed());
    assert!(staging_is_empty(dir.path()), "the stalled upload's staging file is removed");

    // Only the well-formed upload became a job.
    let list: Value = client().get(server.url("/jobs")).send().unwrap().json().unwrap();
    let ids: Vec<&str> = list["jobs"].as_array().unwrap().iter().map(|j| j["id"].as_str().unwrap()).collect();
    assert_eq!(ids, [id.as_str()]);
    wait_status(&server, &id, "succeeded", Duration::from_secs(120));
}
