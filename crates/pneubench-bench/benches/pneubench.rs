//! `cargo bench -p pneubench-bench`: one law step per scheme, one plant step per fidelity,
//! whole runs, and the thesis campaign.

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
    let nominal = experiment(NOMINAL_CONTINUOUS_2S);
    group.bench_function("continuous_ideal", |b| {
        b.iter(|| black_box(nominal.simulate()))
    });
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

criterion_group!(benches, law_step, plant_step, runs, campaign);
criterion_main!(benches);
