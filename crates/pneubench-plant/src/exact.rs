//! The exact plant step over one control period (the path every sampled run takes).
//!
//! Between two ticks the valve commands are held (zero-order hold), so everything the
//! realistic rig uses is linear with constant coefficients, piece by piece:
//!
//! - valves (section 3.2), each chamber from its state at the piece's start, with the target
//!   `u = clamp(K r, 0, ceiling)` (`ceiling` the valve's limit or a lost supply):
//!   - ideal: `p = u`;
//!   - fopdt (eq. 3.9): `p(t) = u + (p0 - u) exp(-t / tau)`; the dead time `t0 = (n + f) T` is a
//!     line of past targets in ticks: the tick's input is the target of `n + 1` ticks ago up to
//!     `f T`, and that of `n` ticks ago after it (one breakpoint inside the tick when `f > 0`);
//!   - second order (eqs. 3.10 to 3.12): `q(t) = u + (q0 - u) exp(-t/tau)`, `p' = (q - p)/t0`,
//!     `p(t) = u + C exp(-t/tau) + (p0 - u - C) exp(-t/t0)`, `C = (q0 - u) tau / (tau - t0)`
//!     (where `tau` and `t0` agree within 1e-6 relative, `t0` is taken 1e-6 apart to keep the
//!     two rates distinct; the pressure then differs by under 1e-6 relative);
//!   - vent dead time ([`crate::valve`]): one exponential per chamber toward its target (0
//!     while vented or told to vent) with the fill or exhaust lag; the line delay a line of
//!     past targets as for eq. 3.9, and each reopening from vent a breakpoint where the
//!     sustained demand reaches the dead time (the plant's `vent` module);
//!   - a stuck valve holds its pressure.
//!
//!   The piston force `P(t) = A1 p1(t) - A2 p2(t)` is a sum of at most three exponentials
//!   (rates 0, 1/tau, 1/t0), N.
//! - stuck (section 3.1, eq. 3.4 with static friction): `x, v` constant while the driving force
//!   `D(t) = P(t) - F_spring + F_ext + F_stop(x, 0)` stays within `[-mu_s(-, x) - F_lock,
//!   mu_s(+, x) + F_lock]`; breakaway is the first zero of a sum of exponentials, located in
//!   closed form (fopdt: `t = tau ln((D(0) - D_inf) / (mu_s - D_inf))`) or, for three terms,
//!   between the closed-form critical points by a safeguarded Newton iteration
//!   ([`crate::expsum`]);
//! - sliding in direction `s` outside the end stops and the back-cap zone (eq. 3.5),
//!   `m v' = P(t) + F_o - c v`, `F_o = -F_spring + F_ext - s (mu_c(s) + F_lock)`,
//!   `c = mu_v(s) + c_damper`, has the closed form
//!   `v(t) = sum_j F_j / (c - m l_j) exp(-l_j t) + (v0 - sum_j F_j / (c - m l_j)) exp(-c t / m)`
//!   for `P + F_o = sum_j F_j exp(-l_j t)`, and `x(t)` its integral. The stop (`v = 0`) is the
//!   first zero of `s v(t)`, found without sampling ([`crate::expsum`]); reaching the stroke's
//!   ends or the edge of the back-cap zone is the zero of the monotone `x(t) - edge`
//!   (safeguarded Newton). After a stop the piston sticks or moves off the other way (true
//!   sticking: no creep);
//! - the lock (chapter 6) switches its holding force on or off exactly `engage_delay_s` or
//!   `release_delay_s` after the command (a breakpoint inside the tick).
//!
//! Which path each segment takes:
//!
//! | segment | path |
//! | --- | --- |
//! | stuck (any valve, in or out of contact, lock or not) | closed form |
//! | sliding, free stroke, viscous friction > 0, `c/m` apart from `1/tau`, `1/t0` by 1e-6 relative | closed form |
//! | sliding inside the end-stop cushions (spring-damper, only pushing) | adaptive |
//! | sliding inside the back-cap zone (`back_cap_extra_friction_n` > 0: friction linear in `x`) | adaptive |
//! | sliding with a friction grade along the stroke (`position_slope_n_per_m` != 0) | adaptive |
//! | sliding with no viscous friction, or `c/m` equal to a valve rate | adaptive |
//!
//! The adaptive path ([`crate::adaptive`]) is Dormand-Prince 5(4) with error control and the
//! same events (stop, stroke ends, zone edge, the cushion's kink where its damper would pull);
//! [`Plant::adaptive_segments`] counts the segments it took.
//!
//! Units SI: m, m/s, N, Pa, s. Assumptions as the module [`crate`] states (pressures are what
//! the valves deliver; constant temperature), and the valve target is limited to
//! `[0, ceiling]` before its lag (the fixed-step integrator clips the output instead; the two
//! agree while `K r` stays within the limit, as with the thesis's unit gain).

