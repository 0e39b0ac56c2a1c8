//! Continuous mode's closed loop, integrated by an adaptive linearly implicit Rosenbrock
//! method with the analytic Jacobian and event location at every kink of the right-hand side.
//!
//! The state is `y = (x, v)` (m, m/s). With the ideal valve each chamber's pressure is the
//! pressure the law's force is regulated to, so the closed loop is the ODE
//!
//! ```text
//! x' = v
//! m v' = F_p(u(t, x, v)) - F_spring + F_end(x, v) - d F_c(d, x) - (c_v(d) + c_damper) v
//! ```
//!
//! while sliding in direction `d = ±1` (thesis eq. 3.6 with Coulomb and viscous friction),
//! and `x' = v' = 0` while stuck, that is while `|driving| <= F_s(push, x)` at `v = 0`. `u` is
//! the sliding-mode law on the true state (section 4.6) and `F_p(u)` the force of the chamber
//! pressures that the signal chain regulates `u` to (`u` in its linear zone, clipped at the
//! supply pressure).
//!
//! Inside the boundary layer the loop is stiff (`s' = -(k/d)|s|^a s`, rates up to 7500 1/s),
//! so the step is ROS2 (Verwer, Spee, Blom, Hundsdorfer 1999, `gamma = 1 + 1/sqrt 2`): order 2
//! for any Jacobian approximation (a W-method, so the explicit time dependence through the
//! reference needs no `f_t` term), L-stable, two right-hand sides and one 2x2 solve per step.
//! Its embedded first-order solution `y + h k1` gives the local-error estimate; the step size
//! follows `h * 0.9 err^(-1/2)` within `[0.2, 5] h`.
//!
//! The right-hand side is smooth except where one of these event functions crosses zero:
//! the velocity (`d v`: a stop, where the piston sticks or moves off), the boundary-layer
//! edges (`s = ±d`), the saturation edges (`u` at the force of full supply pressure on either
//! side), the end stops (`x = 0`, `x = stroke`) and the back-cap friction zone's edge. A step
//! that crosses one is shortened by Illinois iteration on its length until the crossing is
//! bracketed to 1e-12 s, and ends just past it, so no accepted step straddles a kink. Steps also
//! end at every control period's sample point (one trace row each). While stuck, breakaway
//! (`|driving(t)| = F_s`) is checked at each sample point and located between two by the same
//! iteration on time (a breakaway and re-stick both within one period would be missed).

use pneubench_core::control::{Scheme, SlidingModeLaw, sat, sign};
use pneubench_core::signal_chain::SignalChain;
use pneubench_core::{MeasuredState, Trajectory};
use pneubench_plant::{Plant, PlantParameters, PlantState};

/// `gamma` of ROS2.
const GAMMA: f64 = 1.0 + core::f64::consts::FRAC_1_SQRT_2;
/// Absolute floors of the error weights: position (m), velocity (m/s).
const FLOOR: [f64; 2] = [0.01, 0.1];
/// Width to which an event's time is bracketed, s.
const EVENT_WIDTH_S: f64 = 1e-12;
/// Number of event functions.
const EVENTS: usize = 8;

/// The right-hand side at one point, with what the Jacobian needs.
#[derive(Debug, Clone, Copy)]
struct Point {
    f: [f64; 2],
    /// `da/dx`, `da/dv`.
    jac: [f64; 2],
    events: [f64; EVENTS],
}

/// The closed loop of continuous mode with the ideal valve.
pub struct ClosedLoop<'a> {
    law: SlidingModeLaw,
    chain: SignalChain,
    trajectory: &'a Trajectory<'a>,
    params: PlantParameters,
    plant: &'a Plant,
    bore_area_m2: f64,
    rod_area_m2: f64,
    tolerance: f64,
    /// Accepted steps, rejected steps, event iterations (for tests and benchmarks).
    pub counts: [u64; 3],
    /// The right-hand side at the last accepted step's end (time, state, direction), reused
    /// as the next step's first stage.
    last: Option<(f64, [f64; 2], f64, Point)>,
}

