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

/// [`mass_flux`] and its partial derivatives: `(q, dq/dP_u, dq/dP_d)`, kg/(s m²) and
/// kg/(s m² Pa). Choked: `dq/dP_u = C1 / sqrt(T)`, `dq/dP_d = 0`; subsonic, with
/// `phi(r) = r^(1/k) sqrt(w)`, `w = 1 - r^((k-1)/k)`,
/// `phi'(r) = r^(1/k - 1) sqrt(w) / k - (k - 1) / (2 k sqrt(w))`:
/// `dq/dP_d = C2 phi'(r) / sqrt(T)`, `dq/dP_u = C2 (phi - r phi') / sqrt(T)`; laminar:
/// `q = K (P_u - P_d)`, `K = C2 phi(r_lam) / (sqrt(T) (1 - r_lam))`. The stiff pressure step
/// of the orifice model takes its Jacobian from these.
pub fn mass_flux_partials(upstream_pa: f64, downstream_pa: f64) -> (f64, f64, f64) {
    if upstream_pa < downstream_pa {
        let (q, d_u, d_d) = mass_flux_partials(downstream_pa, upstream_pa);
        return (-q, -d_d, -d_u);
    }
    if upstream_pa <= 0.0 {
        return (0.0, 0.0, 0.0);
    }
    let root_t = TEMPERATURE_K.sqrt();
    let r = (downstream_pa / upstream_pa).max(0.0);
    let phi = |r: f64| r.powf(1.0 / GAMMA) * (1.0 - r.powf((GAMMA - 1.0) / GAMMA)).max(0.0).sqrt();
    if r <= critical_ratio() {
        let slope = c1() / root_t;
        (slope * upstream_pa, slope, 0.0)
    } else if r <= LAMINAR_PRESSURE_RATIO {
        let w = (1.0 - r.powf((GAMMA - 1.0) / GAMMA)).max(f64::MIN_POSITIVE);
        let phi_r = phi(r);
        let dphi =
            r.powf(1.0 / GAMMA - 1.0) * w.sqrt() / GAMMA - (GAMMA - 1.0) / (2.0 * GAMMA * w.sqrt());
        let k = c2() / root_t;
        (k * upstream_pa * phi_r, k * (phi_r - r * dphi), k * dphi)
    } else {
        let k = c2() * phi(LAMINAR_PRESSURE_RATIO) / (root_t * (1.0 - LAMINAR_PRESSURE_RATIO));
        (k * (upstream_pa - downstream_pa), k, -k)
    }
}

/// The regulator's flows into one chamber with their partial derivatives (the Jacobian of the
/// orifice flow for the stiff pressure step).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FlowPartials {
    /// Mass flow in through the supply orifice, kg/s.
    pub q_in: f64,
    /// Mass flow out through the exhaust orifice, kg/s.
    pub q_out: f64,
    /// `dq_in / dP` (the chamber's pressure), kg/(s Pa).
    pub q_in_dp: f64,
    /// `dq_out / dP`, kg/(s Pa).
    pub q_out_dp: f64,
    /// `dq_in / du` (the pilot pressure), kg/(s Pa).
    pub q_in_du: f64,
    /// `dq_out / du`, kg/(s Pa).
    pub q_out_du: f64,
    /// The supply orifice's flow per pascal of error inside the band, `A_fill q(P_s, P) / b`,
    /// whether or not it is open now, kg/(s Pa).
    pub fill_band_slope: f64,
    /// The exhaust orifice's, `A_exh q(P, P_atm) / b`, kg/(s Pa).
    pub exhaust_band_slope: f64,
}

/// [`regulator_flows`] with the partial derivatives of both flows in the chamber's pressure
/// and in the pilot (the opening `clamp(e / b, 0, 1)` has slope `1 / b` inside the band,
/// 0 outside; `e = u - (P - P_atm)`). Where the slope jumps, at `e = 0` (from the exhaust's
/// to the supply's), the partials are one side's: while `|e| <= near_pa` the side the error
/// is heading to (the supply's for `toward > 0`, the exhaust's for `toward < 0`, the stiffer
/// one for 0), else the side `e` is on. (The stiff step linearises there: a chamber a
/// rounding error below its set point and filling must be linearised as filling.)
pub fn regulator_flow_partials(
    o: &OrificeParameters,
    (pilot_pa, chamber_pa, supply_pa): (f64, f64, f64),
    shut: bool,
    (near_pa, toward): (f64, f64),
) -> FlowPartials {
    if shut {
        return FlowPartials::default();
    }
    let atm = crate::trapped::ATMOSPHERE_PA;
    let error = pilot_pa - (chamber_pa - atm);
    let band = o.proportional_band_pa.max(f64::MIN_POSITIVE);
    let mut out = FlowPartials::default();
    let fill = (error / band).clamp(0.0, 1.0);
    let exhaust = (-error / band).clamp(0.0, 1.0);
    let (q_fill, _, dq_fill) = mass_flux_partials(atm + supply_pa, chamber_pa);
    let (q_exhaust, dq_exhaust, _) = mass_flux_partials(chamber_pa, atm);
    out.fill_band_slope = o.fill_area_m2 * q_fill / band;
    out.exhaust_band_slope = o.exhaust_area_m2 * q_exhaust / band;
    out.q_in = o.fill_area_m2 * fill * q_fill;
    out.q_out = o.exhaust_area_m2 * exhaust * q_exhaust;
    let (use_fill, use_exhaust) = if error.abs() <= near_pa {
        let fill_side = if toward == 0.0 {
            out.fill_band_slope >= out.exhaust_band_slope
        } else {
            toward > 0.0
        };
        (fill_side, !fill_side)
    } else {
        (fill > 0.0, exhaust > 0.0)
    };
    if use_fill {
        let slope = if fill < 1.0 { 1.0 / band } else { 0.0 };
        out.q_in_dp = o.fill_area_m2 * (fill * dq_fill - slope * q_fill);
        out.q_in_du = o.fill_area_m2 * slope * q_fill;
    }
    if use_exhaust {
        let slope = if exhaust < 1.0 { 1.0 / band } else { 0.0 };
        out.q_out_dp = o.exhaust_area_m2 * (exhaust * dq_exhaust + slope * q_exhaust);
        out.q_out_du = -o.exhaust_area_m2 * slope * q_exhaust;
    }
    out
}

