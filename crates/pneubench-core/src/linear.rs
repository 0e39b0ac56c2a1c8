//! Linear baselines users compare the sliding-mode laws against (not in the thesis):
//! PID and PVA (position, velocity, acceleration feedback), both with model feedforward.
//!
//! With `e = x_d - x`, `e' = x_d' - x'` (the loop's velocity estimate), the law's model
//! `m`, `mu_v`, `mu_c` ([`LawModel`], eq. 3.8) and the feedforward
//!
//! ```text
//! u_ff = m x_d'' + mu_v x_d' + mu_c sign(x_d')          (the force the model needs to follow x_d)
//! ```
//!
//! - **PID** ([`crate::control::Scheme::Pid`]):
//!   `u = u_ff + kp e + ki I + kd e'`, `I_k = I_{k-1} + T e_k` (backward Euler) while
//!   `|e| <= integral_zone_m`, `I = 0` outside it (integral separation: the integral only
//!   removes the stiction dead band `static friction / kp` near the target, it never winds
//!   up over the approach), and the integral force clamped, `|ki I| <= integral_limit_n`.
//! - **PVA** ([`crate::control::Scheme::Pva`]), the classic pneumatic servo law (for example
//!   Wang, Pu and Moore, "A practical control strategy for servo-pneumatic actuator systems",
//!   Control Engineering Practice 7, 1999; Ning and Bone, "Experimental comparison of two
//!   pneumatic servo position control algorithms", IEEE ICMA 2005):
//!   `u = u_ff + kp e + kd e' + ka (x_d'' - a^)`, where `a^` is the acceleration estimated
//!   from the velocity estimate, `a_raw = (v_k - v_{k-1}) / T` through a first-order low-pass
//!   of cut-off `acceleration_cutoff_hz` (`a^_k = a^_{k-1} + beta (a_raw - a^_{k-1})`,
//!   `beta = 1 - exp(-2 pi f_c T)`). Acceleration feedback adds apparent mass `ka`: it damps
//!   the valve-lag resonance that limits the P and V gains.
//!
//! Both are stateful (the integral, the last velocity and the acceleration estimate): the
//! board loop keeps a [`LinearController`] beside the law and resets it at every start. The
//! sliding variable reported is `s = lambda e + e'` with the law's `lambda`, for comparison
//! on the same plots; it plays no part in the force. Non-finite inputs give `u = 0` with
//! [`LawOutput::invalid_input`] and leave the state as it was. No allocation, no panics.
//!
//! Units: `kp` N/m, `ki` N/(m s), `kd` N s/m, `ka` N s^2/m (kg), `integral_limit_n` N,
//! `integral_zone_m` m (the config's `integral_zone_mm` in mm), `acceleration_cutoff_hz` Hz. The defaults ([`LinearGains::DEFAULT`]) were chosen on the
//! realistic chapter 5 rig (20 ms lag, 0.9 N static friction, 2000 counts per inch, 1 kHz) as
//! README.md's baseline section reports.

use crate::control::{LawModel, LawOutput, MeasuredState, Scheme, sign};
use crate::trajectory::ReferenceState;

/// The gains of the linear baselines.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearGains {
    /// Position gain kp, N/m.
    pub kp: f64,
    /// Integral gain ki, N/(m s) (PID only).
    pub ki: f64,
    /// Velocity (derivative) gain kd, N s/m.
    pub kd: f64,
    /// Acceleration gain ka, N s^2/m (PVA only).
    pub ka: f64,
    /// Largest integral force |ki I|, N (PID only).
    pub integral_limit_n: f64,
    /// The integral acts only while |e| is at most this, m (PID only).
    pub integral_zone_m: f64,
    /// Cut-off of the acceleration estimate's low-pass, Hz (PVA only).
    pub acceleration_cutoff_hz: f64,
}

impl LinearGains {
    /// PID's defaults (see the module's documentation; `ka` unused).
    pub const DEFAULT: Self = Self {
        kp: 1000.0,
        ki: 4000.0,
        kd: 50.0,
        ka: 2.0,
        integral_limit_n: 2.0,
        integral_zone_m: 0.002,
        acceleration_cutoff_hz: 30.0,
    };

    /// PVA's defaults: a position gain high enough that the stiction dead band
    /// (`0.9 N / kp`) is within 0.1 mm without an integral, the velocity and acceleration
    /// gains that keep it from overshooting on the chapter 5 rig (`ki` unused).
    pub const PVA: Self = Self {
        kp: 10000.0,
        ki: 0.0,
        kd: 600.0,
        ka: 2.0,
        integral_limit_n: 2.0,
        integral_zone_m: 0.002,
        acceleration_cutoff_hz: 30.0,
    };

