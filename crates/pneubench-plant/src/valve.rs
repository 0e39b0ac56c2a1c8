//! The pressure-regulating valves (thesis section 3.2), one per chamber.
//!
//! The input is the pressure the valve is told to regulate to (from the valve current), Pa; the
//! output is the chamber pressure, Pa, clipped to `[0, max_pressure_pa]` (the regulator cannot
//! exceed its supply nor go below atmosphere: pressures are gauge).
//!
//! - `Ideal`: the chamber pressure is the command.
//! - `Fopdt`, eq. 3.9: `P(s)/R(s) = K exp(-t0 s) / (tau s + 1)`. The dead time is a ring buffer
//!   of `round(t0 / dt)` integrator steps, so it is exact to one step; the lag is the exact
//!   discretisation of the first-order system for an input held over the step,
//!   `p += (K r - p)(1 - exp(-dt / tau))`.
//! - `SecondOrder`, eqs. 3.10 to 3.12: the dead time replaced by a second lag,
//!   `K / ((tau s + 1)(t0 s + 1))`, as two such stages in cascade (the second fed the mean of
//!   the first stage's output over the step).
//!
//! - `VentDeadTime`: a dead time only on reopening from vent (see below).
//!
//! Both valves start vented (0 Pa), with the dead-time buffer full of zeros.
//!
//! ## The valve whose dead time applies only on reopening from vent (`vent_dead_time`)
//!
//! The thesis states "a response time below 20 ms with dead time of 30 ms" for the piezo
//! valves (section 2.3.2.2, line 328) and shows blocked-piston step responses from vent with a
//! visible dead time (chapter 3, Figure 3.2); yet a 30 ms dead time always in the loop makes
//! every scheme oscillate, which the real rig did not (chapter 5). This model puts the dead time
//! where those step responses show it: on opening a vented valve. Symbols (SI):
//!
//! - `u(t) = clamp(K r(t - t_L), 0, ceiling)`, the target: the command `r` (Pa) through the
//!   gain `K` and the line delay `t_L` (`line_delay_s`, always in the loop, exact to one step
//!   like eq. 3.9's dead time), limited to the valve's limit or a lost supply;
//! - `P_v` (`vent_pressure_pa`): a target at or below it is a vent command; a chamber below it
//!   counts as vented;
//! - `t_d` (`dead_time_s`): the delay from vent; `tau_f` (`time_constant_s`) the filling time
//!   constant, `tau_e` (`exhaust_time_constant_s`) the exhausting one.
//!
//! Each chamber is either *vented* or *regulating*:
//!
//! - vented: the valve is in its vent position, `P' = -P / tau_e` (the chamber keeps venting
//!   toward 0 Pa gauge). The valve reopens (becomes regulating) once the target has stayed above
//!   `P_v` for `t_d` without interruption; a target at or below `P_v` restarts that count at 0.
//! - regulating: `P' = (u - P) / tau`, with `tau = tau_f` while `u > P` (filling) and
//!   `tau = tau_e` while `u < P` (exhausting); a vent command (`u <= P_v`) drives it toward
//!   0 Pa with `tau_e`. It becomes vented again when, under a vent command, its pressure has
//!   fallen below `P_v`. A pressurised chamber (above `P_v`) therefore follows a new command at
//!   once (after `t_L` only): no dead time.
//!
//! Between two changes of the target each chamber's pressure is one exponential,
//! `P(t) = u' + (P0 - u') exp(-t / tau)` (`u'` the target it moves to, 0 while vented or under
//! a vent command), so the exact step ([`crate::exact`]) solves it in closed form; the
//! reopening is a breakpoint located exactly inside the tick (not rounded to a step), the
//! line delay one breakpoint when it is a fraction of a tick. The fixed-step integrator here
//! counts the dead time and the line delay in whole steps (exact to one step). Assumptions:
//! the dead time is a property of the vented valve's pilot stage (as the blocked-piston
//! responses suggest), not of the line; a target at or below `P_v` vents (a regulator cannot
//! hold a few kPa gauge); the fill and exhaust lags are first order, like eq. 3.9's.

/// Which valve model (defined in the core, where the config and the supervisor need it).
pub use pneubench_core::rig::ValveKind;

