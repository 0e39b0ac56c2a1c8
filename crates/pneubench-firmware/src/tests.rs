//! The dispatcher: every request answered, every error code produced where the protocol says.

extern crate std;
use super::*;
use pneubench_core::board::{Encoder, LoadCell, LockValve, PressureSensors, ValveOutputs};
use pneubench_core::control::{GainPreset, Scheme};
use pneubench_core::dead_time_estimate::DeadTimeEstimate;
use pneubench_core::estimator::VelocityEstimator;
use pneubench_core::linear::{LinearController, LinearGains};
use pneubench_core::predictor::Predictor;
use pneubench_core::program::{Chamber, ProgramKind};
use pneubench_core::{RigParameters, SignalChain};
use pneubench_protocol::wire::{
    PointChunk, WireEstimates, WireLanding, WireMoveProfile, WirePoint,
};
use pneubench_protocol::{Method, WireGains, WireProgram};
use pneubench_protocol::{WireEstimator, WireLinearGains, WirePredictor};
use std::vec::Vec;

const MAC: [u8; 6] = [0x74, 0xf7, 0x26, 1, 1, 1];

/// A rig that holds still at 10 mm.
struct Still;
impl Encoder for Still {
    fn read_counts(&mut self) -> i64 {
        10_000
    }
}
impl PressureSensors for Still {
    fn read_pa(&mut self) -> [f64; 2] {
        [0.0; 2]
    }
}
impl LoadCell for Still {
    fn read_n(&mut self) -> f64 {
        0.0
    }
}
impl ValveOutputs for Still {
    fn write_volts(&mut self, _: [f64; 2]) {}
}
impl LockValve for Still {
    fn set_engaged(&mut self, _: bool) {}
}

fn firmware() -> Firmware {
    let law = SlidingModeLaw::new(
        Scheme::Smc2,
        GainPreset::Table4_1.gains(Scheme::Smc2),
        LawModel::THESIS,
    );
    let board = BoardLoop::new(
        law,
        VelocityEstimator::difference(1e-3),
        SignalChain::new(&RigParameters::THESIS),
        1e-3,
        0.0,
    );
    Firmware::new(MAC, board, 1_000_000)
}

/// A raw request frame to the board.
fn raw(method: Method, rpc: &[u8; 4], args: &[u8]) -> Frame {
    let mut frame = Frame::new(MAC, method, *rpc);
    frame.set_args(args).unwrap();
    frame
}

/// The (zone, section) of an `_err` reply, or `None` for another reply.
fn refusal(fw: &mut Firmware, frame: &Frame) -> Option<(u8, u8)> {
    let reply = fw.handle(frame).expect("answered");
    assert!(reply.upstream && reply.mac == MAC);
    (&reply.rpc == b"_err").then(|| {
        assert_eq!(reply.method, Method::Status);
        (reply.args()[0], reply.args()[1])
    })
}

fn send(fw: &mut Firmware, request: Request) -> Result<Reply, WireError> {
    let reply = fw.handle(&request.encode(MAC).unwrap()).expect("answered");
    match Reply::decode(&reply, &request).expect("a reply that decodes") {
        Reply::Error(e) => Err(e),
        other => Ok(other),
    }
}

fn program(duration_us: i32) -> WireProgram {
    WireProgram {
        chamber: Chamber::One,
        kind: ProgramKind::Step,
        from_pa: 0,
        to_pa: 100_000,
        change_us: 1000,
        duration_us,
    }
}

/// One request of every kind, each answered with the reply of its own RPC.
#[test]
fn every_request_is_answered() {
    let gains = WireGains::from_gains(&GainPreset::Table4_1.gains(Scheme::Smc1));
    let points = PointChunk::new(&[WirePoint {
        t_us: 0,
        position_um: 1000,
    }])
    .unwrap();
    let requests = [
        Request::Ping,
        Request::NamespaceCount,
        Request::NamespaceName { index: 2 },
        Request::RpcName {
            namespace: 2,
            index: 0,
        },
        Request::RpcArgs {
            namespace: 2,
            index: 3,
        },
        Request::Info { axis: 0 },
        Request::SetRate { rate_mhz: 500_000 },
        Request::SetStream {
            mode: StreamMode::Asynchronous,
            decimation: 2,
        },
        Request::SetScheme {
            axis: 0,
            scheme: Scheme::Smc1,
        },
        Request::SetGains { axis: 0, gains },
        Request::SetModel {
            axis: 0,
            model: WireModel::from_model(&LawModel::THESIS),
        },
        Request::DefaultModel { axis: 0 },
        Request::SetEstimator {
            axis: 0,
            estimator: WireEstimator::Filtered { cutoff_mhz: 50_000 },
        },
        Request::SetBias {
            axis: 0,
            bias_pa: 100_000,
            min_pa: 20_000,
        },
        Request::SetPressureLoop {
            axis: 0,
            gain_milli: 1000,
            integral_milli_per_s: 50_000,
        },
        Request::SetPredictor {
            axis: 0,
            predictor: WirePredictor::from_predictor(&Predictor::new(0.05, 0.01, 1e-3)),
        },
        Request::SetLinearGains {
            axis: 0,
            gains: WireLinearGains::from_gains(&LinearGains::PVA),
        },
        Request::SetMoveProfile {
            axis: 0,
            profile: WireMoveProfile::default(),
        },
        Request::SetLanding {
            axis: 0,
            landing: WireLanding::default(),
        },
        Request::SetEstimates {
            axis: 0,
            estimates: WireEstimates::default(),
        },
        Request::LoadPoints {
            axis: 0,
            first: 0,
            points,
        },
        Request::SetTrajectory {
            axis: 0,
            trajectory: WireTrajectory::Points { count: 1 },
        },
        Request::SetLock {
            axis: 0,
            engaged: true,
        },
        Request::Start { axis: 0 },
        Request::Sample { axis: 0 },
        Request::Status { axis: 0 },
        Request::Stop { axis: 0 },
        Request::OpenLoop {
            axis: 0,
            program: program(10_000),
        },
        Request::Stop { axis: 0 },
        Request::Reset { axis: 0 },
        Request::Abort,
        Request::ClearFault { axis: 0 },
    ];
    let mut fw = firmware();
    for request in requests {
        let reply = send(&mut fw, request).unwrap_or_else(|e| panic!("{request:?}: {e}"));
        assert_eq!(reply.rpc_name(), request.rpc().name, "{request:?}");
    }
}

