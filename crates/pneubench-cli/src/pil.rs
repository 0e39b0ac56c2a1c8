//! `pneubench pil CONFIG.toml --out DIR [--firmware ELF] [--qemu PROGRAM] [--bench N]
//! [--format text|json]`: processor in the loop. The servo board's firmware
//! (`firmware/mcu`, a Cortex-M4F binary) runs in `qemu-system-arm` (machine `mps2-an386`,
//! `-icount shift=3`); the plant of CONFIG runs here; the host drives the firmware over Bowler
//! on its UART0 exactly as it drives the emulator (`pneubench_host::run`, synchronous
//! streaming), and writes the same trace.csv and metrics.json as `host run`, plus
//! firmware.json (the firmware's own figures: instructions per tick, stack depth, statics).
//!
//! Lockstep, as the emulator's `--pace lockstep`: each `smpl` request of a running board first
//! runs one tick. Here a tick is an exchange on the firmware's UART1 (`pneubench-pil`): the
//! plant sends its readings for tick k, the firmware runs tick k at its next timer period and
//! answers its outputs, the plant applies them and advances one period. Each tick's sensor
//! reads and output writes happen in the order of `BoardLoop::tick`, so the plant's noise
//! draws, and with them the run, are those of `simulate --control sampled`.

use crate::output::{Format, create_dir, write_atomically};
use anyhow::{Context, bail};
use pneubench_core::board::{Encoder, LoadCell, LockValve, PressureSensors, ValveOutputs};
use pneubench_host::{Client, Streaming};
use pneubench_link::Link;
use pneubench_pil::frame::OVERHEAD;
use pneubench_pil::{
    ActuatorFrame, BenchKind, BenchRequest, BenchResult, BoardConfig, Kind, MAX_PAYLOAD, Parser,
    Report, SensorFrame, Writer, encode,
};
use pneubench_plant::SimulatedRig;
use pneubench_protocol::{Framing, Method, Parser as BowlerParser};
use pneubench_sim::Experiment;
use std::io::{self, Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// QEMU's instruction-count shift: one instruction is 2^3 ns of virtual time.
pub const ICOUNT_SHIFT: u32 = 3;
/// How long the firmware may take to answer the plant.
const PLANT_TIMEOUT: Duration = Duration::from_secs(10);

/// Arguments of `pil`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The experiment (the rig and faults of the plant; the board's law and trajectory).
    config: PathBuf,
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
    /// The firmware ELF (built by `cargo build --release` in firmware/mcu).
    #[arg(
        long,
        default_value = "firmware/mcu/target/thumbv7em-none-eabihf/release/pneubench-mcu"
    )]
    firmware: PathBuf,
    /// The QEMU program.
    #[arg(long, default_value = "qemu-system-arm")]
    qemu: String,
    /// Also time N evaluations of each scheme's law and signal chain in f64 and f32 on the
    /// firmware (0: no).
    #[arg(long, default_value_t = 0)]
    bench: u16,
    /// What to print on stdout.
    #[arg(long, value_enum, default_value = "text")]
    format: Format,
}

/// QEMU, killed when dropped.
struct Qemu(Child);

impl Drop for Qemu {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// The plant's end of the firmware's UART1.
struct Plant {
    stream: TcpStream,
    parser: Parser,
    rig: SimulatedRig,
    tick: u32,
    cost_counts: Vec<u32>,
}

impl Plant {
    fn send(&mut self, kind: Kind, payload: &[u8]) -> io::Result<()> {
        let mut out = [0u8; MAX_PAYLOAD + OVERHEAD];
        let n = encode(kind, payload, &mut out)
            .ok_or_else(|| io::Error::other("PIL payload too long"))?;
        self.stream.write_all(&out[..n])
    }