/// Valve model parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValveParameters {
    /// Model.
    pub kind: ValveKind,
    /// Static gain K (chamber pressure per commanded pressure).
    pub gain: f64,
    /// Time constant tau, s. Thesis: response below 20 ms.
    pub time_constant_s: f64,
    /// Dead time t0, s (fopdt; for `vent_dead_time` the delay from vent; for the second-order
    /// model its second time constant). Thesis: 30 ms.
    pub dead_time_s: f64,
    /// Highest output pressure, Pa.
    pub max_pressure_pa: f64,
    /// Exhausting time constant of `vent_dead_time`, s (usually as `time_constant_s`).
    pub exhaust_time_constant_s: f64,
    /// `vent_dead_time`: a target at or below it vents, a chamber below it is vented, Pa.
    pub vent_pressure_pa: f64,
    /// `vent_dead_time`: the delay always in the loop (the line), s.
    pub line_delay_s: f64,
}

impl ValveParameters {
    /// The delay always in the loop, s: the fopdt dead time, the vent valve's line delay,
    /// 0 for the others.
    pub fn loop_delay_s(&self) -> f64 {
        match self.kind {
            ValveKind::Fopdt => self.dead_time_s,
            ValveKind::VentDeadTime => self.line_delay_s,
            ValveKind::Ideal | ValveKind::SecondOrder => 0.0,
        }
    }
}

/// A valve's pressure over one integrator step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValveStep {
    /// Pressure at the end of the step, Pa.
    pub end_pa: f64,
    /// Mean pressure over the step, Pa.
    pub mean_pa: f64,
}

/// One valve with its state.
#[derive(Debug, Clone)]
pub struct Valve {
    pub(crate) kind: ValveKind,
    pub(crate) gain: f64,
    pub(crate) max_pressure_pa: f64,
    /// Time constant of the first lag, s.
    pub(crate) lag_s: f64,
    /// Dead time (fopdt) or time constant of the second lag (second order), s.
    pub(crate) second_s: f64,
    /// Per-step retention of the first lag, exp(-dt/tau).
    retain_lag: f64,
    /// Per-step retention of the second lag (second order), exp(-dt/t0).
    retain_second: f64,
    /// Mean over a step of a unit first-order transient, (tau/dt)(1 - exp(-dt/tau)).
    mean_lag: f64,
    delay: Vec<f64>,
    head: usize,
    /// `vent_dead_time`: exhausting time constant, s, its per-step retention and mean.
    pub(crate) exhaust_s: f64,
    retain_exhaust: f64,
    mean_exhaust: f64,
    /// `vent_dead_time`: the vent threshold, Pa.
    pub(crate) vent_pa: f64,
    /// `vent_dead_time`: the chamber is vented (the valve in its vent position).
    pub(crate) vented: bool,
    /// `vent_dead_time`: how long the target has stayed above the vent threshold while
    /// vented, s (exact step) ...
    pub(crate) vent_timer_s: f64,
    /// ... and in steps (fixed step), with the dead time in steps.
    vent_timer_steps: usize,
    vent_delay_steps: usize,
    /// The latest target out of the line (fixed step; ideal, fopdt, vent_dead_time), Pa.
    pub(crate) last_delayed_pa: f64,
    pub(crate) first_stage_pa: f64,
    pub(crate) output_pa: f64,
    pub(crate) supply_pa: f64,
    pub(crate) stuck: bool,
}

fn retention(dt_s: f64, time_constant_s: f64) -> f64 {
    if time_constant_s > 0.0 {
        (-dt_s / time_constant_s).exp()
    } else {
        0.0
    }
}

impl Valve {
    /// A vented valve stepped every `dt_s`.
    pub fn new(parameters: &ValveParameters, dt_s: f64) -> Self {
        let delay_steps = (parameters.loop_delay_s() / dt_s).round() as usize;
        let mean = |tau: f64| {
            if tau > 0.0 {
                tau / dt_s * (1.0 - retention(dt_s, tau))
            } else {
                0.0
            }
        };
        Self {
            kind: parameters.kind,
            gain: parameters.gain,
            max_pressure_pa: parameters.max_pressure_pa,
            lag_s: parameters.time_constant_s,
            second_s: parameters.dead_time_s,
            retain_lag: retention(dt_s, parameters.time_constant_s),
            retain_second: retention(dt_s, parameters.dead_time_s),
            mean_lag: mean(parameters.time_constant_s),
            delay: vec![0.0; delay_steps],
            head: 0,
            exhaust_s: parameters.exhaust_time_constant_s,
            retain_exhaust: retention(dt_s, parameters.exhaust_time_constant_s),
            mean_exhaust: mean(parameters.exhaust_time_constant_s),
            vent_pa: parameters.vent_pressure_pa,
            vented: true,
            vent_timer_s: 0.0,
            vent_timer_steps: 0,
            last_delayed_pa: 0.0,
            vent_delay_steps: if parameters.kind == ValveKind::VentDeadTime {
                (parameters.dead_time_s / dt_s).round() as usize
            } else {
                0
            },
            first_stage_pa: 0.0,
            output_pa: 0.0,
            supply_pa: f64::INFINITY,
            stuck: false,
        }
    }