/// `vest` 3 and 4 set the differentiator and the observer with their parameters; `bias`
/// sets and clears the bias; unusable values are refused and change nothing.
#[test]
fn new_estimators_and_the_bias_take_effect() {
    let mut fw = firmware();
    let levant = WireEstimator::Levant {
        lipschitz_mm_per_s3: 2_000_000,
    };
    send(
        &mut fw,
        Request::SetEstimator {
            axis: 0,
            estimator: levant,
        },
    )
    .unwrap();
    assert_eq!(fw.board.estimator, VelocityEstimator::levant(1e-3, 2000.0));
    let observer = WireEstimator::Observer {
        bandwidth_mrad_s: 80_000,
    };
    send(
        &mut fw,
        Request::SetEstimator {
            axis: 0,
            estimator: observer,
        },
    )
    .unwrap();
    assert_eq!(fw.board.estimator, VelocityEstimator::observer(1e-3, 80.0));
    assert_eq!(
        send(
            &mut fw,
            Request::SetEstimator {
                axis: 0,
                estimator: WireEstimator::Levant {
                    lipschitz_mm_per_s3: 0
                },
            },
        ),
        Err(WireError::BadValue)
    );
    assert_eq!(fw.board.estimator, VelocityEstimator::observer(1e-3, 80.0));
    let bias = Request::SetBias {
        axis: 0,
        bias_pa: 100_000,
        min_pa: 20_000,
    };
    assert_eq!(
        send(&mut fw, bias),
        Ok(Reply::Bias {
            axis: 0,
            bias_pa: 100_000,
            min_pa: 20_000
        })
    );
    assert_eq!(
        fw.board.bias,
        Some(pneubench_core::bias::BiasPressure {
            bias_pa: 100_000.0,
            min_pa: 20_000.0
        })
    );
    for (bias_pa, min_pa) in [(10_000, 20_000), (100_000, 0), (10_000_000, 20_000)] {
        assert_eq!(
            send(
                &mut fw,
                Request::SetBias {
                    axis: 0,
                    bias_pa,
                    min_pa
                }
            ),
            Err(WireError::BadValue),
            "{bias_pa} {min_pa}"
        );
    }
    assert!(fw.board.bias.is_some());
    send(
        &mut fw,
        Request::SetBias {
            axis: 0,
            bias_pa: 0,
            min_pa: 0,
        },
    )
    .unwrap();
    assert_eq!(fw.board.bias, None);
}

