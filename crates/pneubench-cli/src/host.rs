//! `pneubench host --connect URL (run CONFIG.toml --out DIR [--format json] [--view [--listen
//! ADDR]] | ping | status | clear | stop | abort | reset)`.

use crate::board::FramingArg;
use crate::output::{Format, Transaction};
use anyhow::Context;
use pneubench_core::supervisor::FaultCode;
use pneubench_experiment::{Config, Resolved};
use pneubench_host::{Client, HostRun, ModelSource, RunOptions, Streaming};
use pneubench_protocol::AxisState;
use pneubench_protocol::fault::Described;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// The axis the commands act on (today's board has one).
const AXIS: u8 = 0;

/// Set by the SIGINT/SIGTERM handler: the run in progress tells the board to stop.
static STOP_RUN: AtomicBool = AtomicBool::new(false);
/// Set by the run once it has told the board to stop.
static RUN_STOPPED: AtomicBool = AtomicBool::new(false);
/// Set by the run when it ended with another error after the signal (the board not
/// reached, or refusing): nothing more will be sent.
static RUN_FAILED: AtomicBool = AtomicBool::new(false);
/// How long the handler waits for the run to stop the board before it exits anyway (the
/// board's watchdog then stops it: the host no longer talks to it).
const STOP_WAIT: Duration = Duration::from_secs(3);

/// On SIGINT/SIGTERM during `host run`: before the handler removes the run's partial output
/// and exits with 130, the run tells the board to stop (every axis it started; the valves
/// vent) and turns its stream off; the terminal is told which happened.
pub(crate) fn stop_board_on_interrupt() -> RunCancel {
    crate::output::on_interrupt(|| {
        STOP_RUN.store(true, Ordering::SeqCst);
        let deadline = std::time::Instant::now() + STOP_WAIT;
        let ended = || RUN_STOPPED.load(Ordering::SeqCst) || RUN_FAILED.load(Ordering::SeqCst);
        while !ended() && std::time::Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(5));
        }
        // Not `eprintln!`: a closed stderr must not panic the signal handler.
        let _ = writeln!(
            std::io::stderr(),
            "{}",
            if RUN_STOPPED.load(Ordering::SeqCst) {
                "host interrupted: the board was told to stop (valves vented)"
            } else if RUN_FAILED.load(Ordering::SeqCst) {
                "host interrupted while the board was not answering: nothing was started"
            } else {
                "host interrupted: the board did not confirm the stop in time; its watchdog \
                 stops a run whose host has gone quiet"
            }
        );
    });
    RunCancel(&STOP_RUN)
}

/// The cancel flag of a `host run` ([`RunOptions::cancel`]).
#[derive(Debug, Clone, Copy)]
pub(crate) struct RunCancel(pub &'static AtomicBool);

impl RunCancel {
    /// A run's result, seen from the command: a cancelled run (the signal handler asked for
    /// it, and now owns the exit) tells the handler that the board was stopped and waits for
    /// the process to end. So does any error once the signal came (a ping that timed out
    /// while the handler waited): the handler, not this error, ends the process, with 130.
    pub(crate) fn check<T>(
        self,
        result: Result<T, pneubench_host::HostError>,
    ) -> Result<T, pneubench_host::HostError> {
        let flag = match &result {
            Err(pneubench_host::HostError::Cancelled) => &RUN_STOPPED,
            Err(_) if self.0.load(Ordering::SeqCst) => &RUN_FAILED,
            _ => return result,
        };
        flag.store(true, Ordering::SeqCst);
        loop {
            std::thread::park();
        }
    }
}

/// Arguments of `host`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The board: tcp://HOST:PORT or serial:///dev/ttyX?baud=N.
    #[arg(long)]
    connect: String,
    /// Frame format.
    #[arg(long, value_enum, default_value = "checksum")]
    framing: FramingArg,
    /// Reply timeout per attempt, ms.
    #[arg(long, default_value_t = 500)]
    timeout_ms: u64,
    /// Attempts per synchronous call.
    #[arg(long, default_value_t = 3)]
    attempts: u32,
    #[command(subcommand)]
    action: Action,
}

