//! The routes (all read-only, GET/HEAD), the bearer-token check and the embedded assets.
//!
//! | route | what |
//! | --- | --- |
//! | `/` | the live page (`assets/web/index.html`) |
//! | `/assets/{file}` | its scripts, styles and the vendored chart library, embedded |
//! | `/metrics` | Prometheus text (OpenMetrics 1.0), [`super::metrics`] |
//! | `/api/status` | the latest status reply (as `bridge/{id}/daf/status`) |
//! | `/api/events?since_id=N&limit=M` | events after `N`, oldest first ([`EventsPage`]); from the journal and results directory too when memory does not reach back (after a restart) |
//! | `/api/events/{id}/trace` | that event's evidence window (strain and acceleration) |
//! | `/api/alerts` | the recent alerts, oldest first |
//! | `/api/modal` | tracked fn and damping over time |
//! | `/api/live?since_id=N` | the live feed, server-sent events ([`super::sse`]) |
//! | `/healthz` | `ok` while the publication loop reports; never needs the token |
//!
//! With a token configured every route but `/healthz` needs `Authorization: Bearer TOKEN`
//! or the `daf_token` cookie; a browser logs in once with `/?token=TOKEN`, which sets the
//! cookie (HttpOnly, SameSite=Strict, Secure over TLS) and redirects to `/` so the token
//! leaves the address bar. Nothing here reads the agent's configuration: no secret can be
//! served.
//!
//! [`EventsPage`]: super::state::EventsPage

use super::app::App;
use crate::agent::sink::history::HistoryQuery;
use axum::body::Body;
use axum::extract::rejection::{PathRejection, QueryRejection};
use axum::extract::{Path, Query, Request, State};
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::{Json, Router};
use serde::Deserialize;
use std::time::Duration;

/// `/healthz` answers 503 when the last status reply is older than this.
pub const STATUS_STALE_AFTER: Duration = Duration::from_secs(10);
/// Events per `/api/events` reply when `limit` is not given.
pub const DEFAULT_EVENTS_LIMIT: usize = 1000;
/// Largest `limit` accepted.
pub const MAX_EVENTS_LIMIT: usize = 10_000;
/// Name of the login cookie.
pub const TOKEN_COOKIE: &str = "daf_token";

/// One embedded file.
struct Asset {
    name: &'static str,
    content_type: &'static str,
    body: &'static [u8],
}