/// `prlp` sets the cascaded pressure loop (gain and integral rate in thousandths) and echoes
/// it; both 0 turn it off; values outside the config's limits (0 to 100, 0 to 1e4 1/s) are
/// refused with `BadValue` and change nothing, as is any change while running; `pred` and
/// `rset` leave it as it is.
#[test]
fn the_pressure_loop_is_set_checked_and_idle_only() {
    let mut fw = firmware();
    assert_eq!(fw.board.pressure_loop, None);
    let set = |gain_milli, integral_milli_per_s| Request::SetPressureLoop {
        axis: 0,
        gain_milli,
        integral_milli_per_s,
    };
    assert_eq!(
        send(&mut fw, set(1500, 50_000)),
        Ok(Reply::PressureLoop {
            axis: 0,
            gain_milli: 1500,
            integral_milli_per_s: 50_000
        })
    );
    let loop_on = Some(pneubench_core::pressure_loop::PressureLoop::new(1.5, 50.0));
    assert_eq!(fw.board.pressure_loop, loop_on);
    // The limits themselves are accepted; one thousandth beyond either, or below 0, is not.
    send(&mut fw, set(100_000, 10_000_000)).unwrap();
    send(&mut fw, set(0, 10_000_000)).unwrap();
    send(&mut fw, set(1500, 50_000)).unwrap();
    for (gain_milli, integral_milli_per_s) in [
        (100_001, 0),
        (-1, 0),
        (1000, 10_000_001),
        (1000, -1),
        (i32::MIN, i32::MAX),
    ] {
        assert_eq!(
            send(&mut fw, set(gain_milli, integral_milli_per_s)),
            Err(WireError::BadValue),
            "{gain_milli} {integral_milli_per_s}"
        );
        assert_eq!(fw.board.pressure_loop, loop_on);
    }
    // The predictor's reset leaves it (as it leaves the bias).
    send(
        &mut fw,
        Request::SetPredictor {
            axis: 0,
            predictor: WirePredictor::from_predictor(&Predictor::new(0.02, 0.03, 1e-3)),
        },
    )
    .unwrap();
    assert_eq!(fw.board.pressure_loop, loop_on);
    // So does the reset (a setting, not run state).
    send(&mut fw, Request::Reset { axis: 0 }).unwrap();
    assert_eq!(fw.board.pressure_loop, loop_on);
    send(&mut fw, Request::Start { axis: 0 }).unwrap();
    for request in [set(0, 0), set(2000, 0)] {
        assert_eq!(send(&mut fw, request), Err(WireError::Busy));
        assert_eq!(fw.board.pressure_loop, loop_on);
    }
    send(&mut fw, Request::Stop { axis: 0 }).unwrap();
    send(&mut fw, set(0, 0)).unwrap();
    assert_eq!(fw.board.pressure_loop, None);
}

/// `pred` sets the predictor (lag, dead time in periods, bandwidth, static friction), `prvw`
/// its reference preview and `lgan` the linear gains, each echoed; values outside the config's limits are refused with
/// `BadValue` and change nothing; both are idle only; `schm` puts the scheme's linear defaults
/// back.
#[test]
fn the_predictor_and_the_linear_gains_take_effect() {
    let mut fw = firmware();
    let mut p = Predictor::new(0.035, 0.012, 1e-3);
    p.observer_bandwidth_rad_s = 80.0;
    p.static_friction_n = 1.5;
    let predictor = WirePredictor::from_predictor(&p);
    assert_eq!(
        send(&mut fw, Request::SetPredictor { axis: 0, predictor }),
        Ok(Reply::Predictor { axis: 0, predictor })
    );
    assert_eq!(fw.board.predictor, p);
    assert_eq!(fw.board.predictor.dead_time_ticks, 12);
    for bad in [
        WirePredictor {
            dead_time_us: 1_000_001,
            ..predictor
        },
        WirePredictor {
            valve_time_constant_us: -1,
            ..predictor
        },
        WirePredictor {
            observer_bandwidth_mrad_s: 0,
            ..predictor
        },
        WirePredictor {
            static_friction_mn: -1,
            ..predictor
        },
    ] {
        assert_eq!(
            send(
                &mut fw,
                Request::SetPredictor {
                    axis: 0,
                    predictor: bad
                }
            ),
            Err(WireError::BadValue),
            "{bad:?}"
        );
    }
    assert_eq!(fw.board.predictor, p);
    // `prvw` sets the preview alone, to the microsecond; out of 0..=1 s it is refused.
    assert_eq!(
        send(
            &mut fw,
            Request::SetPreview {
                axis: 0,
                preview_us: 12_500
            }
        ),
        Ok(Reply::Preview {
            axis: 0,
            preview_us: 12_500
        })
    );
    assert_eq!(fw.board.predictor.preview_s, 0.0125);
    for preview_us in [-1, 1_000_001] {
        assert_eq!(
            send(
                &mut fw,
                Request::SetPreview {
                    axis: 0,
                    preview_us
                }
            ),
            Err(WireError::BadValue)
        );
    }
    assert_eq!(fw.board.predictor.preview_s, 0.0125);
    // `mvpf` sets the move profile and the mass-estimate switch; a value out of range, or
    // one of acceleration and speed 0 without the other, is refused and changes nothing.
    let profile = pneubench_protocol::wire::WireMoveProfile {
        acceleration_mm_s2: 20_000,
        speed_um_s: 300_000,
        approach_nm: 25_400,
        mass_estimate: true,
        measured_force: true,
    };
    assert_eq!(
        send(&mut fw, Request::SetMoveProfile { axis: 0, profile }),
        Ok(Reply::MoveProfile { axis: 0, profile })
    );
    let set = fw.board.predictor;
    assert_eq!(set.move_profile.acceleration_mps2, 20.0);
    assert_eq!(set.move_profile.speed_mps, 0.3);
    assert_eq!(set.move_profile.approach_m, 2.54e-5);
    assert!(set.mass.enabled && set.measured_force);
    for bad in [
        pneubench_protocol::wire::WireMoveProfile {
            speed_um_s: 0,
            ..profile
        },
        pneubench_protocol::wire::WireMoveProfile {
            acceleration_mm_s2: -1,
            ..profile
        },
        pneubench_protocol::wire::WireMoveProfile {
            speed_um_s: 10_000_001,
            ..profile
        },
        pneubench_protocol::wire::WireMoveProfile {
            approach_nm: 1_000_001,
            ..profile
        },
    ] {
        assert_eq!(
            send(
                &mut fw,
                Request::SetMoveProfile {
                    axis: 0,
                    profile: bad
                }
            ),
            Err(WireError::BadValue),
            "{bad:?}"
        );
        assert_eq!(fw.board.predictor, set);
    }
    // `pred` puts the default preview and move profile back.
    send(&mut fw, Request::SetPredictor { axis: 0, predictor }).unwrap();
    assert_eq!(fw.board.predictor, p);
    assert_eq!(
        pneubench_protocol::wire::WireMoveProfile::from_predictor(&p),
        pneubench_protocol::wire::WireMoveProfile::default()
    );
    let g = LinearGains {
        kp: 2500.0,
        kd: 80.0,
        ..LinearGains::DEFAULT
    };
    let gains = WireLinearGains::from_gains(&g);
    assert_eq!(
        send(&mut fw, Request::SetLinearGains { axis: 0, gains }),
        Ok(Reply::LinearGains { axis: 0, gains })
    );
    assert_eq!(fw.board.linear, LinearController::new(g, 1e-3));
    for bad in [
        WireLinearGains { kp: -1, ..gains },
        WireLinearGains {
            acceleration_cutoff_mhz: 0,
            ..gains
        },
    ] {
        assert_eq!(
            send(
                &mut fw,
                Request::SetLinearGains {
                    axis: 0,
                    gains: bad
                }
            ),
            Err(WireError::BadValue),
            "{bad:?}"
        );
    }
    assert_eq!(fw.board.linear.gains, g);
    send(&mut fw, Request::Start { axis: 0 }).unwrap();
    assert_eq!(
        send(&mut fw, Request::SetPredictor { axis: 0, predictor }),
        Err(WireError::Busy)
    );
    assert_eq!(
        send(&mut fw, Request::SetLinearGains { axis: 0, gains }),
        Err(WireError::Busy)
    );
    assert_eq!(
        send(
            &mut fw,
            Request::SetPreview {
                axis: 0,
                preview_us: 0
            }
        ),
        Err(WireError::Busy)
    );
    send(&mut fw, Request::Stop { axis: 0 }).unwrap();
    send(
        &mut fw,
        Request::SetScheme {
            axis: 0,
            scheme: Scheme::Pva,
        },
    )
    .unwrap();
    assert_eq!(fw.board.linear.gains, LinearGains::PVA);
}