/// What to do with the board.
#[derive(Debug, clap::Subcommand)]
enum Action {
    /// Reset the board's axis (its rig back to the initial state), configure it from CONFIG,
    /// run the trajectory, write trace.csv and metrics.json. CONFIG's `[plant]` is not the
    /// board's rig (a warning says so); the law's model comes from CONFIG's `[controller]`
    /// model_* keys, or else from the board's default model.
    Run {
        /// The experiment (`[controller]`, `[trajectory]`, `[run]`, `[metrics]`).
        config: PathBuf,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// What to print on stdout.
        #[arg(long, value_enum, default_value = "text")]
        format: Format,
        /// Streaming: the board sends samples by itself (async) or the host asks each (sync).
        #[arg(long, value_enum, default_value = "async")]
        stream: StreamArg,
        /// Asynchronous streaming: one sample every N ticks.
        #[arg(long, default_value_t = 1)]
        decimation: u16,
        /// Serve a live, read-only view of the run in a browser (the page of `pneubench
        /// view`); its address goes to stderr. The run's output is the same without it.
        #[arg(long)]
        view: bool,
        /// The view's address (port 0 picks a free one).
        #[arg(long, default_value = "127.0.0.1:8350", requires = "view")]
        listen: String,
        /// Allow a view address other than loopback.
        #[arg(long, requires = "view")]
        allow_remote: bool,
    },
    /// Ping the board and list its namespaces.
    Ping,
    /// The board's state, latched fault (in words, with its time) and loop timing.
    Status,
    /// Clear a latched fault.
    Clear,
    /// Stop the run; the valves vent.
    Stop,
    /// Abort: valves vented, rod lock engaged, fault `aborted` latched.
    Abort,
    /// Reset: stop, clear the run state and put the rig back to its initial state (the
    /// emulator restores its rig; a real board homes). Refused while a fault is latched.
    Reset,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum StreamArg {
    Async,
    Sync,
}

/// Runs `host`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let timeout = Duration::from_millis(args.timeout_ms.max(1));
    let link = pneubench_link::connect(&args.connect, timeout)?;
    let mut client = Client::new(link, args.framing.framing());
    client.timeout = timeout;
    client.attempts = args.attempts;
    let url = &args.connect;
    match args.action {
        Action::Ping => {
            client.ping().with_context(|| format!("pinging {url}"))?;
            let namespaces = client.namespaces()?;
            println!("{url} answers; namespaces: {}", namespaces.join(" "));
        }
        Action::Status => {
            let s = client
                .status(AXIS)
                .with_context(|| format!("asking {url} for its status"))?;
            let period_s = client.info(AXIS)?.period_s().unwrap_or(0.0);
            let state = match s.state {
                AxisState::Idle => "idle",
                AxisState::Running => "running",
                AxisState::Fault => "fault",
            };
            let fault = match (s.fault, s.fault_tick) {
                (FaultCode::None, _) => "no fault".to_string(),
                (code, Some(tick)) => format!(
                    "fault {} at tick {tick} ({:.3} s); valves vented, rod lock engaged",
                    Described(code),
                    f64::from(tick) * period_s
                ),
                (code, None) => {
                    format!("fault {}; valves vented, rod lock engaged", Described(code))
                }
            };
            println!(
                "state {state}, tick {}, {fault}, lateness p50 {} us, p99 {} us, max {} us, {} overruns, {} samples streamed",
                s.tick,
                s.lateness_p50_us,
                s.lateness_p99_us,
                s.lateness_max_us,
                s.overruns,
                s.samples_sent
            );
        }
        Action::Clear => match client.clear_latched_fault(AXIS)? {
            Some(code) => println!("cleared fault {}", Described(code)),
            None => println!("no fault was latched"),
        },
        Action::Stop => {
            client.stop(AXIS)?;
            println!("stopped; the valves vent");
        }
        Action::Abort => {
            client.abort()?;
            println!("aborted: valves vented, rod lock engaged, fault `aborted` latched");
        }
        Action::Reset => {
            client
                .reset(AXIS)
                .with_context(|| format!("resetting {url}"))?;
            println!("reset: run state cleared, the rig back to its initial state");
        }
        Action::Run {
            config,
            out,
            format,
            stream,
            decimation,
            view,
            listen,
            allow_remote,
        } => {
            anyhow::ensure!(decimation > 0, "--decimation must be at least 1");
            if crate::host_axes::has_axes(&config) {
                // A board of several axes: every axis logged (crate::host_axes).
                anyhow::ensure!(
                    !view,
                    "--view shows one axis: not with a config of [[axes]]"
                );
                let streaming = match stream {
                    StreamArg::Async => Streaming::Asynchronous { decimation },
                    StreamArg::Sync => Streaming::Synchronous,
                };
                return crate::host_axes::run(&mut client, &config, &out, format, streaming, url);
            }
            // --out is checked and locked before the run, so a bad one loses no run's data.
            let transaction = Transaction::dir(&out)?;
            let mut feed = if view {
                Some(start_view(&listen, allow_remote, url)?)
            } else {
                None
            };
            let streaming = match stream {
                StreamArg::Async => Streaming::Asynchronous { decimation },
                StreamArg::Sync => Streaming::Synchronous,
            };
            let (experiment, model) = load(&config)?;
            let cancel = stop_board_on_interrupt();
            let options = RunOptions {
                model,
                cancel: Some(cancel.0),
                ..RunOptions::new(streaming)
            };
            let result = cancel.check(match feed.as_mut() {
                Some(feed) => {
                    pneubench_host::run_observed(&mut client, &experiment, &options, feed)
                }
                None => pneubench_host::run_with(&mut client, &experiment, &options),
            });
            let result = match result {
                Ok(result) => result,
                Err(e) => {
                    if let Some(feed) = feed.as_mut() {
                        feed.end(&format!("the run failed: {e}"), None, None);
                    }
                    return Err(e)
                        .with_context(|| format!("running {} on {url}", config.display()));
                }
            };
            transaction.write("trace.csv", &result.trace.to_csv_bytes())?;
            transaction.write(
                "metrics.json",
                (serde_json::to_string_pretty(&result.metrics)? + "\n").as_bytes(),
            )?;
            transaction.commit()?;
            if let Some(feed) = feed.as_mut() {
                let what = match result.fault {
                    Some(f) => format!("ended by fault {}", Described(f.code)),
                    None => "the run reached its duration".into(),
                };
                let board = client.status(AXIS).ok();
                let trace = out.join("trace.csv").display().to_string();
                feed.end(&what, Some(trace), board.as_ref());
            }
            report(&result, format, url, &out)?;
        }
    }
    Ok(())
}

