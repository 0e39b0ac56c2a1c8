//! # pneubench-mcu
//!
//! The servo board's firmware (thesis section 5.1) on a Cortex-M4F: QEMU's `mps2-an386`.
//! The core's board loop, supervisor and lock, and the same Bowler RPC server as the emulator
//! (`pneubench-board`), with no heap:
//!
//! - SysTick paces the loop at the control rate (1 kHz by default; `rate` changes it);
//! - UART0 carries Bowler to the host;
//! - UART1 is the processor-in-the-loop link to the plant on the PC (`pneubench-pil`): the
//!   encoder, ADC and DAC values that QEMU does not model cross it, one exchange per tick;
//! - the lock valve is the FPGA I/O block's LED0 output.
//!
//! Lockstep: a tick runs when its period is due *and* the plant's sensor frame has arrived;
//! it answers with the outputs, so the plant advances exactly once per tick. Between ticks the
//! firmware answers every Bowler request that has arrived. The tick's cost is counted on
//! CMSDK timer 1 (25 MHz); run QEMU with `-icount shift=3` and one count is 5 instructions.
#![no_std]
#![no_main]

mod bench;
mod devices;
mod glue;
mod hw;
mod stack;

use core::sync::atomic::{AtomicU32, Ordering};
use cortex_m::peripheral::{SYST, syst::SystClkSource};
use cortex_m_rt::{entry, exception};
use devices::PilDevices;
use glue::{FRAME_BYTES, Server};
use hw::{CLOCK_HZ, CostTimer, LockPin, RxInterrupt, Uart};
use pneubench_core::board::{BoardLoop, Clock};
use pneubench_core::control::{GainPreset, LawModel, Scheme, SlidingModeLaw};
use pneubench_core::{RigParameters, SignalChain, VelocityEstimator};
use pneubench_pil::frame::OVERHEAD;
use pneubench_pil::{
    ActuatorFrame, BenchRequest, BoardConfig, Kind, MAX_PAYLOAD, Parser, Report, SensorFrame,
    Writer, encode,
};

/// Control periods elapsed since the loop was last paced (SysTick adds one each period).
static PERIODS: AtomicU32 = AtomicU32::new(0);

#[exception]
fn SysTick() {
    PERIODS.fetch_add(1, Ordering::Relaxed);
}

/// The core's tick source on SysTick: control periods since the loop was last paced.
struct PeriodClock;

impl Clock for PeriodClock {
    fn now_ticks(&self) -> u64 {
        u64::from(PERIODS.load(Ordering::Relaxed))
    }
}

/// The UARTs' receive interrupts only wake the main loop from WFI: clear them and return.
#[exception]
unsafe fn DefaultHandler(irq: i16) {
    match irq {
        0 => Uart::clear_rx_interrupt(Uart::UART0),
        2 => Uart::clear_rx_interrupt(Uart::UART1),
        _ => {}
    }
}

/// Programs SysTick for a control period, s (clamped to its 24-bit reload).
fn pace(syst: &mut SYST, period_s: f64) {
    let reload = (period_s * f64::from(CLOCK_HZ)) as u32;
    syst.disable_counter();
    syst.set_clock_source(SystClkSource::Core);
    syst.set_reload(reload.clamp(2, 1 << 24) - 1);
    syst.clear_current();
    syst.enable_interrupt();
    syst.enable_counter();
    PERIODS.store(0, Ordering::Relaxed);
}

/// Sleeps until an interrupt (a period, a byte) unless `ready` says there is work. Interrupts
/// are masked from the check to the WFI, so one that comes in between still wakes it (WFI
/// wakes on a pending interrupt). Sleeping, rather than polling the UARTs, leaves QEMU's
/// I/O thread the time to deliver the next byte.
fn sleep_unless(ready: impl FnOnce() -> bool) {
    cortex_m::interrupt::disable();
    if !ready() {
        cortex_m::asm::wfi();
    }
    // SAFETY: not inside a critical section: interrupts were enabled before `disable` above.
    unsafe { cortex_m::interrupt::enable() };
}

/// The loop before the plant configures it: the thesis's rig and scheme 2, Table 4.1.
fn default_board() -> BoardLoop {
    let law = SlidingModeLaw::new(
        Scheme::Smc2,
        GainPreset::Table4_1.gains(Scheme::Smc2),
        LawModel::THESIS,
    );
    let counts_per_m = 2000.0 / 0.0254;
    BoardLoop::new(
        law,
        VelocityEstimator::difference(0.001),
        SignalChain::new(&RigParameters::THESIS),
        0.001,
        counts_per_m,
    )
}

/// The figures measured so far.
#[derive(Default)]
struct Figures {
    stack_boot: u32,
    ticks: u32,
    cost_sum: u64,
    cost_max: u32,
    late: u32,
}

fn send(uart: &mut Uart, kind: Kind, payload: &[u8]) {
    let mut out = [0u8; MAX_PAYLOAD + OVERHEAD];
    if let Some(n) = encode(kind, payload, &mut out) {
        uart.write_all(&out[..n]);
    }
}