    /// Limits the output to a (lost) supply pressure, Pa.
    pub fn set_supply_pa(&mut self, supply_pa: f64) {
        self.supply_pa = supply_pa;
    }

    /// Freezes the output where it is (a stuck valve).
    pub fn stick(&mut self) {
        self.stuck = true;
    }

    /// The delay always in the loop (fopdt dead time, vent valve's line delay), in integrator
    /// steps.
    pub fn delay_steps(&self) -> usize {
        self.delay.len()
    }

    /// Whether the valve is in its vent position, needing the dead time to reopen
    /// (`vent_dead_time` only; the other models have no such state and answer `false`).
    pub fn is_vented(&self) -> bool {
        self.kind == ValveKind::VentDeadTime && self.vented
    }

    /// The chamber pressure now, Pa.
    pub fn output_pa(&self) -> f64 {
        self.output_pa
    }

    /// The highest pressure the valve can deliver now (its limit or a lost supply), Pa.
    pub fn ceiling_pa(&self) -> f64 {
        self.max_pressure_pa.min(self.supply_pa).max(0.0)
    }

    /// Advances one integrator step with `command_pa` held over it; returns the pressure at
    /// the end of the step.
    pub fn step(&mut self, command_pa: f64) -> f64 {
        self.step_with_mean(command_pa).end_pa
    }

    /// Advances one integrator step and returns the pressure at its end and its mean over the
    /// step (exact for the ideal and first-order models, trapezoidal for the second-order one).
    pub fn step_with_mean(&mut self, command_pa: f64) -> ValveStep {
        if self.stuck {
            return ValveStep {
                end_pa: self.output_pa,
                mean_pa: self.output_pa,
            };
        }
        let target = self.gain * command_pa;
        let start = self.output_pa;
        let ceiling = self.max_pressure_pa.min(self.supply_pa).max(0.0);
        let (end, mean) = match self.kind {
            ValveKind::Ideal => {
                self.last_delayed_pa = target.min(ceiling);
                (target, target)
            }
            ValveKind::Fopdt => {
                let delayed = self.delayed(target);
                self.last_delayed_pa = delayed.min(ceiling);
                (
                    delayed + (start - delayed) * self.retain_lag,
                    delayed + (start - delayed) * self.mean_lag,
                )
            }
            ValveKind::VentDeadTime => {
                let delayed = self.delayed(target).min(ceiling);
                self.vent_step(delayed, start)
            }
            ValveKind::SecondOrder => {
                let before = self.first_stage_pa;
                self.first_stage_pa = target + (before - target) * self.retain_lag;
                let feed = 0.5 * (before + self.first_stage_pa);
                let end = feed + (start - feed) * self.retain_second;
                (end, 0.5 * (start + end))
            }
        };
        let clip = |p: f64| p.clamp(0.0, ceiling);
        self.output_pa = clip(end);
        if self.kind == ValveKind::VentDeadTime
            && !self.vented
            && self.output_pa < self.vent_pa
            && self.delay_target_is_vent()
        {
            self.vented = true;
            self.vent_timer_steps = 0;
        }
        ValveStep {
            end_pa: self.output_pa,
            mean_pa: clip(mean),
        }
    }

    /// Puts the vent valve in its vent position, its reopening count at 0.
    pub(crate) fn mark_vented(&mut self) {
        self.vented = true;
        self.vent_timer_steps = 0;
        self.vent_timer_s = 0.0;
    }

    /// The target `delay_steps` steps ago (the line), recording this one.
    fn delayed(&mut self, target: f64) -> f64 {
        if self.delay.is_empty() {
            return target;
        }
        let oldest = self.delay[self.head];
        self.delay[self.head] = target;
        self.head = (self.head + 1) % self.delay.len();
        oldest
    }

