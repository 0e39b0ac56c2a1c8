//! The campaign run loop in bounded memory.
//!
//! Worker threads take runs in run order from a shared counter, simulate them, write each
//! trace (when asked) and hand the finished runs to the caller's thread, which receives them
//! strictly in run order whatever order they finish in (a reorder buffer). A worker does not
//! start run `i` until run `i - window` has been handed over, so the buffer never holds more
//! than `window` runs, and a run's trace is dropped as soon as it is written unless the caller
//! keeps it (the runs a report draws). A run's spec is built when the run starts (for a
//! [`crate::campaign::Plan`]) and dropped once handed over, so memory is independent of the
//! number of runs.
//!
//! A shard (`K/N`) runs the runs whose index `i` has `i % N == K - 1`, in run order.

use crate::campaign::{Campaign, CampaignError, ResultsKind, RunSet, RunSpec};
use crate::faults::FaultOutcome;
use pneubench_sim::Outcome;
use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Condvar, Mutex, mpsc};

/// The most worker threads a campaign runs with; more are refused by the CLI and clamped here.
pub const MAX_THREADS: usize = 1024;

/// Which per-run trace files a campaign writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TraceOutput {
    /// No trace files: no trace is formatted (the report still draws the runs it keeps).
    None,
    /// `runs/<id>.csv` for every run.
    #[default]
    Csv,
    /// `runs/<id>.npy` for every run (see [`pneubench_sim::Trace::to_npy_bytes`]).
    Npy,
}

impl TraceOutput {
    /// Its `--trace` name: `none`, `csv` or `npy`.
    pub fn name(self) -> &'static str {
        match self {
            Self::None => "none",
            Self::Csv => "csv",
            Self::Npy => "npy",
        }
    }

    /// A run's trace file name, `<id>.csv` or `<id>.npy`, and its bytes (`None` for no trace).
    pub fn file(self, id: &str, trace: &pneubench_sim::Trace) -> Option<(String, Vec<u8>)> {
        match self {
            Self::None => None,
            Self::Csv => Some((format!("{id}.csv"), trace.to_csv_bytes())),
            Self::Npy => Some((format!("{id}.npy"), trace.to_npy_bytes())),
        }
    }
}

/// How to run a campaign.
pub struct RunOptions<'a> {
    /// Where the trace files go (`runs/`), and whether they are written.
    pub traces: Option<(&'a Path, TraceOutput)>,
    /// Whether run `index` keeps its trace in memory for the caller.
    pub keep_trace: &'a (dyn Fn(usize) -> bool + Sync),
    /// Set it to stop: no new run starts.
    pub cancel: &'a AtomicBool,
    /// Worker threads (at least 1).
    pub threads: usize,
    /// Called after each run.
    pub progress: &'a (dyn Fn() + Sync),
}

/// A finished run, handed over in run order.
#[derive(Debug)]
pub struct Finished<'c> {
    /// Its index in the campaign's run order.
    pub index: usize,
    /// What was run.
    pub spec: Cow<'c, RunSpec>,
    /// Its metrics, and its trace when kept (empty otherwise).
    pub outcome: Outcome,
    /// For a faults campaign: detection, safe state and excursion (computed from the trace).
    pub fault: Option<FaultOutcome>,
}

struct Window {
    next: usize,
    handed: usize,
    stop: bool,
}

type Ran<'c> = Result<(Cow<'c, RunSpec>, Outcome, Option<FaultOutcome>), CampaignError>;
type Message<'c> = (usize, Ran<'c>);

/// Which runs of a campaign to run: shard `k` (1-based) of `n`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// This shard, from 1 to `n`.
    pub k: usize,
    /// Shards in all.
    pub n: usize,
}

impl Shard {
    /// The whole campaign.
    pub const ALL: Shard = Shard { k: 1, n: 1 };

    /// How many of `total` runs this shard has.
    pub fn count(self, total: usize) -> usize {
        (total + self.n - self.k) / self.n
    }

    /// The run index of this shard's `position`-th run.
    pub fn index(self, position: usize) -> usize {
        position * self.n + self.k - 1
    }
}

