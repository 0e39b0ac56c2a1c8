//! The orifice chambers on stiff parameters: a narrow proportional band, the widest accepted
//! orifice, a dead volume of a cubic millimetre. Each open-loop run (fill, drive into the end
//! stop, reverse, hold part-way) finishes in a bounded number of steps (counted, not timed),
//! with no integration failure, and agrees with the same run at a much tighter tolerance; the
//! implicit step is what takes the stiff stretches. A band of a thousandth of a pascal (a
//! bang-bang regulator) runs too, within the budget, and a budget that runs out is an error.

use pneubench_plant::{OrificeParameters, Plant, PlantParameters, ValveKind};

const T: f64 = 1e-3;
const SUPPLY: f64 = 689_476.0;

/// The chapter 5 rig's valve (a 20 ms first-order pilot) with the given orifice, band and
/// dead volume.
fn parameters(area_m2: f64, band_pa: f64, dead_volume_m3: f64) -> PlantParameters {
    let mut p = PlantParameters::thesis();
    p.valve.kind = ValveKind::Fopdt;
    p.valve.time_constant_s = 0.02;
    p.valve.dead_time_s = 0.0;
    p.chambers.orifice = Some(OrificeParameters::richer_hurmuzlu(
        area_m2, area_m2, SUPPLY, band_pa,
    ));
    p.chambers.dead_volume_m3 = dead_volume_m3;
    p
}

/// The commands of tick `n`: fill chamber 1 (the piston runs into the far end stop), then
/// chamber 2 with chamber 1 vented (back to the other end), then both part-way.
fn command(n: usize) -> [f64; 2] {
    match n {
        0..300 => [2.5e5, 0.0],
        300..600 => [0.0, 3.0e5],
        _ => [1.6e5, 1.4e5],
    }
}

/// Runs `ticks` periods at `tol`: the positions and gauge pressures of every tick.
fn run(p: PlantParameters, tol: f64, ticks: usize) -> (Plant, Vec<[f64; 3]>) {
    let mut plant = Plant::new(p, T, 0.05);
    let mut out = Vec::with_capacity(ticks);
    for n in 0..ticks {
        plant.advance_exact(command(n), T, tol, true);
        assert!(
            plant.integration_failure().is_none(),
            "tick {n} at {tol}: {}",
            plant.integration_failure().unwrap()
        );
        let s = plant.state();
        out.push([s.position_m, s.chamber1_pa, s.chamber2_pa]);
    }
    (plant, out)
}

/// Every stiff combination (the defaults; a 100 Pa band; the widest orifice; the dead volume
/// near its lower bound; the 10 Pa band, the lowest accepted, with both; calibrate's fitted
/// orifice): at most 200 step trials per tick on average, and within 1e-6 m and 1e-4 of the
/// supply (70 Pa) of the same run at 1e-12 everywhere.
#[test]
fn stiff_chambers_finish_in_bounded_steps_and_agree_with_a_tight_reference() {
    let cases = [
        // (area, band, dead volume, average step trials per tick at most)
        (2.0e-7, 2.0e4, 1.0e-6, 200.0),
        (2.0e-7, 100.0, 1.0e-6, 200.0),
        (1.0e-4, 100.0, 1.0e-6, 200.0),
        (1.0e-4, 100.0, 7.0e-8, 200.0),
        (1.0e-4, 10.0, 7.0e-8, 200.0),
        (2.0e-5, 2.0e4, 1.5e-7, 200.0),
    ];
    let ticks = 1000;
    for (area, band, dead, per_tick) in cases {
        let p = parameters(area, band, dead);
        let (plant, fast) = run(p, 1e-10, ticks);
        let steps = plant.orifice_steps();
        let average = steps.total() as f64 / ticks as f64;
        println!("area {area} band {band} dead {dead}: {steps:?}, {average} per tick");
        assert!(
            average <= per_tick,
            "area {area} band {band} dead {dead}: {average} step trials per tick ({steps:?})"
        );
        let (_, reference) = run(p, 1e-12, ticks);
        let mut worst = [0.0f64; 3];
        for (a, b) in fast.iter().zip(&reference) {
            for i in 0..3 {
                worst[i] = worst[i].max((a[i] - b[i]).abs());
            }
        }
        assert!(
            worst[0] < 1e-6 && worst[1] < 1e-4 * SUPPLY && worst[2] < 1e-4 * SUPPLY,
            "area {area} band {band} dead {dead}: worst differences {worst:?}"
        );
        let (lo, hi) = fast.iter().fold((f64::MAX, f64::MIN), |(lo, hi), r| {
            (lo.min(r[0]), hi.max(r[0]))
        });
        assert!(
            hi - lo > 0.05,
            "the piston crossed the stroke: {lo} to {hi}"
        );
    }
}

/// On the stiffest accepted combination the stiff stretches are taken by the implicit step.
#[test]
fn the_stiffest_case_takes_implicit_steps() {
    let (plant, _) = run(parameters(1.0e-4, 10.0, 7.0e-8), 1e-10, 1000);
    let steps = plant.orifice_steps();
    assert!(steps.implicit > steps.explicit, "{steps:?}");
}

/// A band of 1e-3 Pa (the regulator a bang-bang valve; the config refuses bands under
/// 10 Pa): the plant still runs it within the budget and its chambers settle at their pilots.
#[test]
fn a_bang_bang_band_runs_within_the_budget() {
    let (plant, rows) = run(parameters(2.0e-7, 1e-3, 1.0e-6), 1e-10, 1000);
    let steps = plant.orifice_steps();
    assert!(
        steps.most_in_a_piece < pneubench_plant::MAX_STEPS_PER_PIECE,
        "{steps:?}"
    );
    let last = rows.last().unwrap();
    // The pilot reaches 1.6e5 / 1.4e5 with its 20 ms lag long before the end.
    assert!((last[1] - 1.6e5).abs() < 1.0, "{last:?}");
    assert!((last[2] - 1.4e5).abs() < 1.0, "{last:?}");
}

/// A budget that runs out ends in a clear error and the plant holds from then on (no hang,
/// no answer past the failure): the tolerance far below rounding (1e-30) cannot be met.
#[test]
fn an_exhausted_budget_is_an_error_and_the_plant_holds() {
    let mut plant = Plant::new(parameters(1.0e-4, 100.0, 1.0e-9), T, 0.05);
    let mut failed_at = None;
    for n in 0..50 {
        plant.advance_exact(command(n), T, 1e-30, true);
        if plant.integration_failure().is_some() {
            failed_at = Some(n);
            break;
        }
    }
    let failure = plant.integration_failure().expect("the budget runs out");
    let message = failure.to_string();
    assert!(
        message.contains("orifice_proportional_band_pa"),
        "{message}"
    );
    assert!(message.contains("20000 steps"), "{message}");
    assert!(failed_at.is_some());
    let held = *plant.state();
    let steps = plant.orifice_steps().total();
    plant.advance_exact([3.0e5, 0.0], T, 1e-10, true);
    assert_eq!(plant.orifice_steps().total(), steps, "no more steps");
    assert_eq!(plant.state().position_m, held.position_m);
    assert_eq!(plant.state().chamber1_pa, held.chamber1_pa);
}
