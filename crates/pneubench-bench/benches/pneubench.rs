//! `cargo bench -p pneubench-bench`: one law step per scheme, one plant step per fidelity,
//! whole runs, trace formatting, and the thesis campaign.

use criterion::{Criterion, criterion_group, criterion_main};
use pneubench_bench::{NOMINAL_CONTINUOUS_2S, REALISTIC_2S, experiment};
use pneubench_core::{GainPreset, LawModel, MeasuredState, ReferenceState, Scheme, SlidingModeLaw};
use pneubench_plant::{Plant, PlantParameters, ValveKind};
use std::hint::black_box;

fn law_step(c: &mut Criterion) {
    let mut group = c.benchmark_group("law_step");
    for scheme in Scheme::ALL {
        let law = SlidingModeLaw::new(scheme, GainPreset::Table4_1.gains(scheme), LawModel::THESIS);
        let reference = ReferenceState {
            position_m: 0.0381,
            velocity_mps: 0.0,
            acceleration_mps2: 0.0,
        };
        let mut measured = MeasuredState {
            position_m: 0.02,
            velocity_mps: 0.1,
        };
        group.bench_function(scheme.name(), |b| {
            b.iter(|| {
                measured.position_m += 1e-9;
                black_box(law.update(black_box(&reference), black_box(&measured)))
            })
        });
    }
    group.finish();
}

fn plant_step(c: &mut Criterion) {
    let mut group = c.benchmark_group("plant_step");
    for (name, kind, dead_time_s) in [
        ("ideal", ValveKind::Ideal, 0.0),
        ("fopdt", ValveKind::Fopdt, 0.0),
        ("fopdt_dead_30ms", ValveKind::Fopdt, 0.03),
        ("second_order", ValveKind::SecondOrder, 0.03),
    ] {
        let mut parameters = PlantParameters::thesis();
        parameters.valve.kind = kind;
        parameters.valve.dead_time_s = dead_time_s;
        let mut plant = Plant::new(parameters, 5e-5, 0.05);
        let mut k = 0u64;
        group.bench_function(name, |b| {
            b.iter(|| {
                k += 1;
                let p = if k % 2000 < 1000 { 1.5e5 } else { 0.0 };
                plant.step(black_box([p, 0.0]));
                black_box(plant.state().position_m)
            })
        });
        // One whole 1 ms control period with the exact step (20 of the steps above), pushed
        // toward 50 mm from either side (stick-slip on the free stroke, no cushion).
        let mut plant = Plant::new(parameters, 1e-3, 0.05);
        plant.prepare_exact(1e-3);
        group.bench_function(format!("{name}_exact_tick_1ms"), |b| {
            b.iter(|| {
                let command = if plant.state().position_m < 0.05 {
                    [1.5e5, 0.0]
                } else {
                    [0.0, 1.5e5]
                };
                plant.advance_exact(black_box(command), 1e-3, 1e-10, true);
                black_box(plant.state().position_m)
            })
        });
    }
    group.finish();
}

fn runs(c: &mut Criterion) {
    let mut group = c.benchmark_group("run_2s");
    group.sample_size(20);
    let realistic = experiment(REALISTIC_2S);
    group.bench_function("sampled_fopdt_quantized", |b| {
        b.iter(|| black_box(realistic.simulate()))
    });
    let fixed20 = experiment(&format!(
        "{REALISTIC_2S}plant_integrator = \"fixed_step\"\nintegrator_substeps = 20\n"
    ));
    group.bench_function("sampled_fopdt_quantized_fixed_20_substeps", |b| {
        b.iter(|| black_box(fixed20.simulate()))
    });
    let nominal = experiment(NOMINAL_CONTINUOUS_2S);
    group.bench_function("continuous_ideal", |b| {
        b.iter(|| black_box(nominal.simulate()))
    });
    group.finish();
}