/// Position, velocity, sliding direction (0 stuck) and time of the integration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopState {
    /// Time, s.
    pub t_s: f64,
    /// Position, m.
    pub x_m: f64,
    /// Velocity, m/s.
    pub v_mps: f64,
    /// Sliding direction (±1), or 0 while stuck.
    pub direction: f64,
    /// Current step size, s.
    pub h_s: f64,
}

impl LoopState {
    /// At rest (stuck) at `x_m` at t = 0, with a first step of `h_s`.
    pub fn at_rest(x_m: f64, h_s: f64) -> Self {
        Self {
            t_s: 0.0,
            x_m,
            v_mps: 0.0,
            direction: 0.0,
            h_s,
        }
    }
}

impl<'a> ClosedLoop<'a> {
    /// The plant's state at a loop state reached `period_s` after `before`: pressures of the
    /// law's force there, piston and end-stop forces, mean acceleration over the period.
    pub fn plant_state(&self, state: &LoopState, before: &PlantState, period_s: f64) -> PlantState {
        let (u, ..) = self.law(state.t_s, state.x_m, state.v_mps);
        let (p, _) = self.pressures(u);
        PlantState {
            t_s: state.t_s,
            position_m: state.x_m,
            velocity_mps: state.v_mps,
            acceleration_mps2: (state.v_mps - before.velocity_mps) / period_s,
            stuck: state.direction == 0.0,
            chamber1_pa: p[0],
            chamber2_pa: p[1],
            piston_force_n: p[0] * self.bore_area_m2 - p[1] * self.rod_area_m2,
            end_stop_force_n: self.plant.end_stop_force_at_n(state.x_m, state.v_mps),
            lock_engaged: false,
        }
    }

    /// The loop of a law on a plant (its parameters, end stops and friction), for a trajectory.
    pub fn new(
        law: SlidingModeLaw,
        trajectory: &'a Trajectory<'a>,
        plant: &'a Plant,
        tolerance: f64,
    ) -> Self {
        let params = *plant.parameters();
        Self {
            law,
            chain: SignalChain::new(&params.rig),
            trajectory,
            bore_area_m2: params.rig.bore_area_m2(),
            rod_area_m2: params.rig.rod_side_area_m2(),
            params,
            plant,
            tolerance,
            counts: [0; 3],
            last: None,
        }
    }

    /// The chamber pressures (Pa) of the ideal valves for the law's force `u`, and whether
    /// they are in the linear zone (neither the chain nor the valve clips).
    pub fn pressures(&self, u: f64) -> ([f64; 2], bool) {
        let wanted = self.chain.force_to_pressures(u);
        let reg = |p: f64| {
            self.chain
                .voltage_to_pressure_pa(self.chain.pressure_to_voltage_v(p))
        };
        let valve = &self.params.valve;
        let clip = |p: f64| (valve.gain * p).clamp(0.0, valve.max_pressure_pa);
        let (t1, t2) = (
            valve.gain * reg(wanted.chamber1_pa),
            valve.gain * reg(wanted.chamber2_pa),
        );
        let linear =
            !wanted.saturated && t1 <= valve.max_pressure_pa && t2 <= valve.max_pressure_pa;
        (
            [clip(reg(wanted.chamber1_pa)), clip(reg(wanted.chamber2_pa))],
            linear,
        )
    }

    /// The force `u` at which the pressures clip, forward and backward, N.
    fn saturation_forces(&self) -> (f64, f64) {
        let v = &self.params.valve;
        let p = self
            .chain
            .max_pressure_pa()
            .min(v.max_pressure_pa / v.gain.max(1e-300));
        (p * self.bore_area_m2, -p * self.rod_area_m2)
    }

