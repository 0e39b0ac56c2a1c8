//! Bias-pressure mapping of a law's force (not in the thesis): both chambers stay pressurised.
//!
//! The thesis drives one chamber and vents the other ([`crate::signal_chain`], SPEC-NOTES
//! section 2). On a valve whose dead time applies on reopening from vent (`vent_dead_time`)
//! every reversal of the force then waits that dead time, and on a rig whose idle chamber is
//! trapped behind a shut valve (`idle_chamber = "trapped"`) the idle chamber's compressed air
//! holds the piston short. With a bias both chambers are always commanded above the vent
//! threshold: no valve vents, so none reopens from vent and none is shut.
//!
//! ## Equations (gauge pressures, SI)
//!
//! The force on the piston (eq. 3.2, absolute pressures `P_i + p_atm`, rod area
//! `A_rod = A1 - A2` open to the atmosphere):
//!
//! ```text
//! F = (p1 + p_atm) A1 - (p2 + p_atm) A2 - p_atm A_rod = p1 A1 - p2 A2
//! ```
//!
//! so in gauge pressures the atmosphere drops out. For a law's force `F`, a bias `P_b` and the
//! bias's own force `F_b = P_b (A1 - A2)` (both chambers at `P_b` push toward extension), the
//! nominal command splits the difference `F - F_b` equally between the chambers:
//!
//! ```text
//! p1* = P_b + (F - F_b) / (2 A1),   p2* = P_b - (F - F_b) / (2 A2)
//! ```
//!
//! which gives `p1* A1 - p2* A2 = F` exactly. Both pressures must lie in `[P_min, P_max]`
//! (`P_min` above the valve's vent threshold). Along the line `p1 A1 - p2 A2 = F` that holds
//! for
//!
//! ```text
//! p1 in [max(P_min, (F + P_min A2) / A1), min(P_max, (F + P_max A2) / A1)]
//! ```
//!
//! and `p1` is `p1*` clamped to that interval, `p2 = (p1 A1 - F) / A2`: the force stays the
//! law's wherever the interval is not empty, that is for
//! `P_min A1 - P_max A2 <= F <= P_max A1 - P_min A2`. Beyond it the command saturates at the
//! corner (`p1 = P_max, p2 = P_min` extending, `p1 = P_min, p2 = P_max` retracting) and is
//! flagged saturated. The range is narrower than the vented mapping's by `P_min A2` (extend)
//! and `P_min A1` (retract).
//!
//! Assumptions: both valves regulate with the same first-order lag, so the force lags the
//! command as in the predictor's model; the air used rises with `P_b` (both chambers are
//! refilled on every motion), which the runs' air metric shows.

use crate::signal_chain::{ChamberCommand, SignalChain};

/// Default least chamber pressure, Pa (10 times the simulated valve's 2 kPa vent threshold).
pub const DEFAULT_MIN_PRESSURE_PA: f64 = 20_000.0;

/// The bias of both chambers and the least pressure either is commanded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BiasPressure {
    /// Bias pressure `P_b`, Pa gauge.
    pub bias_pa: f64,
    /// Least commanded pressure `P_min`, Pa gauge (above the vent threshold).
    pub min_pa: f64,
}

impl BiasPressure {
    /// Whether the settings are usable with a maximum pressure: `0 < P_min <= P_b <= P_max`,
    /// all finite.
    pub fn is_valid(&self, max_pressure_pa: f64) -> bool {
        self.min_pa.is_finite()
            && self.bias_pa.is_finite()
            && self.min_pa > 0.0
            && self.min_pa <= self.bias_pa
            && self.bias_pa <= max_pressure_pa
    }

