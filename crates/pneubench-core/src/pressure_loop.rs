//! A cascaded pressure loop (not in the thesis): an inner proportional-integral loop per chamber
//! on the pressure sensors, under whichever law commands the chambers.
//!
//! The classic pneumatic servo is a cascade: an outer position loop asks for a force, the force
//! is split into chamber pressures, and an inner loop holds each chamber at its pressure. The
//! thesis's board sends its pressure command to the valves open loop (each valve regulates its
//! own outlet, eq. 3.9 with the lag of Table 5.1) and reads the chamber sensors only for the
//! force (eq. 3.2). With this loop on, the board corrects each chamber's command by its
//! measured error, so the chamber follows faster than the valve's lag and without the valve's
//! own regulation error (a valve gain off 1, a sensor offset).
//!
//! ## Equations (chamber `i`, period `T`, gauge pressures, SI)
//!
//! With `r_i,k` the chamber pressure the law's force asks for (the vented or the bias mapping,
//! [`crate::signal_chain`], [`crate::bias`]) and `p_i,k` the sensor's reading at tick `k`:
//!
//! ```text
//! e_i,k = r_i,k - p_i,k
//! c_i,k = r_i,k + K_p e_i,k + K_i T S_i,k,     S_i,k = S_i,k-1 + e_i,k
//! ```
//!
//! `c_i,k` is clamped to `[0, P_max]` (the supervisor's `max_pressure_pa`, as every command is),
//! and the sum grows only while the command is not clamped or the error would bring it back
//! (conditional integration: no wind-up while a chamber vents or saturates). A reading that is
//! not finite leaves the command at `r_i,k` and the sum as it was.
//!
//! **On a first-order valve without dead time** (`p' = (c - p) / tau`) the inner loop with
//! `K_i = 0` is, in continuous time, `p' = (1 + K_p)(r - p) / tau`: the lag shortened to
//! `tau / (1 + K_p)` with no steady-state error. Sampled at `T` with `rho = exp(-T / tau)` the
//! chamber is `p_k+1 = rho p_k + (1 - rho) c_k`, so the loop's pole is
//! `rho - K_p (1 - rho)`: stable for `K_p < (1 + rho) / (1 - rho)` (79 at `tau` 20 ms and
//! 1 kHz), dead-beat at `K_p = rho / (1 - rho)` (19.5), oscillating between. **A dead time of
//! `d` periods** makes the characteristic polynomial `z^(d+1) - rho z^d + K_p (1 - rho)`, whose
//! roots leave the unit circle at far lower gains: at `tau` 20 ms and 1 kHz the limit is 20.5
//! at one period, 3.6 at 10 ms and 1.7 at 30 ms (by simulating the recursion; the tests check
//! the 30 ms one). Held well inside that, the loop barely shortens the lag: it is a baseline
//! for the lag rig, and on a rig with the dead time always in the loop it shows why a predictor
//! is needed. A sensor's noise and its ADC
//! step reach the command times `K_p`.
//!
//! Assumptions: both chambers' sensors read the chamber the valve feeds (no line between them);
//! the reading is the tick's, taken before the command is sent, as the law's.

/// Highest proportional gain accepted (dimensionless; the sampled loop is unstable from about
/// `2 tau / T`, 40 for the Table 5.1 lag at 1 kHz).
pub const MAX_GAIN: f64 = 100.0;

/// Highest integral rate accepted, 1/s.
pub const MAX_INTEGRAL_PER_S: f64 = 1.0e4;

/// The inner loop's gains and its state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PressureLoop {
    /// Proportional gain `K_p` (dimensionless, 0 to [`MAX_GAIN`]).
    pub gain: f64,
    /// Integral rate `K_i`, 1/s (0 to [`MAX_INTEGRAL_PER_S`]).
    pub integral_per_s: f64,
    sums: [f64; 2],
}

impl PressureLoop {
    /// A loop with gains `gain` and `integral_per_s`, its sums empty.
    pub fn new(gain: f64, integral_per_s: f64) -> Self {
        Self {
            gain,
            integral_per_s,
            sums: [0.0; 2],
        }
    }

    /// Whether both gains are finite and within their limits.
    pub fn is_valid(&self) -> bool {
        (0.0..=MAX_GAIN).contains(&self.gain)
            && (0.0..=MAX_INTEGRAL_PER_S).contains(&self.integral_per_s)
    }

    /// Forgets the sums (at every start).
    pub fn reset(&mut self) {
        self.sums = [0.0; 2];
    }