use crate::PlantParameters;
use crate::adaptive;
use crate::expsum::ExpSum;
use crate::valve::ValveKind;
use crate::{Plant, PlantState};
use pneubench_core::control::sign;

/// How the plant is advanced between control ticks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PlantIntegrator {
    /// The exact per-tick step: closed form where linear with distinct rates, adaptive
    /// segments at `tolerance` elsewhere (the default).
    Exact {
        /// Relative tolerance of the adaptive segments.
        tolerance: f64,
    },
    /// Every sliding segment adaptive at `tolerance` (a reference for the closed form).
    Adaptive {
        /// Relative tolerance.
        tolerance: f64,
    },
    /// The fixed-step integrator with `substeps` steps per period (the former default; a
    /// reference, first order in its event times).
    FixedStep {
        /// Steps per control period.
        substeps: u32,
    },
}

impl PlantIntegrator {
    /// The default: exact, adaptive segments at [`adaptive::DEFAULT_TOLERANCE`].
    pub const DEFAULT: Self = Self::Exact {
        tolerance: adaptive::DEFAULT_TOLERANCE,
    };
}

/// The dead-time line in ticks and the segment counter of the exact step.
#[derive(Debug, Clone)]
pub(crate) struct TickState {
    period_s: f64,
    /// Past targets per valve: `history[i][(head + j) % len]` is the target of `j` ticks ago.
    history: [Vec<f64>; 2],
    head: usize,
    whole_ticks: usize,
    fraction: f64,
    pub(crate) adaptive_segments: u64,
    last_stop_s: Option<f64>,
    last_breakaway_s: Option<f64>,
    /// `(rate, exp(-rate T))` of the valve's rates.
    decays: [(f64, f64); 6],
}

impl TickState {
    fn new(parameters: &PlantParameters, period_s: f64) -> Self {
        let valve = &parameters.valve;
        let (whole_ticks, fraction) = if has_line(valve.kind) {
            let ticks = valve.loop_delay_s() / period_s;
            let whole = (ticks + 1e-9).floor();
            let fraction = ticks - whole;
            (whole as usize, if fraction < 1e-9 { 0.0 } else { fraction })
        } else {
            (0, 0.0)
        };
        let len = whole_ticks + 2;
        Self {
            period_s,
            history: [vec![0.0; len], vec![0.0; len]],
            head: 0,
            whole_ticks,
            fraction,
            adaptive_segments: 0,
            last_stop_s: None,
            last_breakaway_s: None,
            decays: {
                let decay = |r: f64| (r, (-r * period_s).exp());
                let lag = |tc: f64| {
                    if tc > 0.0 {
                        decay(1.0 / tc)
                    } else {
                        (f64::INFINITY, 0.0)
                    }
                };
                let m = parameters.total_mass_kg();
                let f = &parameters.friction;
                let c = |s: f64| f.viscous_ns_per_m(s) + parameters.damper_ns_per_m;
                [
                    lag(valve.time_constant_s),
                    lag(valve.dead_time_s),
                    lag(valve.time_constant_s * (1.0 + 2e-6)),
                    lag(valve.exhaust_time_constant_s),
                    decay(c(1.0) / m),
                    decay(c(-1.0) / m),
                ]
            },
        }
    }