#[entry]
fn main() -> ! {
    stack::paint();
    let mut core = cortex_m::Peripherals::take().expect("taken once, at reset");
    let mut host = Uart::new(Uart::UART0);
    let mut plant = Uart::new(Uart::UART1);
    let timer = CostTimer::start();
    let mut lock = LockPin;
    let server: &'static mut Server =
        cortex_m::singleton!(: Server = Server::new(default_board(), 12_700)).expect("once");
    // The start-up peak (the server is built on the stack, then moved to its static), then
    // the stack is painted again for the peak in operation.
    let stack_boot = stack::used_bytes() as u32;
    stack::paint();
    let mut parser = Parser::new();
    let mut period_s = server.board().period_s;
    pace(&mut core.SYST, period_s);
    // A tick runs once its sensor frame is in and a period has begun since the last tick.
    let clock = PeriodClock;
    let mut last_period = 0;
    let mut pending: Option<SensorFrame> = None;
    let mut figures = Figures {
        stack_boot,
        ..Figures::default()
    };
    let mut reply = [0u8; FRAME_BYTES];
    // SAFETY: the handlers of these interrupts (DefaultHandler) only clear them.
    unsafe {
        cortex_m::peripheral::NVIC::unmask(RxInterrupt::Uart0);
        cortex_m::peripheral::NVIC::unmask(RxInterrupt::Uart1);
    }
    loop {
        while let Some(byte) = host.try_read() {
            if let Some(n) = server.push(byte, &mut reply) {
                host.write_all(&reply[..n]);
            }
        }
        if server.board().period_s != period_s {
            period_s = server.board().period_s;
            pace(&mut core.SYST, period_s);
            last_period = 0;
        }
        while pending.is_none() {
            let Some(byte) = plant.try_read() else { break };
            if let Some((kind, payload)) = parser.push(byte) {
                pending = plant_frame(kind, payload, server, &mut plant, &figures, &timer);
                if pending.is_some() && clock.now_ticks() > last_period {
                    figures.late += 1;
                }
            }
        }
        match pending {
            Some(sensors) if clock.now_ticks() > last_period => {
                last_period = clock.now_ticks();
                pending = None;
                let mut devices = PilDevices {
                    sensors,
                    outputs: ActuatorFrame {
                        tick: sensors.tick,
                        ..ActuatorFrame::default()
                    },
                    lock: &mut lock,
                };
                let start = timer.now();
                let sample = server.tick(&mut devices, &mut reply);
                let cost = timer.since(start);
                let mut outputs = devices.outputs;
                outputs.running = server.board().is_running();
                outputs.fault = server.board().supervisor.fault() as u8;
                outputs.cost_counts = cost;
                let mut payload = [0u8; ActuatorFrame::LEN];
                outputs.write(&mut Writer::new(&mut payload));
                send(&mut plant, Kind::Actuators, &payload);
                if let Some(n) = sample {
                    host.write_all(&reply[..n]);
                }
                figures.ticks += 1;
                figures.cost_sum += u64::from(cost);
                figures.cost_max = figures.cost_max.max(cost);
            }
            Some(_) => sleep_unless(|| clock.now_ticks() > last_period || host.has_byte()),
            // Polled: sleeping here until the byte's interrupt is slower in QEMU.
            None => {}
        }
    }
}

/// Handles a frame from the plant; returns the sensor frame of a tick to run.
fn plant_frame(
    kind: Kind,
    payload: &[u8],
    server: &mut Server,
    plant: &mut Uart,
    figures: &Figures,
    timer: &CostTimer,
) -> Option<SensorFrame> {
    match kind {
        Kind::Sensors => return SensorFrame::read(payload),
        Kind::Config => {
            if let Some(config) = BoardConfig::read(payload) {
                server.configure(config.board_loop(), config.pm_per_count);
                send(plant, Kind::ConfigAck, &[]);
            }
        }
        Kind::Query => {
            let (frames, errors) = server.parser_counts();
            let report = Report {
                timer_hz: CLOCK_HZ,
                ticks: figures.ticks,
                cost_sum_counts: figures.cost_sum,
                cost_max_counts: figures.cost_max,
                late_ticks: figures.late,
                stack_used_bytes: stack::used_bytes() as u32,
                stack_boot_bytes: figures.stack_boot,
                stack_size_bytes: stack::size_bytes() as u32,
                static_ram_bytes: stack::static_bytes() as u32,
                bowler_frames: frames,
                link_errors: errors,
            };
            let mut out = [0u8; 64];
            let mut w = Writer::new(&mut out);
            report.write(&mut w);
            let n = w.finish().unwrap_or(0);
            send(plant, Kind::Report, &out[..n]);
        }
        Kind::Bench => {
            if let Some(request) = BenchRequest::read(payload) {
                let result = bench::run(&request, timer);
                let mut out = [0u8; 16];
                let mut w = Writer::new(&mut out);
                result.write(&mut w);
                let n = w.finish().unwrap_or(0);
                send(plant, Kind::BenchResult, &out[..n]);
            }
        }
        Kind::ConfigAck | Kind::Actuators | Kind::Report | Kind::BenchResult => {}
    }
    None
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    // Safe state as far as this side can reach: lock engaged; the plant, hearing no more
    // actuator frames, stops the run.
    LockPin.set(true);
    loop {
        cortex_m::asm::wfi();
    }
}
