//! Rig parameters: what the controller and the signal chain need to know about the cylinder.
//!
//! The cylinder (thesis section 2.3.2.1): glass bore 9.3 mm, stroke 114 mm, 689 kPa (100 psi)
//! gauge at most. Piston areas, eqs. 3.6 and 3.7:
//!
//! ```text
//! A1 = pi/4 d1^2            bore side (chamber 1)
//! A2 = pi/4 (d1^2 - d2^2)   rod side (chamber 2)
//! ```
//!
//! The rod diameter d2 is not given in the thesis; 3.175 mm (1/8 in) is an assumption of
//! pneubench, kept as a parameter.

/// Which valve model the rig's pressure regulators follow (thesis section 3.2; the models
/// themselves are the plant's).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "snake_case")
)]
pub enum ValveKind {
    /// Chamber pressure equals the command.
    Ideal,
    /// First order plus dead time, eq. 3.9.
    Fopdt,
    /// Two first-order lags, eq. 3.11.
    SecondOrder,
    /// A dead time only on reopening from vent: a vented chamber needs the dead time of
    /// sustained command before it fills; a pressurised one follows its command with a
    /// first-order lag (fill and exhaust time constants apart), behind an always-on line delay.
    VentDeadTime,
}

impl ValveKind {
    /// The config name.
    pub fn name(self) -> &'static str {
        match self {
            ValveKind::Ideal => "ideal",
            ValveKind::Fopdt => "fopdt",
            ValveKind::SecondOrder => "second_order",
            ValveKind::VentDeadTime => "vent_dead_time",
        }
    }

    /// The valve's first-order lag, s, from its `valve_time_constant_s` and
    /// `valve_dead_time_s`: 0 for the ideal valve, the time constant for the others, and for
    /// the second-order valve its second time constant (the dead-time key) where the first is
    /// 0 (the zero stage follows at once: it is the first-order lag of the second). The one
    /// rule of the law's default valve model, the supervisor's and continuous mode's loop.
    pub fn first_order_lag_s(self, time_constant_s: f64, dead_time_s: f64) -> f64 {
        match self {
            ValveKind::Ideal => 0.0,
            ValveKind::SecondOrder if time_constant_s <= 0.0 => dead_time_s,
            _ => time_constant_s,
        }
    }
}

/// Geometry and limits of the cylinder. Every field is SI and says its unit in its name.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigParameters {
    /// Bore diameter d1, m. Thesis: 9.3 mm.
    pub bore_diameter_m: f64,
    /// Rod diameter d2, m. Not in the thesis: 3.175 mm assumed.
    pub rod_diameter_m: f64,
    /// Usable stroke, m. Thesis: 114 mm.
    pub stroke_m: f64,
    /// Highest chamber pressure (gauge), Pa. Thesis: 689 kPa (100 psi).
    pub max_pressure_pa: f64,
}

impl Default for RigParameters {
    fn default() -> Self {
        Self::THESIS
    }
}

impl RigParameters {
    /// The thesis's cylinder, with the assumed 3.175 mm rod.
    pub const THESIS: Self = Self {
        bore_diameter_m: 0.0093,
        rod_diameter_m: 0.003175,
        stroke_m: 0.114,
        max_pressure_pa: 689_476.0,
    };

    /// Bore-side piston area A1 (eq. 3.6), m².
    pub fn bore_area_m2(&self) -> f64 {
        core::f64::consts::FRAC_PI_4 * self.bore_diameter_m * self.bore_diameter_m
    }

    /// Rod-side piston area A2 (eq. 3.7), m².
    pub fn rod_side_area_m2(&self) -> f64 {
        core::f64::consts::FRAC_PI_4
            * (self.bore_diameter_m * self.bore_diameter_m
                - self.rod_diameter_m * self.rod_diameter_m)
    }

    /// Largest force the bore side can push with, N (A1 times the maximum pressure).
    pub fn max_extend_force_n(&self) -> f64 {
        self.bore_area_m2() * self.max_pressure_pa
    }

    /// Largest force the rod side can pull with, N (A2 times the maximum pressure).
    pub fn max_retract_force_n(&self) -> f64 {
        self.rod_side_area_m2() * self.max_pressure_pa
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Thesis section 2.3.2.1: 689 kPa on the 9.3 mm bore gives 46.8 N.
    #[test]
    fn full_pressure_on_the_bore_gives_46_8_newtons() {
        let force = RigParameters::THESIS.max_extend_force_n();
        assert!((force - 46.8).abs() < 0.05, "got {force} N");
    }

    #[test]
    fn rod_side_is_smaller_by_the_rod_area() {
        let rig = RigParameters::THESIS;
        let rod_area = core::f64::consts::FRAC_PI_4 * rig.rod_diameter_m * rig.rod_diameter_m;
        assert!((rig.bore_area_m2() - rig.rod_side_area_m2() - rod_area).abs() < 1e-15);
    }
}
