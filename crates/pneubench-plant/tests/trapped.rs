//! The trapped idle chamber against physics: `(P + P_atm) V^n` constant along the motion from
//! the moment the valve shuts, the energy of the frictionless gas spring conserved, and its
//! small-oscillation frequency.

use pneubench_plant::trapped::ATMOSPHERE_PA;
use pneubench_plant::{FrictionParameters, IdleChamber, Plant, PlantParameters, ValveKind};

const T: f64 = 1e-3;
const TOL: f64 = 1e-12;
const V0: f64 = 1.0e-6;

fn plant(n: f64, x0: f64, kind: ValveKind) -> Plant {
    let mut p = PlantParameters::thesis();
    p.valve.kind = kind;
    p.chambers.idle = IdleChamber::Trapped;
    p.chambers.dead_volume_m3 = V0;
    p.chambers.polytropic_index = n;
    p.friction = FrictionParameters::symmetric(0.0, 0.0, 0.0);
    Plant::new(p, T, x0)
}

/// The chambers' polytropic potential: `U = -(C V^(1-n) / (1-n) - P_atm V)` per chamber
/// (`C ln V` for n = 1), whose derivative in x is minus the chamber's force on the piston.
fn potential(plant: &Plant, invariants: [f64; 2], x: f64, n: f64) -> f64 {
    (0..2)
        .map(|i| {
            let v = plant.chamber_volume_m3(i, x);
            let g = if n == 1.0 {
                invariants[i] * v.ln()
            } else {
                invariants[i] * v.powf(1.0 - n) / (1.0 - n)
            };
            -(g - ATMOSPHERE_PA * v)
        })
        .sum()
}

fn invariant(plant: &Plant, i: usize, pa: f64, x: f64, n: f64) -> f64 {
    (pa + ATMOSPHERE_PA) * plant.chamber_volume_m3(i, x).powf(n)
}

/// Both valves shut from the start: both chambers hold atmospheric air; set moving at 0.2 m/s
/// without friction, the piston oscillates on the gas spring. Along it, each chamber keeps
/// `(P + P_atm) V^n` and the energy `m v^2 / 2 + U` stays what it was, for n = 1 and 1.4.
#[test]
fn gas_spring_keeps_its_air_and_its_energy() {
    for n in [1.0, 1.4] {
        let (x0, v0) = (0.05, 0.2);
        let mut p = plant(n, x0, ValveKind::Fopdt);
        p.set_velocity_mps(v0);
        let m = p.parameters().total_mass_kg();
        let c = [invariant(&p, 0, 0.0, x0, n), invariant(&p, 1, 0.0, x0, n)];
        let e0 = 0.5 * m * v0 * v0 + potential(&p, c, x0, n);
        let (mut lo, mut hi) = (x0, x0);
        for k in 0..1000 {
            p.advance_exact([0.0, 0.0], T, TOL, true);
            let s = *p.state();
            lo = lo.min(s.position_m);
            hi = hi.max(s.position_m);
            for (i, pa) in [s.chamber1_pa, s.chamber2_pa].into_iter().enumerate() {
                let now = invariant(&p, i, pa, s.position_m, n);
                assert!(
                    (now - c[i]).abs() <= 1e-12 * c[i],
                    "n {n} tick {k} chamber {i}"
                );
            }
            let e = 0.5 * m * s.velocity_mps.powi(2) + potential(&p, c, s.position_m, n);
            let scale = 0.5 * m * v0 * v0;
            assert!((e - e0).abs() < 1e-7 * scale, "n {n} tick {k}: {e} vs {e0}");
        }
        // It did oscillate (a few mm each way), inside the stroke.
        assert!(
            lo < x0 - 2e-3 && hi > x0 + 2e-3 && lo > 0.0 && hi < 0.114,
            "{lo} {hi}"
        );
    }
}