    /// Records this tick's targets and returns each valve's input before and after the
    /// breakpoint `fraction * T`.
    fn push(&mut self, targets: [f64; 2]) -> [[f64; 2]; 2] {
        let len = self.history[0].len();
        self.head = if self.head == 0 {
            len - 1
        } else {
            self.head - 1
        };
        let wrap = |i: usize| if i >= len { i - len } else { i };
        let (now_at, before_at) = (
            wrap(self.head + self.whole_ticks),
            wrap(self.head + self.whole_ticks + 1),
        );
        let mut out = [[0.0; 2]; 2];
        for i in 0..2 {
            self.history[i][self.head] = targets[i];
            let now = self.history[i][now_at];
            let before = self.history[i][before_at];
            out[i] = [if self.fraction > 0.0 { before } else { now }, now];
        }
        out
    }

    /// `exp(-r h)`, from the cache when `h` is a whole period and `r` a valve rate.
    #[inline]
    pub(crate) fn decay(&self, r: f64, h: f64) -> f64 {
        if h == self.period_s {
            for &(rate, factor) in &self.decays {
                if rate == r {
                    return factor;
                }
            }
        }
        (-r * h).exp()
    }
}

/// Whether the valve model has a line of past targets (a delay always in the loop).
fn has_line(kind: ValveKind) -> bool {
    matches!(kind, ValveKind::Fopdt | ValveKind::VentDeadTime)
}

/// `f(h)` with the tick's cached decays.
#[inline]
fn end_value(tick: Option<&TickState>, f: &ExpSum, h: f64) -> f64 {
    match tick {
        Some(tick) => f
            .terms()
            .map(|(c, r)| if r == 0.0 { c } else { c * tick.decay(r, h) })
            .fold(0.0, |sum, term| sum + term),
        None => f.eval(h),
    }
}

/// Whether two rates are apart enough for the closed form (1e-6 relative).
fn distinct(a: f64, b: f64) -> bool {
    (a - b).abs() > 1e-6 * a.abs().max(b.abs())
}

/// `integral_0^t exp(-l s) ds`.
pub(crate) fn integral(l: f64, t: f64) -> f64 {
    if l == 0.0 { t } else { -(-l * t).exp_m1() / l }
}

/// One chamber's pressure law over a piece: `(p(t), q(t))` from `(p0, q0)` toward `u`.
#[inline]
pub(crate) fn chamber_law(valve: &crate::Valve, u: f64) -> (ExpSum, ExpSum) {
    let (p0, q0) = (valve.output_pa, valve.first_stage_pa);
    if valve.stuck {
        return (ExpSum::constant(p0), ExpSum::constant(q0));
    }
    let lag = |from: f64, tc: f64| {
        let mut s = ExpSum::constant(u);
        if tc > 0.0 {
            s.add(from - u, 1.0 / tc);
        }
        s
    };
    match valve.kind {
        ValveKind::Ideal => (ExpSum::constant(u), ExpSum::constant(u)),
        ValveKind::Fopdt => {
            let p = lag(p0, valve.lag_s);
            (p, p)
        }
        ValveKind::VentDeadTime => {
            // Vented or told to vent: toward 0 with the exhaust lag; else the fill or exhaust
            // lag by the sign of the error (see crate::valve).
            let demand = u > valve.vent_pa;
            let (goal, tc) = if valve.vented || !demand {
                (0.0, valve.exhaust_s)
            } else if u > p0 {
                (u, valve.lag_s)
            } else {
                (u, valve.exhaust_s)
            };
            let mut p = ExpSum::constant(goal);
            if tc > 0.0 {
                p.add(p0 - goal, 1.0 / tc);
            }
            (p, p)
        }
        ValveKind::SecondOrder => {
            let (tau, second) = (valve.lag_s, valve.second_s);
            let q = lag(q0, tau);
            if second <= 0.0 {
                return (q, q);
            }
            if tau <= 0.0 {
                return (lag(p0, second), q);
            }
            let second = if distinct(tau, second) {
                second
            } else {
                tau * (1.0 + 2e-6)
            };
            let c = (q0 - u) * tau / (tau - second);
            let mut p = ExpSum::constant(u);
            p.add(c, 1.0 / tau);
            p.add(p0 - u - c, 1.0 / second);
            (p, q)
        }
    }
}