/// Formatting one realistic 2 s trace (2001 rows x 24 columns) as CSV: through serde and
/// `csv` (the writer before), and directly with `ryu`/`itoa` (`Trace::to_csv_bytes`); and as
/// `.npy` (`Trace::to_npy_bytes`).
fn trace_csv(c: &mut Criterion) {
    let mut group = c.benchmark_group("trace_csv_2001_rows");
    let trace = experiment(REALISTIC_2S).simulate().trace;
    group.bench_function("serde_csv", |b| {
        b.iter(|| {
            let mut writer = csv::Writer::from_writer(Vec::with_capacity(600_000));
            for row in &trace.rows {
                writer.serialize(row).unwrap();
            }
            black_box(writer.into_inner().unwrap())
        })
    });
    group.bench_function("direct_ryu", |b| b.iter(|| black_box(trace.to_csv_bytes())));
    // The same trace as `trace.npy` (raw little-endian records).
    group.bench_function("npy", |b| b.iter(|| black_box(trace.to_npy_bytes())));
    group.finish();
}

fn campaign(c: &mut Criterion) {
    let mut group = c.benchmark_group("campaign");
    group.sample_size(10);
    let thesis = pneubench_lab::Campaign::load("thesis").expect("built-in campaign");
    group.bench_function("thesis_in_memory", |b| {
        b.iter(|| black_box(thesis.run(None, &|| {}).unwrap()))
    });
    group.finish();
}

/// Fixed device readings: the tick's own cost, without a plant.
struct StubDevices(i64);
impl pneubench_core::board::Encoder for StubDevices {
    fn read_counts(&mut self) -> i64 {
        self.0 += 1;
        self.0 % 3000
    }
}
impl pneubench_core::board::PressureSensors for StubDevices {
    fn read_pa(&mut self) -> [f64; 2] {
        [2.0e5, 0.0]
    }
}
impl pneubench_core::board::LoadCell for StubDevices {
    fn read_n(&mut self) -> f64 {
        3.0
    }
}
impl pneubench_core::board::ValveOutputs for StubDevices {
    fn write_volts(&mut self, volts: [f64; 2]) {
        black_box(volts);
    }
}
impl pneubench_core::board::LockValve for StubDevices {
    fn set_engaged(&mut self, engaged: bool) {
        black_box(engaged);
    }
}

fn protocol(c: &mut Criterion) {
    use pneubench_protocol::{Framing, MAX_FRAME_LEN, Parser, Request, StreamMode, WireSample};
    let experiment = experiment(REALISTIC_2S);
    let board = experiment.board_loop(2000.0 / 0.0254);
    let mut firmware = pneubench_firmware::Firmware::new([1; 6], board, 12_700_000);
    let stream = Request::SetStream {
        mode: StreamMode::Asynchronous,
        decimation: 1,
    }
    .encode([1; 6])
    .unwrap();
    firmware.handle(&stream).expect("strm answered");
    firmware.board.start();
    let trajectory = experiment.trajectory.as_core();
    let mut devices = StubDevices(0);
    let sample = firmware.board.tick(&trajectory, &mut devices);
    let frame = WireSample::from_sample(0, &sample)
        .async_frame([1; 6])
        .unwrap();
    let mut bytes = [0u8; MAX_FRAME_LEN];
    let n = frame.encode(Framing::WithDataChecksum, &mut bytes).unwrap();

    let mut group = c.benchmark_group("bowler");
    group.throughput(criterion::Throughput::Elements(1));
    group.bench_function("encode_sample_frame", |b| {
        b.iter(|| {
            let mut out = [0u8; MAX_FRAME_LEN];
            black_box(
                black_box(&frame)
                    .encode(Framing::WithDataChecksum, &mut out)
                    .unwrap(),
            )
        })
    });
    let mut parser = Parser::new(Framing::WithDataChecksum);
    group.bench_function("parse_sample_frame", |b| {
        b.iter(|| {
            let mut got = None;
            for &byte in black_box(&bytes[..n]) {
                got = parser.push(byte).or(got);
            }
            black_box(got.unwrap())
        })
    });
    group.finish();

    let mut group = c.benchmark_group("board_tick");
    let mut board = experiment.board_loop(2000.0 / 0.0254);
    board.start();
    group.bench_function("loop_tick", |b| {
        b.iter(|| black_box(board.tick(black_box(&trajectory), &mut devices)))
    });
    group.bench_function("firmware_tick_with_async_frame", |b| {
        b.iter(|| {
            let frame = firmware.tick(&mut devices).expect("async frame");
            let mut out = [0u8; MAX_FRAME_LEN];
            black_box(frame.encode(Framing::WithDataChecksum, &mut out).unwrap())
        })
    });
    group.finish();
}

criterion_group!(
    benches, law_step, plant_step, runs, trace_csv, campaign, protocol
);
criterion_main!(benches);