impl Campaign {
    /// Runs every run on `options.threads` workers and calls `consume` for each, in run order,
    /// on the calling thread. Stops at the first error (of a run or of `consume`), or when
    /// `options.cancel` is set (then an error says how many runs were done).
    pub fn run_streaming<'c>(
        &'c self,
        options: &RunOptions<'_>,
        consume: impl FnMut(Finished<'c>) -> Result<(), CampaignError>,
    ) -> Result<(), CampaignError> {
        run_streaming(self, Shard::ALL, options, consume)
    }
}

/// Runs one shard of `set`'s runs (all of them with [`Shard::ALL`]) on `options.threads`
/// workers and calls `consume` for each, in run order, on the calling thread (see
/// [`Campaign::run_streaming`]).
pub fn run_streaming<'c, S: RunSet + ?Sized>(
    set: &'c S,
    shard: Shard,
    options: &RunOptions<'_>,
    mut consume: impl FnMut(Finished<'c>) -> Result<(), CampaignError>,
) -> Result<(), CampaignError> {
    {
        let total = shard.count(set.run_count());
        // Never more workers than runs, nor than MAX_THREADS (a thread each is spawned).
        let threads = options.threads.clamp(1, MAX_THREADS).min(total.max(1));
        let window = 4 * threads + 16;
        let shared = Mutex::new(Window {
            next: 0,
            handed: 0,
            stop: false,
        });
        let wake = Condvar::new();
        let (sender, receiver) = mpsc::channel::<Message<'c>>();
        let faults = set.meta().results == ResultsKind::Faults;
        std::thread::scope(|scope| {
            for _ in 0..threads {
                let sender = sender.clone();
                let (shared, wake) = (&shared, &wake);
                scope.spawn(move || {
                    loop {
                        let index = {
                            let mut w = shared.lock().unwrap_or_else(|p| p.into_inner());
                            while !w.stop && w.next < total && w.next >= w.handed + window {
                                w = wake.wait(w).unwrap_or_else(|p| p.into_inner());
                            }
                            if w.stop || w.next >= total || options.cancel.load(Ordering::Relaxed) {
                                break;
                            }
                            w.next += 1;
                            w.next - 1
                        };
                        let result = run_one(set, shard.index(index), options, faults);
                        (options.progress)();
                        if sender.send((index, result)).is_err() {
                            break;
                        }
                    }
                });
            }
            drop(sender);
            let mut pending: BTreeMap<usize, Ran<'c>> = BTreeMap::new();
            let mut handed = 0;
            let mut failure = None;
            let stop = |failure: Option<CampaignError>| {
                shared.lock().unwrap_or_else(|p| p.into_inner()).stop = true;
                wake.notify_all();
                failure
            };
            for (index, result) in receiver.iter() {
                if failure.is_some() {
                    continue;
                }
                pending.insert(index, result);
                while let Some(result) = pending.remove(&handed) {
                    let step = result.and_then(|(spec, outcome, fault)| {
                        consume(Finished {
                            index: shard.index(handed),
                            spec,
                            outcome,
                            fault,
                        })
                    });
                    if let Err(e) = step {
                        failure = stop(Some(e));
                        break;
                    }
                    handed += 1;
                    shared.lock().unwrap_or_else(|p| p.into_inner()).handed = handed;
                    wake.notify_all();
                }
            }
            if let Some(e) = failure {
                return Err(e);
            }
            if handed < total {
                let _ = stop(None);
                return Err(CampaignError::Write {
                    path: "<campaign>".into(),
                    cause: format!("interrupted after {handed} of {total} runs"),
                });
            }
            Ok(())
        })
    }
}

fn run_one<'c, S: RunSet + ?Sized>(
    set: &'c S,
    index: usize,
    options: &RunOptions<'_>,
    faults: bool,
) -> Ran<'c> {
    let spec = set.spec(index)?;
    let mut outcome = spec.experiment.simulate();
    if let Some((dir, kind)) = options.traces
        && let Some((name, bytes)) = kind.file(&spec.id, &outcome.trace)
    {
        let path = dir.join(name);
        std::fs::write(&path, bytes).map_err(|e| CampaignError::Write {
            path: path.display().to_string(),
            cause: e.to_string(),
        })?;
    }
    let fault = faults.then(|| crate::faults::outcome_of(&spec, &outcome.trace.rows));
    if !(options.keep_trace)(index) {
        outcome.trace = pneubench_sim::Trace::default();
    }
    Ok((spec, outcome, fault))
}
