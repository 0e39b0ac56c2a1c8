//! `pneubench board [--config CONFIG.toml] (--listen ADDR | --pty) [--pace realtime|lockstep]
//! [--framing checksum|legacy]`: the emulated servo board.

use anyhow::Context;
use pneubench_board::{Emulator, LinkSource, Pace};
use pneubench_link::Link;
use pneubench_protocol::Framing;
use pneubench_sim::{Config, Experiment};
use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Loop pacing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PaceArg {
    /// A tick at every wall-clock period; lateness measured.
    Realtime,
    /// As fast as the host drives it.
    Lockstep,
}

/// Frame format of the link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum FramingArg {
    /// Current Bowler: a trailing data checksum.
    Checksum,
    /// Legacy revision 3: no data checksum.
    Legacy,
}

impl FramingArg {
    /// The core's framing.
    pub fn framing(self) -> Framing {
        match self {
            FramingArg::Checksum => Framing::WithDataChecksum,
            FramingArg::Legacy => Framing::Legacy,
        }
    }
}

/// Arguments of `board`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The rig (`[plant]`), control rate, integrator and seed (`[run]`) and default law; with
    /// `[[axes]]`, one table of such sections per axis (a board of up to four axes).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Serve Bowler on this TCP address (e.g. 127.0.0.1:1965; port 0 picks a free one).
    #[arg(long, conflicts_with = "pty", required_unless_present = "pty")]
    listen: Option<String>,
    /// Serve on a new pseudo-terminal; its path is the first line printed.
    #[arg(long)]
    pty: bool,
    /// Loop pacing.
    #[arg(long, value_enum, default_value = "realtime")]
    pace: PaceArg,
    /// Frame format.
    #[arg(long, value_enum, default_value = "checksum")]
    framing: FramingArg,
}

/// Runs `board` until SIGINT or SIGTERM.
pub fn run(args: Args) -> anyhow::Result<()> {
    // A config with [[axes]] is a board of several axes (pneubench_board::config).
    let experiments = match &args.config {
        Some(path) => pneubench_board::config::board_experiments_from_path(path)?,
        None => vec![Experiment::from_config(&Config::default(), "<defaults>")?],
    };
    let pace = match args.pace {
        PaceArg::Realtime => Pace::Realtime,
        PaceArg::Lockstep => Pace::Lockstep,
    };
    let mut emulator = match experiments.as_slice() {
        [experiment] => Emulator::new(experiment, args.framing.framing(), pace),
        several => {
            let refs: Vec<&Experiment> = several.iter().collect();
            Emulator::with_axes(&refs, args.framing.framing(), pace)?
        }
    };
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = Arc::clone(&stop);
        ctrlc::set_handler(move || stop.store(true, Ordering::Relaxed))
            .context("cannot install the SIGINT/SIGTERM handler")?;
    }
    let mut stdout = std::io::stdout();
    if args.pty {
        let (master, slave) =
            serialport::TTYPort::pair().context("cannot open a pseudo-terminal")?;
        let path =
            serialport::SerialPort::name(&slave).context("the pseudo-terminal has no path")?;
        writeln!(stdout, "{path}")?;
        stdout.flush()?;
        // The slave stays open here, so the line stays up between hosts.
        let mut source = PtySource(Some(Box::new(master)));
        emulator
            .run(&mut source, &stop)
            .context("serving the pseudo-terminal")?;
        drop(slave);
    } else {
        let address = args.listen.as_deref().unwrap_or_default();
        let listener = std::net::TcpListener::bind(address)
            .with_context(|| format!("cannot listen on {address}"))?;
        listener.set_nonblocking(true)?;
        writeln!(stdout, "listening on tcp://{}", listener.local_addr()?)?;
        stdout.flush()?;
        let mut source = TcpSource(listener);
        emulator.run(&mut source, &stop).context("serving TCP")?;
    }
    let report = emulator.lateness().report();
    writeln!(
        stdout,
        "stopped after {} paced ticks; lateness p50 {} us, p99 {} us, max {} us; {} overruns",
        emulator.lateness().count(),
        report.lateness_p50_us,
        report.lateness_p99_us,
        report.lateness_max_us,
        report.overruns
    )?;
    let events = emulator.events();
    writeln!(
        stdout,
        "{} periods, {} requests (at most {} in one period), {} clients lost, {} refused, \
         {} frames dropped",
        events.ticks,
        events.requests,
        events.max_requests_per_tick,
        events.links_lost,
        events.refused,
        events.dropped_frames
    )?;
    if let Some((axis, tick)) = events.plant_failure {
        let failure = emulator
            .axis(axis)
            .and_then(|(_, rig)| rig.plant().integration_failure());
        if let Some(failure) = failure {
            eprintln!(
                "error: axis {axis}: the simulated rig failed in period {tick} \
                 (fault plant_failure latched): {failure}"
            );
        }
    }
    Ok(())
}

/// The pseudo-terminal's master: one link for the board's life, kept when a host goes away.
struct PtySource(Option<Box<dyn Link>>);

impl LinkSource<'static> for PtySource {
    fn accept(&mut self) -> std::io::Result<Option<Box<dyn Link>>> {
        Ok(self.0.take())
    }

    fn closed(&mut self, link: Box<dyn Link>) -> Option<Box<dyn Link>> {
        Some(link)
    }
}

/// A TCP listener: each connection a client (the board serves one, refuses the others).
struct TcpSource(std::net::TcpListener);

impl LinkSource<'static> for TcpSource {
    fn accept(&mut self) -> std::io::Result<Option<Box<dyn Link>>> {
        match self.0.accept() {
            Ok((stream, _)) => {
                stream.set_nodelay(true)?;
                Ok(Some(Box::new(stream)))
            }
            // Nothing waiting, or a client that gave up before it was accepted.
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock
                        | std::io::ErrorKind::ConnectionAborted
                        | std::io::ErrorKind::ConnectionReset
                        | std::io::ErrorKind::Interrupted
                ) =>
            {
                Ok(None)
            }
            Err(e) => Err(e),
        }
    }
}