/// `mvld` sets the move profile's landing, `estm` the friction estimate and the dead-time
/// estimate at the board's period, each echoed; values the config refuses are refused with
/// `BadValue` and change nothing (a landing faster than the move, one of its two values 0, a
/// range longer than the predictor's queue or wider than the candidates at the board's rate, a
/// memory of 0, the friction estimate without the mass estimate); both are idle only; `pred`
/// puts the defaults back.
#[test]
fn the_landing_and_the_estimates_take_effect() {
    let mut fw = firmware();
    let predictor = WirePredictor::from_predictor(&Predictor::new(0.02, 0.03, 1e-3));
    send(&mut fw, Request::SetPredictor { axis: 0, predictor }).unwrap();
    let fresh = (fw.board.predictor, fw.board.dead_time);
    let profile = WireMoveProfile {
        acceleration_mm_s2: 20_000,
        speed_um_s: 300_000,
        mass_estimate: true,
        ..WireMoveProfile::default()
    };
    send(&mut fw, Request::SetMoveProfile { axis: 0, profile }).unwrap();
    let landing = WireLanding {
        speed_um_s: 20_000,
        landing_nm: 3_000_000,
        hold_us: 50_000,
        hold_band_nm: 25_400,
    };
    assert_eq!(
        send(&mut fw, Request::SetLanding { axis: 0, landing }),
        Ok(Reply::Landing { axis: 0, landing })
    );
    let set = fw.board.predictor;
    assert_eq!(set.move_profile.landing_speed_mps, 0.02);
    assert_eq!(set.move_profile.landing_m, 0.003);
    assert_eq!(set.move_profile.hold_s, 0.05);
    assert_eq!(set.move_profile.hold_band_m, 2.54e-5);
    for bad in [
        WireLanding {
            hold_us: -1,
            ..landing
        },
        WireLanding {
            hold_us: 10_000_001,
            ..landing
        },
        WireLanding {
            hold_band_nm: 1_000_001,
            ..landing
        },
        WireLanding {
            speed_um_s: 300_001,
            ..landing
        },
        WireLanding {
            speed_um_s: 0,
            ..landing
        },
        WireLanding {
            landing_nm: 0,
            ..landing
        },
        WireLanding {
            landing_nm: -1,
            ..landing
        },
        WireLanding {
            landing_nm: 100_000_001,
            ..landing
        },
    ] {
        assert_eq!(
            send(
                &mut fw,
                Request::SetLanding {
                    axis: 0,
                    landing: bad
                }
            ),
            Err(WireError::BadValue),
            "{bad:?}"
        );
        assert_eq!(fw.board.predictor, set);
    }
    let estimates = WireEstimates {
        friction: true,
        dead_time: true,
        dead_time_min_us: 10_000,
        dead_time_max_us: 64_000,
        memory_us: 500_000,
        friction_slope: false,
        friction_travel_um: 15_000,
    };
    assert_eq!(
        send(&mut fw, Request::SetEstimates { axis: 0, estimates }),
        Ok(Reply::Estimates { axis: 0, estimates })
    );
    let estimated = DeadTimeEstimate::from_times(true, 0.01, 0.064, 0.5, 1e-3);
    assert_eq!(fw.board.dead_time, estimated);
    assert_eq!((estimated.min_ticks, estimated.max_ticks), (10, 64));
    assert!(fw.board.predictor.mass.friction);
    assert!(!fw.board.predictor.mass.slope);
    assert_eq!(fw.board.predictor.mass.travel_m, 0.015);
    let set = (fw.board.predictor, fw.board.dead_time);
    for bad in [
        // 65 candidates (0 to 64 periods).
        WireEstimates {
            dead_time_min_us: 0,
            ..estimates
        },
        // 128 periods: beyond the predictor's queue.
        WireEstimates {
            dead_time_min_us: 100_000,
            dead_time_max_us: 128_000,
            ..estimates
        },
        WireEstimates {
            dead_time_max_us: 9_999,
            ..estimates
        },
        WireEstimates {
            dead_time_min_us: -1,
            ..estimates
        },
        WireEstimates {
            dead_time: false,
            dead_time_max_us: 1_000_001,
            ..estimates
        },
        WireEstimates {
            memory_us: 0,
            ..estimates
        },
        WireEstimates {
            memory_us: 100_000_001,
            ..estimates
        },
        WireEstimates {
            friction_travel_um: -1,
            ..estimates
        },
        WireEstimates {
            friction_travel_um: 10_000_001,
            ..estimates
        },
    ] {
        assert_eq!(
            send(
                &mut fw,
                Request::SetEstimates {
                    axis: 0,
                    estimates: bad
                }
            ),
            Err(WireError::BadValue),
            "{bad:?}"
        );
        assert_eq!((fw.board.predictor, fw.board.dead_time), set, "{bad:?}");
    }
    // With the estimate off the range is not checked against the periods (as the config).
    let off = WireEstimates {
        dead_time: false,
        dead_time_min_us: 0,
        dead_time_max_us: 500_000,
        ..estimates
    };
    send(
        &mut fw,
        Request::SetEstimates {
            axis: 0,
            estimates: off,
        },
    )
    .unwrap();
    assert!(!fw.board.dead_time.enabled);
    // The friction estimate needs the mass estimate.
    send(
        &mut fw,
        Request::SetMoveProfile {
            axis: 0,
            profile: WireMoveProfile {
                mass_estimate: false,
                ..profile
            },
        },
    )
    .unwrap();
    let set = (fw.board.predictor, fw.board.dead_time);
    assert_eq!(
        send(&mut fw, Request::SetEstimates { axis: 0, estimates }),
        Err(WireError::BadValue)
    );
    assert_eq!((fw.board.predictor, fw.board.dead_time), set);
    // At 2 kHz the same range is 20 to 128 periods: refused.
    send(&mut fw, Request::SetMoveProfile { axis: 0, profile }).unwrap();
    send(
        &mut fw,
        Request::SetRate {
            rate_mhz: 2_000_000,
        },
    )
    .unwrap();
    assert_eq!(
        send(&mut fw, Request::SetEstimates { axis: 0, estimates }),
        Err(WireError::BadValue)
    );
    send(
        &mut fw,
        Request::SetRate {
            rate_mhz: 1_000_000,
        },
    )
    .unwrap();
    send(&mut fw, Request::SetEstimates { axis: 0, estimates }).unwrap();
    send(&mut fw, Request::SetLanding { axis: 0, landing }).unwrap();
    // Idle only.
    send(&mut fw, Request::Start { axis: 0 }).unwrap();
    assert_eq!(
        send(&mut fw, Request::SetLanding { axis: 0, landing }),
        Err(WireError::Busy)
    );
    assert_eq!(
        send(&mut fw, Request::SetEstimates { axis: 0, estimates }),
        Err(WireError::Busy)
    );
    send(&mut fw, Request::Stop { axis: 0 }).unwrap();
    // `pred` puts the defaults back: no landing, both estimates off, the config's range.
    // The vent level the start took from the supervisor stays.
    send(&mut fw, Request::SetPredictor { axis: 0, predictor }).unwrap();
    let vent_pa = fw.board.supervisor.config.valve_vent_pressure_pa;
    assert!(vent_pa > 0.0);
    let mut defaults = fresh;
    defaults.1.vent_pa = vent_pa;
    assert_eq!((fw.board.predictor, fw.board.dead_time), defaults);
    assert_eq!(
        WireLanding::from_predictor(&fw.board.predictor),
        WireLanding::default()
    );
    assert_eq!(
        WireEstimates::from_settings(&fw.board.predictor, &fw.board.dead_time, 1e-3),
        WireEstimates::default()
    );
    assert_eq!(WireEstimates::default().to_dead_time(1e-3), Some(fresh.1));
}

