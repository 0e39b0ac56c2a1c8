//! The physical chamber model (`chamber_model = "orifice"`): air flows through the
//! regulator's orifices into and out of the chambers, after Richer and Hurmuzlu (2000).
//!
//! Source: E. Richer and Y. Hurmuzlu, "A High Performance Pneumatic Force Actuator System:
//! Part I - Nonlinear Mathematical Model", ASME J. Dyn. Sys., Meas., Control 122(3), 416-425,
//! 2000 (the thesis's reference \[54\], line 429): the standard orifice equation for the mass
//! flow and the energy balance of each chamber with its dead volume. The thesis's own model
//! (section 3.2) takes the chamber pressure to be what the valve delivers; this one makes the
//! delivery physical: finite flow, compressible air, the chamber's volume changing with the
//! piston.
//!
//! ## Equations (SI: Pa absolute unless said gauge, kg/s, m³, K)
//!
//! Mass flow through an orifice of effective area `A_e` (the discharge coefficient times the
//! area, m²) from an upstream pressure `P_u` to a downstream one `P_d` (the standard orifice
//! equation, Richer and Hurmuzlu's eq. 1, with `r = P_d / P_u`):
//!
//! ```text
//! q = A_e C1 P_u / sqrt(T)                                     r <= P_cr  (choked)
//! q = A_e C2 P_u / sqrt(T) r^(1/k) sqrt(1 - r^((k-1)/k))       P_cr < r <= r_lam (subsonic)
//! q = q(r_lam) (1 - r) / (1 - r_lam)                           r_lam < r <= 1 (laminar)
//! C1 = sqrt(k / R (2 / (k + 1))^((k+1)/(k-1)))   = 0.04041 s K^0.5 / m
//! C2 = sqrt(2 k / (R (k - 1)))                   = 0.15616 s K^0.5 / m
//! P_cr = (2 / (k + 1))^(k / (k - 1))             = 0.528
//! ```
//!
//! and `q(P_u, P_d) = -q(P_d, P_u)` for flow the other way. `k` = 1.4 (air), `R` = 287.05 J/(kg
//! K), `T` = 293.15 K (the supply's temperature, constant). The laminar piece near `r = 1`
//! (`r_lam` = [`LAMINAR_PRESSURE_RATIO`], 0.999) replaces the subsonic law's infinite slope
//! at `r = 1` by a straight line through the same point, as ISO 6358-3 and most simulators do,
//! so that a chamber venting to atmosphere approaches it smoothly (the subsonic law alone is not
//! Lipschitz there and no integrator can meet a tolerance on it); it changes the flow only
//! within 0.1 % of equal pressures.
//!
//! Each chamber (Richer and Hurmuzlu's eq. 13, energy balance with polytropic coefficients):
//!
//! ```text
//! P' = (R T / V) (alpha_in q_in - alpha_out q_out) - alpha P V' / V
//! V_1 = V_0 + A_1 x,   V_2 = V_0 + A_2 (L - x)
//! ```
//!
//! `q_in`, `q_out` the mass flows in and out (kg/s, each of either sign; a negative `q_in`
//! counts with `alpha_out`, a negative `q_out` with `alpha_in`), `V_0` the dead volume at each
//! end (`chamber_dead_volume_m3`: ports, fittings, tube), `A_1`, `A_2` of eqs. 3.6 and 3.7, `L`
//! the stroke. Richer and Hurmuzlu found charging close to adiabatic (`alpha_in = k`),
//! discharging close to isothermal (`alpha_out = 1`) and took `alpha = 1.2` for the volume
//! change; those are the defaults ([`OrificeParameters::richer_hurmuzlu`]).
//!
//! ## The regulator (an assumption: Richer and Hurmuzlu drive a spool valve, not a regulator)
//!
//! The thesis's valves are pressure regulators (Hoerbiger PRE-I: a piezo pilot, a main stage
//! that compares its outlet pressure with the pilot's). Here the pilot pressure `u(t)` (gauge)
//! is what the valve model (`valve = ...`, [`crate::valve`]) delivers, and the main stage opens
//! its supply or its exhaust orifice in proportion to the error, fully at the proportional band
//! `b` (`orifice_proportional_band_pa`):
//!
//! ```text
//! e = u - (P - P_atm)
//! q_in  = A_fill clamp(e / b, 0, 1) q(P_s, P)          (P_s = P_atm + supply, supply gauge)
//! q_out = A_exh clamp(-e / b, 0, 1) q(P, P_atm)
//! ```
//!
//! so a chamber settles exactly at its pilot pressure (no flow at `e = 0`), fills at the
//! choked rate from vent, and exhausts at its orifice's rate. With `idle_chamber = "trapped"` a
//! shut valve (its target at or below the vent threshold, or vented for `vent_dead_time`) closes
//! both orifices: the chamber keeps its air, `P V^alpha` constant. The supply is
//! `orifice_supply_pressure_pa` (gauge; not in the thesis: 100 psi, the cylinder's and the
//! valves' limit, by default), or a lost supply's pressure if lower.
//!
//! Free parameters (what the thesis gives no number for): the effective areas `A_fill`,
//! `A_exh` and the dead volume `V_0`; the band `b` is a fixed assumption (a 20 kPa default,
//! 3 % of the valve's range). Integration: adaptive, error-controlled Dormand-Prince 5(4) on
//! position, velocity and both pressures, with the stop, breakaway and stroke-end events
//! located (the plant's `orifice_step` module). Tests (`tests/orifice.rs`): the choked flow
//! against its analytic value, the filling and exhausting of a fixed volume against their closed
//! forms (isothermal and adiabatic), the chamber's mass against the integral of its flows.

