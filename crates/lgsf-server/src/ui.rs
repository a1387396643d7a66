//! The browser dashboard: `GET /` (the job list and the upload form) and `GET /ui/jobs/{id}`
//! (one job: live progress, attempts, summary, results and the 3D view) answer with one page
//! whose ES modules pick the view, and `GET /ui/{version}/{file}` serves those modules, the
//! stylesheet and three.js (vendored from npm by `scripts/vendor-three.sh`). Everything is
//! embedded in the binary; the page fetches nothing from elsewhere.
//!
//! The page itself holds no job data: the modules read it from the JSON API with the token
//! the tab was given, so the dashboard is no way around `--api-tokens`. Assets are named by
//! a version derived from their content and cached for a year; the page is revalidated on
//! every load, and a strict Content-Security-Policy allows scripts from this origin only.

use crate::problem::Problem;
use axum::extract::Path;
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::Router;
use rust_embed::RustEmbed;
use std::sync::OnceLock;

/// The dashboard's own modules and stylesheet.
#[derive(RustEmbed)]
#[folder = "ui/app"]
struct AppAssets;

/// three.js, as published on npm.
#[derive(RustEmbed)]
#[folder = "ui/vendor/three"]
struct ThreeAssets;

/// The page's template; `{{assets}}` stands for the versioned asset path.
const PAGE_TEMPLATE: &str = include_str!("../ui/page.html");

/// The rendered page and what its headers need, made once.
struct Page {
    /// Content version of the assets (hex), the middle part of their URLs.
    version: String,
    html: String,
    csp: HeaderValue,
}

fn page_data() -> &'static Page {
    static PAGE: OnceLock<Page> = OnceLock::new();
    PAGE.get_or_init(|| {
        let version = assets_version();
        let html = PAGE_TEMPLATE.replace("{{assets}}", &format!("/ui/{version}"));
        let csp = content_security_policy(&html);
        Page { version, html, csp: HeaderValue::from_str(&csp).expect("the policy is ASCII") }
    })
}

/// A digest over every asset's name and content: it changes whenever one of them does.
fn assets_version() -> String {
    use sha2::{Digest as _, Sha256};
    let mut names: Vec<(String, [u8; 32])> = AppAssets::iter()
        .filter_map(|n| AppAssets::get(&n).map(|f| (n.to_string(), f.metadata.sha256_hash())))
        .chain(ThreeAssets::iter().filter_map(|n| ThreeAssets::get(&n).map(|f| (n.to_string(), f.metadata.sha256_hash()))))
        .collect();
    names.sort();
    let mut digest = Sha256::new();
    for (name, hash) in &names {
        digest.update(name.as_bytes());
        digest.update(hash);
    }
    crate::intake::hex(&digest.finalize()[..8])
}

/// The page's policy: scripts, styles, data and workers from this origin only, plus the one
/// inline import map by its hash; no frames, plugins or form posts elsewhere.
fn content_security_policy(html: &str) -> String {
    use base64::Engine as _;
    use sha2::{Digest as _, Sha256};
    let import_map = html
        .split_once("<script type=\"importmap\">")
        .and_then(|(_, rest)| rest.split_once("</script>"))
        .map(|(map, _)| map)
        .expect("the page has an import map");
    let hash = base64::engine::general_purpose::STANDARD.encode(Sha256::digest(import_map.as_bytes()));
    format!(
        "default-src 'self'; script-src 'self' 'sha256-{hash}'; style-src 'self'; img-src 'self' data: blob:; \
         connect-src 'self'; object-src 'none'; base-uri 'none'; form-action 'self'; frame-ancestors 'none'"
    )
}

/// The dashboard's routes.
pub fn routes<S: Clone + Send + Sync + 'static>() -> Router<S> {
    Router::new()
        .route("/", get(page))
        .route("/ui/jobs/{id}", get(page))
        .route("/ui/{version}/{file}", get(asset))
        .layer(tower_http::compression::CompressionLayer::new())
}

