//! Times the law and signal chain in f64 (the core's, and the generic copy) and in f32, on
//! this processor, for the numeric decision (`docs/FIRMWARE.md`).

use crate::hw::CostTimer;
use core::hint::black_box;
use pneubench_core::control::{GainPreset, LawModel, Scheme, SlidingModeLaw};
use pneubench_core::{
    MeasuredState, ReferenceState, RigParameters, SignalChain, VelocityEstimator,
};
use pneubench_pil::numeric::{Real, Tick};
use pneubench_pil::{BenchKind, BenchRequest, BenchResult};

const PERIOD_S: f64 = 0.001;
const COUNTS_PER_M: f64 = 2000.0 / 0.0254;

/// The encoder count of iteration `i`: a slow ramp through 38.1 mm, 3 counts per tick.
fn counts(i: u16) -> i64 {
    black_box(i64::from(i) * 3)
}

fn generic<R: Real>(
    law: &SlidingModeLaw,
    request: &BenchRequest,
    timer: &CostTimer,
) -> BenchResult {
    let mut tick = Tick::<R>::new(law, &RigParameters::THESIS, PERIOD_S, COUNTS_PER_M);
    let reference = [R::of(0.0381), R::ZERO, R::ZERO];
    let mut force = R::ZERO;
    let start = timer.now();
    for i in 0..request.iterations {
        let out = tick.tick(counts(i), black_box(reference));
        force = black_box(out.force_n + out.volts[0] + out.volts[1]);
    }
    BenchResult {
        counts: timer.since(start),
        force_n: force.to_f64(),
    }
}

fn core_f64(law: &SlidingModeLaw, request: &BenchRequest, timer: &CostTimer) -> BenchResult {
    let chain = SignalChain::new(&RigParameters::THESIS);
    let mut estimator = VelocityEstimator::difference(PERIOD_S);
    let reference = ReferenceState {
        position_m: 0.0381,
        velocity_mps: 0.0,
        acceleration_mps2: 0.0,
    };
    let mut force = 0.0;
    let start = timer.now();
    for i in 0..request.iterations {
        let position_m = counts(i) as f64 / COUNTS_PER_M;
        let velocity_mps = estimator.update(position_m);
        let out = law.update(
            &black_box(reference),
            &MeasuredState {
                position_m,
                velocity_mps,
            },
        );
        let wanted = chain.force_to_pressures(out.force_n);
        let volts = [
            chain.pressure_to_voltage_v(wanted.chamber1_pa),
            chain.pressure_to_voltage_v(wanted.chamber2_pa),
        ];
        force = black_box(out.force_n + volts[0] + volts[1]);
    }
    BenchResult {
        counts: timer.since(start),
        force_n: force,
    }
}

/// Runs a request.
pub fn run(request: &BenchRequest, timer: &CostTimer) -> BenchResult {
    let scheme = match request.scheme {
        1 => Scheme::Smc1,
        2 => Scheme::Smc2,
        _ => Scheme::Smc3,
    };
    let law = SlidingModeLaw::new(scheme, GainPreset::Table4_1.gains(scheme), LawModel::THESIS);
    match request.kind {
        BenchKind::LawF64 => core_f64(&law, request, timer),
        BenchKind::GenericF64 => generic::<f64>(&law, request, timer),
        BenchKind::GenericF32 => generic::<f32>(&law, request, timer),
        BenchKind::Calibrate => {
            let loops = u32::from(request.iterations) * 1000;
            let start = timer.now();
            // SAFETY: a register-only countdown loop: no memory, no stack, flags clobbered.
            unsafe {
                core::arch::asm!(
                    "2:",
                    "subs {n}, {n}, #1",
                    "bne 2b",
                    n = inout(reg) loops.max(1) => _,
                );
            }
            BenchResult {
                counts: timer.since(start),
                force_n: 0.0,
            }
        }
        BenchKind::Empty => {
            let start = timer.now();
            for i in 0..request.iterations {
                black_box(counts(i));
            }
            BenchResult {
                counts: timer.since(start),
                force_n: 0.0,
            }
        }
    }
}
