//! The orifice chamber model against physics: the choked flow against its analytic value,
//! filling and exhausting a fixed volume against the closed forms (isothermal and adiabatic),
//! the chambers' mass against the integral of their flows, a shut chamber's `P V^alpha`, and a
//! regulated chamber settling at its pilot pressure.

use pneubench_plant::orifice::{self, GAS_CONSTANT, TEMPERATURE_K, mass_flux};
use pneubench_plant::trapped::ATMOSPHERE_PA;
use pneubench_plant::{
    FrictionParameters, IdleChamber, OrificeParameters, Plant, PlantParameters, ValveKind,
    air_mass_kg,
};

const T: f64 = 1e-3;
const TOL: f64 = 1e-10;
const SUPPLY: f64 = 689_476.0;
const AREA: f64 = 2.0e-7;

fn parameters(alpha_in: f64, alpha_out: f64, alpha: f64) -> PlantParameters {
    let mut p = PlantParameters::thesis();
    p.valve.kind = ValveKind::Ideal;
    let mut o = OrificeParameters::richer_hurmuzlu(AREA, AREA, SUPPLY, 2.0e4);
    o.alpha_in = alpha_in;
    o.alpha_out = alpha_out;
    o.alpha_volume = alpha;
    p.chambers.orifice = Some(o);
    p.chambers.dead_volume_m3 = 2.0e-6;
    p
}

/// A piston held by a static friction no pressure here can beat: the bore side is a fixed
/// volume.
fn blocked(alpha_in: f64, alpha_out: f64) -> Plant {
    let mut p = parameters(alpha_in, alpha_out, 1.2);
    p.friction = FrictionParameters::symmetric(22.8, 1.0e3, 1.0e3);
    Plant::new(p, T, 0.05)
}

/// Choked flow: `q = A C1 P_u / sqrt(T)` with `C1` from its definition, and the flow at the
/// critical ratio equal from both laws.
#[test]
fn choked_flow_is_the_analytic_value() {
    let k: f64 = 1.4;
    let c1 = (k / GAS_CONSTANT * (2.0 / (k + 1.0)).powf((k + 1.0) / (k - 1.0))).sqrt();
    for pu in [2.0e5, 5.0e5, 7.9e5] {
        for r in [0.0, 0.1, 0.3, 0.5] {
            let q = mass_flux(pu, r * pu);
            let expected = c1 * pu / TEMPERATURE_K.sqrt();
            assert!(
                (q - expected).abs() <= 1e-12 * expected,
                "{q} vs {expected}"
            );
        }
        // Subsonic law at the critical ratio gives the choked value (the laws meet).
        let rc = orifice::critical_ratio();
        let c2 = orifice::c2();
        let sub = c2 * pu / TEMPERATURE_K.sqrt()
            * rc.powf(1.0 / k)
            * (1.0 - rc.powf((k - 1.0) / k)).sqrt();
        assert!((sub - c1 * pu / TEMPERATURE_K.sqrt()).abs() < 1e-9 * sub);
    }
}

/// Filling a fixed volume V at the choked rate: `P(t) = P_atm + alpha_in R T A C1 P_s t /
/// (V sqrt(T))` while `P / P_s <= 0.528`, for alpha_in = 1 (isothermal) and 1.4 (adiabatic);
/// the time to reach 300 kPa absolute within 1 microsecond of the closed form.
#[test]
fn filling_a_fixed_volume_follows_the_closed_form() {
    for alpha_in in [1.0, 1.4] {
        let mut plant = blocked(alpha_in, 1.0);
        let volume = plant.chamber_volume_m3(0, 0.05);
        let ps = ATMOSPHERE_PA + SUPPLY;
        let rate = alpha_in * GAS_CONSTANT * TEMPERATURE_K * AREA * orifice::c1() * ps
            / (TEMPERATURE_K.sqrt() * volume);
        let target_abs = 3.0e5;
        let t_closed = (target_abs - ATMOSPHERE_PA) / rate;
        let choked_until = orifice::critical_ratio() * ps;
        let mut reached = None;
        let mut previous = ATMOSPHERE_PA;
        for n in 1..=200 {
            plant.advance_exact([SUPPLY, 0.0], T, TOL, true);
            let p = plant.state().chamber1_pa + ATMOSPHERE_PA;
            let t = n as f64 * T;
            assert_eq!(plant.state().position_m, 0.05);
            if p < choked_until {
                let expected = ATMOSPHERE_PA + rate * t;
                assert!(
                    (p - expected).abs() < 1e-6 * expected,
                    "t {t}: {p} vs {expected}"
                );
            }
            if reached.is_none() && p >= target_abs {
                // Linear inside the tick while choked: interpolate the crossing.
                reached = Some(t - T * (p - target_abs) / (p - previous));
            }
            previous = p;
        }
        let reached = reached.expect("reaches 300 kPa");
        assert!(
            (reached - t_closed).abs() < 1e-6,
            "alpha_in {alpha_in}: {reached} vs {t_closed}"
        );
    }
}