    /// The law's force and its partial derivatives `(u, du/dx, du/dv, s)` on the true state.
    fn law(&self, t: f64, x: f64, v: f64) -> (f64, f64, f64, f64) {
        let reference = self.trajectory.sample(t);
        let out = self.law.update(
            &reference,
            &MeasuredState {
                position_m: x,
                velocity_mps: v,
            },
        );
        let g = self.law.gains;
        let m = self.law.model.mass_kg;
        let s = out.sliding_variable;
        let inside = s.abs() < g.boundary;
        // d(switching)/ds through the smooth parts: sat's linear zone and scheme 2's |s|^a.
        let dsw = match self.law.scheme {
            // The predictor scheme is scheme 1's law on the state (no prediction here).
            Scheme::Smc1 | Scheme::Psmc => {
                if inside {
                    g.k / g.boundary
                } else {
                    0.0
                }
            }
            Scheme::Smc2 => {
                // |s|^a from the law's own switching force m k |s|^a sat(s/d) (no second pow).
                let edge = sat(s / g.boundary);
                let abs_pow = if edge != 0.0 && g.k != 0.0 {
                    out.switching_force_n / (m * g.k * edge)
                } else {
                    0.0
                };
                if inside {
                    m * g.k * (g.exponent + 1.0) * abs_pow / g.boundary
                } else {
                    m * g.k * g.exponent * abs_pow / s.abs()
                }
            }
            Scheme::Smc3 => m * g.k + if inside { m * g.zeta / g.boundary } else { 0.0 },
            // The stateful linear baselines run in sampled mode only (the config refuses them
            // in continuous mode); the law gives them no force here.
            Scheme::Pid | Scheme::Pva | Scheme::Dsmc => 0.0,
        };
        // s = lambda (x_d - x) + (x_d' - x'); u_eq = m (.. - lambda x') + mu_v x' + ..
        let du_dx = -g.lambda * dsw;
        let du_dv = -m * g.lambda + self.law.model.viscous_friction_ns_per_m - dsw;
        (out.force_n, du_dx, du_dv, s)
    }

    /// The driving force at rest (`v = 0`): pressures, spring, end stops, N.
    fn driving_at_rest(&self, t: f64, x: f64) -> f64 {
        let (u, ..) = self.law(t, x, 0.0);
        let (p, _) = self.pressures(u);
        p[0] * self.bore_area_m2 - p[1] * self.rod_area_m2 - self.params.spring_force_n
            + self.plant.end_stop_force_at_n(x, 0.0)
    }

    /// Breakaway margin at rest: `|driving| - F_s(push)`; positive means it moves off.
    fn breakaway_margin(&self, t: f64, x: f64) -> (f64, f64) {
        let driving = self.driving_at_rest(t, x);
        let push = sign(driving);
        (driving.abs() - self.params.friction.static_n(push, x), push)
    }

    /// The right-hand side while sliding in `direction`.
    fn point(&self, t: f64, y: [f64; 2], direction: f64) -> Point {
        let [x, v] = y;
        let p = &self.params;
        let (u, du_dx, du_dv, s) = self.law(t, x, v);
        let (pa, linear) = self.pressures(u);
        let dfp = if linear { p.valve.gain } else { 0.0 };
        let end = self.plant.end_stop_force_at_n(x, v);
        let stroke = p.rig.stroke_m;
        let (k_end, c_end) = if (x < 0.0 || x > stroke) && end != 0.0 {
            (p.end_stop_stiffness_n_per_m, p.end_stop_damping_ns_per_m)
        } else {
            (0.0, 0.0)
        };
        let fr = &p.friction;
        let c = fr.viscous_ns_per_m(direction) + p.damper_ns_per_m;
        let zone = fr.back_cap_zone_m;
        let dcoul_dx = if fr.back_cap_extra_n != 0.0 && zone > 0.0 && x > 0.0 && x < zone {
            -fr.back_cap_extra_n / zone
        } else {
            0.0
        };
        let mass = p.total_mass_kg();
        let force = pa[0] * self.bore_area_m2 - pa[1] * self.rod_area_m2 - p.spring_force_n + end
            - direction * fr.coulomb_n(direction, x)
            - c * v;
        let (sat_fwd, sat_back) = self.saturation_forces();
        let b = self.law.gains.boundary;
        Point {
            f: [v, force / mass],
            jac: [
                (dfp * du_dx - k_end - direction * dcoul_dx) / mass,
                (dfp * du_dv - c_end - c) / mass,
            ],
            events: [
                direction * v,
                s / b - 1.0,
                s / b + 1.0,
                u - sat_fwd,
                u - sat_back,
                x,
                x - stroke,
                if zone > 0.0 { x - zone } else { 1.0 },
            ],
        }
    }

