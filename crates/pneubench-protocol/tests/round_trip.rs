//! Every request and reply through its encoding, the Bowler frame (both framings) and the
//! parser, and back: the same value.

use pneubench_core::control::Scheme;
use pneubench_core::program::{Chamber, ProgramKind};
use pneubench_core::supervisor::FaultCode;
use pneubench_protocol::wire::{
    Bytes, POINTS_PER_FRAME, WireEstimates, WireLanding, WireMoveProfile,
};
use pneubench_protocol::*;
use proptest::prelude::*;

fn framing() -> impl Strategy<Value = Framing> {
    prop_oneof![Just(Framing::Legacy), Just(Framing::WithDataChecksum)]
}

fn scheme() -> impl Strategy<Value = Scheme> {
    prop::sample::select(Scheme::EVERY.to_vec())
}

fn fault() -> impl Strategy<Value = FaultCode> {
    prop::sample::select([&[FaultCode::None][..], &FaultCode::ALL].concat())
}

fn stream_mode() -> impl Strategy<Value = StreamMode> {
    prop::sample::select(StreamMode::ALL.to_vec())
}

prop_compose! {
    fn gains()(v in any::<[i32; 5]>()) -> WireGains {
        WireGains { lambda: v[0], k: v[1], boundary: v[2], exponent: v[3], zeta: v[4] }
    }
}

prop_compose! {
    fn model()(v in any::<[i32; 3]>()) -> WireModel {
        WireModel { mass_ukg: v[0], viscous_u_ns_per_m: v[1], coulomb_un: v[2] }
    }
}

prop_compose! {
    fn predictor()(v in any::<[i32; 4]>(), extended in any::<bool>()) -> WirePredictor {
        WirePredictor {
            valve_time_constant_us: v[0],
            dead_time_us: v[1],
            observer_bandwidth_mrad_s: v[2],
            static_friction_mn: v[3],
            extended,
        }
    }
}

prop_compose! {
    fn linear_gains()(v in any::<[i32; 7]>()) -> WireLinearGains {
        WireLinearGains {
            kp: v[0],
            ki: v[1],
            kd: v[2],
            ka: v[3],
            integral_limit_mn: v[4],
            integral_zone_um: v[5],
            acceleration_cutoff_mhz: v[6],
        }
    }
}

prop_compose! {
    fn move_profile()(v in any::<[i32; 3]>(), b in any::<[bool; 2]>()) -> WireMoveProfile {
        WireMoveProfile {
            acceleration_mm_s2: v[0], speed_um_s: v[1], approach_nm: v[2],
            mass_estimate: b[0], measured_force: b[1],
        }
    }
}

prop_compose! {
    fn landing()(v in any::<[i32; 4]>()) -> WireLanding {
        WireLanding { speed_um_s: v[0], landing_nm: v[1], hold_us: v[2], hold_band_nm: v[3] }
    }
}

prop_compose! {
    fn estimates()(v in any::<[i32; 4]>(), b in any::<[bool; 3]>()) -> WireEstimates {
        WireEstimates {
            friction: b[0], dead_time: b[1], dead_time_min_us: v[0], dead_time_max_us: v[1],
            memory_us: v[2], friction_slope: b[2], friction_travel_um: v[3],
        }
    }
}

fn estimator() -> impl Strategy<Value = WireEstimator> {
    prop_oneof![
        Just(WireEstimator::Difference),
        any::<i32>().prop_map(|cutoff_mhz| WireEstimator::Filtered { cutoff_mhz }),
        any::<i32>().prop_map(|lipschitz_mm_per_s3| WireEstimator::Levant {
            lipschitz_mm_per_s3
        }),
        any::<i32>().prop_map(|bandwidth_mrad_s| WireEstimator::Observer { bandwidth_mrad_s }),
        any::<i32>().prop_map(|timeout_us| WireEstimator::EdgeTiming { timeout_us }),
    ]
}

