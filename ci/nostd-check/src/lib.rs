//! One control step of each scheme, through the signal chain, with no std and no heap.
#![no_std]

use pneubench_core::{
    GainPreset, LawModel, MeasuredState, RigParameters, Scheme, SignalChain, SlidingModeLaw,
    Trajectory, VelocityEstimator,
};

/// Returns the chamber-1 valve voltage for one tick of `scheme_number` (1 to 3).
pub fn pneubench_tick(scheme_number: u8, t_s: f64, position_m: f64) -> f64 {
    let scheme = match scheme_number {
        1 => Scheme::Smc1,
        2 => Scheme::Smc2,
        _ => Scheme::Smc3,
    };
    let law = SlidingModeLaw::new(scheme, GainPreset::Table4_1.gains(scheme), LawModel::THESIS);
    let mut estimator = VelocityEstimator::difference(0.001);
    let velocity_mps = estimator.update(position_m);
    let reference = Trajectory::Sine {
        amplitude_m: 0.0254,
        frequency_hz: 0.05,
        offset_m: 0.02921,
    }
    .sample(t_s);
    let out = law.update(&reference, &MeasuredState { position_m, velocity_mps });
    let chain = SignalChain::new(&RigParameters::THESIS);
    chain.pressure_to_voltage_v(chain.force_to_pressures(out.force_n).chamber1_pa)
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    loop {}
}