    /// Waits for a frame of `kind`; returns its payload.
    fn expect(&mut self, kind: Kind) -> io::Result<Vec<u8>> {
        let deadline = Instant::now() + PLANT_TIMEOUT;
        let mut byte = [0u8; 1];
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(io::Error::new(
                    io::ErrorKind::TimedOut,
                    format!("no {kind:?} frame from the firmware within {PLANT_TIMEOUT:?}"),
                ));
            }
            self.stream.set_read_timeout(Some(left))?;
            match self.stream.read(&mut byte) {
                Ok(0) => return Err(io::ErrorKind::UnexpectedEof.into()),
                Ok(_) => {
                    if let Some((got, payload)) = self.parser.push(byte[0])
                        && got == kind
                    {
                        return Ok(payload.to_vec());
                    }
                }
                Err(e) if pneubench_link::is_timeout(&e) => {}
                Err(e) => return Err(e),
            }
        }
    }

    /// One tick: readings out, outputs in, one period on. Returns whether the law runs on.
    fn tick(&mut self) -> io::Result<bool> {
        let sensors = SensorFrame {
            tick: self.tick,
            counts: self.rig.read_counts(),
            capture: self.rig.read_edge_capture(),
            pressures_pa: self.rig.read_pa(),
            load_cell_n: self.rig.read_n(),
        };
        let mut payload = [0u8; SensorFrame::LEN];
        sensors.write(&mut Writer::new(&mut payload));
        self.send(Kind::Sensors, &payload)?;
        let reply = self.expect(Kind::Actuators)?;
        let outputs = ActuatorFrame::read(&reply)
            .ok_or_else(|| io::Error::other("garbled actuator frame"))?;
        if outputs.tick != self.tick {
            return Err(io::Error::other(format!(
                "the firmware answered tick {} for tick {}",
                outputs.tick, self.tick
            )));
        }
        self.rig.set_engaged(outputs.lock_engaged);
        self.rig.write_volts(outputs.volts);
        self.rig.advance();
        if let Some(failure) = self.rig.plant().integration_failure() {
            // As `simulate` does: the run stops with the reason, never on a frozen rig.
            return Err(io::Error::other(failure.to_string()));
        }
        self.tick += 1;
        self.cost_counts.push(outputs.cost_counts);
        Ok(outputs.running)
    }
}

/// The host's link to the firmware's UART0, with the plant behind it: a `smpl` request to a
/// running board runs the plant's tick exchange before it is sent.
struct PilLink {
    host: TcpStream,
    plant: Arc<Mutex<Plant>>,
    down: BowlerParser,
    up: BowlerParser,
    running: bool,
    pending: Vec<u8>,
}

impl Read for PilLink {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let n = self.host.read(buf)?;
        for &byte in &buf[..n] {
            if let Some(frame) = self.up.push(byte)
                && &frame.rpc == b"strt"
                && frame.method == Method::Post
            {
                self.running = true;
            }
        }
        Ok(n)
    }
}

impl Write for PilLink {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        for &byte in buf {
            self.pending.push(byte);
            if let Some(frame) = self.down.push(byte) {
                match (&frame.rpc, frame.method) {
                    (b"smpl", Method::Get) if self.running => {
                        let mut plant = self
                            .plant
                            .lock()
                            .map_err(|_| io::Error::other("plant poisoned"))?;
                        self.running = plant.tick()?;
                    }
                    (b"stop" | b"abrt", _) => self.running = false,
                    _ => {}
                }
                self.host.write_all(&self.pending)?;
                self.pending.clear();
            }
        }
        self.host.write_all(&self.pending)?;
        self.pending.clear();
        Ok(buf.len())
    }

    fn flush(&mut self) -> io::Result<()> {
        self.host.flush()
    }
}

impl Link for PilLink {
    fn set_read_timeout(&mut self, timeout: Duration) -> io::Result<()> {
        Link::set_read_timeout(&mut self.host, timeout)
    }

    fn set_nonblocking(&mut self) -> io::Result<()> {
        Link::set_nonblocking(&mut self.host)
    }
}

/// The board settings the emulator takes from the experiment.
fn board_config(experiment: &Experiment, rig: &SimulatedRig) -> BoardConfig {
    let counts_per_m = rig.counts_per_m();
    let board = experiment.board_loop(counts_per_m);
    BoardConfig {
        period_s: experiment.period_s,
        counts_per_m,
        band_m: board.band_m,
        pm_per_count: (1e12 / counts_per_m).round() as i32,
        rig: experiment.plant.rig,
        law: experiment.law,
        // The board's starting estimator; the host's `vest` sets the experiment's (the
        // differentiator and the observer go only that way).
        estimator_alpha: match experiment.estimator {
            pneubench_core::VelocityEstimator::Filtered { alpha, .. } => alpha,
            _ => 0.0,
        },
        supervisor: experiment.supervisor,
    }
}

