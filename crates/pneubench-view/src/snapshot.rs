//! What `GET /api/status` answers and what a display batch carries.

use pneubench_core::SlidingModeGains;
use pneubench_sim::{Experiment, TraceRow};
use serde::Serialize;

/// A law's gains, for the page.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Gains {
    /// `lambda`, 1/s.
    pub lambda: f64,
    /// `k`.
    pub k: f64,
    /// Boundary-layer width, m/s.
    pub boundary: f64,
    /// Scheme 2's exponent.
    pub exponent: f64,
    /// Scheme 3's `zeta`, m/s².
    pub zeta: f64,
}

impl Gains {
    /// The core's gains.
    pub fn of(g: &SlidingModeGains) -> Self {
        Self {
            lambda: g.lambda,
            k: g.k,
            boundary: g.boundary,
            exponent: g.exponent,
            zeta: g.zeta,
        }
    }
}

/// The board's loop lateness (from its `stat`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Lateness {
    /// Median, us.
    pub p50_us: u32,
    /// 99th percentile, us.
    pub p99_us: u32,
    /// Worst, us.
    pub max_us: u32,
    /// Periods started after the next was due.
    pub overruns: u32,
}

/// One displayed sample, in display units.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LivePoint {
    /// The board's tick.
    pub tick: u32,
    /// Time, s.
    pub t_s: f64,
    /// Position, mm.
    pub x_mm: f64,
    /// Reference, mm.
    pub ref_mm: f64,
    /// Error (reference - position), mm.
    pub error_mm: f64,
    /// Sliding variable, m/s.
    pub s: f64,
    /// Chamber pressures, kPa.
    pub p1_kpa: f64,
    /// Chamber 2 pressure, kPa.
    pub p2_kpa: f64,
    /// Valve 1 voltage, V.
    pub valve1_v: f64,
    /// Valve 2 voltage, V.
    pub valve2_v: f64,
    /// Load cell, N.
    pub load_n: f64,
    /// Rod lock engaged.
    pub locked: bool,
    /// Fault code (0 none).
    pub fault_code: u8,
}

impl LivePoint {
    /// The displayed values of a trace row.
    pub fn of(r: &TraceRow, tick: u32) -> Self {
        Self {
            tick,
            t_s: r.t_s,
            x_mm: r.x_m * 1e3,
            ref_mm: r.x_ref_m * 1e3,
            error_mm: r.error_m * 1e3,
            s: r.s,
            p1_kpa: r.p1_pa * 1e-3,
            p2_kpa: r.p2_pa * 1e-3,
            valve1_v: r.valve1_v,
            valve2_v: r.valve2_v,
            load_n: r.load_cell_n,
            locked: r.lock_engaged,
            fault_code: r.fault_code,
        }
    }
}

/// Points as columns (what the plots take).
pub fn columns(points: &[LivePoint]) -> serde_json::Value {
    let col = |f: &dyn Fn(&LivePoint) -> f64| points.iter().map(f).collect::<Vec<f64>>();
    serde_json::json!({
        "tick": points.iter().map(|p| p.tick).collect::<Vec<u32>>(),
        "t_s": col(&|p| p.t_s),
        "x_mm": col(&|p| p.x_mm),
        "ref_mm": col(&|p| p.ref_mm),
        "error_mm": col(&|p| p.error_mm),
        "s": col(&|p| p.s),
        "p1_kpa": col(&|p| p.p1_kpa),
        "p2_kpa": col(&|p| p.p2_kpa),
        "valve1_v": col(&|p| p.valve1_v),
        "valve2_v": col(&|p| p.valve2_v),
        "load_n": col(&|p| p.load_n),
        "locked": points.iter().map(|p| p.locked).collect::<Vec<bool>>(),
    })
}

/// The view's state, as `GET /api/status` answers (the server adds the viewer counts).
#[derive(Debug, Clone, Default, Serialize)]
pub struct Snapshot {
    /// `live` (a board) or `review` (finished runs).
    pub mode: String,
    /// The board's URL.
    pub connect: String,
    /// Whether the last status request was answered.
    pub link_ok: bool,
    /// The board's state: idle, running or fault.
    pub board_state: String,
    /// The board's tick.
    pub board_tick: u32,
    /// The latched fault in words (`no fault` if none).
    pub fault: String,
    /// Its code.
    pub fault_code: u8,
    /// The board's loop lateness.
    pub lateness: Lateness,
    /// Whether the view runs a run now.
    pub running: bool,
    /// The run's scheme.
    pub scheme: String,
    /// The run's gains (or the last set).
    pub gains: Gains,
    /// The run's trajectory kind.
    pub trajectory: String,
    /// The run's duration, s.
    pub duration_s: f64,
    /// Samples received.
    pub received: u64,
    /// Samples expected up to the newest but never received.
    pub lost: u64,
    /// Samples received twice.
    pub duplicated: u64,
    /// Samples that came after a later one.
    pub reordered: u64,
    /// Asynchronous frames the host's queue dropped.
    pub host_dropped: u64,
    /// The newest displayed sample.
    pub last: Option<LivePoint>,
    /// How the last run ended.
    pub ended: Option<String>,
    /// Where the last run's trace went.
    pub trace: Option<String>,
    /// The last error.
    pub last_error: Option<String>,
    /// How many runs the view started.
    pub runs: u64,
}

impl Snapshot {
    /// A new run of `experiment`.
    pub fn begin_run(&mut self, experiment: &Experiment, kind: &str) {
        self.running = true;
        self.runs += 1;
        self.scheme = experiment.law.scheme.name().to_string();
        self.gains = Gains::of(&experiment.law.gains);
        self.trajectory = kind.to_string();
        self.duration_s = experiment.periods as f64 * experiment.period_s;
        self.update_counts(0, 0, 0, 0, 0);
        self.last = None;
        self.ended = None;
        self.last_error = None;
    }

    /// The run's counters.
    pub fn update_counts(&mut self, received: u64, lost: u64, dup: u64, reord: u64, dropped: u64) {
        self.received = received;
        self.lost = lost;
        self.duplicated = dup;
        self.reordered = reord;
        self.host_dropped = dropped;
    }
}
