//! The board's per-tick arithmetic, generic over the number type, to weigh f64 against f32.
//!
//! A copy of the core's law (`pneubench_core::control`, thesis eqs. 4.1, 4.2, 4.9, 4.14,
//! 4.18), backward-difference velocity estimator and signal chain (force to chamber pressure,
//! pressure to 4-20 mA, mA to board volts), written once over [`Real`]. In f64 it reproduces
//! the core bit for bit (tested against it); in f32 it is what the board would compute on the
//! Cortex-M4F's single-precision FPU. The core keeps f64 (see `docs/FIRMWARE.md`): this module
//! only exists to measure the alternative, on the microcontroller (cost per tick) and on the
//! PC (the difference in a run's counts).

use pneubench_core::control::{Scheme, SlidingModeLaw};
use pneubench_core::rig::RigParameters;

/// The arithmetic the tick needs.
pub trait Real:
    Copy
    + PartialOrd
    + core::ops::Add<Output = Self>
    + core::ops::Sub<Output = Self>
    + core::ops::Mul<Output = Self>
    + core::ops::Div<Output = Self>
    + core::ops::Neg<Output = Self>
{
    /// 0.
    const ZERO: Self;
    /// 1.
    const ONE: Self;
    /// From f64 (rounded to nearest).
    fn of(v: f64) -> Self;
    /// To f64 (exact).
    fn to_f64(self) -> f64;
    /// From an encoder count.
    fn of_counts(counts: i64) -> Self;
    /// `|x|`.
    fn abs(self) -> Self;
    /// `x^y`.
    fn pow(self, y: Self) -> Self;
    /// Whether finite.
    fn finite(self) -> bool;
}

impl Real for f64 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    fn of(v: f64) -> Self {
        v
    }
    fn to_f64(self) -> f64 {
        self
    }
    fn of_counts(counts: i64) -> Self {
        counts as f64
    }
    fn abs(self) -> Self {
        libm::fabs(self)
    }
    fn pow(self, y: Self) -> Self {
        libm::pow(self, y)
    }
    fn finite(self) -> bool {
        self.is_finite()
    }
}

impl Real for f32 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    fn of(v: f64) -> Self {
        v as f32
    }
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
    fn of_counts(counts: i64) -> Self {
        counts as f32
    }
    fn abs(self) -> Self {
        libm::fabsf(self)
    }
    fn pow(self, y: Self) -> Self {
        libm::powf(self, y)
    }
    fn finite(self) -> bool {
        self.is_finite()
    }
}

fn clamp<R: Real>(v: R, lo: R, hi: R) -> R {
    if v < lo {
        lo
    } else if v > hi {
        hi
    } else {
        v
    }
}

fn sign<R: Real>(y: R) -> R {
    if y > R::ZERO {
        R::ONE
    } else if y < R::ZERO {
        -R::ONE
    } else {
        R::ZERO
    }
}

/// The law, estimator and chain of one board, in `R`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tick<R> {
    scheme: Scheme,
    lambda: R,
    k: R,
    boundary: R,
    exponent: R,
    zeta: R,
    mass: R,
    viscous: R,
    coulomb: R,
    period: R,
    counts_per_m: R,
    bore_area: R,
    rod_area: R,
    max_pa: R,
    previous_m: Option<R>,
}

/// One tick's result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickOutput<R> {
    /// Force, N.
    pub force_n: R,
    /// Valve voltages, V.
    pub volts: [R; 2],
}

impl<R: Real> Tick<R> {
    /// The tick of a law on a rig, at a control period and encoder resolution.
    pub fn new(
        law: &SlidingModeLaw,
        rig: &RigParameters,
        period_s: f64,
        counts_per_m: f64,
    ) -> Self {
        let (g, m) = (&law.gains, &law.model);
        Self {
            scheme: law.scheme,
            lambda: R::of(g.lambda),
            k: R::of(g.k),
            boundary: R::of(g.boundary),
            exponent: R::of(g.exponent),
            zeta: R::of(g.zeta),
            mass: R::of(m.mass_kg),
            viscous: R::of(m.viscous_friction_ns_per_m),
            coulomb: R::of(m.coulomb_friction_n),
            period: R::of(period_s),
            counts_per_m: R::of(counts_per_m),
            bore_area: R::of(rig.bore_area_m2()),
            rod_area: R::of(rig.rod_side_area_m2()),
            max_pa: R::of(rig.max_pressure_pa),
            previous_m: None,
        }
    }

    /// The force of the law (eqs. 4.1, 4.2 and 4.9, 4.14 or 4.18); 0 if not finite.
    pub fn force(&self, reference: [R; 3], position: R, velocity: R) -> R {
        let [x_d, v_d, a_d] = reference;
        let s = self.lambda * (x_d - position) + (v_d - velocity);
        let saturated = clamp(s / self.boundary, -R::ONE, R::ONE);
        let m = self.mass;
        let equivalent = m * (a_d + self.lambda * v_d - self.lambda * velocity)
            + self.viscous * velocity
            + self.coulomb * sign(velocity);
        let switching = match self.scheme {
            // The predictor scheme is scheme 1 on the predicted state the caller passes.
            Scheme::Smc1 | Scheme::Psmc => self.k * saturated,
            Scheme::Smc2 => m * self.k * s.abs().pow(self.exponent) * saturated,
            Scheme::Smc3 => m * (self.k * s + self.zeta * saturated),
            // The stateful linear baselines are outside this f32 study (as in the core's
            // `SlidingModeLaw::update`, no force).
            Scheme::Pid | Scheme::Pva | Scheme::Dsmc => return R::ZERO,
        };
        let force = equivalent + switching;
        if force.finite() { force } else { R::ZERO }
    }

    /// Force to the two valve voltages: one chamber driven, the other vented, the pressure
    /// clamped, 4 to 20 mA over 0 to the maximum pressure, 2 mA per volt.
    pub fn volts(&self, force: R) -> [R; 2] {
        let (p1, p2) = if force >= R::ZERO {
            (force / self.bore_area, R::ZERO)
        } else {
            (R::ZERO, -force / self.rod_area)
        };
        let volt = |p: R| {
            let p = clamp(p, R::ZERO, self.max_pa);
            let fraction = clamp(p / self.max_pa, R::ZERO, R::ONE);
            let ma = R::of(4.0) + (R::of(20.0) - R::of(4.0)) * fraction;
            clamp(ma / R::of(2.0), R::ZERO, R::of(10.0))
        };
        [volt(p1), volt(p2)]
    }

    /// One tick on an encoder count against a reference (position, velocity, acceleration).
    pub fn tick(&mut self, counts: i64, reference: [R; 3]) -> TickOutput<R> {
        let position = R::of_counts(counts) / self.counts_per_m;
        let velocity = self
            .previous_m
            .map_or(R::ZERO, |p| (position - p) / self.period);
        self.previous_m = Some(position);
        let force_n = self.force(reference, position, velocity);
        TickOutput {
            force_n,
            volts: self.volts(force_n),
        }
    }
}