/// The inputs held over one piece of a tick.
#[derive(Clone, Copy)]
pub(crate) struct Piece {
    pub(crate) start_s: f64,
    pub(crate) length_s: f64,
    pub(crate) targets: [f64; 2],
    pub(crate) clamp_n: f64,
}

impl Plant {
    /// Sets up the exact step for control periods of `period_s` (its dead-time line), so that
    /// no tick allocates; [`Plant::advance_exact`] does it on its first call otherwise.
    pub fn prepare_exact(&mut self, period_s: f64) {
        self.tick = Some(TickState::new(&self.parameters, period_s));
    }

    /// Segments the exact step has handed to the adaptive integrator so far.
    pub fn adaptive_segments(&self) -> u64 {
        self.tick.as_ref().map_or(0, |t| t.adaptive_segments)
    }

    /// The simulated times of the latest stop (velocity reaching 0 while sliding) and the
    /// latest breakaway the exact step located, s.
    pub fn last_events_s(&self) -> (Option<f64>, Option<f64>) {
        self.tick
            .as_ref()
            .map_or((None, None), |t| (t.last_stop_s, t.last_breakaway_s))
    }

    pub(crate) fn record(&mut self, stop: bool, at_s: f64) {
        if let Some(tick) = self.tick.as_mut() {
            if stop {
                tick.last_stop_s = Some(at_s);
            } else {
                tick.last_breakaway_s = Some(at_s);
            }
        }
    }

    /// Advances one control period of `period_s` with the valve commands (Pa) held, exactly
    /// (see the module docs); `closed_form = false` sends every sliding segment to the
    /// adaptive integrator at `tolerance` (a reference).
    pub fn advance_exact(
        &mut self,
        command_pa: [f64; 2],
        period_s: f64,
        tolerance: f64,
        closed_form: bool,
    ) {
        // The parameters by reference (a copy of them every tick is a memcpy).
        let valve_parameters = self.parameters.valve;
        let parameters = &self.parameters;
        let tick = self
            .tick
            .get_or_insert_with(|| TickState::new(parameters, period_s));
        let period_s = tick.period_s;
        let fraction = tick.fraction;
        let mut targets = [0.0; 2];
        for (i, valve) in self.valves.iter_mut().enumerate() {
            let ceiling = valve.ceiling_pa();
            valve.output_pa = valve.output_pa.min(ceiling);
            valve.first_stage_pa = valve.first_stage_pa.min(ceiling);
            targets[i] = (valve.gain * command_pa[i]).clamp(0.0, ceiling);
        }
        let inputs = if has_line(valve_parameters.kind) {
            tick.push(targets)
        } else {
            [[targets[0]; 2], [targets[1]; 2]]
        };
        let ceilings = [self.valves[0].ceiling_pa(), self.valves[1].ceiling_pa()];
        let input = |after: usize| {
            [
                inputs[0][after].min(ceilings[0]),
                inputs[1][after].min(ceilings[1]),
            ]
        };
        let lock_switch = self.lock_switch_s(period_s);
        let holding = self.parameters.lock.map_or(0.0, |l| l.holding_force_n);
        let clamp_before = if self.state.lock_engaged {
            holding
        } else {
            0.0
        };
        let clamp_after = if self.lock_command { holding } else { 0.0 };
        let valve_break = fraction * period_s;
        let mut breaks = [period_s; 3];
        let mut n = 0;
        for b in [Some(valve_break), lock_switch].into_iter().flatten() {
            if b > 0.0 && b < period_s {
                breaks[n] = b;
                n += 1;
            }
        }
        breaks[..n].sort_by(f64::total_cmp);
        breaks[n] = period_s;
        let PlantState {
            position_m: x0,
            velocity_mps: v0,
            ..
        } = self.state;
        let mut start = 0.0;
        for &end in &breaks[..=n] {
            let engaged = lock_switch.is_some_and(|s| s <= start);
            let piece = Piece {
                start_s: self.state.t_s + start,
                length_s: end - start,
                targets: input(usize::from(fraction > 0.0 && start >= valve_break)),
                clamp_n: if engaged { clamp_after } else { clamp_before },
            };
            if piece.length_s > 0.0 {
                if valve_parameters.kind == ValveKind::VentDeadTime {
                    self.vent_piece(piece, tolerance, closed_form);
                } else {
                    self.exact_piece(piece, tolerance, closed_form);
                }
            }
            start = end;
        }
        if lock_switch.is_some() {
            self.state.lock_engaged = self.lock_command;
        }
        let (x, v) = (self.state.position_m, self.state.velocity_mps);
        let (p1, p2) = (self.valves[0].output_pa, self.valves[1].output_pa);
        self.state.t_s += period_s;
        self.state.acceleration_mps2 = (v - v0) / period_s;
        self.state.chamber1_pa = p1;
        self.state.chamber2_pa = p2;
        self.state.piston_force_n = p1 * self.bore_area_m2 - p2 * self.rod_side_area_m2;
        self.state.end_stop_force_n = self.end_stop_force_n(x, v);
        if self.parameters.chambers.orifice.is_some() {
            self.finish_orifice_state();
        }
        let _ = x0;
    }

