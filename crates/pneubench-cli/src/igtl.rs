//! `pneubench igtl --listen ADDR [--connect URL] [CONFIG.toml] [--framing checksum|legacy]`:
//! the OpenIGTLink bridge between 3D Slicer (or any OpenIGTLink client) and a stage of one to
//! four axes, each a servo board at a URL or a board simulated in this process.

use crate::board::FramingArg;
use anyhow::Context;
use pneubench_bridge::{BoardSpec, Bridge, BridgeConfig, HostStage, SimStage};
use pneubench_host::Client;
use pneubench_link::Link;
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
    /// The board of every axis that names none in `[[axes]]`: tcp://HOST:PORT or
    /// serial:///dev/ttyX?baud=N.
    #[arg(long)]
    connect: Option<String>,
    /// The config: `[igtl]` (registration, pose rate), the rig's sections as the board was
    /// given them (stroke, braking margin, band), and `[[axes]]` for a stage of several axes.
    config: Option<PathBuf>,
    /// Frame format of the board links (simulated boards use checksum framing).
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
    let simulated: Vec<_> = config
        .axes
        .iter()
        .filter(|a| a.board == Some(BoardSpec::Simulated))
        .map(|a| &a.experiment)
        .collect();
    let sim = SimStage::new(&simulated).context("simulating the stage's boards")?;
    let mut next_sim = 0;
    let mut stages = Vec::with_capacity(config.axes.len());
    for axis in &config.axes {
        let (link, framing, url): (Box<dyn Link>, _, String) = match &axis.board {
            Some(BoardSpec::Simulated) => {
                next_sim += 1;
                let link = Box::new(sim.link(next_sim - 1));
                (link, pneubench_bridge::sim_stage::SIM_FRAMING, "sim".into())
            }
            spec => {
                let url = match spec {
                    Some(BoardSpec::Url(url)) => url.clone(),
                    _ => args.connect.clone().with_context(|| {
                        format!(
                            "{} names no board: give --connect URL, or `board` in its [[axes]] table",
                            axis.name
                        )
                    })?,
                };
                let link = pneubench_link::connect(&url, timeout)?;
                (link, args.framing.framing(), url)
            }
        };
        let mut client = Client::new(link, framing);
        client.timeout = timeout;
        let stage = HostStage::connect(client)
            .with_context(|| format!("preparing the board of {} at {url}", axis.name))?;
        stages.push(stage);
    }
    if args.connect.is_some() && config.axes.iter().all(|a| a.board.is_some()) {
        eprintln!("igtl: every axis names its board: --connect is not used");
    }
    // The simulated boards run in real time from here on, whether or not a peer is connected.
    let _sim_loop = (!simulated.is_empty()).then(|| sim.spawn_realtime());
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
    // The axes go to the log (stderr): stdout's first line is the address, and a caller may
    // read only that one.
    if config.axes.len() > 1 {
        for (i, axis) in config.axes.iter().enumerate() {
            let board = match &axis.board {
                Some(BoardSpec::Simulated) => "simulated".to_string(),
                Some(BoardSpec::Url(url)) => url.clone(),
                None => args.connect.clone().unwrap_or_default(),
            };
            eprintln!(
                "igtl: {}: direction {:?}, workspace {} to {} mm, board {board}",
                axis.name,
                config.frame.direction(i),
                axis.workspace_min_mm,
                axis.workspace_max_mm
            );
        }
    }
    let mut bridge = Bridge::with_axes(stages, config)?;
    let mut log = |line: &str| eprintln!("igtl: {line}");
    pneubench_bridge::server::serve(&listener, &mut bridge, &stop, &mut log)
        .context("serving OpenIGTLink")?;
    writeln!(stdout, "stopped; the boards keep their last command")?;
    Ok(())
}
