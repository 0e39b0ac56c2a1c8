//! `pneubench view --connect URL [--listen 127.0.0.1:PORT] [--allow-remote] [--config
//! CONFIG.toml] [--out DIR]`, or `pneubench view --open DIR_OR_TRACE`: the bench in a browser.

use crate::board::FramingArg;
use crate::output::Transaction;
use anyhow::Context;
use pneubench_host::Client;
use pneubench_sim::Config;
use std::io::Write;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

/// How long an interrupted view waits for its run in progress to be stopped and written.
const SHUTDOWN_WAIT: Duration = Duration::from_secs(10);

/// Arguments of `view`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The board: tcp://HOST:PORT or serial:///dev/ttyX?baud=N.
    #[arg(long, required_unless_present = "open", conflicts_with = "open")]
    connect: Option<String>,
    /// Review a finished run (trace.csv, or a directory with one) or a campaign's runs.
    #[arg(long)]
    open: Option<PathBuf>,
    /// Serve HTTP on this address (port 0 picks a free one).
    #[arg(long, default_value = "127.0.0.1:8350")]
    listen: String,
    /// Allow an address other than loopback (controls still need the token).
    #[arg(long)]
    allow_remote: bool,
    /// Base experiment for the page's controls: scheme, gains, estimator, rate, metrics.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Where each run's trace.csv, metrics.json and manifest.json go (DIR/run-NNN/, the
    /// first number not yet there; each run is one output set, written as `host run` writes
    /// its --out).
    #[arg(long, default_value = "view-runs")]
    out: PathBuf,
    /// Frame format.
    #[arg(long, value_enum, default_value = "checksum")]
    framing: FramingArg,
    /// Reply timeout per attempt, ms.
    #[arg(long, default_value_t = 500)]
    timeout_ms: u64,
}

/// Runs `view` until the process is ended.
pub fn run(args: Args) -> anyhow::Result<()> {
    let address: SocketAddr = args
        .listen
        .parse()
        .with_context(|| format!("--listen {}: not an IP address and port", args.listen))?;
    anyhow::ensure!(
        address.ip().is_loopback() || args.allow_remote,
        "--listen {address} is not a loopback address; add --allow-remote to serve other machines (controls still need the token)"
    );
    let token = pneubench_view::new_token().context("cannot read the OS's randomness")?;
    let state = if let Some(path) = &args.open {
        let review = pneubench_view::Review::open(path).map_err(anyhow::Error::msg)?;
        pneubench_view::reviewing(review, token.clone())
    } else {
        let url = args.connect.as_deref().unwrap_or_default();
        let base = match &args.config {
            Some(path) => Config::from_path(path)?,
            None => Config::default(),
        };
        // The base must be valid on its own: every start and gain change is merged into it.
        pneubench_sim::Experiment::from_config(&base, "the base config")?;
        let timeout = Duration::from_millis(args.timeout_ms.max(1));
        let link = pneubench_link::connect(url, timeout)?;
        let mut client = Client::new(link, args.framing.framing());
        client.timeout = timeout;
        client.ping().with_context(|| format!("pinging {url}"))?;
        let writer = Box::new(Runs::new(&args.out));
        let state = pneubench_view::live(client, base, url, writer, token.clone());
        interrupt_finishes_the_run(Arc::clone(&state))?;
        state
    };
    pneubench_view::serve_blocking(&address.to_string(), state, |bound| {
        let mut out = std::io::stdout();
        let _ = writeln!(out, "view on http://{bound}/");
        let _ = writeln!(out, "token: {token}");
        let _ = writeln!(out, "controls: http://{bound}/?token={token}");
        let _ = out.flush();
    })
    .with_context(|| format!("serving on {address}"))
}

/// On SIGINT/SIGTERM: the run in progress is stopped on the board and written as a complete
/// set (or, if that cannot be done in time, its partial files are removed), the terminal is
/// told which, and the process exits with status 130.
fn interrupt_finishes_the_run(state: Arc<pneubench_view::AppState>) -> anyhow::Result<()> {
    crate::output::on_interrupt(move || {
        let what = pneubench_view::shut_down(&state, SHUTDOWN_WAIT);
        // Not `eprintln!`: a closed stderr must not panic the signal handler.
        let _ = writeln!(std::io::stderr(), "view interrupted: {what}");
    });
    crate::output::install_signal_handler()
}

/// The view's runs: `DIR/run-NNN/`, each one output transaction.
struct Runs {
    out: PathBuf,
    next: u32,
}

impl Runs {
    fn new(out: &Path) -> Self {
        Self {
            out: out.to_path_buf(),
            next: 1,
        }
    }

    /// The next `run-NNN` not yet in `out` (a run of an earlier view is never replaced).
    fn next_name(&mut self) -> String {
        loop {
            let name = format!("run-{:03}", self.next);
            self.next += 1;
            let taken = std::fs::symlink_metadata(self.out.join(&name)).is_ok()
                || std::fs::symlink_metadata(self.out.join(format!(".{name}.lock"))).is_ok();
            if !taken {
                return name;
            }
        }
    }
}

impl pneubench_view::RunWriter for Runs {
    fn write_run(&mut self, files: &[(&str, Vec<u8>)]) -> Result<PathBuf, String> {
        let name = self.next_name();
        let target = self.out.join(name);
        let write = || -> anyhow::Result<()> {
            let transaction = Transaction::dir(&target)?;
            for (name, bytes) in files {
                transaction.write(name, bytes)?;
            }
            transaction.commit()
        };
        write().map_err(|e| format!("{e:#}"))?;
        Ok(target)
    }
}