/// Ratio of specific heats of air.
pub const GAMMA: f64 = 1.4;
/// Gas constant of air, J/(kg K).
pub const GAS_CONSTANT: f64 = 287.05;
/// Temperature of the supply air, K (20 °C).
pub const TEMPERATURE_K: f64 = 293.15;
/// Above this downstream-to-upstream ratio the flow is taken laminar (linear in the
/// pressure difference).
pub const LAMINAR_PRESSURE_RATIO: f64 = 0.999;

/// `C1 = sqrt(k / R (2 / (k + 1))^((k+1)/(k-1)))`, s K^0.5 / m.
pub fn c1() -> f64 {
    (GAMMA / GAS_CONSTANT * (2.0 / (GAMMA + 1.0)).powf((GAMMA + 1.0) / (GAMMA - 1.0))).sqrt()
}

/// `C2 = sqrt(2 k / (R (k - 1)))`, s K^0.5 / m.
pub fn c2() -> f64 {
    (2.0 * GAMMA / (GAS_CONSTANT * (GAMMA - 1.0))).sqrt()
}

/// The critical pressure ratio `(2 / (k + 1))^(k / (k - 1))`, about 0.528.
pub fn critical_ratio() -> f64 {
    (2.0 / (GAMMA + 1.0)).powf(GAMMA / (GAMMA - 1.0))
}

/// The regulator and chambers of the orifice model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrificeParameters {
    /// Effective area (discharge coefficient times area) of the supply orifice, m².
    pub fill_area_m2: f64,
    /// Effective area of the exhaust orifice, m².
    pub exhaust_area_m2: f64,
    /// Supply pressure, Pa gauge.
    pub supply_pa: f64,
    /// Error at which an orifice is fully open, Pa.
    pub proportional_band_pa: f64,
    /// Polytropic coefficient of the air flowing in.
    pub alpha_in: f64,
    /// Polytropic coefficient of the air flowing out.
    pub alpha_out: f64,
    /// Polytropic coefficient of the volume change.
    pub alpha_volume: f64,
}

impl OrificeParameters {
    /// Richer and Hurmuzlu's coefficients (`alpha_in = 1.4`, `alpha_out = 1`, `alpha = 1.2`)
    /// with the given areas, supply and band.
    pub fn richer_hurmuzlu(
        fill_area_m2: f64,
        exhaust_area_m2: f64,
        supply_pa: f64,
        proportional_band_pa: f64,
    ) -> Self {
        Self {
            fill_area_m2,
            exhaust_area_m2,
            supply_pa,
            proportional_band_pa,
            alpha_in: GAMMA,
            alpha_out: 1.0,
            alpha_volume: 1.2,
        }
    }
}

/// Mass flow per unit effective area from `upstream_pa` to `downstream_pa` (both absolute),
/// kg/(s m²): choked, subsonic or laminar as the module docs say; negative when the flow goes
/// the other way.
pub fn mass_flux(upstream_pa: f64, downstream_pa: f64) -> f64 {
    if upstream_pa < downstream_pa {
        return -mass_flux(downstream_pa, upstream_pa);
    }
    if upstream_pa <= 0.0 {
        return 0.0;
    }
    let root_t = TEMPERATURE_K.sqrt();
    let r = (downstream_pa / upstream_pa).max(0.0);
    let subsonic = |r: f64| {
        c2() * upstream_pa / root_t
            * r.powf(1.0 / GAMMA)
            * (1.0 - r.powf((GAMMA - 1.0) / GAMMA)).max(0.0).sqrt()
    };
    if r <= critical_ratio() {
        c1() * upstream_pa / root_t
    } else if r <= LAMINAR_PRESSURE_RATIO {
        subsonic(r)
    } else {
        subsonic(LAMINAR_PRESSURE_RATIO) * (1.0 - r) / (1.0 - LAMINAR_PRESSURE_RATIO)
    }
}