    /// The defaults of `scheme` ([`Self::PVA`] for PVA, else [`Self::DEFAULT`]).
    pub fn default_for(scheme: Scheme) -> Self {
        if scheme == Scheme::Pva {
            Self::PVA
        } else {
            Self::DEFAULT
        }
    }

    /// The gains as `(config key, value)`, in field order.
    pub fn entries(&self) -> [(&'static str, f64); 7] {
        [
            ("kp", self.kp),
            ("ki", self.ki),
            ("kd", self.kd),
            ("ka", self.ka),
            ("integral_limit_n", self.integral_limit_n),
            ("integral_zone_m", self.integral_zone_m),
            ("acceleration_cutoff_hz", self.acceleration_cutoff_hz),
        ]
    }

    /// `Err(key)` naming the first gain that is not finite and >= 0 (the cut-off must be > 0).
    pub fn validate(&self) -> Result<(), &'static str> {
        for (key, value) in self.entries() {
            let positive = key == "acceleration_cutoff_hz";
            if !value.is_finite() || value < 0.0 || (positive && value == 0.0) {
                return Err(key);
            }
        }
        Ok(())
    }
}

impl Default for LinearGains {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// A linear baseline's gains and state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearController {
    /// Its gains.
    pub gains: LinearGains,
    /// Control period T, s.
    pub period_s: f64,
    integral_m_s: f64,
    previous_velocity_mps: Option<f64>,
    acceleration_mps2: f64,
}

impl LinearController {
    /// A controller with `gains` at period `period_s`, at rest.
    pub fn new(gains: LinearGains, period_s: f64) -> Self {
        Self {
            gains,
            period_s,
            integral_m_s: 0.0,
            previous_velocity_mps: None,
            acceleration_mps2: 0.0,
        }
    }

    /// Forgets the integral and the acceleration estimate (a new run).
    pub fn reset(&mut self) {
        *self = Self::new(self.gains, self.period_s);
    }

    /// The integral of the error, m s.
    pub fn integral_m_s(&self) -> f64 {
        self.integral_m_s
    }

    /// The acceleration estimate, m/s^2.
    pub fn acceleration_mps2(&self) -> f64 {
        self.acceleration_mps2
    }

