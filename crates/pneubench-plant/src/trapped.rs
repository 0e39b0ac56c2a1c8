//! The trapped idle chamber (`idle_chamber = "trapped"`): a valve told to shut holds its air.
//!
//! The thesis drives one valve and keeps the other "shut" (line 499), and notes that the shut
//! chamber's pressure variance decreases as that chamber's volume grows (line 506): trapped
//! air, not a vented chamber. With [`IdleChamber::Trapped`], a chamber whose valve is shut
//! keeps its mass of air, which follows its volume polytropically:
//!
//! ```text
//! (P + P_atm) V^n = C          (C fixed at the moment the valve shuts)
//! V_1 = V_0 + A_1 x            bore side
//! V_2 = V_0 + A_2 (L - x)      rod side
//! ```
//!
//! `P` gauge (Pa), `P_atm` = 101 325 Pa, `V_0` the dead volume at each end (ports, fittings,
//! tube: `chamber_dead_volume_m3`, not in the thesis), `n` the polytropic index
//! (`polytropic_index`: 1 isothermal, 1.4 adiabatic), `A_1`, `A_2` of eqs. 3.6 and 3.7, `L` the
//! stroke. A valve is shut when its (delayed) target is at or below `valve_vent_pressure_pa`
//! (the threshold at which the vented model vents), and, for `vent_dead_time`, while it is
//! vented and has not yet reopened. Reopened, the chamber is regulated again from the pressure
//! it holds. Both chambers start at atmospheric pressure, so an idle chamber from the start
//! holds atmospheric air at its starting volume. Gauge pressures below 0 (expansion) are kept
//! (the air is not vented), down to the vacuum that `C / V^n` gives.
//!
//! Integration: the pressure of a trapped chamber depends on the position, so a sliding segment
//! with one is not linear: the exact step ([`crate::exact`]) hands it to the adaptive
//! Dormand-Prince integrator ([`crate::adaptive`]), error-controlled at the run's tolerance,
//! with the chamber's force `A P(x)` evaluated at every stage; at rest the force is constant
//! and the breakaway stays in closed form. The fixed-step integrator holds the trapped
//! pressure at its value at the step's start over the step (first order). Tests
//! (`tests/trapped.rs`): the relation `(P + P_atm) V^n` along the motion, the energy of the
//! frictionless gas spring (kinetic plus the chambers' polytropic potential) conserved, and its
//! small-oscillation frequency `sqrt(n (P_1 A_1^2 / V_1 + P_2 A_2^2 / V_2) / m)` (absolute
//! pressures).

use crate::Plant;
use crate::valve::ValveKind;

/// Atmospheric pressure, Pa (absolute pressures are gauge plus this).
pub const ATMOSPHERE_PA: f64 = 101_325.0;

/// What a shut valve does to its chamber.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IdleChamber {
    /// The chamber vents through its valve (the thesis's model, the default).
    Vented,
    /// The chamber holds its air: its pressure follows its volume.
    Trapped,
}

/// The chambers' air.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChamberParameters {
    /// What a shut valve does.
    pub idle: IdleChamber,
    /// Dead volume at each end (ports, fittings, tube), m³.
    pub dead_volume_m3: f64,
    /// Polytropic index n (1 isothermal, 1.4 adiabatic).
    pub polytropic_index: f64,
    /// The physical chamber model ([`crate::orifice`]): flow through the regulator's orifices
    /// into chambers of finite volume; `None` for chambers at the valves' pressure.
    pub orifice: Option<crate::orifice::OrificeParameters>,
}

impl ChamberParameters {
    /// Vented idle chambers (the thesis's model), 1 cm³ of dead volume, isothermal.
    pub const DEFAULT: Self = Self {
        idle: IdleChamber::Vented,
        dead_volume_m3: 1.0e-6,
        polytropic_index: 1.0,
        orifice: None,
    };
}

impl Default for ChamberParameters {
    fn default() -> Self {
        Self::DEFAULT
    }
}

impl Plant {
    /// The volume of chamber `i` (0 bore side, 1 rod side) at position `x`, m³ (at least a
    /// thousandth of the dead volume, deep in an end-stop cushion).
    pub fn chamber_volume_m3(&self, i: usize, x: f64) -> f64 {
        let p = &self.parameters;
        let v0 = p.chambers.dead_volume_m3;
        let v = if i == 0 {
            v0 + self.bore_area_m2 * x
        } else {
            v0 + self.rod_side_area_m2 * (p.rig.stroke_m - x)
        };
        v.max(1e-3 * v0)
    }

    /// [`Self::chamber_volume_m3`] and its slope in `x`, m³ and m² (`A_1` bore side, `-A_2`
    /// rod side, 0 on the floor deep in a cushion): the orifice model's volume change and
    /// continuous mode's trapped and orifice rows.
    pub fn chamber_volume_and_slope(&self, i: usize, x: f64) -> (f64, f64) {
        let volume = self.chamber_volume_m3(i, x);
        let slope = if volume <= 1e-3 * self.parameters.chambers.dead_volume_m3 {
            0.0
        } else if i == 0 {
            self.bore_area_m2
        } else {
            -self.rod_side_area_m2
        };
        (volume, slope)
    }

    /// The gauge pressure of trapped chamber `i` at position `x`, Pa; `None` if not trapped.
    pub(crate) fn trapped_pa(&self, i: usize, x: f64) -> Option<f64> {
        let n = self.parameters.chambers.polytropic_index;
        self.trapped[i].map(|c| c * self.chamber_volume_m3(i, x).powf(-n) - ATMOSPHERE_PA)
    }

    /// The force of the trapped chambers on the piston at `x`, N (0 with none trapped).
    pub(crate) fn trapped_force_n(&self, x: f64) -> f64 {
        let mut f = 0.0;
        if let Some(p1) = self.trapped_pa(0, x) {
            f += self.bore_area_m2 * p1;
        }
        if let Some(p2) = self.trapped_pa(1, x) {
            f -= self.rod_side_area_m2 * p2;
        }
        f
    }

    /// Whether any chamber is trapped now.
    pub(crate) fn any_trapped(&self) -> bool {
        self.trapped.iter().any(Option::is_some)
    }

    /// Sets which chambers are trapped for a piece with the (delayed) targets held: a shut
    /// valve keeps the invariant it has or takes `(P + P_atm) V^n` with `pressures_pa` (the
    /// chambers' pressures now); an open one has none.
    pub(crate) fn update_trapped(&mut self, targets: [f64; 2], pressures_pa: [f64; 2]) {
        if self.parameters.chambers.idle != IdleChamber::Trapped {
            return;
        }
        let n = self.parameters.chambers.polytropic_index;
        let x = self.state.position_m;
        for (i, &u) in targets.iter().enumerate() {
            let valve = &self.valves[i];
            let shut = !valve.stuck
                && (u <= valve.vent_pa || (valve.kind == ValveKind::VentDeadTime && valve.vented));
            self.trapped[i] = match (shut, self.trapped[i]) {
                (false, _) => None,
                (true, Some(c)) => Some(c),
                (true, None) => {
                    Some((pressures_pa[i] + ATMOSPHERE_PA) * self.chamber_volume_m3(i, x).powf(n))
                }
            };
        }
    }
}