#[test]
fn setters_take_effect_and_echo() {
    let mut fw = firmware();
    let gains = WireGains::from_gains(&GainPreset::Table5_13.gains(Scheme::Smc3));
    assert_eq!(
        send(&mut fw, Request::SetGains { axis: 0, gains }),
        Ok(Reply::Gains { axis: 0, gains })
    );
    assert_eq!(fw.board.law.gains, gains.to_gains());
    send(&mut fw, Request::SetRate { rate_mhz: 250_000 }).unwrap();
    assert!((fw.board.period_s - 0.004).abs() < 1e-15);
    let model = WireModel {
        mass_ukg: 500_000,
        viscous_u_ns_per_m: 10_000_000,
        coulomb_un: 0,
    };
    send(&mut fw, Request::SetModel { axis: 0, model }).unwrap();
    assert_eq!(fw.board.law.model, model.to_model());
    // The default model stays what the board was built with.
    assert_eq!(
        send(&mut fw, Request::DefaultModel { axis: 0 }),
        Ok(Reply::DefaultModel {
            axis: 0,
            model: WireModel::from_model(&LawModel::THESIS)
        })
    );
}

#[test]
fn core_namespace_error_codes() {
    let mut fw = firmware();
    let cases: [(Frame, (u8, u8)); 12] = [
        (raw(Method::Get, b"nope", &[]), (0, 0x00)),
        (raw(Method::Post, b"_png", &[]), (0, 0x00)),
        (raw(Method::Status, b"_png", &[]), (0, 0x00)),
        (raw(Method::Get, b"_png", &[1]), (0, 0x04)),
        (raw(Method::Get, b"_nms", &[0, 0]), (0, 0x04)),
        (raw(Method::Get, b"_nms", &[9]), (0, 0x05)),
        (raw(Method::Get, b"_rpc", &[]), (0, 0x09)),
        (raw(Method::Get, b"_rpc", &[7, 0]), (0, 0x09)),
        (raw(Method::Get, b"args", &[0]), (0, 0x0a)),
        (raw(Method::Get, b"_rpc", &[0, 9]), (0, 0x0a)),
        (raw(Method::Get, b"_rpc", &[0, 0, 0]), (0, 0x04)),
        (raw(Method::Async, b"_png", &[]), (0, 0x7f)),
    ];
    for (frame, code) in cases {
        assert_eq!(refusal(&mut fw, &frame), Some(code), "{frame:?}");
    }
    assert_eq!(
        refusal(&mut fw, &raw(Method::Other(0x55), b"_png", &[])),
        Some((0, 0x7f))
    );
    // The handler's namespace is in byte 8 of the error reply.
    let reply = fw.handle(&raw(Method::Get, b"_rpc", &[7, 0])).unwrap();
    assert_eq!(reply.id, 1);
}

