//! A small W3C WebDriver client for the browser tests: starts Debian's `chromedriver` on a
//! free loopback port and one headless Chromium session through it, and offers what the
//! dashboard tests need (navigate, find and wait, click, type, run a script, screenshots).

use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const CHROMEDRIVER: &str = "/usr/bin/chromedriver";
const CHROMIUM: &str = "/usr/bin/chromium";
/// The key of an element reference in WebDriver JSON.
const ELEMENT_KEY: &str = "element-6066-11e4-a52e-4f735466cecf";

/// One headless Chromium session and the chromedriver that drives it.
pub struct Browser {
    driver: Child,
    session: String,
    base: String,
    http: reqwest::blocking::Client,
    /// Where the browser saves downloads.
    pub downloads: PathBuf,
}

/// A WebDriver element reference.
#[derive(Debug, Clone)]
pub struct Element(String);

impl Browser {
    /// Starts a browser that saves downloads in `downloads`; `None` (skipped, with a
    /// message) when Debian's chromium and chromium-driver are not installed, unless
    /// `LGSF_REQUIRE_BACKENDS` is set (as `.ci/run` does): then it fails.
    pub fn start(test: &str, downloads: &Path) -> Option<Self> {
        if !Path::new(CHROMEDRIVER).exists() || !Path::new(CHROMIUM).exists() {
            assert!(
                std::env::var_os("LGSF_REQUIRE_BACKENDS").is_none(),
                "LGSF_REQUIRE_BACKENDS is set but {CHROMIUM} / {CHROMEDRIVER} are missing (apt-get install chromium chromium-driver)"
            );
            eprintln!("SKIPPED {test}: install Debian's chromium and chromium-driver to run the browser tests");
            return None;
        }
        let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
        let driver = Command::new(CHROMEDRIVER)
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("start chromedriver");
        let http = reqwest::blocking::Client::builder().timeout(Duration::from_secs(120)).build().unwrap();
        let base = format!("http://127.0.0.1:{port}");
        let started = Instant::now();
        while http.get(format!("{base}/status")).send().ok().and_then(|r| r.json::<Value>().ok()).is_none_or(|s| s["value"]["ready"] != true) {
            assert!(started.elapsed() < Duration::from_secs(30), "chromedriver did not become ready");
            std::thread::sleep(Duration::from_millis(100));
        }
        let profile = downloads.join("profile");
        // the closed network refuses Chromium's background connections: keep them off;
        // WebGL without a GPU through SwiftShader
        let args = [
            "--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--disable-quic", "--no-first-run",
            "--disable-background-networking", "--disable-component-update", "--disable-sync",
            "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--window-size=1280,1000",
        ]
        .iter()
        .map(|a| (*a).to_owned())
        .chain([format!("--user-data-dir={}", profile.display())])
        .collect::<Vec<_>>();
        let capabilities = json!({"capabilities": {"alwaysMatch": {
            "browserName": "chrome",
            "goog:chromeOptions": {
                "binary": CHROMIUM,
                "args": args,
                "prefs": {"download.default_directory": downloads, "download.prompt_for_download": false},
            },
        }}});
        let mut browser = Self { driver, session: String::new(), base, http, downloads: downloads.to_owned() };
        let created = browser.call("POST", "/session", &capabilities);
        browser.session = created["sessionId"].as_str().expect("a session id").to_owned();
        Some(browser)
    }

    fn call(&self, method: &str, path: &str, body: &Value) -> Value {
        let url = if path == "/session" { format!("{}/session", self.base) } else { format!("{}/session/{}{path}", self.base, self.session) };
        let request = match method {
            "GET" => self.http.get(url),
            "DELETE" => self.http.delete(url),
            _ => self.http.post(url).json(body),
        };
        let response: Value = request.send().expect("chromedriver answers").json().expect("chromedriver speaks JSON");
        let value = response.get("value").cloned().unwrap_or(Value::Null);
        assert!(value.get("error").is_none(), "WebDriver {method} {path}: {value}");
        value
    }