    /// Whether the latest target out of the line was a vent command.
    fn delay_target_is_vent(&self) -> bool {
        self.last_delayed_pa <= self.vent_pa
    }

    /// One fixed step of the vent valve with the (delayed, limited) target `u`: reopening after
    /// `vent_delay_steps` steps of sustained demand, then the fill or exhaust lag. Returns the
    /// end and the mean over the step.
    fn vent_step(&mut self, u: f64, start: f64) -> (f64, f64) {
        self.last_delayed_pa = u;
        let demand = u > self.vent_pa;
        if self.vented {
            if !demand {
                self.vent_timer_steps = 0;
            } else if self.vent_timer_steps >= self.vent_delay_steps {
                self.vented = false;
            }
        }
        let (goal, retain, mean) = if self.vented || !demand {
            (0.0, self.retain_exhaust, self.mean_exhaust)
        } else if u > start {
            (u, self.retain_lag, self.mean_lag)
        } else {
            (u, self.retain_exhaust, self.mean_exhaust)
        };
        if self.vented && demand {
            self.vent_timer_steps += 1;
        }
        (goal + (start - goal) * retain, goal + (start - goal) * mean)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(kind: ValveKind, tau: f64, dead: f64) -> ValveParameters {
        ValveParameters {
            kind,
            gain: 1.0,
            time_constant_s: tau,
            dead_time_s: dead,
            max_pressure_pa: 689_476.0,
            exhaust_time_constant_s: tau,
            vent_pressure_pa: 2000.0,
            line_delay_s: 0.0,
        }
    }

    /// Eq. 3.9 step response: nothing until t0, then 1 - exp(-(t - t0)/tau), settling to the
    /// command; the dead time exact to one integrator step.
    #[test]
    fn fopdt_step_response_is_exact() {
        let dt = 1e-4;
        let (tau, dead) = (0.02, 0.03);
        let mut valve = Valve::new(&params(ValveKind::Fopdt, tau, dead), dt);
        assert_eq!(valve.delay_steps(), 300);
        let command = 3.0e5;
        let mut first_rise_step = None;
        for n in 1..=20_000 {
            let p = valve.step(command);
            if p > 0.0 && first_rise_step.is_none() {
                first_rise_step = Some(n);
            }
            let t = n as f64 * dt;
            let expected = if t > dead {
                command * (1.0 - (-(t - dead) / tau).exp())
            } else {
                0.0
            };
            assert!(
                (p - expected).abs() < 1e-6 * command,
                "t = {t}: {p} vs {expected}"
            );
        }
        // Output first moves on step 301, i.e. after exactly 300 steps = 30 ms of dead time.
        assert_eq!(first_rise_step, Some(301));
        assert!((valve.output_pa() - command).abs() < 1e-9 * command);
    }

    /// The mean over a step of the first-order response is the integral of the analytic one.
    #[test]
    fn fopdt_mean_is_the_integral_over_the_step() {
        let (dt, tau, command) = (1e-3, 0.02, 1.0e5);
        let mut valve = Valve::new(&params(ValveKind::Fopdt, tau, 0.0), dt);
        for n in 0..50 {
            let step = valve.step_with_mean(command);
            let (t0, t1) = (n as f64 * dt, (n + 1) as f64 * dt);
            let integral = command * (dt + tau * ((-t1 / tau).exp() - (-t0 / tau).exp()));
            assert!((step.mean_pa * dt - integral).abs() < 1e-9 * command);
        }
    }

    #[test]
    fn second_order_settles_without_overshoot() {
        let mut valve = Valve::new(&params(ValveKind::SecondOrder, 0.02, 0.03), 1e-4);
        let mut previous = 0.0;
        for _ in 0..20_000 {
            let p = valve.step(2.0e5);
            assert!(p >= previous - 1e-9 && p <= 2.0e5 + 1e-6);
            previous = p;
        }
        assert!((previous - 2.0e5).abs() < 1.0);
    }

    #[test]
    fn output_is_clipped_to_the_supply() {
        let mut valve = Valve::new(&params(ValveKind::Ideal, 0.0, 0.0), 1e-4);
        assert_eq!(valve.step(1.0e7), 689_476.0);
        assert_eq!(valve.step(-5.0), 0.0);
    }
}