    /// When in this tick the lock's state changes (s from its start), updating the delay timer.
    fn lock_switch_s(&mut self, period_s: f64) -> Option<f64> {
        let lock = self.parameters.lock?;
        if self.lock_command == self.state.lock_engaged {
            self.lock_timer_s = 0.0;
            return None;
        }
        let delay = if self.lock_command {
            lock.engage_delay_s
        } else {
            lock.release_delay_s
        };
        let remaining = (delay - self.lock_timer_s).max(0.0);
        if remaining < period_s {
            self.lock_timer_s = 0.0;
            Some(remaining)
        } else {
            self.lock_timer_s += period_s;
            None
        }
    }

    /// Whether `(x, moving in s)` is on the free stroke: outside the cushions and the zone.
    pub(crate) fn is_free(&self, x: f64, s: f64) -> bool {
        let p = &self.parameters;
        let stroke = p.rig.stroke_m;
        let in_contact = x < 0.0 || x > stroke || (x == 0.0 && s < 0.0) || (x == stroke && s > 0.0);
        let f = &p.friction;
        let zone = f.back_cap_extra_n > 0.0 && f.back_cap_zone_m > 0.0;
        let in_zone = zone && (x < f.back_cap_zone_m || (x == f.back_cap_zone_m && s < 0.0));
        !(in_contact || in_zone || f.graded())
    }

    /// The nearest edge ahead of `x` moving in `s`: a stroke end or the zone's edge.
    pub(crate) fn edge_ahead(&self, x: f64, s: f64) -> Option<f64> {
        let p = &self.parameters;
        let f = &p.friction;
        let zone = f.back_cap_extra_n > 0.0 && f.back_cap_zone_m > 0.0;
        let edges = [
            0.0,
            if zone { f.back_cap_zone_m } else { 0.0 },
            p.rig.stroke_m,
        ];
        edges
            .into_iter()
            .filter(|&e| s * (e - x) > 0.0)
            .min_by(|a, b| (s * (a - x)).total_cmp(&(s * (b - x))))
    }

    pub(crate) fn exact_piece(&mut self, piece: Piece, tolerance: f64, closed_form: bool) {
        if self.parameters.chambers.orifice.is_some() {
            return self.orifice_piece(piece, tolerance);
        }
        if !self.held_at_rest(&piece) {
            self.general_piece(piece, tolerance, closed_form);
        }
    }