/// The mass flows into one chamber through the regulator: `(q_in, q_out)`, kg/s, for the pilot
/// pressure `pilot_pa` (gauge), the chamber's absolute pressure, the supply (gauge) and whether
/// the valve is shut (both orifices closed).
pub fn regulator_flows(
    o: &OrificeParameters,
    pilot_pa: f64,
    chamber_pa: f64,
    supply_pa: f64,
    shut: bool,
) -> (f64, f64) {
    if shut {
        return (0.0, 0.0);
    }
    let atm = crate::trapped::ATMOSPHERE_PA;
    let error = pilot_pa - (chamber_pa - atm);
    let band = o.proportional_band_pa.max(f64::MIN_POSITIVE);
    let fill = (error / band).clamp(0.0, 1.0);
    let exhaust = (-error / band).clamp(0.0, 1.0);
    let q_in = if fill > 0.0 {
        o.fill_area_m2 * fill * mass_flux(atm + supply_pa, chamber_pa)
    } else {
        0.0
    };
    let q_out = if exhaust > 0.0 {
        o.exhaust_area_m2 * exhaust * mass_flux(chamber_pa, atm)
    } else {
        0.0
    };
    (q_in, q_out)
}

/// The chamber's pressure rate, Pa/s (eq. 13 of Richer and Hurmuzlu): flows `q_in`, `q_out`
/// (kg/s), absolute pressure `p`, volume `v` (m³) and its rate `v_rate` (m³/s).
pub fn pressure_rate(
    o: &OrificeParameters,
    q_in: f64,
    q_out: f64,
    p: f64,
    v: f64,
    v_rate: f64,
) -> f64 {
    let weight = |q: f64, alpha_pos: f64, alpha_neg: f64| {
        if q >= 0.0 {
            alpha_pos * q
        } else {
            alpha_neg * q
        }
    };
    let net = weight(q_in, o.alpha_in, o.alpha_out) - weight(q_out, o.alpha_out, o.alpha_in);
    GAS_CONSTANT * TEMPERATURE_K / v * net - o.alpha_volume * p * v_rate / v
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The constants of the standard orifice equation for air.
    #[test]
    fn constants_of_air() {
        assert!((c1() - 0.040415).abs() < 1e-6, "{}", c1());
        assert!((c2() - 0.156160).abs() < 1e-6, "{}", c2());
        assert!((critical_ratio() - 0.528282).abs() < 1e-5);
    }

    /// The flow is continuous at the critical and laminar ratios, and antisymmetric.
    #[test]
    fn flow_is_continuous_and_antisymmetric() {
        let pu = 5.0e5;
        let at = |r: f64| mass_flux(pu, r * pu);
        let (cr, lam) = (critical_ratio(), LAMINAR_PRESSURE_RATIO);
        assert!((at(cr * (1.0 - 1e-12)) - at(cr * (1.0 + 1e-12))).abs() < 1e-6 * at(cr));
        assert!((at(lam - 1e-12) - at(lam + 1e-12)).abs() < 1e-6 * at(lam));
        assert_eq!(mass_flux(pu, pu), 0.0);
        assert_eq!(mass_flux(2.0e5, pu), -mass_flux(pu, 2.0e5));
        // Monotone in the downstream pressure above the critical ratio.
        let mut previous = at(cr);
        for n in 1..=1000 {
            let q = at(cr + (1.0 - cr) * n as f64 / 1000.0);
            assert!(q <= previous);
            previous = q;
        }
    }

    /// No flow at the set point; a shut valve passes nothing.
    #[test]
    fn regulator_is_quiet_at_its_set_point() {
        let o = OrificeParameters::richer_hurmuzlu(1e-7, 1e-7, 689_476.0, 2.0e4);
        let atm = crate::trapped::ATMOSPHERE_PA;
        assert_eq!(
            regulator_flows(&o, 2.0e5, atm + 2.0e5, 689_476.0, false),
            (0.0, 0.0)
        );
        assert_eq!(regulator_flows(&o, 6.0e5, atm, 689_476.0, true), (0.0, 0.0));
        let (q_in, q_out) = regulator_flows(&o, 6.0e5, atm, 689_476.0, false);
        assert!(q_in > 0.0 && q_out == 0.0);
    }
}
