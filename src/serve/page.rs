//! The editor page's files, embedded in the binary so `fnt serve` needs nothing at run
//! time. Paths are looked up in a fixed table: no request path ever reaches the file
//! system.

use axum::http::{header, StatusCode, Uri};
use axum::response::{IntoResponse, Response};

/// (path, content type, bytes)
const ASSETS: &[(&str, &str, &[u8])] = &[
    ("/", "text/html; charset=utf-8", include_bytes!("../../web/index.html")),
    ("/index.html", "text/html; charset=utf-8", include_bytes!("../../web/index.html")),
    ("/app.js", "text/javascript; charset=utf-8", include_bytes!("../../web/app.js")),
    ("/style.css", "text/css; charset=utf-8", include_bytes!("../../web/style.css")),
    ("/vendor/three.module.js", "text/javascript; charset=utf-8", include_bytes!("../../web/vendor/three.module.js")),
    ("/vendor/three.core.js", "text/javascript; charset=utf-8", include_bytes!("../../web/vendor/three.core.js")),
    (
        "/vendor/addons/controls/OrbitControls.js",
        "text/javascript; charset=utf-8",
        include_bytes!("../../web/vendor/addons/controls/OrbitControls.js"),
    ),
    (
        "/vendor/addons/loaders/GLTFLoader.js",
        "text/javascript; charset=utf-8",
        include_bytes!("../../web/vendor/addons/loaders/GLTFLoader.js"),
    ),
    (
        "/vendor/addons/utils/BufferGeometryUtils.js",
        "text/javascript; charset=utf-8",
        include_bytes!("../../web/vendor/addons/utils/BufferGeometryUtils.js"),
    ),
    (
        "/vendor/addons/utils/SkeletonUtils.js",
        "text/javascript; charset=utf-8",
        include_bytes!("../../web/vendor/addons/utils/SkeletonUtils.js"),
    ),
    (
        "/vendor/addons/environments/RoomEnvironment.js",
        "text/javascript; charset=utf-8",
        include_bytes!("../../web/vendor/addons/environments/RoomEnvironment.js"),
    ),
    ("/vendor/LICENSE", "text/plain; charset=utf-8", include_bytes!("../../web/vendor/LICENSE")),
];

/// Answers a GET for one of the page's files, or 404.
pub async fn asset(uri: Uri) -> Response {
    let path = super::path_of(&uri);
    match ASSETS.iter().find(|(p, _, _)| *p == path) {
        Some((p, ty, bytes)) => {
            let body = from_dev_dir(p).map(axum::body::Bytes::from).unwrap_or(axum::body::Bytes::from_static(bytes));
            ([(header::CONTENT_TYPE, *ty), (header::CACHE_CONTROL, "no-cache")], body).into_response()
        }
        None => super::error(StatusCode::NOT_FOUND, format!("no such page: {}", truncate(path)), vec![]),
    }
}

/// For working on the page: with `FNT_SERVE_WEB=DIR` set, the same table's files are read
/// from DIR (a checkout's `web/`) on every request, so a change needs no rebuild.
fn from_dev_dir(path: &str) -> Option<Vec<u8>> {
    let dir = std::env::var_os("FNT_SERVE_WEB")?;
    let rel = if path == "/" { "index.html" } else { path.trim_start_matches('/') };
    std::fs::read(std::path::Path::new(&dir).join(rel)).ok()
}

fn truncate(s: &str) -> &str {
    let mut end = s.len().min(80);
    while !s.is_char_boundary(end) {
        end -= 1;
    }
    &s[..end]
}