    /// [`Plant::exact_piece`] by the sums, whatever the piece.
    pub(crate) fn general_piece(&mut self, piece: Piece, tolerance: f64, closed_form: bool) {
        self.update_trapped(
            piece.targets,
            [self.valves[0].output_pa, self.valves[1].output_pa],
        );
        let laws = [
            chamber_law(&self.valves[0], piece.targets[0]),
            chamber_law(&self.valves[1], piece.targets[1]),
        ];
        // A trapped chamber's force depends on the position: it is added where the position
        // is known (at rest: constant; sliding: adaptive), not in the sum over time.
        let open = |i: usize| if self.trapped[i].is_some() { 0.0 } else { 1.0 };
        let piston = ExpSum::new()
            .plus_scaled(open(0) * self.bore_area_m2, &laws[0].0)
            .plus_scaled(-open(1) * self.rod_side_area_m2, &laws[1].0);
        let h = piece.length_s;
        let mut t = 0.0;
        let mut dir = sign(self.state.velocity_mps);
        let mut segments = 0;
        while t < h {
            segments += 1;
            if segments > 10_000 {
                // Zeno guard: never reached by the models here; hold the rest of the piece.
                self.state.velocity_mps = 0.0;
                self.state.stuck = true;
                break;
            }
            if self.state.stuck {
                match self.breakaway(&piston, t, h, piece.clamp_n) {
                    Some((tau, s)) if t + tau < h => {
                        t += tau;
                        self.record(false, piece.start_s + t);
                        dir = s;
                        self.state.stuck = false;
                        self.state.velocity_mps = 0.0;
                    }
                    _ => {
                        self.state.velocity_mps = 0.0;
                        t = h;
                    }
                }
                continue;
            }
            if self.state.velocity_mps != 0.0 {
                dir = sign(self.state.velocity_mps);
            } else if dir == 0.0 {
                // Moving with no velocity and no breakaway direction (set from outside): rest.
                self.state.stuck = true;
                continue;
            }
            let x = self.state.position_m;
            let c =
                self.parameters.friction.viscous_ns_per_m(dir) + self.parameters.damper_ns_per_m;
            let beta = c / self.parameters.total_mass_kg();
            let linear = closed_form
                && !self.any_trapped()
                && self.is_free(x, dir)
                && beta > 0.0
                && piston.terms().all(|(_, l)| distinct(l, beta));
            let used = if linear {
                self.slide_closed_form(&piston, t, h, dir, piece.clamp_n)
            } else {
                if let Some(tick) = self.tick.as_mut() {
                    tick.adaptive_segments += 1;
                }
                self.slide_adaptive(&piston, t, h, dir, piece.clamp_n, tolerance)
            };
            t += used;
            if self.state.stuck {
                self.record(true, piece.start_s + t);
            }
        }
        let tick = self.tick.as_ref();
        let x_end = self.state.position_m;
        let held = [self.trapped_pa(0, x_end), self.trapped_pa(1, x_end)];
        for ((valve, law), held) in self.valves.iter_mut().zip(&laws).zip(held) {
            if let Some(pa) = held {
                valve.output_pa = pa;
                valve.first_stage_pa = pa;
            } else if !valve.stuck {
                let ceiling = valve.ceiling_pa();
                valve.output_pa = end_value(tick, &law.0, h).clamp(0.0, ceiling);
                // Only the second-order valve has a first stage of its own (chamber_law
                // gives every other model `(p, p)`); where its two laws coincide the value
                // is the same either way. (Comparing the two sums was a tenth of the step.)
                valve.first_stage_pa = if valve.kind != ValveKind::SecondOrder {
                    valve.output_pa
                } else {
                    end_value(tick, &law.1, h).clamp(0.0, ceiling)
                };
            }
        }
    }

