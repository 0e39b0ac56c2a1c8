//! `pneubench host --connect URL (run CONFIG.toml --out DIR [--format json] | ping | status)`.

use crate::board::FramingArg;
use crate::output::{Format, Transaction};
use anyhow::Context;
use pneubench_host::{Client, Streaming};
use pneubench_sim::Experiment;
use std::path::PathBuf;
use std::time::Duration;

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
    /// Configure the board from CONFIG, run the trajectory, write trace.csv and metrics.json.
    Run {
        /// The experiment ([controller], [trajectory], [run], [metrics]).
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
    },
    /// Ping the board and list its namespaces.
    Ping,
    /// The board's state, faults and loop timing.
    Status,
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
    match args.action {
        Action::Ping => {
            client
                .ping()
                .with_context(|| format!("pinging {}", args.connect))?;
            let namespaces = client.namespaces()?;
            println!(
                "{} answers; namespaces: {}",
                args.connect,
                namespaces.join(" ")
            );
        }
        Action::Status => {
            let s = client
                .status()
                .with_context(|| format!("asking {} for its status", args.connect))?;
            let state = match s.state {
                0 => "idle",
                1 => "running",
                2 => "fault",
                _ => "unknown",
            };
            println!(
                "state {state}, tick {}, fault code {}, lateness p50 {} us, p99 {} us, max {} us, {} overruns, {} samples streamed",
                s.tick,
                s.fault_code,
                s.lateness_p50_us,
                s.lateness_p99_us,
                s.lateness_max_us,
                s.overruns,
                s.samples_sent
            );
        }
        Action::Run {
            config,
            out,
            format,
            stream,
            decimation,
        } => {
            let experiment = Experiment::from_path(&config)?;
            anyhow::ensure!(decimation > 0, "--decimation must be at least 1");
            // --out is checked and locked before the run, so a bad one loses no run's data.
            let transaction = Transaction::dir(&out)?;
            let streaming = match stream {
                StreamArg::Async => Streaming::Asynchronous { decimation },
                StreamArg::Sync => Streaming::Synchronous,
            };
            let result = pneubench_host::run(&mut client, &experiment, streaming)
                .with_context(|| format!("running {} on {}", config.display(), args.connect))?;
            transaction.write("trace.csv", &result.trace.to_csv_bytes())?;
            transaction.write(
                "metrics.json",
                (serde_json::to_string_pretty(&result.metrics)? + "\n").as_bytes(),
            )?;
            transaction.commit()?;
            match format {
                Format::Json => println!("{}", serde_json::to_string(&result.metrics)?),
                Format::Text => {
                    let m = &result.metrics;
                    println!(
                        "{} samples ({} lost, {} duplicated, {} reordered); time_to_band_s {}; overshoot_mm {}; sse_mm {}",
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
        }
    }
    Ok(())
}