fn trajectory() -> impl Strategy<Value = WireTrajectory> {
    prop_oneof![
        any::<[i32; 3]>().prop_map(|v| WireTrajectory::Step {
            initial_um: v[0],
            target_um: v[1],
            start_us: v[2]
        }),
        any::<[i32; 3]>().prop_map(|v| WireTrajectory::Sine {
            amplitude_um: v[0],
            frequency_uhz: v[1],
            offset_um: v[2]
        }),
        (0..=i16::MAX as u16).prop_map(|count| WireTrajectory::Points { count }),
    ]
}

fn points() -> impl Strategy<Value = PointChunk> {
    prop::collection::vec(any::<[i32; 2]>(), 0..=POINTS_PER_FRAME).prop_map(|v| {
        let points: Vec<WirePoint> = v
            .iter()
            .map(|p| WirePoint {
                t_us: p[0],
                position_um: p[1],
            })
            .collect();
        PointChunk::new(&points).unwrap()
    })
}

prop_compose! {
    fn program()(chamber in prop::sample::select(vec![Chamber::One, Chamber::Two]),
                 kind in prop::sample::select(vec![ProgramKind::Step, ProgramKind::Ramp, ProgramKind::Prbs]),
                 v in any::<[i32; 4]>()) -> WireProgram {
        WireProgram { chamber, kind, from_pa: v[0], to_pa: v[1], change_us: v[2], duration_us: v[3] }
    }
}

fn request() -> impl Strategy<Value = Request> {
    let axis = any::<u8>;
    prop_oneof![
        Just(Request::Ping),
        Just(Request::NamespaceCount),
        any::<u8>().prop_map(|index| Request::NamespaceName { index }),
        any::<(u8, u8)>().prop_map(|(namespace, index)| Request::RpcName { namespace, index }),
        any::<(u8, u8)>().prop_map(|(namespace, index)| Request::RpcArgs { namespace, index }),
        axis().prop_map(|axis| Request::Info { axis }),
        any::<i32>().prop_map(|rate_mhz| Request::SetRate { rate_mhz }),
        (stream_mode(), any::<u16>())
            .prop_map(|(mode, decimation)| Request::SetStream { mode, decimation }),
        (axis(), scheme()).prop_map(|(axis, scheme)| Request::SetScheme { axis, scheme }),
        (axis(), gains()).prop_map(|(axis, gains)| Request::SetGains { axis, gains }),
        (axis(), model()).prop_map(|(axis, model)| Request::SetModel { axis, model }),
        (axis(), predictor())
            .prop_map(|(axis, predictor)| Request::SetPredictor { axis, predictor }),
        (axis(), linear_gains()).prop_map(|(axis, gains)| Request::SetLinearGains { axis, gains }),
        (axis(), any::<i32>())
            .prop_map(|(axis, preview_us)| Request::SetPreview { axis, preview_us }),
        (axis(), move_profile())
            .prop_map(|(axis, profile)| Request::SetMoveProfile { axis, profile }),
        (axis(), landing()).prop_map(|(axis, landing)| Request::SetLanding { axis, landing }),
        (axis(), estimates())
            .prop_map(|(axis, estimates)| Request::SetEstimates { axis, estimates }),
        (axis(), any::<i32>(), any::<i32>()).prop_map(|(axis, bias_pa, min_pa)| {
            Request::SetBias {
                axis,
                bias_pa,
                min_pa,
            }
        }),
        (axis(), any::<i32>(), any::<i32>()).prop_map(
            |(axis, gain_milli, integral_milli_per_s)| Request::SetPressureLoop {
                axis,
                gain_milli,
                integral_milli_per_s,
            }
        ),
        axis().prop_map(|axis| Request::DefaultModel { axis }),
        (axis(), estimator())
            .prop_map(|(axis, estimator)| Request::SetEstimator { axis, estimator }),
        (axis(), any::<u16>(), points()).prop_map(|(axis, first, points)| Request::LoadPoints {
            axis,
            first,
            points
        }),
        (axis(), trajectory())
            .prop_map(|(axis, trajectory)| Request::SetTrajectory { axis, trajectory }),
        axis().prop_map(|axis| Request::Start { axis }),
        axis().prop_map(|axis| Request::Stop { axis }),
        Just(Request::Abort),
        axis().prop_map(|axis| Request::Sample { axis }),
        (axis(), any::<bool>()).prop_map(|(axis, engaged)| Request::SetLock { axis, engaged }),
        axis().prop_map(|axis| Request::Status { axis }),
        axis().prop_map(|axis| Request::ClearFault { axis }),
        (axis(), program()).prop_map(|(axis, program)| Request::OpenLoop { axis, program }),
        axis().prop_map(|axis| Request::Reset { axis }),
    ]
}