    /// The commonest piece, without building the sums: the piston stuck, ideal or fopdt valves
    /// (neither stuck nor trapped), and the static band holding over the whole piece by the
    /// bound of [`ExpSum::bounds`]. Each chamber's law is `u + (p0 - u) exp(-t/tau)`, so the
    /// piston's sum has one constant and one decaying coefficient; they are accumulated here
    /// as [`ExpSum::add`] accumulates them (a zero term skipped, the same order), so the bound
    /// and the end pressures are the general path's to the bit. Returns `false`, having
    /// changed nothing, where the general path must run (a breakaway may come).
    fn held_at_rest(&mut self, piece: &Piece) -> bool {
        if !self.state.stuck
            || self.parameters.chambers.idle == crate::IdleChamber::Trapped
            || self.any_trapped()
        {
            return false;
        }
        // The terms of one chamber's law: the constant u, the coefficient of exp(-t/tau).
        let mut terms = [(0.0, None); 2];
        for (i, valve) in self.valves.iter().enumerate() {
            let u = piece.targets[i];
            terms[i] = match valve.kind {
                _ if valve.stuck => return false,
                ValveKind::Ideal => (u, None),
                ValveKind::Fopdt if valve.lag_s > 0.0 => {
                    (u, Some((valve.output_pa - u, 1.0 / valve.lag_s)))
                }
                ValveKind::Fopdt => (u, None),
                _ => return false,
            };
        }
        // ExpSum::add: a zero coefficient is skipped, a rate already present sums into it.
        let add = |slot: &mut Option<f64>, c: f64| {
            if c != 0.0 {
                *slot = Some(slot.map_or(c, |s| s + c));
            }
        };
        let (mut constant, mut decaying) = (None, None);
        let mut rate = None;
        for (k, (u, lag)) in [self.bore_area_m2, -self.rod_side_area_m2]
            .into_iter()
            .zip(terms)
        {
            if u != 0.0 {
                add(&mut constant, k * u);
            }
            if let Some((c, r)) = lag.filter(|(c, _)| *c != 0.0) {
                if rate.is_some_and(|known| known != r) {
                    return false; // two lags: the general path's three-term sum
                }
                rate = Some(r);
                add(&mut decaying, k * c);
            }
        }
        let (rest, s_forward, s_backward) = self.at_rest_n(piece.clamp_n);
        add(&mut constant, rest);
        // ExpSum::bounds over the drive's terms (one of each kind at most).
        let level = 0.0 + constant.unwrap_or(0.0);
        let spread = 0.0 + decaying.map_or(0.0, f64::abs);
        if !(level + spread <= s_forward && level - spread >= -s_backward) {
            return false;
        }
        self.state.velocity_mps = 0.0;
        let h = piece.length_s;
        for (i, (u, lag)) in terms.into_iter().enumerate() {
            // end_value's fold over the law's terms: the constant, then the decaying one.
            let mut end = 0.0;
            if u != 0.0 {
                end += u;
            }
            if let Some((c, r)) = lag.filter(|(c, _)| *c != 0.0) {
                let decay = match self.tick.as_ref() {
                    Some(tick) => tick.decay(r, h),
                    None => (-r * h).exp(),
                };
                end += c * decay;
            }
            let valve = &mut self.valves[i];
            valve.output_pa = end.clamp(0.0, valve.ceiling_pa());
            valve.first_stage_pa = valve.output_pa;
        }
        true
    }

    /// At rest here: the force on the piston besides the chambers' (spring, outside force,
    /// end stop, trapped chambers), and the static band forward and backward with the lock's
    /// `clamp_n`, N.
    fn at_rest_n(&self, clamp_n: f64) -> (f64, f64, f64) {
        let p = &self.parameters;
        let x = self.state.position_m;
        let rest = -p.spring_force_n
            + self.external_force_n
            + self.end_stop_force_n(x, 0.0)
            + self.trapped_force_n(x);
        (
            rest,
            p.friction.static_n(1.0, x) + clamp_n,
            p.friction.static_n(-1.0, x) + clamp_n,
        )
    }