#[test]
fn bench_argument_and_value_errors() {
    let mut fw = firmware();
    let bad_args = Some((0x50, 1));
    let bad_value = Some((0x50, 2));
    for (frame, code) in [
        (raw(Method::Post, b"gain", &[0, 1, 2]), bad_args),
        (raw(Method::Post, b"schm", &[0, 1, 0]), bad_args),
        (raw(Method::Post, b"schm", &[0]), bad_args),
        (raw(Method::Post, b"strt", &[]), bad_args),
        (raw(Method::Post, b"strt", &[0, 0]), bad_args),
        (raw(Method::Critical, b"abrt", &[0]), bad_args),
        (raw(Method::Get, b"info", &[0, 0]), bad_args),
        // tpts: count 2 with one point's bytes.
        (
            raw(Method::Post, b"tpts", &[0, 0, 0, 2, 0, 0, 0, 0, 0, 0, 0, 0]),
            bad_args,
        ),
        (raw(Method::Post, b"schm", &[0, 9]), bad_value),
        (raw(Method::Post, b"strm", &[3, 0, 1]), bad_value),
        (raw(Method::Post, b"strm", &[1, 0, 0]), bad_value),
        (raw(Method::Post, b"rate", &0i32.to_be_bytes()), bad_value),
        (raw(Method::Post, b"lock", &[0, 2]), bad_value),
        (raw(Method::Post, b"vest", &[0, 2, 0, 0, 0, 0]), bad_value),
        (raw(Method::Post, b"vest", &[0, 7, 0, 0, 0, 0]), bad_value),
        (
            raw(
                Method::Post,
                b"traj",
                &[0, 9, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0],
            ),
            bad_value,
        ),
    ] {
        assert_eq!(refusal(&mut fw, &frame), code, "{frame:?}");
    }
    let negative_k = WireGains {
        k: -1,
        ..WireGains::from_gains(&fw.board.law.gains)
    };
    assert_eq!(
        send(
            &mut fw,
            Request::SetGains {
                axis: 0,
                gains: negative_k
            }
        ),
        Err(WireError::BadValue)
    );
    let massless = WireModel {
        mass_ukg: 0,
        ..WireModel::from_model(&LawModel::THESIS)
    };
    assert_eq!(
        send(
            &mut fw,
            Request::SetModel {
                axis: 0,
                model: massless
            }
        ),
        Err(WireError::BadValue)
    );
    assert_eq!(
        send(
            &mut fw,
            Request::OpenLoop {
                axis: 0,
                program: program(0)
            }
        ),
        Err(WireError::BadValue)
    );
    let mut bad_chamber = program(1000).encode_for_test();
    bad_chamber[1] = 3;
    assert_eq!(
        refusal(&mut fw, &raw(Method::Post, b"olrn", &bad_chamber)),
        bad_value
    );
    // Nothing refused changed the law.
    assert_eq!(fw.board.law.gains, firmware().board.law.gains);
}