/// Exhausting a fixed volume while choked (`P >= P_atm / 0.528`):
/// `P(t) = P_0 exp(-t / tau)`, `tau = V sqrt(T) / (alpha_out R T A C1)`, for alpha_out = 1 and
/// 1.4.
#[test]
fn exhausting_a_fixed_volume_follows_the_closed_form() {
    for alpha_out in [1.0, 1.4] {
        let mut plant = blocked(1.4, alpha_out);
        for _ in 0..300 {
            plant.advance_exact([SUPPLY, 0.0], T, TOL, true);
        }
        let p0 = plant.state().chamber1_pa + ATMOSPHERE_PA;
        assert!(
            (p0 - ATMOSPHERE_PA - SUPPLY).abs() < 1.0e3,
            "near the supply: {p0}"
        );
        let volume = plant.chamber_volume_m3(0, 0.05);
        let tau = volume * TEMPERATURE_K.sqrt()
            / (alpha_out * GAS_CONSTANT * TEMPERATURE_K * AREA * orifice::c1());
        let choked_above = ATMOSPHERE_PA / orifice::critical_ratio();
        let mut checked = 0;
        for n in 1..=100 {
            plant.advance_exact([0.0, 0.0], T, TOL, true);
            let p = plant.state().chamber1_pa + ATMOSPHERE_PA;
            let expected = p0 * (-(n as f64) * T / tau).exp();
            // The exhaust orifice is fully open while the gauge pressure exceeds the band.
            if expected > choked_above && p - ATMOSPHERE_PA > 2.0e4 {
                assert!(
                    (p - expected).abs() < 1e-6 * expected,
                    "n {n}: {p} vs {expected}"
                );
                checked += 1;
            }
        }
        assert!(checked > 5, "{checked}");
    }
}

/// Mass conservation, isothermal (every alpha 1, so the air in a chamber is `P V / (R T)`
/// whatever the piston does): along a run that moves the piston both ways, each chamber's air
/// equals its first air plus the integral of its net flow.
#[test]
fn chamber_air_is_its_flows_integral() {
    let mut plant = Plant::new(parameters(1.0, 1.0, 1.0), T, 0.02);
    let m0 = [
        air_mass_kg(ATMOSPHERE_PA, plant.chamber_volume_m3(0, 0.02)),
        air_mass_kg(ATMOSPHERE_PA, plant.chamber_volume_m3(1, 0.02)),
    ];
    let (mut lo, mut hi) = (0.02f64, 0.02f64);
    for n in 0..3000 {
        let command = match (n / 300) % 3 {
            0 => [1.5e5, 0.0],
            1 => [0.0, 2.0e5],
            _ => [8.0e4, 6.0e4],
        };
        plant.advance_exact(command, T, TOL, true);
        let s = *plant.state();
        lo = lo.min(s.position_m);
        hi = hi.max(s.position_m);
        let flowed = plant.orifice_mass_flowed_kg();
        for (i, gauge) in [s.chamber1_pa, s.chamber2_pa].into_iter().enumerate() {
            let air = air_mass_kg(
                gauge + ATMOSPHERE_PA,
                plant.chamber_volume_m3(i, s.position_m),
            );
            let expected = m0[i] + flowed[i];
            assert!(
                (air - expected).abs() < 1e-8 * expected,
                "n {n} chamber {i}: {air} vs {expected}"
            );
        }
    }
    assert!(hi - lo > 0.02, "the piston moved: {lo} to {hi}");
}

/// A trapped idle chamber in the orifice model closes both orifices: its `P V^alpha` stays
/// what it was while the other chamber moves the piston.
#[test]
fn shut_chamber_keeps_p_v_alpha() {
    let mut p = parameters(1.4, 1.0, 1.2);
    p.chambers.idle = IdleChamber::Trapped;
    let mut plant = Plant::new(p, T, 0.01);
    let invariant = |plant: &Plant| {
        let s = plant.state();
        (s.chamber2_pa + ATMOSPHERE_PA) * plant.chamber_volume_m3(1, s.position_m).powf(1.2)
    };
    let c0 = invariant(&plant);
    for _ in 0..500 {
        plant.advance_exact([2.5e5, 0.0], T, TOL, true);
        assert!((invariant(&plant) - c0).abs() < 1e-8 * c0);
    }
    let s = plant.state();
    assert!(s.position_m > 0.03, "moved: {}", s.position_m);
    assert!(
        s.chamber2_pa > 1.0e3,
        "the trapped air compressed: {}",
        s.chamber2_pa
    );
}

/// A regulated chamber with the piston at rest settles exactly at its pilot pressure; the
/// fixed-step path (adaptive inside each step) agrees with the exact one.
#[test]
fn chamber_settles_at_its_pilot_and_paths_agree() {
    let mut exact = blocked(1.4, 1.0);
    let mut fixed = blocked(1.4, 1.0);
    for _ in 0..400 {
        exact.advance_exact([2.0e5, 0.0], T, TOL, true);
        fixed.step([2.0e5, 0.0]);
    }
    let (a, b) = (exact.state().chamber1_pa, fixed.state().chamber1_pa);
    assert!((a - 2.0e5).abs() < 1.0, "{a}");
    assert!((a - b).abs() < 1e-6 * a, "{a} vs {b}");
}