    /// The first breakaway in `(t, h]` of the piston at rest: the time from `t` and the
    /// direction, or `None` if it holds.
    fn breakaway(&self, piston: &ExpSum, t: f64, h: f64, clamp_n: f64) -> Option<(f64, f64)> {
        let p = &self.parameters;
        let x = self.state.position_m;
        let (rest, s_forward, s_backward) = self.at_rest_n(clamp_n);
        let drive = piston.shifted(t).plus_scaled(1.0, &ExpSum::constant(rest));
        // Most ticks: the force cannot leave the static band at all (a cheap bound).
        let (low, high) = drive.bounds();
        if high <= s_forward && low >= -s_backward {
            return None;
        }
        let forward =
            ExpSum::constant(p.friction.static_n(1.0, x) + clamp_n).plus_scaled(-1.0, &drive);
        let backward =
            ExpSum::constant(p.friction.static_n(-1.0, x) + clamp_n).plus_scaled(1.0, &drive);
        let rem = h - t;
        match (
            forward.first_negative(0.0, rem),
            backward.first_negative(0.0, rem),
        ) {
            (None, None) => None,
            (Some(f), None) => Some((f, 1.0)),
            (None, Some(b)) => Some((b, -1.0)),
            (Some(f), Some(b)) => Some(if f <= b { (f, 1.0) } else { (b, -1.0) }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pneubench_core::rng::PortableRng;

    /// A stuck piston's piece without the sums gives what the sums give, bit for bit, on
    /// random pressures and targets around the static band (zero pressures, zero targets,
    /// settled chambers, ideal valves, no lag, a clamp, a spring, an external force, a start
    /// in the end stop's cushion, pieces shorter than a tick, with and without the tick's
    /// cached decays), and it leaves the other pieces to the sums often.
    #[test]
    fn the_held_piece_is_the_general_path_bit_for_bit() {
        let mut rng = PortableRng::seed_from_u64(11);
        let mut uniform = || rng.next_f64();
        let (mut held, mut general_only) = (0, 0);
        for case in 0..6000 {
            let mut parameters = PlantParameters::thesis();
            parameters.valve.kind = if case % 5 == 0 {
                ValveKind::Ideal
            } else {
                ValveKind::Fopdt
            };
            if case % 7 == 0 {
                parameters.valve.time_constant_s = 0.0;
            }
            if case % 2 == 0 {
                parameters.spring_force_n = 0.4 * uniform();
            }
            // Some starts pressed into the back cap's cushion (the end stop's force at rest).
            let x0 = if case % 10 == 3 {
                -1e-4 * uniform()
            } else {
                0.01 + 0.03 * uniform()
            };
            let mut plant = Plant::new(parameters, 0.001, x0);
            if case % 3 == 1 {
                plant.set_external_force_n(2.0 * uniform() - 1.0);
            }
            if case % 3 != 0 {
                plant.prepare_exact(0.001);
            }
            let (a1, a2) = (plant.bore_area_m2, plant.rod_side_area_m2);
            // Pressures whose force is within a few newtons of zero, some of them exactly 0.
            let pressure = |f: &mut dyn FnMut() -> f64| {
                let p1 = if f() < 0.2 { 0.0 } else { 3e5 * f() };
                let p2 = ((a1 * p1 - 3.0 * (2.0 * f() - 1.0)) / a2).max(0.0);
                if f() < 0.2 { [p1, 0.0] } else { [p1, p2] }
            };
            let start = pressure(&mut uniform);
            let mut targets = pressure(&mut uniform);
            if case % 4 == 1 {
                targets = start;
            }
            for (valve, p) in plant.valves.iter_mut().zip(start) {
                valve.output_pa = p;
                valve.first_stage_pa = p;
            }
            plant.state.stuck = true;
            plant.state.velocity_mps = 0.0;
            let piece = Piece {
                start_s: 0.0,
                length_s: if case % 6 == 0 {
                    0.001 * uniform()
                } else {
                    0.001
                },
                targets,
                clamp_n: if case % 9 == 0 { 0.5 } else { 0.0 },
            };
            let mut general = plant.clone();
            if plant.held_at_rest(&piece) {
                held += 1;
                general.general_piece(piece, 1e-10, true);
                for (a, b) in plant.valves.iter().zip(&general.valves) {
                    assert_eq!(a.output_pa.to_bits(), b.output_pa.to_bits(), "case {case}");
                    assert_eq!(a.first_stage_pa.to_bits(), b.first_stage_pa.to_bits());
                }
                assert!(general.state.stuck, "case {case}");
                assert_eq!(general.state.velocity_mps.to_bits(), 0);
                assert_eq!(plant.state, general.state, "case {case}");
            } else {
                general_only += 1;
            }
        }
        assert!(held > 1000 && general_only > 1000, "{held} {general_only}");
    }
}
