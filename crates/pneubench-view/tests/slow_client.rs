//! A browser that stops reading never holds up the sender: the broadcast queue keeps the newest
//! batches, the client misses the rest, and the misses are counted when it reads again.

use axum::body::Body;
use axum::http::Request;
use http_body_util::BodyExt;
use pneubench_sim::Config;
use pneubench_view::{AppState, CLIENT_QUEUE, Snapshot, router};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use tower::ServiceExt;

#[tokio::test]
async fn a_stalled_client_loses_batches_and_they_are_counted() {
    let (batches, _) = tokio::sync::broadcast::channel(CLIENT_QUEUE);
    let state = Arc::new(AppState {
        token: "t".into(),
        jobs: None,
        snapshot: Arc::new(Mutex::new(Snapshot::default())),
        base: Mutex::new(Config::default()),
        batches: batches.clone(),
        clients: AtomicU64::new(0),
        dropped_batches: AtomicU64::new(0),
        refused: AtomicU64::new(0),
        review: None,
    });
    let response = router(Arc::clone(&state))
        .oneshot(Request::get("/api/stream").body(Body::empty()).unwrap())
        .await
        .unwrap();
    assert_eq!(response.status(), 200);
    assert_eq!(state.clients.load(Ordering::Relaxed), 1);
    let mut body = response.into_body();
    // The client reads nothing while 100 batches go out: no send waits or fails.
    let sent = 100;
    for i in 0..sent {
        batches.send(Arc::from(format!("{{\"n\":{i}}}"))).unwrap();
    }
    // It reads again: the oldest it still gets is the first of the newest CLIENT_QUEUE.
    let frame = body.frame().await.unwrap().unwrap();
    let text = String::from_utf8(frame.into_data().unwrap().to_vec()).unwrap();
    let first_kept = sent - CLIENT_QUEUE;
    assert!(text.contains(&format!("{{\"n\":{first_kept}}}")), "{text}");
    assert_eq!(
        state.dropped_batches.load(Ordering::Relaxed),
        first_kept as u64
    );
    drop(body);
    assert_eq!(
        state.clients.load(Ordering::Relaxed),
        0,
        "a gone client is not counted"
    );
}
