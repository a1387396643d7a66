//! The dashboard in a real browser: headless Chromium (Debian's chromium and
//! chromium-driver) driven through WebDriver against the real `lgsf serve`. A cloud is
//! uploaded through the page, its progress seen to move, its 3D view checked from a
//! screenshot, a result downloaded; with tokens on, the page shows the token prompt and no
//! job data until it is given a right one.
//!
//! With `LGSF_SCREENSHOTS_DIR` set (scripts/dashboard-screenshots.sh), the test also saves
//! the list, a job and its 3D view there as PNGs for the README.

mod common;

use common::webdriver::Browser;
use common::{client, get_job, serial, sphere_ply, submit, submit_ok, tiny, wait_running, TestServer};
use std::path::Path;
use std::time::{Duration, Instant};

const MINUTE: Duration = Duration::from_secs(60);
/// The 3D view's clear color (viewer.js `BACKGROUND`).
const BACKGROUND: [u8; 3] = [0x10, 0x15, 0x1c];

/// Share of a PNG's pixels that are not the background, and how many distinct colors
/// (quantized to 4 bits a channel) those pixels have.
fn drawn(png_bytes: &[u8]) -> (f64, usize) {
    let decoder = png::Decoder::new(std::io::Cursor::new(png_bytes));
    let mut reader = decoder.read_info().expect("a PNG");
    let mut pixels = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut pixels).expect("a frame");
    let channels = info.color_type.samples();
    let (mut foreground, mut colors) = (0usize, std::collections::HashSet::new());
    let total = (info.width * info.height) as usize;
    for pixel in pixels[..total * channels].chunks(channels) {
        let distance: i32 = (0..3).map(|c| (i32::from(pixel[c]) - i32::from(BACKGROUND[c])).abs()).sum();
        if distance > 40 {
            foreground += 1;
            colors.insert((pixel[0] >> 4, pixel[1] >> 4, pixel[2] >> 4));
        }
    }
    (foreground as f64 / total as f64, colors.len())
}

/// Saves a screenshot for the README when asked to.
fn keep_screenshot(name: &str, png: &[u8]) {
    if let Some(dir) = std::env::var_os("LGSF_SCREENSHOTS_DIR") {
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(Path::new(&dir).join(name), png).unwrap();
    }
}

/// Waits for a finished download named `name` in the browser's download folder.
fn downloaded(browser: &Browser, name: &str) -> Vec<u8> {
    let path = browser.downloads.join(name);
    let started = Instant::now();
    while !path.exists() {
        assert!(started.elapsed() < MINUTE, "{name} was not downloaded");
        std::thread::sleep(Duration::from_millis(100));
    }
    std::fs::read(path).unwrap()
}

/// The job page's status badge, read in the page (the view re-renders it as events come).
fn status_badge(browser: &Browser) -> String {
    browser.execute("return document.querySelector('h1 .status')?.textContent ?? ''", &[]).as_str().unwrap_or_default().to_owned()
}

/// The job page's progress bar value, in percent.
fn progress_value(browser: &Browser) -> Option<u64> {
    let script = "return document.querySelector('.job-progress [role=progressbar]')?.getAttribute('aria-valuenow')";
    browser.execute(script, &[]).as_str()?.parse().ok()
}

/// Form controls and buttons without a label, an aria-label or text, as HTML.
fn unlabeled(browser: &Browser) -> serde_json::Value {
    browser.execute(
        "return [...document.querySelectorAll('input, select, textarea, button')]\
           .filter(e => !(e.labels?.length || e.getAttribute('aria-label') || e.textContent.trim()))\
           .map(e => e.outerHTML)",
        &[],
    )
}

