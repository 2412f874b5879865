//! The dashboard: one page served from assets embedded in the
//! binary (no separate server, no CDN, works offline) at `/`.
//!
//! The page is a client of the public API and `/v1/stream` only: it is also
//! the reference browser client. It subscribes to the estimates at a low
//! rate (the stream decimates exactly), so it stays light at any sensor
//! rate. The page itself carries no data, so it is served without the token;
//! it asks for the token when the API answers 401 and sends it as
//! `Authorization: Bearer` (and `?token=` on the WebSocket).
//!
//! | asset | what |
//! |---|---|
//! | `assets/index.html` | the layout |
//! | `assets/app.js` | stream client, plots (canvas), finger kinematics, jobs |
//! | `assets/style.css` | the look |
//!
//! The HTTP routes that serve them are in `api::dashboard`.

const INDEX: &str = include_str!("assets/index.html");
const APP: &str = include_str!("assets/app.js");
const STYLE: &str = include_str!("assets/style.css");

/// Whether `path` is one of the dashboard's public (token-free) paths.
pub fn is_public(path: &str) -> bool {
    path == "/" || path.starts_with("/dashboard/")
}

/// An embedded asset: its content type and body.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Asset {
    pub content_type: &'static str,
    pub body: &'static str,
}

/// The page at `/`.
pub const PAGE: Asset = Asset {
    content_type: "text/html; charset=utf-8",
    body: INDEX,
};

/// The asset `/dashboard/{name}`, if there is one.
pub fn asset(name: &str) -> Option<Asset> {
    match name {
        "app.js" => Some(Asset {
            content_type: "text/javascript; charset=utf-8",
            body: APP,
        }),
        "style.css" => Some(Asset {
            content_type: "text/css; charset=utf-8",
            body: STYLE,
        }),
        _ => None,
    }
}