/// Small oscillations: `omega = sqrt(n (P1 A1^2 / V1 + P2 A2^2 / V2) / m)` (absolute
/// pressures, here atmospheric); the stops (v = 0) come every half period.
#[test]
fn gas_spring_small_oscillation_frequency() {
    for n in [1.0, 1.2, 1.4] {
        let x0 = 0.05;
        let mut p = plant(n, x0, ValveKind::Ideal);
        p.set_velocity_mps(1e-3);
        let rig = p.parameters().rig;
        let (a1, a2) = (rig.bore_area_m2(), rig.rod_side_area_m2());
        let (v1, v2) = (p.chamber_volume_m3(0, x0), p.chamber_volume_m3(1, x0));
        let k = n * ATMOSPHERE_PA * (a1 * a1 / v1 + a2 * a2 / v2);
        let omega = (k / p.parameters().total_mass_kg()).sqrt();
        let mut stops = Vec::new();
        for _ in 0..2000 {
            p.advance_exact([0.0, 0.0], T, TOL, true);
            if let Some(t) = p.last_events_s().0 {
                if stops.last() != Some(&t) {
                    stops.push(t);
                }
            }
        }
        assert!(stops.len() > 10, "{stops:?}");
        let half = (stops[stops.len() - 1] - stops[0]) / (stops.len() - 1) as f64;
        let expected = std::f64::consts::PI / omega;
        assert!(
            (half - expected).abs() < 1e-5 * expected,
            "n {n}: {half} vs {expected}"
        );
    }
}

/// Filled to 3 bar, then shut (command 0) while an outside force pushes the piston back: the
/// chamber keeps the air it had at the moment it shut, `(P + P_atm) V^n` from then on; the
/// vented model instead empties it.
#[test]
fn shut_after_a_fill_holds_the_air_it_had() {
    let n = 1.4;
    let mut p = plant(n, 0.05, ValveKind::Fopdt);
    let mut vented = Plant::new(PlantParameters::thesis(), T, 0.05);
    // Hold the piston while filling: a force against the pressure.
    for _ in 0..300 {
        p.set_external_force_n(-20.5);
        p.advance_exact([3.0e5, 0.0], T, TOL, true);
        vented.advance_exact([3.0e5, 0.0], T, TOL, true);
    }
    let s = *p.state();
    let c = invariant(&p, 0, s.chamber1_pa, s.position_m, n);
    p.set_external_force_n(-30.0);
    for _ in 0..200 {
        p.advance_exact([0.0, 0.0], T, TOL, true);
        vented.advance_exact([0.0, 0.0], T, TOL, true);
        let s = *p.state();
        let now = invariant(&p, 0, s.chamber1_pa, s.position_m, n);
        assert!((now - c).abs() <= 1e-12 * c);
    }
    assert!(
        p.state().chamber1_pa > 3.0e5,
        "compressed: {}",
        p.state().chamber1_pa
    );
    assert!(vented.state().chamber1_pa < 1.0e3);
}

/// Open loop, the same commands (chamber 1 filled for 40 ms, then shut; chamber 2 shut
/// throughout, then filled, then shut): the fixed-step plant (trapped pressure held over each
/// step: first order) converges to the exact step (trapped segments adaptive) as its step
/// shrinks, 10 us to 1 us: the largest difference falls about tenfold, to under 0.5 um.
#[test]
fn fixed_step_converges_to_the_exact_step_with_trapped_air() {
    for kind in [ValveKind::Fopdt, ValveKind::VentDeadTime] {
        let make = |dt: f64| {
            let mut p = PlantParameters::thesis();
            p.valve.kind = kind;
            p.valve.dead_time_s = if kind == ValveKind::VentDeadTime {
                0.01
            } else {
                0.0
            };
            p.chambers.idle = IdleChamber::Trapped;
            p.chambers.polytropic_index = 1.4;
            Plant::new(p, dt, 0.03)
        };
        let command = |t: f64| match t {
            t if t < 0.04 => [4.0e5, 0.0],
            t if t < 0.15 => [0.0, 0.0],
            t if t < 0.2 => [0.0, 3.0e5],
            _ => [0.0, 0.0],
        };
        let mut exact = make(T);
        let mut fixed = [(make(1e-5), 100), (make(1e-6), 1000)];
        let mut max_dx = [0.0f64; 2];
        for k in 0..400 {
            let c = command(k as f64 * T);
            exact.advance_exact(c, T, TOL, true);
            for (j, (plant, steps)) in fixed.iter_mut().enumerate() {
                for _ in 0..*steps {
                    plant.step(c);
                }
                let dx = (exact.state().position_m - plant.state().position_m).abs();
                max_dx[j] = max_dx[j].max(dx);
            }
        }
        assert!(exact.adaptive_segments() > 0);
        assert!(exact.state().position_m > 0.035, "it moved");
        assert!(max_dx[1] < 5e-7, "{kind:?}: {max_dx:?} m");
        assert!(max_dx[0] > 5.0 * max_dx[1], "{kind:?}: {max_dx:?} m");
    }
}
