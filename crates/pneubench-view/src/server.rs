//! The HTTP side: the page and its assets (embedded), `GET /api/status`, the live stream
//! (server-sent events), the review endpoints, and the token-guarded controls.

use crate::review::Review;
use crate::snapshot::Snapshot;
use crate::worker::{Command, Job};
use axum::Router;
use axum::body::Bytes;
use axum::extract::{Query, State};
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use pneubench_sim::{Config, Experiment};
use serde_json::{Value, json};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::sync::{broadcast, oneshot};

const PAGE: &str = include_str!("../assets/index.html");
const APP_JS: &str = include_str!("../assets/app.js");
const UPLOT_JS: &str = include_str!("../assets/uPlot.iife.min.js");
const UPLOT_CSS: &str = include_str!("../assets/uPlot.min.css");
const UPLOT_LICENSE: &str = include_str!("../assets/LICENSE-uPlot");

/// Largest control body accepted, bytes (a point list of a few thousand points).
const MAX_BODY: usize = 1 << 20;

/// What every handler shares.
pub struct AppState {
    /// The control token.
    pub token: String,
    /// Controls to the board thread (`None` in review mode).
    pub jobs: Option<SyncSender<Job>>,
    /// The view's state.
    pub snapshot: Arc<Mutex<Snapshot>>,
    /// The base config every start and gain change is applied to.
    pub base: Mutex<Config>,
    /// Display batches.
    pub batches: broadcast::Sender<Arc<str>>,
    /// Browsers (stream clients) connected now.
    pub clients: AtomicU64,
    /// Batches dropped for slow clients, in all.
    pub dropped_batches: AtomicU64,
    /// Requests refused (no token, wrong token, bad body, bad values).
    pub refused: AtomicU64,
    /// The finished runs to review (`None` in live mode).
    pub review: Option<Review>,
}

/// The router over `state`.
pub fn router(state: Arc<AppState>) -> Router {
    Router::new()
        .route("/", get(page))
        .route("/app.js", get(|| asset(APP_JS, "text/javascript")))
        .route(
            "/uPlot.iife.min.js",
            get(|| asset(UPLOT_JS, "text/javascript")),
        )
        .route("/uPlot.min.css", get(|| asset(UPLOT_CSS, "text/css")))
        .route("/LICENSE-uPlot", get(|| asset(UPLOT_LICENSE, "text/plain")))
        .route("/api/status", get(status))
        .route("/api/stream", get(stream))
        .route("/api/hold", get(hold))
        .route("/api/runs", get(runs))
        .route("/api/trace", get(trace))
        .route("/api/start", post(start))
        .route("/api/stop", post(|s, h, b| control(s, h, b, Kind::Stop)))
        .route("/api/abort", post(|s, h, b| control(s, h, b, Kind::Abort)))
        .route("/api/clear", post(|s, h, b| control(s, h, b, Kind::Clear)))
        .route("/api/lock", post(|s, h, b| control(s, h, b, Kind::Lock)))
        .route(
            "/api/release",
            post(|s, h, b| control(s, h, b, Kind::Release)),
        )
        .route("/api/gains", post(gains))
        .with_state(state)
}

async fn asset(body: &'static str, kind: &'static str) -> Response {
    ([(header::CONTENT_TYPE, kind)], body).into_response()
}

async fn page() -> Response {
    ([(header::CONTENT_TYPE, "text/html; charset=utf-8")], PAGE).into_response()
}

