//! f64 against f32 for the board's arithmetic, on the PC: the generic copy of the law and
//! signal chain ([`pneubench_pil::numeric`]) in f64 reproduces the core's board loop count for
//! count on the realistic rig; in f32 it shows what single precision would change in a run.

use pneubench_core::board::{Encoder, LoadCell, LockValve, PressureSensors, ValveOutputs};
use pneubench_core::control::{GainPreset, LawModel, Scheme, SlidingModeLaw};
use pneubench_core::{MeasuredState, ReferenceState, RigParameters, SignalChain};
use pneubench_pil::numeric::{Real, Tick};
use pneubench_sim::{Config, Experiment};

/// The realistic rig of the PIL test: fopdt valve, 0.9 N static friction, 2000 counts/in,
/// sensor noise; the 38.1 mm step.
fn realistic(scheme: &str) -> Experiment {
    let text = format!(
        "[plant]\nvalve = \"fopdt\"\nstatic_friction_n = 0.9\n\
         pressure_sensor_noise_pa = 400.0\nload_cell_noise_n = 0.05\n\
         [controller]\nscheme = \"{scheme}\"\n[trajectory]\ntarget_mm = 38.1\n\
         [run]\ncontrol = \"sampled\"\nduration_s = 2.0\nseed = 7\n"
    );
    let config = Config::from_toml_str(&text, "<numeric>").unwrap();
    Experiment::from_config(&config, "<numeric>").unwrap()
}

/// The run's encoder counts with the law and chain computed in `R`, with the sensor reads and
/// output writes in the board loop's order (so that the noise draws are the same).
fn counts_with<R: Real>(experiment: &Experiment) -> Vec<i64> {
    let mut rig = experiment.rig();
    let mut tick = Tick::<R>::new(
        &experiment.law,
        &experiment.plant.rig,
        experiment.period_s,
        rig.counts_per_m(),
    );
    let trajectory = experiment.trajectory.as_core();
    let mut counts = Vec::new();
    for k in 0..=experiment.periods {
        let c = rig.read_counts();
        rig.read_pa();
        rig.read_n();
        let r = trajectory.sample(k as f64 * experiment.period_s);
        let reference = [r.position_m, r.velocity_mps, r.acceleration_mps2].map(R::of);
        let out = tick.tick(c, reference);
        rig.set_engaged(false);
        rig.write_volts(out.volts.map(R::to_f64));
        rig.advance();
        counts.push(c);
    }
    counts
}

#[test]
fn the_generic_law_in_f64_is_the_core_law_bit_for_bit() {
    let chain = SignalChain::new(&RigParameters::THESIS);
    for scheme in Scheme::ALL {
        let law = SlidingModeLaw::new(scheme, GainPreset::Table4_1.gains(scheme), LawModel::THESIS);
        let tick = Tick::<f64>::new(&law, &RigParameters::THESIS, 0.001, 2000.0 / 0.0254);
        for i in -200..=200 {
            let (x, v) = (0.02 + f64::from(i) * 1.3e-4, f64::from(i) * 7e-4);
            let reference = ReferenceState {
                position_m: 0.0381,
                velocity_mps: 0.01,
                acceleration_mps2: -0.2,
            };
            let core = law.update(
                &reference,
                &MeasuredState {
                    position_m: x,
                    velocity_mps: v,
                },
            );
            let force = tick.force([0.0381, 0.01, -0.2], x, v);
            assert_eq!(force.to_bits(), core.force_n.to_bits(), "{scheme:?} at {i}");
            let wanted = chain.force_to_pressures(core.force_n);
            let volts = [
                chain.pressure_to_voltage_v(wanted.chamber1_pa),
                chain.pressure_to_voltage_v(wanted.chamber2_pa),
            ];
            assert_eq!(tick.volts(force), volts, "{scheme:?} at {i}");
        }
    }
}

#[test]
fn f64_reproduces_the_board_loop_and_f32_stays_within_a_few_counts() {
    for scheme in ["smc1", "smc2", "smc3"] {
        let experiment = realistic(scheme);
        let board: Vec<i64> = experiment
            .run()
            .rows
            .iter()
            .map(|r| r.encoder_counts)
            .collect();
        let f64_counts = counts_with::<f64>(&experiment);
        assert_eq!(f64_counts, board, "{scheme}: the f64 copy is not the core");
        let f32_counts = counts_with::<f32>(&experiment);
        let differing = board
            .iter()
            .zip(&f32_counts)
            .filter(|(a, b)| a != b)
            .count();
        let worst = board
            .iter()
            .zip(&f32_counts)
            .map(|(a, b)| (a - b).abs())
            .max()
            .unwrap();
        let last = (board.last().unwrap() - f32_counts.last().unwrap()).abs();
        println!(
            "{scheme}: f32 differs from f64 at {differing} of {} ticks, by at most {worst} counts; \
             final position {} vs {} counts",
            board.len(),
            f32_counts.last().unwrap(),
            board.last().unwrap()
        );
        // 1.5 in is 3000 counts: f32 keeps the step and its final position to a count or two.
        assert!(
            f32_counts.last().unwrap().abs_diff(3000) <= 3,
            "{scheme}: f32 did not settle"
        );
        assert!(last <= 3, "{scheme}: final positions {last} counts apart");
    }
}