/// Serves a read-only view of the run on `listen` from a thread of its own; says its address
/// on stderr (stdout is the run's report) once it is bound.
fn start_view(listen: &str, allow_remote: bool, url: &str) -> anyhow::Result<pneubench_view::Feed> {
    let address: std::net::SocketAddr = listen
        .parse()
        .with_context(|| format!("--listen {listen}: not an IP address and port"))?;
    anyhow::ensure!(
        address.ip().is_loopback() || allow_remote,
        "--listen {address} is not a loopback address; add --allow-remote to serve other machines"
    );
    let token = pneubench_view::new_token().context("cannot read the OS's randomness")?;
    let (state, feed) = pneubench_view::watching(url, token);
    let (bound, at) = std::sync::mpsc::channel();
    std::thread::Builder::new()
        .name("pneubench-host-view".into())
        .spawn(move || {
            let told = bound.clone();
            let served = pneubench_view::serve_blocking(&address.to_string(), state, move |a| {
                let _ = told.send(Ok(a));
            });
            if let Err(e) = served {
                let _ = bound.send(Err(e));
            }
        })
        .context("cannot start the view's thread")?;
    match at.recv() {
        Ok(Ok(bound)) => {
            eprintln!("view of the run on http://{bound}/ (read-only)");
            Ok(feed)
        }
        Ok(Err(e)) => Err(e).with_context(|| format!("serving the view on {address}")),
        Err(_) => anyhow::bail!("the view on {address} did not start"),
    }
}