macro_rules! asset {
    ($name:literal, $ct:literal) => {
        Asset {
            name: $name,
            content_type: $ct,
            body: include_bytes!(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/web/", $name)),
        }
    };
}

/// Every file of the page; nothing is read from disk at run time.
static ASSETS: [Asset; 6] = [
    asset!("index.html", "text/html; charset=utf-8"),
    asset!("app.js", "text/javascript; charset=utf-8"),
    asset!("app.css", "text/css; charset=utf-8"),
    asset!("vendor/uPlot.iife.min.js", "text/javascript; charset=utf-8"),
    asset!("vendor/uPlot.min.css", "text/css; charset=utf-8"),
    asset!("vendor/uPlot.LICENSE", "text/plain; charset=utf-8"),
];

/// The router of [`App`] (see the module doc).
pub fn router(app: App) -> Router {
    Router::new()
        .route("/", get(index))
        .route("/assets/{*file}", get(asset))
        .route("/metrics", get(metrics))
        .route("/api/status", get(status))
        .route("/api/events", get(events))
        .route("/api/events/{id}/trace", get(trace))
        .route("/api/alerts", get(alerts))
        .route("/api/modal", get(modal))
        .route("/api/live", get(super::sse::live))
        .layer(middleware::from_fn_with_state(app.clone(), auth))
        // Routes added after the layer are not behind it.
        .route("/healthz", get(healthz))
        .fallback(not_found)
        .layer(middleware::map_response(security_headers))
        .with_state(app)
}

/// `{"error": message}` with `code`.
fn error(code: StatusCode, message: impl Into<String>) -> Response {
    let body = serde_json::json!({ "error": message.into() });
    (code, no_store(), Json(body)).into_response()
}

fn no_store() -> [(header::HeaderName, &'static str); 1] {
    [(header::CACHE_CONTROL, "no-store")]
}

async fn security_headers(mut r: Response) -> Response {
    let h = r.headers_mut();
    for (k, v) in [
        (header::X_CONTENT_TYPE_OPTIONS, "nosniff"),
        (header::REFERRER_POLICY, "no-referrer"),
        (header::X_FRAME_OPTIONS, "DENY"),
        (
            header::CONTENT_SECURITY_POLICY,
            "default-src 'self'; img-src 'self' data:; style-src 'self'; \
             script-src 'self'; connect-src 'self'; frame-ancestors 'none'; base-uri 'none'; \
             form-action 'none'",
        ),
    ] {
        h.entry(k).or_insert(HeaderValue::from_static(v));
    }
    r
}

/// The token a request presents: `Authorization: Bearer`, else the login cookie.
fn presented(headers: &HeaderMap) -> Option<&str> {
    if let Some(v) = headers
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
    {
        let (scheme, rest) = v.split_once(' ').unwrap_or((v, ""));
        return scheme.eq_ignore_ascii_case("bearer").then(|| rest.trim());
    }
    headers
        .get_all(header::COOKIE)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(';'))
        .filter_map(|c| c.trim().split_once('='))
        .find(|(k, _)| *k == TOKEN_COOKIE)
        .map(|(_, v)| v)
}

#[derive(Deserialize)]
struct Login {
    token: Option<String>,
}

async fn auth(State(app): State<App>, req: Request, next: Next) -> Response {
    let Some(token) = &app.token else {
        return next.run(req).await;
    };
    if presented(req.headers()).is_some_and(|t| token.matches(t)) {
        return next.run(req).await;
    }
    if req.uri().path() == "/" {
        let login = Query::<Login>::try_from_uri(req.uri()).ok();
        if let Some(t) = login.and_then(|q| q.0.token) {
            if token.matches(&t) {
                let secure = if app.tls { "; Secure" } else { "" };
                let cookie =
                    format!("{TOKEN_COOKIE}={t}; Path=/; HttpOnly; SameSite=Strict{secure}");
                return Response::builder()
                    .status(StatusCode::SEE_OTHER)
                    .header(header::LOCATION, "/")
                    .header(header::SET_COOKIE, cookie)
                    .header(header::CACHE_CONTROL, "no-store")
                    .body(Body::empty())
                    .unwrap_or_default();
            }
        }
        let page = "<!doctype html><meta charset=utf-8><title>daf: token required</title>\
            <p>This view needs its access token: open <code>/?token=TOKEN</code> once \
            (the token is the first line of <code>[http] token_file</code>).</p>";
        let mut r = (StatusCode::UNAUTHORIZED, axum::response::Html(page)).into_response();
        r.headers_mut().insert(
            header::WWW_AUTHENTICATE,
            HeaderValue::from_static("Bearer realm=\"daf\""),
        );
        return r;
    }
    let mut r = error(
        StatusCode::UNAUTHORIZED,
        "a bearer token is required: send `Authorization: Bearer TOKEN`",
    );
    r.headers_mut().insert(
        header::WWW_AUTHENTICATE,
        HeaderValue::from_static("Bearer realm=\"daf\""),
    );
    r
}

/// An embedded file, with an ETag so a browser revalidates cheaply.
fn serve_asset(a: &Asset, headers: &HeaderMap) -> Response {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    a.body.hash(&mut h);
    let etag = format!("\"{:016x}\"", h.finish());
    let cached = headers
        .get(header::IF_NONE_MATCH)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.split(',').any(|t| t.trim() == etag));
    let status = if cached {
        StatusCode::NOT_MODIFIED
    } else {
        StatusCode::OK
    };
    let body = if cached { &[][..] } else { a.body };
    (
        status,
        [
            (header::CONTENT_TYPE, a.content_type.to_string()),
            (header::CACHE_CONTROL, "no-cache".to_string()),
            (header::ETAG, etag),
        ],
        body,
    )
        .into_response()
}

async fn index(headers: HeaderMap) -> Response {
    serve_asset(&ASSETS[0], &headers)
}