/// Compares in time independent of where the strings differ.
fn same(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

/// The token a request bears: header `x-pneubench-token`, or `Authorization: Bearer`.
fn given_token(headers: &HeaderMap) -> Option<&str> {
    headers
        .get("x-pneubench-token")
        .and_then(|v| v.to_str().ok())
        .or_else(|| {
            headers
                .get(header::AUTHORIZATION)
                .and_then(|v| v.to_str().ok())
                .and_then(|v| v.strip_prefix("Bearer "))
        })
        .map(str::trim)
}

/// 401 without a token, 403 with a wrong one.
fn authorize(state: &AppState, headers: &HeaderMap) -> Result<(), Response> {
    let refuse = |code: StatusCode, why: &str| {
        state.refused.fetch_add(1, Ordering::Relaxed);
        Err((code, axum::Json(json!({ "error": why }))).into_response())
    };
    match given_token(headers) {
        None => refuse(StatusCode::UNAUTHORIZED, "this control needs the token"),
        Some(t) if same(t.as_bytes(), state.token.as_bytes()) => Ok(()),
        Some(_) => refuse(StatusCode::FORBIDDEN, "wrong token"),
    }
}

fn is_authorized(state: &AppState, headers: &HeaderMap) -> bool {
    given_token(headers).is_some_and(|t| same(t.as_bytes(), state.token.as_bytes()))
}

fn bad(state: &AppState, code: StatusCode, why: String) -> Response {
    state.refused.fetch_add(1, Ordering::Relaxed);
    (code, axum::Json(json!({ "error": why }))).into_response()
}

async fn status(State(state): State<Arc<AppState>>, headers: HeaderMap) -> Response {
    let snap = state.snapshot.lock().expect("snapshot").clone();
    let mut value = serde_json::to_value(&snap).unwrap_or(Value::Null);
    if let Value::Object(map) = &mut value {
        map.insert(
            "viewers".into(),
            json!(state.clients.load(Ordering::Relaxed)),
        );
        map.insert(
            "view_dropped_batches".into(),
            json!(state.dropped_batches.load(Ordering::Relaxed)),
        );
        map.insert(
            "refused_requests".into(),
            json!(state.refused.load(Ordering::Relaxed)),
        );
        map.insert(
            "control".into(),
            json!(state.jobs.is_some() && is_authorized(&state, &headers)),
        );
        map.insert(
            "display_rate_hz".into(),
            json!(crate::worker::DISPLAY_RATE_HZ),
        );
    }
    axum::Json(value).into_response()
}

/// Counts a stream client for as long as it is connected.
struct Watcher(Arc<AppState>);

impl Drop for Watcher {
    fn drop(&mut self) {
        self.0.clients.fetch_sub(1, Ordering::Relaxed);
    }
}

async fn stream(State(state): State<Arc<AppState>>) -> Response {
    let receiver = state.batches.subscribe();
    state.clients.fetch_add(1, Ordering::Relaxed);
    let watcher = Watcher(Arc::clone(&state));
    let events =
        futures_util::stream::unfold((receiver, watcher), |(mut receiver, watcher)| async move {
            loop {
                match receiver.recv().await {
                    Ok(batch) => {
                        let event = Event::default().data(batch.as_ref());
                        return Some((
                            Ok::<_, std::convert::Infallible>(event),
                            (receiver, watcher),
                        ));
                    }
                    Err(broadcast::error::RecvError::Lagged(n)) => {
                        watcher.0.dropped_batches.fetch_add(n, Ordering::Relaxed);
                    }
                    Err(broadcast::error::RecvError::Closed) => return None,
                }
            }
        });
    Sse::new(events)
        .keep_alive(KeepAlive::default())
        .into_response()
}

/// Answers after `ms` milliseconds (at most 60 s): a page can hold a headless browser's
/// screenshot until its stream has run, by loading an image from here.
async fn hold(Query(q): Query<std::collections::HashMap<String, String>>) -> Response {
    let ms = q
        .get("ms")
        .and_then(|v| v.parse::<u64>().ok())
        .unwrap_or(1000)
        .min(60_000);
    tokio::time::sleep(Duration::from_millis(ms)).await;
    // A 1x1 transparent GIF.
    const GIF: &[u8] = b"GIF89a\x01\x00\x01\x00\x80\x00\x00\x00\x00\x00\x00\x00\x00!\xf9\x04\x01\x00\x00\x00\x00,\x00\x00\x00\x00\x01\x00\x01\x00\x00\x02\x02D\x01\x00;";
    ([(header::CONTENT_TYPE, "image/gif")], GIF).into_response()
}

async fn runs(State(state): State<Arc<AppState>>) -> Response {
    match &state.review {
        Some(review) => axum::Json(json!({ "runs": review.names() })).into_response(),
        None => axum::Json(json!({ "runs": [] })).into_response(),
    }
}

async fn trace(
    State(state): State<Arc<AppState>>,
    Query(q): Query<std::collections::HashMap<String, String>>,
) -> Response {
    let Some(review) = &state.review else {
        return bad(&state, StatusCode::NOT_FOUND, "no runs to review".into());
    };
    let name = q.get("run").map(String::as_str).unwrap_or("");
    match review.load(name) {
        Ok(value) => axum::Json(value).into_response(),
        Err(why) => bad(&state, StatusCode::NOT_FOUND, why),
    }
}

/// A JSON object from a control's body.
fn object(state: &AppState, body: &Bytes) -> Result<serde_json::Map<String, Value>, Response> {
    if body.len() > MAX_BODY {
        return Err(bad(
            state,
            StatusCode::PAYLOAD_TOO_LARGE,
            format!("the body is over {MAX_BODY} bytes"),
        ));
    }
    match serde_json::from_slice::<Value>(body) {
        Ok(Value::Object(map)) => Ok(map),
        Ok(_) => Err(bad(
            state,
            StatusCode::BAD_REQUEST,
            "the body must be a JSON object".into(),
        )),
        Err(e) => Err(bad(
            state,
            StatusCode::BAD_REQUEST,
            format!("the body is not JSON: {e}"),
        )),
    }
}

/// The base config with `patch`'s sections merged in (only `controller`, `trajectory` and
/// `run`, key by key), validated as a config file is.
pub fn patched(
    base: &Config,
    patch: &serde_json::Map<String, Value>,
) -> Result<(Config, Experiment), String> {
    let mut value = serde_json::to_value(base).map_err(|e| e.to_string())?;
    for (section, keys) in patch {
        if !matches!(section.as_str(), "controller" | "trajectory" | "run") {
            return Err(format!(
                "unknown section `{section}` (a start takes controller, trajectory and run)"
            ));
        }
        let Value::Object(keys) = keys else {
            return Err(format!("`{section}` must be an object"));
        };
        let target = value
            .get_mut(section)
            .and_then(Value::as_object_mut)
            .ok_or_else(|| format!("the base config has no `{section}`"))?;
        for (key, v) in keys {
            target.insert(key.clone(), v.clone());
        }
    }
    let config: Config =
        serde_json::from_value(value).map_err(|e| format!("in the request: {e}"))?;
    let experiment = Experiment::from_config(&config, "<request>").map_err(|e| e.to_string())?;
    Ok((config, experiment))
}

async fn submit(state: &AppState, command: Command) -> Response {
    let Some(jobs) = &state.jobs else {
        return bad(
            state,
            StatusCode::NOT_FOUND,
            "this view has no controls (a review, or a watched `host run`)".into(),
        );
    };
    let (reply, answer) = oneshot::channel();
    match jobs.try_send(Job { command, reply }) {
        Ok(()) => {}
        Err(TrySendError::Full(_)) => {
            return bad(
                state,
                StatusCode::SERVICE_UNAVAILABLE,
                "controls queue full; try again".into(),
            );
        }
        Err(TrySendError::Disconnected(_)) => {
            return bad(
                state,
                StatusCode::SERVICE_UNAVAILABLE,
                "the board thread is gone".into(),
            );
        }
    }
    match tokio::time::timeout(Duration::from_secs(20), answer).await {
        Ok(Ok(Ok(done))) => axum::Json(json!({ "ok": done })).into_response(),
        Ok(Ok(Err(why))) => {
            (StatusCode::CONFLICT, axum::Json(json!({ "error": why }))).into_response()
        }
        _ => (
            StatusCode::GATEWAY_TIMEOUT,
            axum::Json(json!({ "error": "no answer from the board thread" })),
        )
            .into_response(),
    }
}

async fn start(State(state): State<Arc<AppState>>, headers: HeaderMap, body: Bytes) -> Response {
    if let Err(r) = authorize(&state, &headers) {
        return r;
    }
    let patch = match object(&state, &body) {
        Ok(p) => p,
        Err(r) => return r,
    };
    let checked = patched(&state.base.lock().expect("base"), &patch);
    match checked {
        Ok((_, experiment)) => submit(&state, Command::Start(Box::new(experiment))).await,
        Err(why) => bad(&state, StatusCode::UNPROCESSABLE_ENTITY, why),
    }
}

async fn gains(State(state): State<Arc<AppState>>, headers: HeaderMap, body: Bytes) -> Response {
    if let Err(r) = authorize(&state, &headers) {
        return r;
    }
    let keys = match object(&state, &body) {
        Ok(p) => p,
        Err(r) => return r,
    };
    for key in keys.keys() {
        if !matches!(
            key.as_str(),
            "scheme" | "lambda" | "k" | "boundary" | "exponent" | "zeta"
        ) {
            return bad(
                &state,
                StatusCode::UNPROCESSABLE_ENTITY,
                format!("unknown gain `{key}`"),
            );
        }
    }
    let mut patch = serde_json::Map::new();
    patch.insert("controller".into(), Value::Object(keys));
    let checked = patched(&state.base.lock().expect("base"), &patch);
    match checked {
        Ok((config, experiment)) => {
            // Also the law's own check, as the board's: every gain in range.
            if let Err(e) = experiment.law.gains.validate(experiment.law.scheme) {
                return bad(&state, StatusCode::UNPROCESSABLE_ENTITY, e.to_string());
            }
            let answer = submit(&state, Command::Gains(experiment.law.gains)).await;
            // The next start runs them too, once the board took them.
            if answer.status().is_success() {
                *state.base.lock().expect("base") = config;
            }
            answer
        }
        Err(why) => bad(&state, StatusCode::UNPROCESSABLE_ENTITY, why),
    }
}

#[derive(Clone, Copy)]
enum Kind {
    Stop,
    Abort,
    Clear,
    Lock,
    Release,
}

async fn control(
    State(state): State<Arc<AppState>>,
    headers: HeaderMap,
    _body: Bytes,
    kind: Kind,
) -> Response {
    if let Err(r) = authorize(&state, &headers) {
        return r;
    }
    let command = match kind {
        Kind::Stop => Command::Stop,
        Kind::Abort => Command::Abort,
        Kind::Clear => Command::Clear,
        Kind::Lock => Command::Lock(true),
        Kind::Release => Command::Lock(false),
    };
    submit(&state, command).await
}