/// Headers every dashboard response carries.
fn hardened(mut response: Response) -> Response {
    let headers = response.headers_mut();
    headers.insert(header::X_CONTENT_TYPE_OPTIONS, HeaderValue::from_static("nosniff"));
    headers.insert(header::REFERRER_POLICY, HeaderValue::from_static("no-referrer"));
    headers.insert(header::X_FRAME_OPTIONS, HeaderValue::from_static("DENY"));
    response
}

async fn page() -> Response {
    let page = page_data();
    hardened(
        (
            [
                (header::CONTENT_TYPE, HeaderValue::from_static("text/html; charset=utf-8")),
                (header::CACHE_CONTROL, HeaderValue::from_static("no-cache")),
                (header::CONTENT_SECURITY_POLICY, page.csp.clone()),
            ],
            page.html.clone(),
        )
            .into_response(),
    )
}

fn content_type(file: &str) -> &'static str {
    match file.rsplit_once('.').map(|(_, ext)| ext) {
        Some("js") => "text/javascript; charset=utf-8",
        Some("css") => "text/css; charset=utf-8",
        Some("svg") => "image/svg+xml",
        _ => "text/plain; charset=utf-8",
    }
}

/// One asset: cached for a year under the current version, revalidated under another (a
/// page loaded before an upgrade still gets today's files), 304 when the ETag matches
/// (weakly, as RFC 9110 has If-None-Match compare).
async fn asset(Path((version, file)): Path<(String, String)>, headers: HeaderMap) -> Response {
    let Some(found) = AppAssets::get(&file).or_else(|| ThreeAssets::get(&file)) else {
        return Problem::new(StatusCode::NOT_FOUND, "not_found", format!("the dashboard has no file `{file}`")).into_response();
    };
    // weak: the same tag names the file plain and gzipped (the compression layer's choice)
    let etag = format!("W/\"{}\"", crate::intake::hex(&found.metadata.sha256_hash()[..16]));
    let caching = if version == page_data().version { "public, max-age=31536000, immutable" } else { "no-cache" };
    let fresh = headers.get(header::IF_NONE_MATCH).and_then(|v| v.to_str().ok()).is_some_and(|v| {
        v.split(',').any(|t| t.trim() == "*" || t.trim().trim_start_matches("W/") == etag.trim_start_matches("W/"))
    });
    let head = [
        (header::ETAG, etag),
        (header::CACHE_CONTROL, caching.to_owned()),
        (header::CONTENT_TYPE, content_type(&file).to_owned()),
    ];
    let response = if fresh { (StatusCode::NOT_MODIFIED, head).into_response() } else { (head, found.data.into_owned()).into_response() };
    hardened(response)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_page_names_only_assets_that_exist_under_the_current_version() {
        let page = page_data();
        assert_eq!(page.version.len(), 16);
        let prefix = format!("/ui/{}/", page.version);
        let referenced: Vec<&str> = page.html.split(&prefix).skip(1).map(|rest| rest.split(['"', '\'']).next().unwrap()).collect();
        assert!(referenced.len() >= 3, "{referenced:?}");
        for file in referenced {
            assert!(AppAssets::get(file).or_else(|| ThreeAssets::get(file)).is_some(), "{file} is not embedded");
        }
    }

    #[test]
    fn app_and_vendored_names_do_not_collide_and_three_keeps_its_license() {
        for name in AppAssets::iter() {
            assert!(ThreeAssets::get(&name).is_none(), "{name} is in both folders");
        }
        let license = ThreeAssets::get("LICENSE").expect("three.js license vendored");
        assert!(std::str::from_utf8(&license.data).unwrap().contains("MIT License"));
    }

    #[test]
    fn the_policy_allows_the_import_map_by_its_hash_and_nothing_inline_else() {
        use base64::Engine as _;
        use sha2::{Digest as _, Sha256};
        let html = "<head><script type=\"importmap\">{\"imports\":{}}</script></head>";
        let csp = content_security_policy(html);
        let expected = base64::engine::general_purpose::STANDARD.encode(Sha256::digest(b"{\"imports\":{}}"));
        assert!(csp.contains(&format!("script-src 'self' 'sha256-{expected}';")), "{csp}");
        assert!(!csp.contains("unsafe"), "{csp}");
    }
}