/// Checks the page's accessibility basics: every control labelled, and at phone width
/// (390 px) nothing wider than the screen but the tables, which scroll in their box.
fn check_basics(browser: &Browser, page: &str, shot: &str) {
    assert_eq!(unlabeled(browser), serde_json::json!([]), "{page} has unlabelled controls");
    browser.resize(390, 844);
    let started = Instant::now();
    while browser.execute("return window.innerWidth", &[]).as_i64().is_none_or(|w| w > 400) {
        assert!(started.elapsed() < MINUTE, "the window did not narrow");
        std::thread::sleep(Duration::from_millis(50));
    }
    let overflow = browser.execute("return document.documentElement.scrollWidth - document.documentElement.clientWidth", &[]);
    assert!(overflow.as_i64().is_some_and(|o| o <= 0), "{page} is wider than a phone by {overflow} px");
    keep_screenshot(shot, &browser.screenshot());
    browser.resize(1280, 1000);
}

/// Waits until the 3D view has drawn a frame after the one counted `frames`.
fn wait_for_frame(browser: &Browser, frames: &str) {
    let started = Instant::now();
    let script = "return document.getElementById('view-canvas')?.dataset.frames";
    while browser.execute(script, &[]).as_str() == Some(frames) {
        assert!(started.elapsed() < MINUTE, "the 3D view drew no new frame");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Waits for `count` different texts of the progress bar inside `scope` (it moves live).
fn progress_texts(browser: &Browser, scope: &str, count: usize) -> Vec<String> {
    let script = "return document.querySelector(arguments[0] + ' [role=progressbar]')?.getAttribute('aria-valuetext')";
    let selector = serde_json::json!(scope);
    let (started, mut texts) = (Instant::now(), Vec::<String>::new());
    while texts.len() < count {
        assert!(started.elapsed() < MINUTE, "the progress in {scope} did not move: {texts:?}");
        if let Some(text) = browser.execute(script, &[selector.clone()]).as_str().filter(|t| !texts.iter().any(|s| s == t)) {
            texts.push(text.to_owned());
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    texts
}

#[test]
fn upload_watch_view_and_download_in_a_real_browser() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let Some(browser) = Browser::start("upload_watch_view_and_download_in_a_real_browser", &dir.path().join("downloads")) else {
        return;
    };
    let data = dir.path().join("data");
    let server = TestServer::start(&data, &["--workers", "1", "--progress-interval", "100ms"]);
    let cloud = dir.path().join("dashboard-cloud.ply");
    std::fs::write(&cloud, sphere_ply(4000, 7)).unwrap();

    // A file that is no cloud: the API's problem, in words, on the page.
    browser.goto(&server.url("/"));
    let file = browser.wait_for("#upload-file", MINUTE);
    browser.wait_for("table.jobs tbody tr", MINUTE);
    check_basics(&browser, "the job list", "dashboard-phone-list.png");
    let notes = dir.path().join("notes.txt");
    std::fs::write(&notes, "not a point cloud\n").unwrap();
    browser.type_into(&file, notes.to_str().unwrap());
    browser.click(&browser.wait_for("#upload-submit", MINUTE));
    let refused = browser.text(&browser.wait_for(".upload [role=alert]:not([hidden])", MINUTE));
    assert!(refused.starts_with("The server refused the upload:") && refused.contains("notes.txt"), "{refused}");
    assert!(browser.url().ends_with('/'), "a refused upload stays on the list");

    // Upload through the page: pick the file, the preset, the tasks and parameters.
    browser.type_into(&file, cloud.to_str().unwrap());
    assert!(browser.text(&browser.wait_for("#upload-chosen", MINUTE)).contains("dashboard-cloud.ply"));
    browser.click(&browser.wait_for("#upload-preset option[value=tiny]", MINUTE));
    browser.click(&browser.wait_for("#task-denoise", MINUTE));
    browser.click(&browser.wait_for("#task-mesh", MINUTE));
    browser.type_into(&browser.wait_for("#upload-params", MINUTE), r#"{"max_iter": 600, "warm_up": 10, "progress_every": 1}"#);
    browser.click(&browser.wait_for("#upload-submit", MINUTE));

    // The page lands on the new job and follows its progress live.
    let started = Instant::now();
    while !browser.url().contains("/ui/jobs/") {
        assert!(started.elapsed() < MINUTE, "the upload did not land on the job; page:\n{}", browser.body_text());
        std::thread::sleep(Duration::from_millis(50));
    }
    let id = browser.url().rsplit('/').next().unwrap().to_owned();
    let job = get_job(&server, &id);
    assert_eq!(job["input"]["name"], "dashboard-cloud.ply");
    assert_eq!(job["params"]["preset"], "tiny");
    assert_eq!(job["params"]["tasks"], serde_json::json!(["normals", "denoise", "mesh"]));
    let mut seen = std::collections::BTreeSet::new();
    loop {
        let status = status_badge(&browser);
        if status == "succeeded" {
            break;
        }
        assert!(!matches!(status.as_str(), "failed" | "canceled"), "the job {status}:\n{}", browser.body_text());
        assert!(started.elapsed() < 3 * MINUTE, "the job did not succeed on the page:\n{}", browser.body_text());
        if status == "processing" {
            seen.extend(progress_value(&browser).filter(|&v| v < 100));
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(seen.len() >= 3, "the progress bar did not move while the job ran: {seen:?}");
    assert!(browser.find_all(".loss polyline").first().and_then(|l| browser.attribute(l, "points")).is_some_and(|p| p.split(' ').count() >= 3), "no loss curve");
    assert_eq!(get_job(&server, &id)["status"], "succeeded");

    // The 3D view drew the cloud: a screenshot of the canvas is not blank.
    let canvas = browser.wait_for("#view-canvas[data-drawn][data-frames]", MINUTE);
    assert_eq!(browser.attribute(&canvas, "data-drawn").as_deref(), Some("4000"));
    let shot = browser.element_screenshot(&canvas);
    let (share, colors) = drawn(&shot);
    assert!(share > 0.03 && colors >= 20, "the canvas looks blank: {share:.4} of it drawn, {colors} colors");
    let frames = browser.attribute(&canvas, "data-frames").unwrap();
    browser.click(&browser.wait_for("#show-mesh", MINUTE));
    wait_for_frame(&browser, &frames);
    let (with_mesh, _) = drawn(&browser.element_screenshot(&canvas));
    assert!(with_mesh > share * 1.2, "the mesh did not draw: {with_mesh:.4} against {share:.4}");
    let view = browser.element_screenshot(&canvas);
    keep_screenshot("dashboard-view.png", &view);
    // the keyboard moves the view too (arrow keys pan)
    let frames = browser.attribute(&canvas, "data-frames").unwrap();
    browser.type_into(&canvas, "\u{E013}\u{E013}\u{E013}");
    wait_for_frame(&browser, &frames);
    assert_ne!(browser.element_screenshot(&canvas), view, "the arrow keys did not move the view");
    check_basics(&browser, "the job page", "dashboard-phone-job.png");
    assert!(browser.body_text().contains("Noise ratio"), "no summary shown");
    browser.execute("window.scrollTo(0, 0)", &[]);
    keep_screenshot("dashboard-job.png", &browser.screenshot());

    // A result downloads whole.
    browser.click(&browser.wait_for("a[data-result=normals]", MINUTE));
    let expected = client().get(server.url(&format!("/jobs/{id}/results/normals.ply"))).send().unwrap().bytes().unwrap();
    assert_eq!(downloaded(&browser, "normals.ply"), expected.to_vec());

    // The list: a running job's progress moves live; paging, cancel, the filter, delete.
    let long = submit_ok(&server, sphere_ply(2000, 3), &tiny(10_000_000, &["normals"]))["id"].as_str().unwrap().to_owned();
    wait_running(&server, &long);
    browser.goto(&server.url("/"));
    let texts = progress_texts(&browser, &format!("tr[data-job='{long}']"), 3);
    assert!(texts.iter().all(|t| t.starts_with("fitting")), "{texts:?}");
    keep_screenshot("dashboard-list.png", &browser.screenshot());
    browser.goto(&server.url("/?limit=1"));
    browser.wait_for(&format!("tr[data-job='{long}']"), MINUTE);
    browser.click(&browser.wait_for(".pager button:nth-child(2)", MINUTE));
    browser.wait_for(&format!("tr[data-job='{id}']"), MINUTE);
    assert_eq!(browser.find_all("tr[data-job]").len(), 1, "one job a page");
    browser.click(&browser.wait_for(".pager button:nth-child(1)", MINUTE));
    browser.click(&browser.wait_for(&format!("tr[data-job='{long}'] button[aria-label^=Cancel]"), MINUTE));
    browser.wait_for(&format!("tr[data-job='{long}'][data-status=canceled]"), MINUTE);
    browser.goto(&server.url("/"));
    browser.click(&browser.wait_for("#status-filter option[value=succeeded]", MINUTE));
    browser.wait_for(&format!("tr[data-job='{id}']"), MINUTE);
    assert!(browser.find_all(&format!("tr[data-job='{long}']")).is_empty(), "the filter shows a canceled job among the succeeded");
    browser.click(&browser.wait_for("#status-filter option[value=canceled]", MINUTE));
    let delete = browser.wait_for(&format!("tr[data-job='{long}'] button[aria-label^=Delete]"), MINUTE);
    assert!(browser.url().ends_with("/?status=canceled"), "the filter is in the address: {}", browser.url());
    browser.click(&delete);
    assert_eq!(browser.text(&delete), "Confirm delete", "delete asks for a second click");
    browser.click(&delete);
    let gone = Instant::now();
    while !browser.find_all(&format!("tr[data-job='{long}']")).is_empty() {
        assert!(gone.elapsed() < MINUTE, "the deleted job stays in the list");
        std::thread::sleep(Duration::from_millis(50));
    }
    assert_eq!(client().get(server.url(&format!("/jobs/{long}"))).send().unwrap().status(), 404);
    drop(server);

    // With tokens: the token prompt and no job data, then the job with a right token.
    let server = TestServer::start_with(&data, &["--workers", "1"], &[("LGSF_API_TOKENS", "open-sesame")]);
    for page in ["/".to_owned(), format!("/ui/jobs/{id}")] {
        browser.goto(&server.url(&page));
        browser.execute("sessionStorage.clear()", &[]);
        browser.goto(&server.url(&page));
        browser.wait_for("#token", MINUTE);
        std::thread::sleep(Duration::from_millis(300));
        let text = browser.body_text();
        assert!(!text.contains("dashboard-cloud") && !text.contains(&id[..8]), "{page} shows job data without a token:\n{text}");
        assert!(browser.find_all("tr[data-job], #view-canvas").is_empty(), "{page} shows jobs without a token");
    }
    browser.goto(&server.url("/"));
    browser.type_into(&browser.wait_for("#token", MINUTE), "wrong\n");
    browser.wait_for(".token-form [role=alert]", MINUTE);
    browser.type_into(&browser.wait_for("#token", MINUTE), "open-sesame\n");
    let row = browser.wait_for(&format!("tr[data-job='{id}']"), MINUTE);
    assert!(browser.text(&row).contains("dashboard-cloud.ply"));
    // the live events carry the token too
    let auth = [("authorization", "Bearer open-sesame")];
    let running = submit(&server, sphere_ply(2000, 5), "scan.ply", Some(&tiny(10_000_000, &["normals"])), &auth);
    let running = running.json::<serde_json::Value>().unwrap()["id"].as_str().unwrap().to_owned();
    browser.goto(&server.url(&format!("/ui/jobs/{running}")));
    progress_texts(&browser, ".job-progress", 3);
    let cancel = client().post(server.url(&format!("/jobs/{running}/cancel"))).header(auth[0].0, auth[0].1).send().unwrap();
    assert!(cancel.status().is_success());
    browser.goto(&server.url(&format!("/ui/jobs/{id}")));
    browser.wait_for("#view-canvas[data-drawn]", MINUTE);
    std::fs::remove_file(browser.downloads.join("normals.ply")).unwrap();
    browser.click(&browser.wait_for("a[data-result=summary]", MINUTE));
    let summary: serde_json::Value = serde_json::from_slice(&downloaded(&browser, "summary.json")).unwrap();
    assert_eq!(summary["input_points"], 4000);
}