#[test]
fn busy_fault_buffer_and_axis_errors() {
    let mut fw = firmware();
    assert_eq!(
        send(
            &mut fw,
            Request::SetTrajectory {
                axis: 0,
                trajectory: WireTrajectory::Points { count: 1 }
            }
        ),
        Err(WireError::Buffer)
    );
    let one = PointChunk::new(&[WirePoint::default()]).unwrap();
    assert_eq!(
        send(
            &mut fw,
            Request::LoadPoints {
                axis: 0,
                first: 5,
                points: one
            }
        ),
        Err(WireError::Buffer)
    );
    for axis in [1, 7, 255] {
        assert_eq!(
            send(&mut fw, Request::Info { axis }),
            Err(WireError::NoSuchAxis)
        );
        if axis != pneubench_protocol::EVERY_AXIS {
            assert_eq!(
                send(&mut fw, Request::Start { axis }),
                Err(WireError::NoSuchAxis)
            );
        }
        assert_eq!(
            send(&mut fw, Request::Reset { axis }),
            Err(WireError::NoSuchAxis)
        );
    }
    // The start of every axis is this board's axis 0 (and only `strt` takes that index).
    send(&mut fw, Request::Start { axis: 255 }).unwrap();
    assert!(fw.board.is_running());
    send(&mut fw, Request::Stop { axis: 0 }).unwrap();
    send(&mut fw, Request::Start { axis: 0 }).unwrap();
    assert_eq!(
        send(
            &mut fw,
            Request::SetScheme {
                axis: 0,
                scheme: Scheme::Smc1
            }
        ),
        Err(WireError::Busy)
    );
    assert_eq!(
        send(&mut fw, Request::Start { axis: 0 }),
        Err(WireError::Busy)
    );
    assert_eq!(
        send(&mut fw, Request::SetRate { rate_mhz: 1 }),
        Err(WireError::Busy)
    );
    send(&mut fw, Request::Abort).unwrap();
    for request in [
        Request::Start { axis: 0 },
        Request::Reset { axis: 0 },
        Request::OpenLoop {
            axis: 0,
            program: program(1000),
        },
    ] {
        assert_eq!(
            send(&mut fw, request),
            Err(WireError::FaultLatched),
            "{request:?}"
        );
    }
    send(&mut fw, Request::ClearFault { axis: 0 }).unwrap();
    send(&mut fw, Request::Start { axis: 0 }).unwrap();
}

/// A law whose scheme needs a gain the others do not: refused at the start, as the config
/// would refuse it.
#[test]
fn start_validates_the_law_as_the_config_does() {
    let mut fw = firmware();
    send(
        &mut fw,
        Request::SetScheme {
            axis: 0,
            scheme: Scheme::Smc1,
        },
    )
    .unwrap();
    let gains = WireGains {
        exponent: 0,
        ..WireGains::from_gains(&fw.board.law.gains)
    };
    send(&mut fw, Request::SetGains { axis: 0, gains }).unwrap();
    send(
        &mut fw,
        Request::SetScheme {
            axis: 0,
            scheme: Scheme::Smc2,
        },
    )
    .unwrap();
    assert_eq!(
        send(&mut fw, Request::Start { axis: 0 }),
        Err(WireError::BadValue)
    );
}

#[test]
fn addressing() {
    let mut fw = firmware();
    let mut other = raw(Method::Get, b"_png", &[]);
    other.mac = [1; 6];
    assert!(fw.handle(&other).is_none());
    let mut broadcast = other;
    broadcast.mac = BROADCAST;
    assert_eq!(fw.handle(&broadcast).unwrap().mac, MAC);
}

#[test]
fn fault_time_status_and_reset() {
    let mut fw = firmware();
    send(&mut fw, Request::Start { axis: 0 }).unwrap();
    for _ in 0..5 {
        fw.tick(&mut Still);
    }
    send(&mut fw, Request::Abort).unwrap();
    fw.tick(&mut Still);
    let Ok(Reply::Status(status)) = send(&mut fw, Request::Status { axis: 0 }) else {
        panic!("no status");
    };
    assert_eq!(
        (status.state, status.fault, status.fault_tick),
        (AxisState::Fault, FaultCode::Aborted, Some(5))
    );
    send(&mut fw, Request::ClearFault { axis: 0 }).unwrap();
    assert!(!fw.reset_requested());
    send(&mut fw, Request::Reset { axis: 0 }).unwrap();
    assert!(fw.take_reset_request());
    assert!(!fw.take_reset_request(), "taken once");
    let Ok(Reply::Status(status)) = send(&mut fw, Request::Status { axis: 0 }) else {
        panic!("no status");
    };
    assert_eq!(
        (status.state, status.tick, status.fault_tick),
        (AxisState::Idle, 0, None)
    );
    assert_eq!(*fw.last_sample(), Sample::default());
}