    /// Opens `url` and waits for it to load.
    pub fn goto(&self, url: &str) {
        self.call("POST", "/url", &json!({"url": url}));
    }

    /// The current address.
    pub fn url(&self) -> String {
        self.call("GET", "/url", &Value::Null).as_str().unwrap_or_default().to_owned()
    }

    /// The elements matching a CSS selector now.
    pub fn find_all(&self, css: &str) -> Vec<Element> {
        let found = self.call("POST", "/elements", &json!({"using": "css selector", "value": css}));
        found.as_array().into_iter().flatten().filter_map(|e| e[ELEMENT_KEY].as_str().map(|id| Element(id.to_owned()))).collect()
    }

    /// Waits up to `timeout` for an element matching `css`.
    pub fn wait_for(&self, css: &str, timeout: Duration) -> Element {
        let started = Instant::now();
        loop {
            if let Some(found) = self.find_all(css).into_iter().next() {
                return found;
            }
            assert!(started.elapsed() < timeout, "no `{css}` after {timeout:?}; the page shows:\n{}", self.body_text());
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// Clicks an element.
    pub fn click(&self, element: &Element) {
        self.call("POST", &format!("/element/{}/click", element.0), &json!({}));
    }

    /// Types `text` into an element (a file input takes a path).
    pub fn type_into(&self, element: &Element, text: &str) {
        self.call("POST", &format!("/element/{}/value", element.0), &json!({"text": text}));
    }

    /// Clears a text field.
    pub fn clear(&self, element: &Element) {
        self.call("POST", &format!("/element/{}/clear", element.0), &json!({}));
    }

    /// An element's attribute, if set.
    pub fn attribute(&self, element: &Element, name: &str) -> Option<String> {
        self.call("GET", &format!("/element/{}/attribute/{name}", element.0), &Value::Null).as_str().map(str::to_owned)
    }

    /// An element's rendered text.
    pub fn text(&self, element: &Element) -> String {
        self.call("GET", &format!("/element/{}/text", element.0), &Value::Null).as_str().unwrap_or_default().to_owned()
    }

    /// The page's visible text.
    pub fn body_text(&self) -> String {
        self.find_all("body").first().map(|b| self.text(b)).unwrap_or_default()
    }

    /// Runs `script` (a function body; `arguments` holds `args`) in the page.
    pub fn execute(&self, script: &str, args: &[Value]) -> Value {
        self.call("POST", "/execute/sync", &json!({"script": script, "args": args}))
    }

    /// Sets the window's outer size.
    pub fn resize(&self, width: u32, height: u32) {
        self.call("POST", "/window/rect", &json!({"width": width, "height": height}));
    }

    /// A PNG of the viewport.
    pub fn screenshot(&self) -> Vec<u8> {
        decode_png_value(&self.call("GET", "/screenshot", &Value::Null))
    }

    /// A PNG of one element, as drawn, scrolled into view first.
    pub fn element_screenshot(&self, element: &Element) -> Vec<u8> {
        let reference = json!({ELEMENT_KEY: element.0});
        self.execute("arguments[0].scrollIntoView({block: 'center'})", &[reference]);
        std::thread::sleep(Duration::from_millis(300));
        decode_png_value(&self.call("GET", &format!("/element/{}/screenshot", element.0), &Value::Null))
    }
}

fn decode_png_value(value: &Value) -> Vec<u8> {
    use base64::Engine as _;
    base64::engine::general_purpose::STANDARD.decode(value.as_str().expect("base64 screenshot")).expect("valid base64")
}

impl Drop for Browser {
    fn drop(&mut self) {
        if !self.session.is_empty() {
            let _ = self.http.delete(format!("{}/session/{}", self.base, self.session)).send();
        }
        let _ = self.driver.kill();
        let _ = self.driver.wait();
    }
}