async fn asset(Path(file): Path<String>, headers: HeaderMap) -> Response {
    match ASSETS[1..].iter().find(|a| a.name == file) {
        Some(a) => serve_asset(a, &headers),
        None => error(StatusCode::NOT_FOUND, format!("no asset {file:?}")),
    }
}

async fn not_found(req: Request) -> Response {
    error(
        StatusCode::NOT_FOUND,
        format!("no route {} (see /)", req.uri().path()),
    )
}

async fn metrics(State(app): State<App>) -> Response {
    (
        [
            (
                header::CONTENT_TYPE,
                "application/openmetrics-text; version=1.0.0; charset=utf-8",
            ),
            (header::CACHE_CONTROL, "no-store"),
        ],
        app.state.metrics_text(),
    )
        .into_response()
}

async fn status(State(app): State<App>) -> Response {
    match app.state.status() {
        Some((s, _)) => (no_store(), Json(&*s)).into_response(),
        None => error(
            StatusCode::SERVICE_UNAVAILABLE,
            "no status yet: the agent has not reported since it started",
        ),
    }
}

async fn healthz(State(app): State<App>) -> Response {
    let (code, text) = match app.state.status() {
        Some((_, age)) if age <= STATUS_STALE_AFTER => (StatusCode::OK, "ok\n".to_string()),
        Some((_, age)) => (
            StatusCode::SERVICE_UNAVAILABLE,
            format!(
                "stale: no status from the publication loop for {:.0} s\n",
                age.as_secs_f64()
            ),
        ),
        None => (
            StatusCode::SERVICE_UNAVAILABLE,
            "starting: no status yet\n".to_string(),
        ),
    };
    (code, no_store(), text).into_response()
}

#[derive(Deserialize)]
struct EventsQuery {
    since_id: Option<u64>,
    limit: Option<usize>,
}

async fn events(State(app): State<App>, q: Result<Query<EventsQuery>, QueryRejection>) -> Response {
    let q = match q {
        Ok(Query(q)) => q,
        Err(e) => return error(StatusCode::BAD_REQUEST, e.body_text()),
    };
    let limit = q.limit.unwrap_or(DEFAULT_EVENTS_LIMIT);
    if !(1..=MAX_EVENTS_LIMIT).contains(&limit) {
        return error(
            StatusCode::BAD_REQUEST,
            format!("limit must be 1 to {MAX_EVENTS_LIMIT}, got {limit}"),
        );
    }
    let since_id = q.since_id.unwrap_or(0);
    let mut page = app.state.events_since(since_id, limit);
    if let Some(source) = app.state.history_for(since_id) {
        // Before this process's first event, or evicted: the journal and results directory.
        let hq = HistoryQuery {
            since_id: Some(since_id),
            limit,
        };
        match tokio::task::spawn_blocking(move || source.read(&hq)).await {
            Ok(Ok(h)) => page.merge_history(h, limit),
            Ok(Err(e)) => {
                tracing::warn!(error = %e, "/api/events: history not read");
                page.damaged.push(e.to_string());
            }
            Err(e) => return error(StatusCode::INTERNAL_SERVER_ERROR, e.to_string()),
        }
    }
    (no_store(), Json(page)).into_response()
}

async fn trace(State(app): State<App>, id: Result<Path<u64>, PathRejection>) -> Response {
    let id = match id {
        Ok(Path(id)) => id,
        Err(e) => {
            return error(
                StatusCode::BAD_REQUEST,
                format!("the event id must be a number: {}", e.body_text()),
            )
        }
    };
    match app.state.trace(id) {
        Some(t) => (no_store(), Json(&*t)).into_response(),
        None if app.state.has_event(id) => error(
            StatusCode::NOT_FOUND,
            format!(
                "event {id}: no evidence window kept (only the newest [http] history_traces are)"
            ),
        ),
        None => error(StatusCode::NOT_FOUND, format!("event {id} is not held")),
    }
}

async fn alerts(State(app): State<App>) -> Response {
    let alerts = app.state.alerts();
    let alerts: Vec<&crate::signal::Alert> = alerts.iter().map(|a| &**a).collect();
    (no_store(), Json(alerts)).into_response()
}

async fn modal(State(app): State<App>) -> Response {
    (no_store(), Json(app.state.modal_history())).into_response()
}