/// The weight `d(net)/dq` of a flow in [`pressure_rate`]'s net inflow: `alpha_pos` for a
/// flow of its own direction, `alpha_neg` for one reversed.
pub fn flow_weight(q: f64, alpha_pos: f64, alpha_neg: f64) -> f64 {
    if q >= 0.0 { alpha_pos } else { alpha_neg }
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
    let net = flow_weight(q_in, o.alpha_in, o.alpha_out) * q_in
        - flow_weight(q_out, o.alpha_out, o.alpha_in) * q_out;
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

    /// The flow's partial derivatives (the stiff step's Jacobian) against central differences
    /// in every regime (choked, subsonic, laminar, reversed) and through the regulator's
    /// band, filling and exhausting.
    #[test]
    fn partials_match_differences() {
        let close = |a: f64, b: f64, what: &str| {
            assert!(
                (a - b).abs() <= 1e-5 * a.abs().max(b.abs()) + 1e-12,
                "{what}: {a} vs {b}"
            );
        };
        let pu = 5.0e5;
        for r in [0.2, 0.6, 0.9, 0.9995, 1.2, 3.0] {
            let pd = r * pu;
            let (q, d_u, d_d) = mass_flux_partials(pu, pd);
            close(q, mass_flux(pu, pd), "q");
            let h = 1e-3;
            close(
                d_u,
                (mass_flux(pu + h, pd) - mass_flux(pu - h, pd)) / (2.0 * h),
                "dq/dPu",
            );
            close(
                d_d,
                (mass_flux(pu, pd + h) - mass_flux(pu, pd - h)) / (2.0 * h),
                "dq/dPd",
            );
        }
        let o = OrificeParameters::richer_hurmuzlu(2e-7, 3e-7, 689_476.0, 2.0e4);
        let atm = crate::trapped::ATMOSPHERE_PA;
        // Inside the band filling and exhausting, and fully open both ways.
        for (pilot, gauge) in [(2.0e5, 1.9e5), (1.0e5, 1.1e5), (4.0e5, 1.0e5), (0.0, 3.0e5)] {
            let p = atm + gauge;
            let f = regulator_flow_partials(&o, (pilot, p, 689_476.0), false, (0.0, 0.0));
            let (q_in, q_out) = regulator_flows(&o, pilot, p, 689_476.0, false);
            close(f.q_in, q_in, "q_in");
            close(f.q_out, q_out, "q_out");
            let h = 1.0e-2;
            let at = |u: f64, p: f64| regulator_flows(&o, u, p, 689_476.0, false);
            let (a, b) = (at(pilot, p + h), at(pilot, p - h));
            close(f.q_in_dp, (a.0 - b.0) / (2.0 * h), "dq_in/dP");
            close(f.q_out_dp, (a.1 - b.1) / (2.0 * h), "dq_out/dP");
            let (a, b) = (at(pilot + h, p), at(pilot - h, p));
            close(f.q_in_du, (a.0 - b.0) / (2.0 * h), "dq_in/du");
            close(f.q_out_du, (a.1 - b.1) / (2.0 * h), "dq_out/du");
        }
        assert_eq!(
            regulator_flow_partials(&o, (3.0e5, atm, 689_476.0), true, (0.0, 0.0)),
            FlowPartials::default()
        );
        // Inside the band the slopes of both orifices, open or not.
        let f = regulator_flow_partials(
            &o,
            (2.0e5, atm + 2.0e5 - 10.0, 689_476.0),
            false,
            (0.0, 0.0),
        );
        close(f.fill_band_slope * 10.0, f.q_in, "fill slope");
        assert!(f.exhaust_band_slope > 0.0 && f.q_out == 0.0);
        // At the set point, the side the error heads to.
        let at = |toward: f64| {
            regulator_flow_partials(
                &o,
                (2.0e5, atm + 2.0e5 + 1e-6, 689_476.0),
                false,
                (1e-3, toward),
            )
        };
        assert!(at(1.0).q_in_du > 0.0 && at(1.0).q_out_du == 0.0);
        assert!(at(-1.0).q_out_du < 0.0 && at(-1.0).q_in_du == 0.0);
        // Heading nowhere: the stiffer side (the supply's, from 100 psi).
        assert!(at(0.0).q_in_du > 0.0 && at(0.0).q_out_du == 0.0);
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