/// The experiment of CONFIG, and where the law's model comes from. Warns about what the board
/// does not take from CONFIG.
fn load(config: &Path) -> anyhow::Result<(Resolved, ModelSource)> {
    let parsed = Config::from_path(config)?;
    let experiment = Resolved::from_config(&parsed, &config.display().to_string())?;
    let table: Option<toml::Table> = std::fs::read_to_string(config)
        .ok()
        .and_then(|text| text.parse().ok());
    let has = |key: &str| table.as_ref().is_some_and(|t| t.contains_key(key));
    if has("plant") || has("faults") {
        eprintln!(
            "warning: {} has a [plant] or [[faults]] section; a board runs on its own rig, so they are ignored (the board's rig is what it is)",
            config.display()
        );
    }
    let c = &parsed.controller;
    let model = if c.model_mass_kg.is_none()
        && c.model_viscous_friction_ns_per_m.is_none()
        && c.model_coulomb_friction_n.is_none()
    {
        ModelSource::Board
    } else {
        ModelSource::Experiment
    };
    Ok((experiment, model))
}

fn report(result: &HostRun, format: Format, url: &str, out: &Path) -> anyhow::Result<()> {
    if let Some(fault) = result.fault {
        eprintln!(
            "fault {} at {:.3} s (tick {}): the supervisor stopped the run, vented both valves and engaged the rod lock; clear it with `pneubench host --connect {url} clear`",
            Described(fault.code),
            result.fault_time_s().unwrap_or(0.0),
            fault.tick
        );
    }
    if result.dropped > 0 {
        eprintln!(
            "warning: the host's receive queue was full and dropped {} samples",
            result.dropped
        );
    }
    match format {
        Format::Json => println!("{}", serde_json::to_string(&result.metrics)?),
        Format::Text => {
            let m = &result.metrics;
            let model = &result.model;
            println!(
                "law model: mass {} kg, viscous friction {} N s/m, Coulomb friction {} N",
                nine_digits(model.mass_kg),
                nine_digits(model.viscous_friction_ns_per_m),
                nine_digits(model.coulomb_friction_n)
            );
            let ended = match result.fault {
                Some(f) => format!(
                    "; ended by fault {} at {:.3} s",
                    f.code.name(),
                    result.fault_time_s().unwrap_or(0.0)
                ),
                None => String::new(),
            };
            println!(
                "{} samples ({} lost, {} duplicated, {} reordered){ended}; time_to_band_s {}; overshoot_mm {}; sse_mm {}",
                result.trace.rows.len(),
                result.lost,
                result.duplicated,
                result.reordered,
                m.time_to_band_s
                    .map_or("none".into(), |t| format!("{t:.3}")),
                m.overshoot_mm.map_or("-".into(), |v| format!("{v:.4}")),
                m.sse_mm.map_or("-".into(), |v| format!("{v:.4}"))
            );
            println!(
                "wrote {}/trace.csv, metrics.json, manifest.json",
                out.display()
            );
        }
    }
    Ok(())
}

/// A value as printed for a person: rounded to nine significant digits, so that the
/// fixed-point round trip of the wire (0.268 kg comes back as 0.26799999999999996) reads as
/// what was set.
fn nine_digits(value: f64) -> f64 {
    if value == 0.0 || !value.is_finite() {
        return value;
    }
    let scale = 10f64.powi(8 - value.abs().log10().floor() as i32);
    (value * scale).round() / scale
}