    /// The chambers' commands for references `reference_pa` and readings `measured_pa` (Pa
    /// gauge) at period `period_s`, each clamped to `[0, max_pa]`.
    pub fn command(
        &mut self,
        reference_pa: [f64; 2],
        measured_pa: [f64; 2],
        period_s: f64,
        max_pa: f64,
    ) -> [f64; 2] {
        let mut out = reference_pa;
        for ((c, (&r, &p)), sum) in out
            .iter_mut()
            .zip(reference_pa.iter().zip(&measured_pa))
            .zip(self.sums.iter_mut())
        {
            let e = r - p;
            if !e.is_finite() {
                continue;
            }
            let integral = self.integral_per_s * period_s;
            let trial = r + self.gain * e + integral * (*sum + e);
            let clamped = trial.clamp(0.0, max_pa);
            // Integrate only where the command is free, or where the error pulls it back.
            *c = if clamped == trial || (trial > max_pa && e < 0.0) || (trial < 0.0 && e > 0.0) {
                *sum += e;
                clamped
            } else {
                (r + self.gain * e + integral * *sum).clamp(0.0, max_pa)
            };
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A first-order valve (20 ms, 1 kHz) under the loop, a step of the reference: the chamber
    /// reaches it with the pole `rho - K (1 - rho)` of the module's analysis, to 1e-9 of the
    /// closed form, and without the loop at the valve's own `rho`.
    #[test]
    fn the_loop_shortens_the_lag_as_its_pole_says() {
        let (t, tau) = (1e-3, 0.02);
        let rho = libm::exp(-t / tau);
        for gain in [0.0, 1.0, 5.0, 19.0] {
            let mut l = PressureLoop::new(gain, 0.0);
            let pole = rho - gain * (1.0 - rho);
            let (r, mut p) = (2.0e5, 0.0);
            for k in 1..=1000 {
                let [c, _] = l.command([r, 0.0], [p, 0.0], t, f64::INFINITY);
                p = rho * p + (1.0 - rho) * c;
                let closed = r * (1.0 + gain) * (1.0 - rho) / (1.0 - pole)
                    * (1.0 - libm::pow(pole, k as f64));
                assert!(
                    (p - closed).abs() < 1e-9 * r,
                    "K {gain} k {k}: {p} {closed}"
                );
            }
            // The loop's steady state is the reference (the gain's (1 + K)(1 - rho) / (1 - pole)
            // is 1).
            assert!((p - r).abs() < 1e-6 * r, "K {gain}: {p}");
        }
    }

    /// A valve that delivers 90 % of its command: proportional alone leaves
    /// `r / (1 + 0.9 K) * 0.1`-type error; with the integral the chamber reaches the reference.
    #[test]
    fn the_integral_removes_the_valves_own_error() {
        let (t, tau, g) = (1e-3, 0.02, 0.9);
        let rho = libm::exp(-t / tau);
        let run = |ki: f64| {
            let mut l = PressureLoop::new(2.0, ki);
            let (r, mut p) = (3.0e5, 0.0);
            for _ in 0..3000 {
                let [c, _] = l.command([r, 0.0], [p, 0.0], t, 7e5);
                p = rho * p + (1.0 - rho) * g * c;
            }
            (r - p) / r
        };
        let p_only = run(0.0);
        // Proportional: the steady state g (1 + K) r / (1 + g K).
        assert!((p_only - (1.0 - 0.9 * 3.0 / 2.8)).abs() < 1e-9, "{p_only}");
        assert!(run(20.0).abs() < 1e-6);
    }

    /// A vented chamber (reference 0) stays vented, and its sum does not wind up: a later
    /// reference is met without the overshoot a wound-up sum would give. A saturated chamber
    /// likewise. A reading that is not finite passes the reference through.
    #[test]
    fn no_wind_up_and_no_nan() {
        let mut l = PressureLoop::new(1.0, 50.0);
        for _ in 0..1000 {
            // Reading above the vented reference: the command would go negative.
            let c = l.command([0.0, 6.9e5], [1e4, 5e5], 1e-3, 6e5);
            assert_eq!(c, [0.0, 6e5]);
        }
        assert_eq!(l.sums, [0.0, 0.0]);
        assert_eq!(
            l.command([1e5, 2e5], [f64::NAN, f64::INFINITY], 1e-3, 6e5),
            [1e5, 2e5]
        );
        assert_eq!(l.sums, [0.0, 0.0]);
        l.command([1e5, 0.0], [0.0, 0.0], 1e-3, 6e5);
        assert!(l.sums[0] > 0.0);
        l.reset();
        assert_eq!(l.sums, [0.0, 0.0]);
        assert!(PressureLoop::new(5.0, 10.0).is_valid());
        for (g, i) in [
            (-1.0, 0.0),
            (0.0, -1.0),
            (f64::NAN, 0.0),
            (101.0, 0.0),
            (0.0, 2e4),
        ] {
            assert!(!PressureLoop::new(g, i).is_valid(), "{g} {i}");
        }
    }

    /// The sampled loop's stability limit on a first-order valve: stable below
    /// `(1 + rho) / (1 - rho)`, unstable above; with a 30 ms dead time between 1.6 and 1.9.
    #[test]
    fn the_dead_time_lowers_the_stable_gain() {
        let (t, tau) = (1e-3, 0.02);
        let rho = libm::exp(-t / tau);
        let grows = |gain: f64, d: usize| {
            let mut l = PressureLoop::new(gain, 0.0);
            let mut p = 0.0;
            let mut sent = [0.0f64; 4000];
            let mut worst: f64 = 0.0;
            for k in 0..4000 {
                let [c, _] = l.command([1e5, 0.0], [p, 0.0], t, f64::INFINITY);
                sent[k] = c;
                let acting = if k >= d { sent[k - d] } else { 0.0 };
                p = rho * p + (1.0 - rho) * acting;
                if !p.is_finite() || p.abs() >= 1e12 {
                    return true;
                }
                if k > 3000 {
                    worst = worst.max((p - 1e5).abs());
                }
            }
            worst > 1e3
        };
        let limit = (1.0 + rho) / (1.0 - rho);
        assert!(!grows(0.95 * limit, 0) && grows(1.05 * limit, 0));
        assert!(!grows(1.6, 30) && grows(1.9, 30));
    }
}
