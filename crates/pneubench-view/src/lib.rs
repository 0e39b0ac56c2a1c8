//! # pneubench-view
//!
//! The bench, live in a browser. `pneubench view` connects the host's [`Client`] to a board
//! and serves one page (all assets embedded: the page, its script, and uPlot 1.6 vendored from
//! npm with its MIT licence; no CDN) with the run's position and reference, error against the
//! 0.1 mm band, sliding variable, chamber pressures, valve voltages, load cell and lock state,
//! and the run's status (scheme and gains, fault in words, samples received, lost,
//! duplicated, the board's lateness).
//!
//! One thread owns the client (the [`worker`]): it receives every sample at full rate and
//! hands each run's `trace.csv` and `metrics.json`, when it ends, to a [`RunWriter`] (the
//! CLI's writes each run as one output transaction with its `manifest.json`, as `pneubench
//! host run` does; [`shut_down`] ends a run in progress into a complete set when the process
//! is interrupted), and sends the page a display-decimated batch every 25 ms through a broadcast channel
//! that never blocks it: a browser that cannot keep up misses batches (counted in
//! `view_dropped_batches`). Any number of browsers watch at once.
//!
//! Controls are `POST`s under `/api/` and need the token made at start-up from the OS's
//! randomness (`getrandom`): without one the answer is 401, with a wrong one 403. Every
//! start and gain change is the base config with the request's `controller`, `trajectory`
//! and `run` keys merged in, validated as a config file is, before it reaches the board.
//! The server binds 127.0.0.1 unless told otherwise (the command line asks for an explicit
//! `--allow-remote`).

mod review;
mod server;
mod snapshot;
mod watch;
pub mod worker;

pub use review::Review;
pub use server::{AppState, patched, router};
pub use snapshot::{Gains, Lateness, LivePoint, Snapshot};
pub use watch::{Feed, watching};
pub use worker::RunWriter;

use pneubench_host::Client;
use pneubench_link::Link;
use pneubench_sim::Config;
use std::sync::atomic::AtomicU64;
use std::sync::mpsc::TrySendError;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::{broadcast, oneshot};

/// Batches a stream client may fall behind before it misses some.
pub const CLIENT_QUEUE: usize = 64;
/// Controls waiting for the board thread before a new one is refused.
pub const CONTROL_QUEUE: usize = 16;

/// A new control token: 128 bits from the OS's randomness, as 32 hex digits.
pub fn new_token() -> Result<String, getrandom::Error> {
    let mut bytes = [0u8; 16];
    getrandom::fill(&mut bytes)?;
    Ok(bytes.iter().map(|b| format!("{b:02x}")).collect())
}

/// Starts the board thread over `client` and returns the server's state. Each run, when it
/// ends, goes to `writer`.
pub fn live<L: Link + Send + 'static>(
    client: Client<L>,
    base: Config,
    connect: &str,
    writer: Box<dyn RunWriter>,
    token: String,
) -> Arc<AppState> {
    let snapshot = Arc::new(Mutex::new(Snapshot {
        mode: "live".into(),
        connect: connect.to_string(),
        fault: "unknown".into(),
        board_state: "unknown".into(),
        ..Snapshot::default()
    }));
    let (batches, _) = broadcast::channel(CLIENT_QUEUE);
    let (jobs, receiver) = std::sync::mpsc::sync_channel(CONTROL_QUEUE);
    let worker = worker::Worker::new(client, Arc::clone(&snapshot), batches.clone(), writer);
    std::thread::Builder::new()
        .name("pneubench-view-board".into())
        .spawn(move || worker.run(receiver))
        .expect("a thread for the board");
    Arc::new(AppState {
        token,
        jobs: Some(jobs),
        snapshot,
        base: Mutex::new(base),
        batches,
        clients: AtomicU64::new(0),
        dropped_batches: AtomicU64::new(0),
        refused: AtomicU64::new(0),
        review: None,
    })
}

/// For a process that is ending (SIGINT, SIGTERM): asks the board thread to stop the run in
/// progress and write what it received as a complete set, waits for it up to `timeout`, and
/// says what was done. The board thread serves no control after it. Blocking: call it from a
/// signal handler's thread, not from the server's runtime.
pub fn shut_down(state: &AppState, timeout: Duration) -> String {
    let Some(jobs) = &state.jobs else {
        return "no board, no run".into();
    };
    let deadline = Instant::now() + timeout;
    let (reply, mut answer) = oneshot::channel();
    let mut job = worker::Job {
        command: worker::Command::Shutdown,
        reply,
    };
    loop {
        match jobs.try_send(job) {
            Ok(()) => break,
            Err(TrySendError::Disconnected(_)) => return "the board thread had ended".into(),
            Err(TrySendError::Full(back)) if Instant::now() < deadline => {
                job = back;
                std::thread::sleep(Duration::from_millis(5));
            }
            Err(TrySendError::Full(_)) => return "the board thread did not answer".into(),
        }
    }
    loop {
        match answer.try_recv() {
            Ok(Ok(what) | Err(what)) => return what,
            Err(oneshot::error::TryRecvError::Closed) => {
                return "the board thread ended without an answer".into();
            }
            Err(oneshot::error::TryRecvError::Empty) if Instant::now() < deadline => {
                std::thread::sleep(Duration::from_millis(5));
            }
            Err(oneshot::error::TryRecvError::Empty) => {
                return "the board thread did not answer in time".into();
            }
        }
    }
}

/// The server's state for reviewing finished runs (no board, no controls).
pub fn reviewing(review: Review, token: String) -> Arc<AppState> {
    let (batches, _) = broadcast::channel(1);
    Arc::new(AppState {
        token,
        jobs: None,
        snapshot: Arc::new(Mutex::new(Snapshot {
            mode: "review".into(),
            ..Snapshot::default()
        })),
        base: Mutex::new(Config::default()),
        batches,
        clients: AtomicU64::new(0),
        dropped_batches: AtomicU64::new(0),
        refused: AtomicU64::new(0),
        review: Some(review),
    })
}

/// Serves `state` on `listener` until the process ends.
pub async fn serve(listener: tokio::net::TcpListener, state: Arc<AppState>) -> std::io::Result<()> {
    axum::serve(listener, router(state)).await
}

/// Binds `address`, calls `bound` with the address it got (port 0 picks a free one), and
/// serves `state` on a runtime of its own until the process ends.
pub fn serve_blocking(
    address: &str,
    state: Arc<AppState>,
    bound: impl FnOnce(std::net::SocketAddr),
) -> std::io::Result<()> {
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    runtime.block_on(async move {
        let listener = tokio::net::TcpListener::bind(address).await?;
        bound(listener.local_addr()?);
        serve(listener, state).await
    })
}