/// Starts QEMU with the firmware, its UARTs connected to two local sockets.
fn start_qemu(args: &Args) -> anyhow::Result<(Qemu, TcpStream, TcpStream)> {
    if !args.firmware.is_file() {
        bail!(
            "no firmware at {} (build it: cargo build --release --manifest-path firmware/mcu/Cargo.toml)",
            args.firmware.display()
        );
    }
    let listeners = [
        TcpListener::bind("127.0.0.1:0")?,
        TcpListener::bind("127.0.0.1:0")?,
    ];
    let serial = |l: &TcpListener| -> anyhow::Result<String> {
        Ok(format!(
            "tcp:127.0.0.1:{},nodelay=on",
            l.local_addr()?.port()
        ))
    };
    let child = Command::new(&args.qemu)
        .args([
            "-machine",
            "mps2-an386",
            "-display",
            "none",
            "-monitor",
            "none",
        ])
        .args(["-icount", &format!("shift={ICOUNT_SHIFT},sleep=off")])
        .arg("-kernel")
        .arg(&args.firmware)
        .args(["-serial", &serial(&listeners[0])?])
        .args(["-serial", &serial(&listeners[1])?])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .with_context(|| {
            format!(
                "cannot start {} (on Debian: apt-get install qemu-system-arm)",
                args.qemu
            )
        })?;
    let mut qemu = Qemu(child);
    let accept = |listener: &TcpListener, qemu: &mut Qemu| -> anyhow::Result<TcpStream> {
        listener.set_nonblocking(true)?;
        let deadline = Instant::now() + Duration::from_secs(10);
        loop {
            match listener.accept() {
                Ok((stream, _)) => {
                    stream.set_nonblocking(false)?;
                    stream.set_nodelay(true)?;
                    return Ok(stream);
                }
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                    if let Some(status) = qemu.0.try_wait()? {
                        bail!(
                            "{} exited ({status}) before connecting its UARTs",
                            args.qemu
                        );
                    }
                    if Instant::now() > deadline {
                        bail!("{} did not connect its UARTs within 10 s", args.qemu);
                    }
                    std::thread::sleep(Duration::from_millis(5));
                }
                Err(e) => return Err(e.into()),
            }
        }
    };
    let host = accept(&listeners[0], &mut qemu)?;
    let plant = accept(&listeners[1], &mut qemu)?;
    Ok((qemu, host, plant))
}

/// Instructions for timer counts: the timer runs at `timer_hz` of virtual time, and one
/// instruction is 2^ICOUNT_SHIFT ns of it.
fn instructions(counts: f64, timer_hz: u32) -> f64 {
    counts * 1e9 / f64::from(timer_hz) / f64::from(1u32 << ICOUNT_SHIFT)
}

/// Times the law and chain of each scheme in f64 and f32 on the firmware.
fn bench(plant: &mut Plant, iterations: u16, timer_hz: u32) -> anyhow::Result<serde_json::Value> {
    let mut rows = Vec::new();
    let mut payload = [0u8; 4];
    BenchRequest {
        kind: BenchKind::Calibrate,
        scheme: 1,
        iterations,
    }
    .write(&mut Writer::new(&mut payload));
    plant.send(Kind::Bench, &payload)?;
    let calibration = BenchResult::read(&plant.expect(Kind::BenchResult)?)
        .context("garbled bench result from the firmware")?;
    let per_loop = instructions(f64::from(calibration.counts), timer_hz)
        / (f64::from(iterations.max(1)) * 1000.0);
    for scheme in 1..=3u8 {
        let mut run = |kind: BenchKind| -> anyhow::Result<BenchResult> {
            let mut payload = [0u8; 4];
            BenchRequest {
                kind,
                scheme,
                iterations,
            }
            .write(&mut Writer::new(&mut payload));
            plant.send(Kind::Bench, &payload)?;
            BenchResult::read(&plant.expect(Kind::BenchResult)?)
                .context("garbled bench result from the firmware")
        };
        let empty = run(BenchKind::Empty)?.counts;
        let mut row = serde_json::json!({ "scheme": scheme });
        for (kind, name) in [
            (BenchKind::LawF64, "core_f64"),
            (BenchKind::GenericF64, "generic_f64"),
            (BenchKind::GenericF32, "generic_f32"),
        ] {
            let result = run(kind)?;
            let per = instructions(
                f64::from(result.counts.saturating_sub(empty)) / f64::from(iterations.max(1)),
                timer_hz,
            );
            row[format!("{name}_instructions")] = serde_json::json!(per.round());
            row[format!("{name}_last_force_n")] = serde_json::json!(result.force_n);
        }
        rows.push(row);
    }
    Ok(serde_json::json!({
        "calibration_instructions_per_two_instruction_loop": per_loop,
        "law_and_chain": rows,
    }))
}