    /// One period of `scheme` (PID or PVA; any other scheme is evaluated as PID) on `model`;
    /// `lambda` only for the reported sliding variable.
    pub fn update(
        &mut self,
        scheme: Scheme,
        model: &LawModel,
        lambda: f64,
        reference: &ReferenceState,
        measured: &MeasuredState,
    ) -> LawOutput {
        let inputs = [
            reference.position_m,
            reference.velocity_mps,
            reference.acceleration_mps2,
            measured.position_m,
            measured.velocity_mps,
        ];
        if inputs.iter().any(|v| !v.is_finite())
            || !self.period_s.is_finite()
            || self.period_s <= 0.0
        {
            return LawOutput {
                invalid_input: true,
                ..LawOutput::default()
            };
        }
        let g = self.gains;
        let t = self.period_s;
        let error_m = reference.position_m - measured.position_m;
        let error_rate = reference.velocity_mps - measured.velocity_mps;
        // The acceleration estimate (PVA), from the velocity estimate.
        if let Some(previous) = self.previous_velocity_mps {
            let raw = (measured.velocity_mps - previous) / t;
            let beta = 1.0 - libm::exp(-2.0 * core::f64::consts::PI * g.acceleration_cutoff_hz * t);
            self.acceleration_mps2 += beta * (raw - self.acceleration_mps2);
        }
        self.previous_velocity_mps = Some(measured.velocity_mps);
        let feedforward_n = model.mass_kg * reference.acceleration_mps2
            + model.viscous_friction_ns_per_m * reference.velocity_mps
            + model.coulomb_friction_n * sign(reference.velocity_mps);
        let feedback_n = match scheme {
            Scheme::Pva => {
                g.kp * error_m
                    + g.kd * error_rate
                    + g.ka * (reference.acceleration_mps2 - self.acceleration_mps2)
            }
            _ => {
                if libm::fabs(error_m) <= g.integral_zone_m {
                    self.integral_m_s += t * error_m;
                } else {
                    self.integral_m_s = 0.0;
                }
                if g.ki > 0.0 {
                    let limit = g.integral_limit_n / g.ki;
                    self.integral_m_s = self.integral_m_s.clamp(-limit, limit);
                } else {
                    self.integral_m_s = 0.0;
                }
                g.kp * error_m + g.ki * self.integral_m_s + g.kd * error_rate
            }
        };
        let force_n = feedforward_n + feedback_n;
        if !force_n.is_finite() {
            return LawOutput {
                error_m,
                invalid_input: true,
                ..LawOutput::default()
            };
        }
        LawOutput {
            force_n,
            sliding_variable: lambda * error_m + error_rate,
            error_m,
            equivalent_force_n: feedforward_n,
            switching_force_n: feedback_n,
            in_boundary_layer: false,
            invalid_input: false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn measured(position_m: f64, velocity_mps: f64) -> MeasuredState {
        MeasuredState {
            position_m,
            velocity_mps,
        }
    }

    /// PID: the proportional and derivative terms and the backward-Euler integral, clamped.
    #[test]
    fn pid_terms_and_integral_clamp() {
        let gains = LinearGains {
            kp: 100.0,
            ki: 1000.0,
            kd: 5.0,
            integral_limit_n: 0.5,
            integral_zone_m: 0.05,
            ..LinearGains::DEFAULT
        };
        let mut c = LinearController::new(gains, 1e-3);
        let model = LawModel::THESIS;
        let reference = ReferenceState {
            position_m: 0.01,
            ..ReferenceState::default()
        };
        let out = c.update(Scheme::Pid, &model, 12.0, &reference, &measured(0.0, 0.02));
        // kp e + ki T e + kd (0 - v)
        let expected = 100.0 * 0.01 + 1000.0 * 1e-3 * 0.01 - 5.0 * 0.02;
        assert!((out.force_n - expected).abs() < 1e-12, "{}", out.force_n);
        for _ in 0..1000 {
            c.update(Scheme::Pid, &model, 12.0, &reference, &measured(0.0, 0.0));
        }
        assert!((c.integral_m_s() * 1000.0 - 0.5).abs() < 1e-12);
        // Outside the zone the integral is dropped (integral separation).
        let far = ReferenceState {
            position_m: 0.1,
            ..ReferenceState::default()
        };
        c.update(Scheme::Pid, &model, 12.0, &far, &measured(0.0, 0.0));
        assert_eq!(c.integral_m_s(), 0.0);
        c.update(Scheme::Pid, &model, 12.0, &reference, &measured(0.0, 0.0));
        c.reset();
        assert_eq!(c.integral_m_s(), 0.0);
    }

    /// PVA: the acceleration estimate of a velocity ramp converges to its slope, and the
    /// feedforward is the model's force along the reference.
    #[test]
    fn pva_acceleration_estimate_and_feedforward() {
        let mut c = LinearController::new(LinearGains::DEFAULT, 1e-3);
        let model = LawModel::THESIS;
        let reference = ReferenceState {
            position_m: 0.0,
            velocity_mps: 0.0,
            acceleration_mps2: 0.0,
        };
        for k in 0..2000 {
            let v = 2.0 * k as f64 * 1e-3; // a = 2 m/s^2
            c.update(Scheme::Pva, &model, 12.0, &reference, &measured(0.0, v));
        }
        assert!((c.acceleration_mps2() - 2.0).abs() < 1e-9);
        let mut c = LinearController::new(
            LinearGains {
                kp: 0.0,
                kd: 0.0,
                ka: 0.0,
                ..LinearGains::DEFAULT
            },
            1e-3,
        );
        let moving = ReferenceState {
            position_m: 0.0,
            velocity_mps: 0.01,
            acceleration_mps2: 0.5,
        };
        let out = c.update(Scheme::Pva, &model, 12.0, &moving, &measured(0.0, 0.01));
        let expected = 0.268 * 0.5 + 22.8 * 0.01 + 0.8;
        assert!((out.force_n - expected).abs() < 1e-12);
    }

    #[test]
    fn bad_inputs_and_gains() {
        let mut c = LinearController::new(LinearGains::DEFAULT, 1e-3);
        let reference = ReferenceState {
            position_m: f64::NAN,
            ..ReferenceState::default()
        };
        let out = c.update(
            Scheme::Pid,
            &LawModel::THESIS,
            12.0,
            &reference,
            &measured(0.0, 0.0),
        );
        assert!(out.invalid_input && out.force_n == 0.0);
        assert_eq!(c.integral_m_s(), 0.0);
        let mut g = LinearGains::DEFAULT;
        assert_eq!(g.validate(), Ok(()));
        g.kd = -1.0;
        assert_eq!(g.validate(), Err("kd"));
        g.kd = 1.0;
        g.acceleration_cutoff_hz = 0.0;
        assert_eq!(g.validate(), Err("acceleration_cutoff_hz"));
    }
}
