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
    let (sim, places) = SimStage::for_config(&config).context("simulating the stage's boards")?;
    // One link per board: a board of several axes (`board_axis`) is shared by its axes.
    let mut groups: Vec<(String, Vec<usize>)> = Vec::new();
    for (i, axis) in config.axes.iter().enumerate() {
        let key = match (&axis.board, places[i]) {
            (_, Some((board, _))) => format!("sim #{board}"),
            (Some(BoardSpec::Url(url)), None) => url.clone(),
            (_, None) => args.connect.clone().with_context(|| {
                format!(
                    "{} names no board: give --connect URL, or `board` in its [[axes]] table",
                    axis.name
                )
            })?,
        };
        // Axes that name no board_axis keep a link of their own, as before board_axis.
        let shared = axis.board_axis.is_some() || places[i].is_some();
        match groups.iter_mut().find(|(k, _)| shared && *k == key) {
            Some((_, members)) => members.push(i),
            None => groups.push((key, vec![i])),
        }
    }
    let mut slots: Vec<Option<HostStage<Box<dyn Link>>>> =
        (0..config.axes.len()).map(|_| None).collect();
    for (url, members) in &groups {
        let (link, framing): (Box<dyn Link>, _) = match places[members[0]] {
            Some((board, _)) => (
                Box::new(sim.link(board)),
                pneubench_bridge::sim_stage::SIM_FRAMING,
            ),
            None => (
                pneubench_link::connect(url, timeout)?,
                args.framing.framing(),
            ),
        };
        let board_axes: Vec<u8> = members
            .iter()
            .map(|&i| places[i].map_or(config.axes[i].board_axis.unwrap_or(0), |(_, k)| k))
            .collect();
        let mut client = Client::new(link, framing);
        client.timeout = timeout;
        let names: Vec<&str> = members
            .iter()
            .map(|&i| config.axes[i].name.as_str())
            .collect();
        let stages = HostStage::connect_axes(client, &board_axes)
            .with_context(|| format!("preparing the board of {} at {url}", names.join(", ")))?;
        for (&i, stage) in members.iter().zip(stages) {
            slots[i] = Some(stage);
        }
    }
    let stages: Vec<_> = slots.into_iter().flatten().collect();
    let simulated = places.iter().any(Option::is_some);
    if args.connect.is_some() && config.axes.iter().all(|a| a.board.is_some()) {
        eprintln!("igtl: every axis names its board: --connect is not used");
    }
    // The simulated boards run in real time from here on, whether or not a peer is connected.
    let _sim_loop = simulated.then(|| sim.spawn_realtime());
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
            let mut board = match &axis.board {
                Some(BoardSpec::Simulated) => "simulated".to_string(),
                Some(BoardSpec::Url(url)) => url.clone(),
                None => args.connect.clone().unwrap_or_default(),
            };
            if let Some(k) = axis.board_axis {
                board += &format!(", its axis {k}");
            }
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