prop_compose! {
    fn sample()(axis in any::<u8>(), tick in any::<u32>(), v in any::<[i32; 10]>(), status in any::<u8>(), fault in fault()) -> WireSample {
        WireSample {
            axis, tick, t_us: v[0], encoder_counts: v[1], pressures_pa: [v[2], v[3]], load_cell_mn: v[4],
            valve_uv: [v[5], v[6]], s_micro: v[7], force_micro: v[8], velocity_micro: v[9], status, fault,
        }
    }
}

prop_compose! {
    fn status()(axis in any::<u8>(), state in prop::sample::select(AxisState::ALL.to_vec()), tick in any::<u32>(),
                fault in fault(), fault_tick in prop::option::of(0..=i32::MAX as u32), v in any::<[u32; 5]>()) -> BoardStatus {
        BoardStatus {
            axis, state, tick, fault, fault_tick, lateness_p50_us: v[0], lateness_p99_us: v[1],
            lateness_max_us: v[2], overruns: v[3], samples_sent: v[4],
        }
    }
}

fn method() -> impl Strategy<Value = Method> {
    any::<u8>().prop_map(Method::from_byte)
}

/// A reply and a request it answers.
fn reply() -> impl Strategy<Value = (Reply, Request)> {
    let axis = any::<u8>;
    let types = || prop::collection::vec(any::<u8>(), 0..=16).prop_map(|v| Bytes::new(&v).unwrap());
    prop_oneof![
        Just((Reply::Pong, Request::Ping)),
        any::<u8>().prop_map(|count| (Reply::NamespaceCount { count }, Request::NamespaceCount)),
        ("[a-z.*;0-9]{0,40}", any::<u8>()).prop_map(|(name, count)| (
            Reply::NamespaceName {
                name: Bytes::new(name.as_bytes()).unwrap(),
                count
            },
            Request::NamespaceName { index: 0 }
        )),
        (any::<[u8; 3]>(), any::<[u8; 4]>()).prop_map(|(v, name)| (
            Reply::RpcName {
                namespace: v[0],
                index: v[1],
                count: v[2],
                name
            },
            Request::RpcName {
                namespace: 0,
                index: 0
            }
        )),
        (any::<[u8; 2]>(), method(), types(), method(), types()).prop_map(
            |(v, down, down_types, up, up_types)| (
                Reply::RpcArgs {
                    namespace: v[0],
                    index: v[1],
                    down,
                    down_types,
                    up,
                    up_types
                },
                Request::RpcArgs {
                    namespace: 0,
                    index: 0
                }
            )
        ),
        (any::<[u8; 2]>(), any::<[i32; 3]>(), any::<u16>()).prop_map(|(a, v, buffer_points)| (
            Reply::Info(BoardInfo {
                axis: a[0],
                axes: a[1],
                rate_mhz: v[0],
                pm_per_count: v[1],
                max_pressure_pa: v[2],
                buffer_points
            }),
            Request::Info { axis: a[0] }
        )),
        any::<i32>().prop_map(|rate_mhz| (Reply::Rate { rate_mhz }, Request::SetRate { rate_mhz })),
        (stream_mode(), any::<u16>()).prop_map(|(mode, decimation)| (
            Reply::Stream { mode, decimation },
            Request::SetStream { mode, decimation }
        )),
        (axis(), scheme()).prop_map(|(axis, scheme)| (
            Reply::Scheme { axis, scheme },
            Request::SetScheme { axis, scheme }
        )),
        (axis(), gains()).prop_map(|(axis, gains)| (
            Reply::Gains { axis, gains },
            Request::SetGains { axis, gains }
        )),
        (axis(), model()).prop_map(|(axis, model)| (
            Reply::Model { axis, model },
            Request::SetModel { axis, model }
        )),
        (axis(), predictor()).prop_map(|(axis, predictor)| (
            Reply::Predictor { axis, predictor },
            Request::SetPredictor { axis, predictor }
        )),
        (axis(), linear_gains()).prop_map(|(axis, gains)| (
            Reply::LinearGains { axis, gains },
            Request::SetLinearGains { axis, gains }
        )),
        (axis(), any::<i32>()).prop_map(|(axis, preview_us)| (
            Reply::Preview { axis, preview_us },
            Request::SetPreview { axis, preview_us }
        )),
        (axis(), move_profile()).prop_map(|(axis, profile)| (
            Reply::MoveProfile { axis, profile },
            Request::SetMoveProfile { axis, profile }
        )),
        (axis(), landing()).prop_map(|(axis, landing)| (
            Reply::Landing { axis, landing },
            Request::SetLanding { axis, landing }
        )),
        (axis(), estimates()).prop_map(|(axis, estimates)| (
            Reply::Estimates { axis, estimates },
            Request::SetEstimates { axis, estimates }
        )),
        (axis(), any::<i32>(), any::<i32>()).prop_map(|(axis, bias_pa, min_pa)| (
            Reply::Bias {
                axis,
                bias_pa,
                min_pa
            },
            Request::SetBias {
                axis,
                bias_pa,
                min_pa
            }
        )),
        (axis(), any::<i32>(), any::<i32>()).prop_map(
            |(axis, gain_milli, integral_milli_per_s)| (
                Reply::PressureLoop {
                    axis,
                    gain_milli,
                    integral_milli_per_s
                },
                Request::SetPressureLoop {
                    axis,
                    gain_milli,
                    integral_milli_per_s
                }
            )
        ),
        (axis(), model()).prop_map(|(axis, model)| (
            Reply::DefaultModel { axis, model },
            Request::DefaultModel { axis }
        )),
        (axis(), estimator()).prop_map(|(axis, estimator)| (
            Reply::Estimator { axis, estimator },
            Request::SetEstimator { axis, estimator }
        )),
        (axis(), any::<u16>(), points()).prop_map(|(axis, loaded, points)| (
            Reply::PointsLoaded { axis, loaded },
            Request::LoadPoints {
                axis,
                first: 0,
                points
            }
        )),
        (axis(), trajectory()).prop_map(|(axis, trajectory)| (
            Reply::Trajectory { axis, trajectory },
            Request::SetTrajectory { axis, trajectory }
        )),
        axis().prop_map(|axis| (Reply::Started { axis }, Request::Start { axis })),
        axis().prop_map(|axis| (Reply::Stopped { axis }, Request::Stop { axis })),
        Just((Reply::Aborted, Request::Abort)),
        sample().prop_map(|s| (Reply::Sample(s), Request::Sample { axis: s.axis })),
        (axis(), any::<bool>()).prop_map(|(axis, engaged)| (
            Reply::Lock { axis, engaged },
            Request::SetLock { axis, engaged }
        )),
        status().prop_map(|s| (Reply::Status(s), Request::Status { axis: s.axis })),
        axis().prop_map(|axis| (Reply::FaultCleared { axis }, Request::ClearFault { axis })),
        (axis(), program()).prop_map(|(axis, program)| (
            Reply::OpenLoop { axis, program },
            Request::OpenLoop { axis, program }
        )),
        axis().prop_map(|axis| (Reply::Reset { axis }, Request::Reset { axis })),
        (any::<(u8, u8)>(), request()).prop_map(|((zone, section), request)| (
            Reply::Error(WireError::from_code(zone, section)),
            request
        )),
    ]
}