/// Asynchronous streaming sends every `decimation`-th tick while running, and decodes.
#[test]
fn async_stream_of_a_program() {
    let mut fw = firmware();
    send(
        &mut fw,
        Request::SetStream {
            mode: StreamMode::Asynchronous,
            decimation: 2,
        },
    )
    .unwrap();
    send(
        &mut fw,
        Request::OpenLoop {
            axis: 0,
            program: program(10_000),
        },
    )
    .unwrap();
    let frames: usize = (0..20)
        .filter_map(|_| fw.tick(&mut Still))
        .map(|f| {
            let s = WireSample::decode(&f).unwrap();
            assert!(f.method == Method::Async && f.id == 2 && s.is_running());
            s
        })
        .count();
    // Ticks 0..=10 run (the program ends after 10 ms); every second one is sent.
    assert_eq!(frames, 6);
    assert!(fw.program().is_none());
}

trait EncodeForTest {
    fn encode_for_test(&self) -> [u8; 19];
}

impl EncodeForTest for WireProgram {
    /// The `olrn` arguments, axis first.
    fn encode_for_test(&self) -> [u8; 19] {
        let frame = Request::OpenLoop {
            axis: 0,
            program: *self,
        }
        .encode(MAC)
        .unwrap();
        frame.args().try_into().unwrap()
    }
}

/// A rig at a settable count.
struct At(i64);
impl Encoder for At {
    fn read_counts(&mut self) -> i64 {
        self.0
    }
}
impl PressureSensors for At {
    fn read_pa(&mut self) -> [f64; 2] {
        [0.0; 2]
    }
}
impl LoadCell for At {
    fn read_n(&mut self) -> f64 {
        0.0
    }
}
impl ValveOutputs for At {
    fn write_volts(&mut self, _: [f64; 2]) {}
}
impl LockValve for At {
    fn set_engaged(&mut self, _: bool) {}
}

/// After a reset the rig is back at its start: the supervisor does not take that for an
/// encoder jump (it would without the reset's fresh supervisor).
#[test]
fn reset_forgets_the_encoder_history() {
    let mut fw = firmware();
    fw.board.supervisor.config.encoder_max_step_counts = 100;
    send(&mut fw, Request::Start { axis: 0 }).unwrap();
    fw.tick(&mut At(38_100));
    send(&mut fw, Request::Stop { axis: 0 }).unwrap();
    let mut moved = fw.clone();
    send(&mut fw, Request::Reset { axis: 0 }).unwrap();
    assert!(fw.take_reset_request());
    send(&mut fw, Request::Start { axis: 0 }).unwrap();
    assert_eq!(fw.tick(&mut At(0)), None);
    assert_eq!(fw.last_sample().fault, FaultCode::None);
    // The same jump without the reset is a fault.
    send(&mut moved, Request::Start { axis: 0 }).unwrap();
    moved.tick(&mut At(0));
    assert_eq!(moved.last_sample().fault, FaultCode::EncoderJump);
    assert_eq!(fw.board.supervisor.config.encoder_max_step_counts, 100);
}

/// Bytes in, one reply out per complete request, garbage skipped.
#[test]
fn feeding_bytes() {
    use pneubench_protocol::{Framing, MAX_FRAME_LEN};
    let mut fw = firmware();
    let mut parser = Parser::new(Framing::Legacy);
    let mut bytes = [0u8; MAX_FRAME_LEN];
    let n = Request::Status { axis: 0 }
        .encode(BROADCAST)
        .unwrap()
        .encode(Framing::Legacy, &mut bytes)
        .unwrap();
    let stream = [&[0xffu8, 0x00, 0x42][..], &bytes[..n], &bytes[..n]].concat();
    let replies: Vec<Frame> = stream
        .iter()
        .filter_map(|&b| fw.feed(&mut parser, b))
        .collect();
    assert_eq!(replies.len(), 2);
    assert!(replies.iter().all(|r| &r.rpc == b"stat" && r.upstream));
}

/// `schm` selects the linear baselines by wire number (5 PID, 6 PVA); their gains do not
/// travel, so each starts from its own defaults, and the board runs them.
#[test]
fn linear_baselines_are_selected_with_their_default_gains() {
    use pneubench_core::linear::LinearGains;
    let mut fw = firmware();
    for (scheme, gains) in [
        (Scheme::Pva, LinearGains::PVA),
        (Scheme::Pid, LinearGains::DEFAULT),
    ] {
        assert_eq!(Scheme::try_from(scheme.number()), Ok(scheme));
        send(&mut fw, Request::SetScheme { axis: 0, scheme }).unwrap();
        assert_eq!(fw.board.law.scheme, scheme);
        assert_eq!(fw.board.linear.gains, gains);
    }
    send(&mut fw, Request::Start { axis: 0 }).unwrap();
}