/// The firmware's figures as JSON.
fn figures(report: &Report, costs: &[u32]) -> serde_json::Value {
    let hz = report.timer_hz;
    let mean = if costs.is_empty() {
        0.0
    } else {
        costs.iter().map(|&c| f64::from(c)).sum::<f64>() / costs.len() as f64
    };
    let max = costs.iter().copied().max().unwrap_or(0);
    serde_json::json!({
        "machine": "qemu-system-arm -machine mps2-an386 (Cortex-M4F)",
        "icount_shift": ICOUNT_SHIFT,
        "timer_hz": hz,
        "run_ticks": costs.len(),
        "instructions_per_tick_mean": instructions(mean, hz).round(),
        "instructions_per_tick_max": instructions(f64::from(max), hz).round(),
        "instructions_per_tick_max_since_reset": instructions(f64::from(report.cost_max_counts), hz).round(),
        "firmware_ticks_since_reset": report.ticks,
        "late_sensor_frames": report.late_ticks,
        "stack_used_bytes": report.stack_used_bytes,
        "stack_boot_bytes": report.stack_boot_bytes,
        "stack_reserved_bytes": report.stack_size_bytes,
        "static_ram_bytes": report.static_ram_bytes,
        "bowler_frames": report.bowler_frames,
        "bowler_frames_dropped": report.link_errors,
    })
}

/// Runs `pil`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let experiment = Experiment::from_path(&args.config)?;
    let rig = experiment.rig();
    let config = board_config(&experiment, &rig);
    let (_qemu, host, plant_stream) = start_qemu(&args)?;
    let mut plant = Plant {
        stream: plant_stream,
        parser: Parser::new(),
        rig,
        tick: 0,
        cost_counts: Vec::with_capacity(experiment.periods as usize + 1),
    };
    let mut payload = [0u8; MAX_PAYLOAD];
    let mut w = Writer::new(&mut payload);
    config.write(&mut w);
    let n = w
        .finish()
        .context("the board settings do not fit a PIL frame")?;
    plant.send(Kind::Config, &payload[..n])?;
    plant.expect(Kind::ConfigAck).with_context(|| {
        format!(
            "the firmware did not take the board settings (is {} the pneubench-mcu \
                 firmware for mps2-an386?)",
            args.firmware.display()
        )
    })?;
    let plant = Arc::new(Mutex::new(plant));
    let link = PilLink {
        host,
        plant: Arc::clone(&plant),
        down: BowlerParser::new(Framing::WithDataChecksum),
        up: BowlerParser::new(Framing::WithDataChecksum),
        running: false,
        pending: Vec::new(),
    };
    let mut client = Client::new(link, Framing::WithDataChecksum);
    client.timeout = Duration::from_secs(5);
    let result = pneubench_host::run(&mut client, &experiment.resolved(), Streaming::Synchronous)
        .with_context(|| {
        format!("running {} on the firmware in QEMU", args.config.display())
    })?;
    drop(client);
    let mut plant = plant
        .lock()
        .map_err(|_| anyhow::anyhow!("the plant's lock was poisoned"))?;
    let plant = &mut *plant;
    plant.send(Kind::Query, &[])?;
    let report = Report::read(&plant.expect(Kind::Report)?).context("garbled firmware report")?;
    let mut firmware = figures(&report, &plant.cost_counts);
    if args.bench > 0 {
        firmware["bench_per_evaluation"] = bench(plant, args.bench, report.timer_hz)?;
    }
    create_dir(&args.out)?;
    let mut csv = Vec::new();
    {
        let mut writer = pneubench_sim::trace::csv_writer(&mut csv);
        result
            .trace
            .write_to(&mut writer)
            .context("cannot format the trace")?;
        writer.flush()?;
    }
    write_atomically(&args.out.join("trace.csv"), &csv)?;
    write_atomically(
        &args.out.join("metrics.json"),
        (serde_json::to_string_pretty(&result.metrics)? + "\n").as_bytes(),
    )?;
    write_atomically(
        &args.out.join("firmware.json"),
        (serde_json::to_string_pretty(&firmware)? + "\n").as_bytes(),
    )?;
    print_summary(&args, &result, &firmware)
}

fn print_summary(
    args: &Args,
    result: &pneubench_host::HostRun,
    firmware: &serde_json::Value,
) -> anyhow::Result<()> {
    match args.format {
        Format::Json => println!("{}", serde_json::to_string(&result.metrics)?),
        Format::Text => {
            let m = &result.metrics;
            println!(
                "{} samples ({} lost); time_to_band_s {}; sse_mm {}; instructions per tick mean {} max {}; stack {} of {} bytes",
                result.trace.rows.len(),
                result.lost,
                m.time_to_band_s
                    .map_or("none".into(), |t| format!("{t:.3}")),
                m.sse_mm.map_or("-".into(), |v| format!("{v:.4}")),
                firmware["instructions_per_tick_mean"],
                firmware["instructions_per_tick_max"],
                firmware["stack_used_bytes"],
                firmware["stack_reserved_bytes"],
            );
            println!(
                "wrote {}/trace.csv, metrics.json, firmware.json",
                args.out.display()
            );
        }
    }
    Ok(())
}
