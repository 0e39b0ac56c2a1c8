//! `pneubench igtl --listen ADDR --connect URL [CONFIG.toml] [--framing checksum|legacy]`: the
//! OpenIGTLink bridge between 3D Slicer (or any OpenIGTLink client) and a servo board.

use crate::board::FramingArg;
use anyhow::Context;
use pneubench_bridge::{Bridge, BridgeConfig, HostStage};
use pneubench_host::Client;
use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// Arguments of `igtl`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Serve OpenIGTLink on this TCP address (e.g. 127.0.0.1:18944; port 0 picks a free one).
    #[arg(long)]
    listen: String,
    /// The board: tcp://HOST:PORT or serial:///dev/ttyX?baud=N.
    #[arg(long)]
    connect: String,
    /// The config: `[igtl]` (registration, workspace, pose rate) and the rig's sections, as the
    /// board was given them (stroke, braking margin, band).
    config: Option<PathBuf>,
    /// Frame format of the board link.
    #[arg(long, value_enum, default_value = "checksum")]
    framing: FramingArg,
    /// Board reply timeout per attempt, ms.
    #[arg(long, default_value_t = 500)]
    timeout_ms: u64,
}

/// Runs `igtl` until SIGINT or SIGTERM.
pub fn run(args: Args) -> anyhow::Result<()> {
    let (config, _) = match &args.config {
        Some(path) => BridgeConfig::from_path(path)?,
        None => BridgeConfig::from_toml_str("", "<defaults>")?,
    };
    let timeout = Duration::from_millis(args.timeout_ms.max(1));
    let link = pneubench_link::connect(&args.connect, timeout)?;
    let mut client = Client::new(link, args.framing.framing());
    client.timeout = timeout;
    let stage = HostStage::connect(client)
        .with_context(|| format!("preparing the board at {}", args.connect))?;
    let listener = std::net::TcpListener::bind(&args.listen)
        .with_context(|| format!("cannot listen on {}", args.listen))?;
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = Arc::clone(&stop);
        ctrlc::set_handler(move || stop.store(true, Ordering::Relaxed))
            .context("cannot install the SIGINT/SIGTERM handler")?;
    }
    let mut stdout = std::io::stdout();
    writeln!(stdout, "listening on tcp://{}", listener.local_addr()?)?;
    stdout.flush()?;
    let mut bridge = Bridge::new(stage, config);
    let mut log = |line: &str| eprintln!("igtl: {line}");
    pneubench_bridge::server::serve(&listener, &mut bridge, &stop, &mut log)
        .context("serving OpenIGTLink")?;
    writeln!(stdout, "stopped; the board keeps its last command")?;
    Ok(())
}