    /// One ROS2 step of length `h` from `(t, y)` whose right-hand side is `p0`: the new state
    /// and the scaled error norm.
    fn step(&self, t: f64, y: [f64; 2], p0: &Point, h: f64, direction: f64) -> ([f64; 2], f64) {
        // W = I - gamma h J with J = [[0, 1], [a_x, a_v]].
        let gh = GAMMA * h;
        let (w11, w12, w21, w22) = (1.0, -gh, -gh * p0.jac[0], 1.0 - gh * p0.jac[1]);
        let det = w11 * w22 - w12 * w21;
        let solve = |r: [f64; 2]| {
            [
                (w22 * r[0] - w12 * r[1]) / det,
                (w11 * r[1] - w21 * r[0]) / det,
            ]
        };
        let k1 = solve(p0.f);
        let y1 = [y[0] + h * k1[0], y[1] + h * k1[1]];
        let f1 = self.point(t + h, y1, direction).f;
        let k2 = solve([f1[0] - 2.0 * k1[0], f1[1] - 2.0 * k1[1]]);
        let out = [
            y[0] + h * (1.5 * k1[0] + 0.5 * k2[0]),
            y[1] + h * (1.5 * k1[1] + 0.5 * k2[1]),
        ];
        let mut err = 0.0f64;
        for i in 0..2 {
            let e = 0.5 * h * (k1[i] + k2[i]);
            let w = self.tolerance * (out[i].abs().max(y[i].abs()) + FLOOR[i]);
            err = err.max((e / w).abs());
        }
        (out, err)
    }

    /// Advances the loop to `t_end` (a sample point), in at most a million steps (a bound
    /// against a runaway, far above need: the nominal run takes about 270 steps per 1 ms
    /// period at the tightest accepted tolerance, 1e-10, and 3.5 at the default 1e-6).
    pub fn advance_to(&mut self, state: &mut LoopState, t_end: f64) {
        let mut guard = 0u32;
        while state.t_s < t_end && guard < 1_000_000 {
            guard += 1;
            if state.direction == 0.0 {
                self.stuck_until(state, t_end);
            } else {
                self.slide_until(state, t_end);
            }
        }
        state.t_s = t_end;
    }

    /// Stuck: locate a breakaway before `t_end`, or stay at rest until then.
    fn stuck_until(&mut self, state: &mut LoopState, t_end: f64) {
        let x = state.x_m;
        let (m0, push0) = self.breakaway_margin(state.t_s, x);
        if m0 > 0.0 {
            state.direction = push0;
            state.v_mps = 0.0;
            return;
        }
        let (m1, _) = self.breakaway_margin(t_end, x);
        if m1 <= 0.0 {
            state.t_s = t_end;
            return;
        }
        let (mut lo, mut hi, mut glo, mut ghi) = (state.t_s, t_end, m0, m1);
        let mut side = 0i8;
        while hi - lo > EVENT_WIDTH_S {
            self.counts[2] += 1;
            let t = (lo * ghi - hi * glo) / (ghi - glo);
            let t = if t > lo && t < hi { t } else { 0.5 * (lo + hi) };
            let (g, _) = self.breakaway_margin(t, x);
            if g > 0.0 {
                (hi, ghi) = (t, g);
                if side == 1 {
                    glo *= 0.5;
                }
                side = 1;
            } else {
                (lo, glo) = (t, g);
                if side == -1 {
                    ghi *= 0.5;
                }
                side = -1;
            }
        }
        let (_, push) = self.breakaway_margin(hi, x);
        state.t_s = hi;
        state.direction = push;
        state.v_mps = 0.0;
    }

