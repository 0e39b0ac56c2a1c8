//! A board's law settings survive a change of its control rate: the move profile, the
//! estimates and their switches set before `rate` are the ones the law runs with after it,
//! their windows, ranges and memories kept in seconds.

use pneubench_core::board::BoardLoop;
use pneubench_core::dead_time_estimate::DeadTimeEstimate;
use pneubench_core::move_profile::MoveProfile;
use pneubench_core::{
    GainPreset, LawModel, RigParameters, Scheme, SignalChain, SlidingModeLaw, VelocityEstimator,
};

#[test]
fn a_rate_change_keeps_the_predictors_settings() {
    let law = SlidingModeLaw::new(
        Scheme::Dsmc,
        GainPreset::Table4_1.gains(Scheme::Dsmc),
        LawModel::THESIS,
    );
    let mut board = BoardLoop::new(
        law,
        VelocityEstimator::difference(1e-3),
        SignalChain::new(&RigParameters::THESIS),
        1e-3,
        1.0 / 1.27e-5,
    );
    let profile = MoveProfile {
        acceleration_mps2: 20.0,
        speed_mps: 0.3,
        approach_m: 2.54e-5,
        landing_speed_mps: 0.02,
        landing_m: 0.003,
        hold_s: 0.05,
        hold_band_m: 2.54e-5,
    };
    board.predictor.move_profile = profile;
    board.predictor.measured_force = true;
    board.predictor.extended = true;
    board.predictor.mass.enabled = true;
    board.predictor.mass.friction = true;
    board.predictor.mass.slope = false;
    board.predictor.mass.travel_m = 0.015;
    board.dead_time = DeadTimeEstimate::from_times(true, 0.02, 0.04, 0.5, 1e-3);
    board.set_period_s(2e-3);
    let p = &board.predictor;
    assert_eq!(p.move_profile, profile);
    assert!(p.measured_force && p.extended && p.mass.enabled && p.mass.friction);
    assert!(!p.mass.slope);
    assert_eq!(p.mass.travel_m, 0.015);
    assert_eq!(p.mass.window_ticks, 5, "10 ms at 500 Hz");
    assert!(
        (p.mass.forgetting - (1.0 - 2e-3 / 2.0)).abs() < 1e-12,
        "2 s memory"
    );
    let d = board.dead_time;
    assert!(d.enabled);
    assert_eq!((d.min_ticks, d.max_ticks), (10, 20));
    assert!((d.forgetting - (1.0 - 2e-3 / 0.5)).abs() < 1e-12);
}