/// The argument bytes a type list declares, when every type has a fixed size.
fn declared_len(types: &[u8]) -> Option<usize> {
    use pneubench_protocol::namespace::types::{I08, I16, I32};
    types
        .iter()
        .map(|t| match *t {
            I08 => Some(1),
            I16 => Some(2),
            I32 => Some(4),
            _ => None,
        })
        .sum()
}

/// The frame through the bytes of `framing` and the parser.
fn over_the_wire(frame: &Frame, framing: Framing) -> Frame {
    let mut bytes = [0u8; MAX_FRAME_LEN];
    let n = frame.encode(framing, &mut bytes).unwrap();
    let mut parser = Parser::new(framing);
    let delivered: Vec<Frame> = bytes[..n].iter().filter_map(|&b| parser.push(b)).collect();
    assert_eq!(delivered.len(), 1);
    delivered[0]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(3000))]

    #[test]
    fn every_request_round_trips(request in request(), framing in framing(), mac in any::<[u8; 6]>()) {
        let frame = request.encode(mac).unwrap();
        prop_assert!(!frame.upstream);
        prop_assert_eq!(frame.rpc, request.rpc().name);
        let received = over_the_wire(&frame, framing);
        prop_assert_eq!(Request::decode(&received), Ok(request));
        // What the board advertises (`args`) is what the codec writes.
        if let (Some(len), false) = (declared_len(request.rpc().down_types), &request.rpc().name == b"_nms") {
            prop_assert_eq!(received.args().len(), len);
        }
        // Exact lengths: one byte more or less is refused (but `_nms`, whose two shapes differ
        // by one byte).
        let args = received.args();
        let nms = &request.rpc().name == b"_nms";
        if !args.is_empty() && !nms {
            let mut short = received;
            short.set_args(&args[..args.len() - 1]).unwrap();
            prop_assert!(Request::decode(&short).is_err());
        }
        if args.len() < MAX_ARGS_LEN && !nms {
            let mut long = received;
            long.set_args(&[args, &[0]].concat()).unwrap();
            prop_assert!(Request::decode(&long).is_err());
        }
    }

    #[test]
    fn every_reply_round_trips((reply, request) in reply(), framing in framing(), mac in any::<[u8; 6]>()) {
        let frame = reply.encode(mac).unwrap();
        prop_assert!(frame.upstream && frame.mac == mac);
        let received = over_the_wire(&frame, framing);
        prop_assert_eq!(Reply::decode(&received, &request), Ok(reply));
        if let (Some(len), false) = (declared_len(request.rpc().up_types), matches!(reply, Reply::Error(_))) {
            prop_assert_eq!(received.args().len(), len, "{:?}", reply);
        }
    }

    /// Any arguments under any RPC name and method: decoding never panics.
    #[test]
    fn hostile_requests_never_panic(name in prop::sample::select(
            pneubench_protocol::namespace::NAMESPACES.iter().flat_map(|n| n.rpcs.iter().map(|r| r.name)).collect::<Vec<_>>()),
            method in method(), args in prop::collection::vec(any::<u8>(), 0..=MAX_ARGS_LEN), request in request()) {
        let mut frame = Frame::new(BROADCAST, method, name);
        frame.set_args(&args).unwrap();
        // What decodes is what it encodes back to: no byte is ignored.
        if let Ok(decoded) = Request::decode(&frame) {
            if matches!(method, Method::Get | Method::Post | Method::Critical) {
                let again = decoded.encode(BROADCAST).unwrap();
                prop_assert_eq!(again.args(), frame.args());
            }
        }
        let _ = Reply::decode(&frame, &request);
        let _ = WireSample::decode(&frame);
    }
}

#[test]
fn unknown_fault_bytes_are_errors_not_no_fault() {
    let sample = WireSample::default();
    let mut frame = Reply::Sample(sample).encode([0; 6]).unwrap();
    let mut args = frame.args().to_vec();
    *args.last_mut().unwrap() = FaultCode::ALL.len() as u8 + 1;
    frame.set_args(&args).unwrap();
    assert_eq!(
        Reply::decode(&frame, &Request::Sample { axis: 0 }),
        Err(WireError::BadValue)
    );
}

#[test]
fn the_async_sample_frame() {
    let sample = WireSample {
        tick: 7,
        fault: FaultCode::StrokeLimit,
        ..WireSample::default()
    };
    let frame = sample.async_frame([1; 6]).unwrap();
    assert_eq!(
        (frame.method, frame.id, frame.upstream),
        (Method::Async, 2, true)
    );
    assert_eq!(frame.args().len(), pneubench_protocol::sample::SAMPLE_LEN);
    assert_eq!(frame.encoded_len(Framing::WithDataChecksum), 63);
    assert_eq!(WireSample::decode(&frame), Ok(sample));
}