    /// Sliding: one accepted step (shortened to end at `t_end` or just past an event).
    fn slide_until(&mut self, state: &mut LoopState, t_end: f64) {
        let d = state.direction;
        let t = state.t_s;
        let y = [state.x_m, state.v_mps];
        let p0 = match self.last {
            Some((tl, yl, dl, p)) if tl == t && yl == y && dl == d => p,
            _ => self.point(t, y, d),
        };
        let proposal = state.h_s;
        let mut h = proposal.min(t_end - t).max(1e-14);
        loop {
            let (y1, err) = self.step(t, y, &p0, h, d);
            if (err.is_nan() || err > 1.0) && h > 1e-13 {
                self.counts[1] += 1;
                let shrink = if err.is_finite() {
                    (0.9 / err.sqrt()).clamp(0.2, 0.9)
                } else {
                    0.2
                };
                h *= shrink;
                continue;
            }
            let p1 = self.point(t + h, y1, d);
            self.last = Some((t + h, y1, d, p1));
            if let Some(i) = first_crossing(&p0.events, &p1.events) {
                let (h_event, y_event) = self.locate(t, y, &p0, h, d, i);
                self.accept(state, t + h_event, y_event, d, h);
                if i == 0 {
                    self.stop(state);
                }
                return;
            }
            self.counts[0] += 1;
            let grow = if err > 0.0 {
                (0.9 / err.sqrt()).clamp(0.2, 5.0)
            } else {
                5.0
            };
            let clipped = t + h >= t_end;
            // A step cut short at a sample point keeps the proposal it was cut from.
            let next = if clipped && grow >= 1.0 {
                proposal.max(h * grow)
            } else {
                h * grow
            };
            self.accept(state, t + h, y1, d, next);
            if clipped {
                state.t_s = t_end;
            }
            return;
        }
    }

    fn accept(&self, state: &mut LoopState, t: f64, y: [f64; 2], d: f64, h_next: f64) {
        state.t_s = t;
        state.x_m = y[0];
        state.v_mps = y[1];
        state.direction = d;
        state.h_s = h_next.max(1e-9);
    }

    /// The velocity reached zero: stick, or move off in the direction of the push.
    fn stop(&self, state: &mut LoopState) {
        state.v_mps = 0.0;
        let (margin, push) = self.breakaway_margin(state.t_s, state.x_m);
        state.direction = if margin > 0.0 { push } else { 0.0 };
    }

    /// Illinois iteration on the step length for event `i`, which crosses within `h`: the
    /// shortest step that ends past it (within `EVENT_WIDTH_S`) and its end state.
    fn locate(
        &mut self,
        t: f64,
        y: [f64; 2],
        p0: &Point,
        h: f64,
        d: f64,
        i: usize,
    ) -> (f64, [f64; 2]) {
        let (mut lo, mut hi) = (0.0, h);
        let mut glo = p0.events[i];
        let (mut y_hi, _) = self.step(t, y, p0, h, d);
        let mut ghi = self.point(t + h, y_hi, d).events[i];
        let mut side = 0i8;
        let mut iterations = 0;
        while hi - lo > EVENT_WIDTH_S && iterations < 60 {
            iterations += 1;
            self.counts[2] += 1;
            let mid = (lo * ghi - hi * glo) / (ghi - glo);
            let mid = if mid > lo && mid < hi {
                mid
            } else {
                0.5 * (lo + hi)
            };
            let (ym, _) = self.step(t, y, p0, mid, d);
            let g = self.point(t + mid, ym, d).events[i];
            if crossed(glo, g, i) {
                (hi, ghi, y_hi) = (mid, g, ym);
                if side == 1 {
                    glo *= 0.5;
                }
                side = 1;
            } else {
                (lo, glo) = (mid, g);
                if side == -1 {
                    ghi *= 0.5;
                }
                side = -1;
            }
        }
        self.counts[0] += 1;
        (hi, y_hi)
    }
}

/// Whether event `i` crossed from `g0` to `g1` (the velocity event only downwards).
fn crossed(g0: f64, g1: f64, i: usize) -> bool {
    if i == 0 {
        g0 >= 0.0 && g1 < 0.0
    } else {
        (g0 < 0.0 && g1 >= 0.0) || (g0 > 0.0 && g1 <= 0.0)
    }
}

/// The event function that crossed first over a step (by linear interpolation), if any.
fn first_crossing(g0: &[f64; EVENTS], g1: &[f64; EVENTS]) -> Option<usize> {
    let mut first: Option<(usize, f64)> = None;
    for i in 0..EVENTS {
        if crossed(g0[i], g1[i], i) {
            let theta = g0[i] / (g0[i] - g1[i]);
            if first.is_none_or(|(_, best)| theta < best) {
                first = Some((i, theta));
            }
        }
    }
    first.map(|(i, _)| i)
}
