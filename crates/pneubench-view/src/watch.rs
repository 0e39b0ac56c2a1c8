//! A live view of a run that someone else drives (`pneubench host run --view`): the runner
//! owns the client and tells a [`Feed`] each sample as it keeps it (the host's
//! [`Observer`]); the feed decimates for display and hands the page a batch every
//! [`BATCH`] through the same never-blocking broadcast as the live view. No controls: the run
//! is the command line's.

use crate::server::AppState;
use crate::snapshot::{Gains, LivePoint, Snapshot};
use crate::worker::{BATCH, DISPLAY_RATE_HZ};
use pneubench_experiment::{Resolved, TraceRow};
use pneubench_host::{Observer, Progress};
use pneubench_protocol::WireSample;
use pneubench_sim::config::Config;
use std::sync::atomic::AtomicU64;
use std::sync::{Arc, Mutex};
use std::time::Instant;
use tokio::sync::broadcast;

/// Feeds a watched run to the page (see the module's documentation).
pub struct Feed {
    snapshot: Arc<Mutex<Snapshot>>,
    batches: broadcast::Sender<Arc<str>>,
    pending: Vec<LivePoint>,
    display_every: u32,
    last_flush: Instant,
    progress: Progress,
}

/// The server's state for watching a run driven elsewhere, and the feed that drives it.
pub fn watching(connect: &str, token: String) -> (Arc<AppState>, Feed) {
    let snapshot = Arc::new(Mutex::new(Snapshot {
        mode: "host run".into(),
        connect: connect.to_string(),
        link_ok: true,
        board_state: "idle".into(),
        fault: "no fault".into(),
        ..Snapshot::default()
    }));
    let (batches, _) = broadcast::channel(crate::CLIENT_QUEUE);
    let state = Arc::new(AppState {
        token,
        jobs: None,
        snapshot: Arc::clone(&snapshot),
        base: Mutex::new(Config::default()),
        batches: batches.clone(),
        clients: AtomicU64::new(0),
        dropped_batches: AtomicU64::new(0),
        refused: AtomicU64::new(0),
        review: None,
    });
    let feed = Feed {
        snapshot,
        batches,
        pending: Vec::new(),
        display_every: 1,
        last_flush: Instant::now(),
        progress: Progress::default(),
    };
    (state, feed)
}

impl Feed {
    /// Sends the pending display points and the counters to the page.
    fn flush(&mut self) {
        self.last_flush = Instant::now();
        let points = std::mem::take(&mut self.pending);
        let mut snap = self.snapshot.lock().expect("snapshot");
        let p = self.progress;
        snap.update_counts(p.received, p.lost, p.duplicated, p.reordered, 0);
        if let Some(last) = points.last() {
            snap.last = Some(last.clone());
        }
        drop(snap);
        if !points.is_empty() {
            let json = serde_json::json!({ "points": crate::snapshot::columns(&points) });
            // No receiver is not an error: nobody is watching.
            let _ = self.batches.send(Arc::from(json.to_string()));
        }
    }

    /// The run has ended: `what` happened, its trace is at `trace` (if written); the board's
    /// `status` after it, if asked.
    pub fn end(
        &mut self,
        what: &str,
        trace: Option<String>,
        board: Option<&pneubench_protocol::BoardStatus>,
    ) {
        self.flush();
        let mut snap = self.snapshot.lock().expect("snapshot");
        snap.running = false;
        snap.ended = Some(what.to_string());
        snap.trace = trace;
        if let Some(s) = board {
            crate::worker::show_status(&mut snap, s);
        } else {
            snap.board_state = "idle".into();
        }
    }
}

impl Observer for Feed {
    fn started(&mut self, experiment: &Resolved, period_s: f64) {
        self.display_every = ((1.0 / period_s) / DISPLAY_RATE_HZ).round().max(1.0) as u32;
        self.progress = Progress::default();
        self.pending.clear();
        let mut snap = self.snapshot.lock().expect("snapshot");
        snap.running = true;
        snap.runs += 1;
        snap.board_state = "running".into();
        snap.scheme = experiment.law.scheme.name().to_string();
        snap.gains = Gains::of(&experiment.law.gains);
        snap.trajectory = experiment.trajectory.kind_name().to_string();
        snap.duration_s = experiment.periods as f64 * period_s;
        snap.update_counts(0, 0, 0, 0, 0);
        snap.last = None;
        snap.ended = None;
    }

    fn sample(&mut self, sample: &WireSample, row: &TraceRow, progress: &Progress) {
        self.progress = *progress;
        if sample.tick % self.display_every == 0 || sample.is_faulted() {
            self.pending.push(LivePoint::of(row, sample.tick));
        }
        if sample.is_faulted() {
            let mut snap = self.snapshot.lock().expect("snapshot");
            snap.fault_code = sample.fault as u8;
            snap.fault = pneubench_protocol::fault::Described(sample.fault).to_string();
            snap.board_state = "fault".into();
        }
        if self.last_flush.elapsed() >= BATCH {
            self.flush();
        }
    }
}