    /// The chamber pressures for a force (module docs), with the chain's areas and maximum
    /// pressure. A non-finite force commands both chambers to `P_b` (zero net force less the
    /// bias's own), flagged saturated.
    pub fn pressures(&self, chain: &SignalChain, force_n: f64) -> ChamberCommand {
        let (a1, a2) = (chain.bore_area_m2(), chain.rod_side_area_m2());
        let (p_min, p_max, p_b) = (self.min_pa, chain.max_pressure_pa(), self.bias_pa);
        if !force_n.is_finite() {
            return ChamberCommand {
                chamber1_pa: p_b,
                chamber2_pa: p_b,
                saturated: true,
            };
        }
        let lo = p_min.max((force_n + p_min * a2) / a1);
        let hi = p_max.min((force_n + p_max * a2) / a1);
        if lo > hi {
            let extend = force_n > 0.0;
            return ChamberCommand {
                chamber1_pa: if extend { p_max } else { p_min },
                chamber2_pa: if extend { p_min } else { p_max },
                saturated: true,
            };
        }
        let f_b = p_b * (a1 - a2);
        let nominal = p_b + (force_n - f_b) / (2.0 * a1);
        let p1 = nominal.clamp(lo, hi);
        let p2 = ((p1 * a1 - force_n) / a2).clamp(p_min, p_max);
        ChamberCommand {
            chamber1_pa: p1,
            chamber2_pa: p2,
            saturated: false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rig::RigParameters;

    fn chain() -> SignalChain {
        SignalChain::new(&RigParameters::default())
    }

    #[test]
    fn pressures_stay_in_range_and_give_the_force_where_not_saturated() {
        let c = chain();
        let (a1, a2, p_max) = (c.bore_area_m2(), c.rod_side_area_m2(), c.max_pressure_pa());
        for bias_pa in [20e3, 100e3, 300e3, p_max / 2.0, p_max] {
            let b = BiasPressure {
                bias_pa,
                min_pa: DEFAULT_MIN_PRESSURE_PA,
            };
            let f_max = p_max * a1 - b.min_pa * a2;
            let f_min = b.min_pa * a1 - p_max * a2;
            for i in -120..=120 {
                let f = 60.0 * i as f64 / 100.0;
                let cmd = b.pressures(&c, f);
                for p in [cmd.chamber1_pa, cmd.chamber2_pa] {
                    assert!(p >= b.min_pa && p <= p_max, "{bias_pa} {f}: {p}");
                }
                let inside = f <= f_max && f >= f_min;
                assert_eq!(cmd.saturated, !inside, "{bias_pa} {f}");
                let given = c.pressure_force_n(cmd.chamber1_pa, cmd.chamber2_pa);
                if inside {
                    assert!((given - f).abs() < 1e-9, "{bias_pa} {f}: {given}");
                } else {
                    let edge = if f > 0.0 { f_max } else { f_min };
                    assert!((given - edge).abs() < 1e-9, "{bias_pa} {f}: {given}");
                }
            }
        }
    }

    #[test]
    fn zero_force_splits_about_the_bias_by_the_area_ratio() {
        let c = chain();
        let (a1, a2) = (c.bore_area_m2(), c.rod_side_area_m2());
        let b = BiasPressure {
            bias_pa: 200e3,
            min_pa: DEFAULT_MIN_PRESSURE_PA,
        };
        let cmd = b.pressures(&c, 0.0);
        // Zero force: p1 A1 = p2 A2, with p1 = P_b - F_b / (2 A1) and p2 = P_b + F_b / (2 A2).
        let f_b = 200e3 * (a1 - a2);
        assert!((cmd.chamber1_pa - (200e3 - f_b / (2.0 * a1))).abs() < 1e-6);
        assert!((cmd.chamber2_pa - (200e3 + f_b / (2.0 * a2))).abs() < 1e-6);
        assert!((cmd.chamber1_pa * a1 - cmd.chamber2_pa * a2).abs() < 1e-9);
    }

    #[test]
    fn a_non_finite_force_holds_the_bias() {
        let b = BiasPressure {
            bias_pa: 150e3,
            min_pa: DEFAULT_MIN_PRESSURE_PA,
        };
        let cmd = b.pressures(&chain(), f64::NAN);
        assert!(cmd.saturated);
        assert_eq!([cmd.chamber1_pa, cmd.chamber2_pa], [150e3, 150e3]);
        assert!(b.is_valid(689e3));
        assert!(!BiasPressure { min_pa: 0.0, ..b }.is_valid(689e3));
        assert!(!BiasPressure { bias_pa: 1e6, ..b }.is_valid(689e3));
    }
}
