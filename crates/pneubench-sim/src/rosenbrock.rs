//! Continuous mode's closed loop, integrated by an adaptive linearly implicit Rosenbrock-W
//! method with the analytic Jacobian, dense output and event location at every kink of the
//! right-hand side.
//!
//! The state is `y = (x, v)` (m, m/s). With the ideal valve each chamber's pressure is the
//! pressure the law's force is regulated to (the fopdt valve's loop, with the chamber
//! pressures in the state, is [`crate::rosenbrock_lag`]), so the closed loop is the ODE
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
//! supply pressure). The chain's voltage round trip (pressure to 4-20 mA to board volts and
//! back) is the identity on `[0, P_max]` up to rounding, so the right-hand side skips it; the
//! trace rows still report the volts. Scheme 2's `|s|^a` is the platform's `f64::powf`
//! ([`SlidingModeLaw::update_with_pow`]): no firmware runs continuous mode, so the bit-for-bit
//! agreement with the firmware's `libm` that the sampled law keeps is not needed here.
//!
//! Inside the boundary layer the loop is stiff (`s' = -(k/d)|s|^a s`, rates up to 7500 1/s),
//! so the step is ROS34PW2 (J. Rang and L. Angermann, "New Rosenbrock W-methods of order 3
//! for partial differential algebraic equations of index 1", BIT Numerical Mathematics 45
//! (2005) 761-787): four stages, order 3 for any Jacobian approximation (a W-method, so the
//! explicit time dependence through the reference needs no `f_t` term: the autonomous form's
//! time column of the Jacobian is taken as zero), L-stable and stiffly accurate, with an
//! embedded order-2 solution for the local-error estimate. The step size follows
//! `h * 0.9 err^(-1/3)` within `[0.2, 5] h`. Between accepted steps the solution is the cubic
//! Hermite interpolant of `(x, v)` and `(x', v')` at both ends (error `O(h^4)`, within the
//! method's own), so the 1 ms sample points no longer end steps.
//!
//! The right-hand side is smooth except where one of these event functions crosses zero:
//! the velocity (`d v`: a stop, where the piston sticks or moves off), the boundary-layer
//! edges (`s = ±d`), the saturation edges (`u` at the force of full supply pressure on either
//! side), the end stops (`x = 0`, `x = stroke`) and the back-cap friction zone's edge. A step
//! that crosses one is shortened by Illinois iteration on its length until the crossing is
//! bracketed to 1e-12 s, and ends just past it, so no accepted step straddles a kink. Steps
//! also end at the reference's own kinks (a step's start, a piecewise-linear trajectory's
//! points). While stuck, breakaway (`|driving(t)| = F_s`) is checked at each sample point and
//! located between two by the same iteration on time (a breakaway and re-stick both within
//! one period would be missed).

use pneubench_core::control::{LawOutput, Scheme, SlidingModeLaw, sat, sign};
use pneubench_core::signal_chain::SignalChain;
use pneubench_core::{MeasuredState, Trajectory};
use pneubench_plant::{Plant, PlantParameters, PlantState};

/// The ROS34PW2 tableau, shared with the orifice chambers' stiff step.
use pneubench_plant::ros34pw2;

/// Absolute floors of the error weights: position (m), velocity (m/s).
const FLOOR: [f64; 2] = [0.01, 0.1];
/// Width to which an event's time is bracketed, s.
pub(crate) const EVENT_WIDTH_S: f64 = 1e-12;
/// Number of event functions.
const EVENTS: usize = 8;

/// One ROS34PW2 step of length `h` for `y' = f(t, y)` on `y = (x, v)` with the Jacobian
/// approximation `J = [[0, 1], [jac[0], jac[1]]]`, from `(t, y)` where `f = f0`: the new
/// state, the local-error estimate (the order-3 solution minus the order-2 one) and the
/// stages (for the dense output). `f` is called three times.
fn ros34pw2_step(
    t: f64,
    y: [f64; 2],
    f0: [f64; 2],
    jac: [f64; 2],
    h: f64,
    f: impl FnMut(f64, [f64; 2]) -> [f64; 2],
) -> ([f64; 2], [f64; 2], [[f64; 2]; 4]) {
    use ros34pw2::GAMMA;
    // W = I - gamma h J.
    let gh = GAMMA * h;
    let (w12, w21, w22) = (-gh, -gh * jac[0], 1.0 - gh * jac[1]);
    let det = w22 - w12 * w21;
    // k = h W^-1 (f + J g), for the stage's right-hand side f and coupling g.
    let stage = |fi: [f64; 2], g: [f64; 2]| {
        let r = [
            h * (fi[0] + g[1]),
            h * (fi[1] + jac[0] * g[0] + jac[1] * g[1]),
        ];
        [(w22 * r[0] - w12 * r[1]) / det, (r[1] - w21 * r[0]) / det]
    };
    ros34pw2_stages(t, y, f0, h, stage, f)
}

/// One ROS34PW2 step of length `h` for `y' = f(t, y)` on `N` states from `(t, y)` where
/// `f = f0`, with `stage(f_i, g_i)` the stage solution `h W^-1 (f_i + J g_i)` (`W = I - gamma
/// h J`, `J` the Jacobian approximation): the new state, the local-error estimate (the
/// order-3 solution minus the order-2 one) and the stages. `f` is called three times.
pub(crate) fn ros34pw2_stages<const N: usize>(
    t: f64,
    y: [f64; N],
    f0: [f64; N],
    h: f64,
    stage: impl Fn([f64; N], [f64; N]) -> [f64; N],
    mut f: impl FnMut(f64, [f64; N]) -> [f64; N],
) -> ([f64; N], [f64; N], [[f64; N]; 4]) {
    use ros34pw2::*;
    let comb = |c: &[(f64, [f64; N])]| {
        let mut out = [0.0; N];
        for (a, k) in c {
            for i in 0..N {
                out[i] += a * k[i];
            }
        }
        out
    };
    let plus = |a: [f64; N], b: [f64; N]| std::array::from_fn(|i| a[i] + b[i]);
    let k1 = stage(f0, [0.0; N]);
    let f2 = f(t + C[1] * h, plus(y, comb(&[(A21, k1)])));
    let k2 = stage(f2, comb(&[(G21, k1)]));
    let f3 = f(t + C[2] * h, plus(y, comb(&[(A31, k1), (A32, k2)])));
    let k3 = stage(f3, comb(&[(G31, k1), (G32, k2)]));
    let f4 = f(t + h, plus(y, k3));
    let k4 = stage(f4, comb(&[(G41, k1), (G42, k2), (G43, k3)]));
    let ks = [k1, k2, k3, k4];
    let mut out = y;
    let mut err = [0.0; N];
    for (i, k) in ks.iter().enumerate() {
        for c in 0..N {
            out[c] += B[i] * k[c];
            err[c] += (B[i] - B2[i]) * k[c];
        }
    }
    (out, err, ks)
}

/// The continuous extension of a ROS34PW2 step from `y0` with stages `ks`, at the fraction
/// `theta` in `[0, 1]` of the step.
pub(crate) fn dense<const N: usize>(theta: f64, y0: [f64; N], ks: &[[f64; N]; 4]) -> [f64; N] {
    let mut out = y0;
    for (k, bi) in ks.iter().zip(&ros34pw2::BI) {
        let w = theta * (bi[0] + theta * (bi[1] + theta * bi[2]));
        for i in 0..N {
            out[i] += w * k[i];
        }
    }
    out
}

/// The right-hand side at one point, with what the Jacobian needs.
#[derive(Debug, Clone, Copy)]
struct Point {
    f: [f64; 2],
    /// `da/dx`, `da/dv`.
    jac: [f64; 2],
    events: [f64; EVENTS],
}

/// Where the integration stands (ahead of the last sample point while sliding).
#[derive(Debug, Clone, Copy)]
struct Cursor {
    t: f64,
    y: [f64; 2],
    /// Sliding direction (±1), 0 while stuck.
    d: f64,
    /// The next step's proposed length, s.
    h: f64,
    /// The right-hand side at `(t, y)` in direction `d` (while sliding).
    p: Option<Point>,
}

/// The last accepted sliding step, for the dense output.
#[derive(Debug, Clone, Copy)]
struct Segment {
    t0: f64,
    t1: f64,
    y0: [f64; 2],
    ks: [[f64; 2]; 4],
    d: f64,
}

/// The closed loop of continuous mode with the ideal valve.
pub struct ClosedLoop<'a> {
    pub(crate) law: SlidingModeLaw,
    pub(crate) chain: SignalChain,
    pub(crate) trajectory: &'a Trajectory<'a>,
    pub(crate) params: PlantParameters,
    pub(crate) plant: &'a Plant,
    pub(crate) bore_area_m2: f64,
    pub(crate) rod_area_m2: f64,
    /// The law's force at which the pressures clip, forward and backward, N.
    pub(crate) saturation_n: (f64, f64),
    pub(crate) tolerance: f64,
    /// The reference's kinks (times at which it jumps or its slope does), increasing.
    pub(crate) breakpoints: Vec<f64>,
    /// Accepted steps, rejected steps, event iterations, right-hand side evaluations (for
    /// tests and benchmarks).
    pub counts: [u64; 4],
    cursor: Option<Cursor>,
    segment: Option<Segment>,
}

/// Position, velocity, sliding direction (0 stuck) and time of the loop at a sample point.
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
    /// The integrator's next step size, s.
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

/// The times at which a trajectory's reference is not smooth, increasing.
fn breakpoints(trajectory: &Trajectory<'_>) -> Vec<f64> {
    match *trajectory {
        Trajectory::Step { start_s, .. } => vec![start_s],
        Trajectory::Sine { .. } => Vec::new(),
        Trajectory::Points(points) => points.iter().map(|p| p.t_s).collect(),
    }
}

impl<'a> ClosedLoop<'a> {
    /// The law's output on the true state `(x, v)` at `t`, with the `pow` of the right-hand
    /// side.
    pub fn law_output(&self, t: f64, x: f64, v: f64) -> LawOutput {
        self.law.update_with_pow(
            &self.trajectory.sample(t),
            &MeasuredState {
                position_m: x,
                velocity_mps: v,
            },
            f64::powf,
        )
    }

    /// The plant's state at a loop state reached `period_s` after `before`: pressures of the
    /// law's force there, piston and end-stop forces, mean acceleration over the period; and
    /// the law's output there.
    pub fn plant_state(
        &self,
        state: &LoopState,
        before: &PlantState,
        period_s: f64,
    ) -> (PlantState, LawOutput) {
        let law = self.law_output(state.t_s, state.x_m, state.v_mps);
        let (p, _) = self.pressures(law.force_n);
        let plant = PlantState {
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
        };
        (plant, law)
    }

    /// The loop of a law on a plant (its parameters, end stops and friction), for a trajectory.
    pub fn new(
        law: SlidingModeLaw,
        trajectory: &'a Trajectory<'a>,
        plant: &'a Plant,
        tolerance: f64,
    ) -> Self {
        let params = *plant.parameters();
        let chain = SignalChain::new(&params.rig);
        let (bore_area_m2, rod_area_m2) =
            (params.rig.bore_area_m2(), params.rig.rod_side_area_m2());
        let v = &params.valve;
        let p_max = chain
            .max_pressure_pa()
            .min(v.max_pressure_pa / v.gain.max(1e-300));
        let mut breaks = breakpoints(trajectory);
        breaks.retain(|t| t.is_finite());
        breaks.sort_by(f64::total_cmp);
        Self {
            law,
            chain,
            trajectory,
            bore_area_m2,
            rod_area_m2,
            saturation_n: (p_max * bore_area_m2, -p_max * rod_area_m2),
            params,
            plant,
            tolerance,
            breakpoints: breaks,
            counts: [0; 4],
            cursor: None,
            segment: None,
        }
    }

    /// The chamber pressures (Pa) of the ideal valves for the law's force `u`, and whether
    /// they are in the linear zone (neither the chain nor the valve clips).
    pub fn pressures(&self, u: f64) -> ([f64; 2], bool) {
        let wanted = self.chain.force_to_pressures(u);
        let valve = &self.params.valve;
        let (t1, t2) = (
            valve.gain * wanted.chamber1_pa,
            valve.gain * wanted.chamber2_pa,
        );
        let linear =
            !wanted.saturated && t1 <= valve.max_pressure_pa && t2 <= valve.max_pressure_pa;
        let clip = |p: f64| p.clamp(0.0, valve.max_pressure_pa);
        ([clip(t1), clip(t2)], linear)
    }

    /// The law's force and its partial derivatives `(u, du/dx, du/dv, s)` on the true state.
    pub(crate) fn law(&self, t: f64, x: f64, v: f64) -> (f64, f64, f64, f64) {
        let out = self.law_output(t, x, v);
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

    /// Breakaway margin at rest: positive means the piston moves off, in the direction of
    /// the push. It is `|driving| - F_s(push)` with the law's force at rest, unless the
    /// piston, once moving, would decelerate at once: the law's `mu_c sign(v)` term switches
    /// on with the motion and may turn the force against it, and a static friction below the
    /// Coulomb friction may leave the force short of the sliding friction. The margin is then
    /// the (negative) net force of the sliding right-hand side at `v = 0+` in the push
    /// direction (without it a move-off and a stop would follow each other in steps of
    /// 1e-12 s).
    fn breakaway_margin(&self, t: f64, x: f64) -> (f64, f64) {
        let driving = self.driving_at_rest(t, x);
        let push = sign(driving);
        let friction = &self.params.friction;
        let margin = driving.abs() - friction.static_n(push, x);
        if margin <= 0.0 || push == 0.0 {
            return (margin, push);
        }
        // The sliding right-hand side's net force in the push direction at v = 0+.
        let (u, ..) = self.law(t, x, push * f64::MIN_POSITIVE);
        let (p, _) = self.pressures(u);
        let moving =
            p[0] * self.bore_area_m2 - p[1] * self.rod_area_m2 - self.params.spring_force_n
                + self.plant.end_stop_force_at_n(x, 0.0)
                - push * friction.coulomb_n(push, x);
        (margin.min(push * moving), push)
    }

    /// The right-hand side while sliding in `direction`.
    fn point(&mut self, t: f64, y: [f64; 2], direction: f64) -> Point {
        self.counts[3] += 1;
        let [x, v] = y;
        let p = &self.params;
        // At a move-off (v = 0) the law's `mu_c sign(v)` takes the sliding direction, as the
        // plant's friction does: with sign(0) = 0 the step's first stage would see another
        // force than its later ones, and the combination could come out moving backwards.
        let v_law = if v == 0.0 {
            direction * f64::MIN_POSITIVE
        } else {
            v
        };
        let (u, du_dx, du_dv, s) = self.law(t, x, v_law);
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
        let (sat_fwd, sat_back) = self.saturation_n;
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

    /// One ROS34PW2 step of length `h` from `(t, y)` whose right-hand side is `p0`: the new
    /// state, the scaled error norm and the stages.
    fn step(
        &mut self,
        t: f64,
        y: [f64; 2],
        p0: &Point,
        h: f64,
        direction: f64,
    ) -> ([f64; 2], f64, [[f64; 2]; 4]) {
        let (out, e, ks) = ros34pw2_step(t, y, p0.f, p0.jac, h, |ts, ys| {
            self.point(ts, ys, direction).f
        });
        let mut err = 0.0f64;
        for i in 0..2 {
            let w = self.tolerance * (out[i].abs().max(y[i].abs()) + FLOOR[i]);
            err = err.max((e[i] / w).abs());
        }
        (out, err, ks)
    }

    /// The loop's state at the sample point `t_end` (not before the previous one), in at
    /// most a million steps from there (a bound against a runaway, far above need).
    pub fn advance_to(&mut self, state: &mut LoopState, t_end: f64) {
        let mut cur = self.cursor.unwrap_or(Cursor {
            t: state.t_s,
            y: [state.x_m, state.v_mps],
            d: state.direction,
            h: state.h_s,
            p: None,
        });
        let mut guard = 0u32;
        while cur.t < t_end && guard < 1_000_000 {
            guard += 1;
            if cur.d == 0.0 {
                self.stuck_until(&mut cur, t_end);
            } else {
                self.slide(&mut cur);
            }
        }
        match self.segment {
            // Past the sample point: the last step spans it.
            Some(s) if cur.t > t_end && s.t0 <= t_end && t_end <= s.t1 => {
                let h = s.t1 - s.t0;
                let theta = if h > 0.0 { (t_end - s.t0) / h } else { 1.0 };
                let y = dense(theta, s.y0, &s.ks);
                (state.x_m, state.v_mps, state.direction) = (y[0], y[1], s.d);
            }
            _ => (state.x_m, state.v_mps, state.direction) = (cur.y[0], cur.y[1], cur.d),
        }
        state.t_s = t_end;
        state.h_s = cur.h;
        self.cursor = Some(cur);
    }

    /// Stuck: locate a breakaway before `t_end`, or stay at rest until then.
    fn stuck_until(&mut self, cur: &mut Cursor, t_end: f64) {
        let x = cur.y[0];
        cur.y[1] = 0.0;
        cur.p = None;
        let (m0, push0) = self.breakaway_margin(cur.t, x);
        if m0 > 0.0 {
            cur.d = push0;
            return;
        }
        let (m1, _) = self.breakaway_margin(t_end, x);
        if m1 <= 0.0 {
            cur.t = t_end;
            return;
        }
        let (mut lo, mut hi, mut glo, mut ghi) = (cur.t, t_end, m0, m1);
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
        cur.t = hi;
        cur.d = push;
    }

    /// The first breakpoint of the reference after `t`, if any.
    pub(crate) fn next_breakpoint(&self, t: f64) -> Option<f64> {
        let i = self.breakpoints.partition_point(|&b| b <= t);
        self.breakpoints.get(i).copied()
    }

    /// Sliding: one accepted step (shortened to end at the reference's next kink or just past
    /// an event).
    fn slide(&mut self, cur: &mut Cursor) {
        let (t, y, d) = (cur.t, cur.y, cur.d);
        let p0 = match cur.p {
            Some(p) => p,
            None => self.point(t, y, d),
        };
        let proposal = cur.h;
        let limit = self.next_breakpoint(t);
        let mut h = proposal.max(1e-14);
        let mut clipped = false;
        if let Some(b) = limit.filter(|&b| b - t <= h) {
            h = b - t;
            clipped = true;
        }
        loop {
            let (y1, err, ks) = self.step(t, y, &p0, h, d);
            if (err.is_nan() || err > 1.0) && h > 1e-13 {
                self.counts[1] += 1;
                h *= shrink(err);
                clipped = false;
                continue;
            }
            // At a kink of the reference, the events are checked on its left limit.
            let t1 = if clipped {
                limit.unwrap_or(t + h)
            } else {
                t + h
            };
            let t_left = if clipped {
                t1 - 4.0 * f64::EPSILON * t1.abs()
            } else {
                t1
            };
            let p1 = self.point(t_left, y1, d);
            if let Some(i) = first_crossing(&p0.events, &p1.events) {
                let (h_event, y_event, p_event, ks) = self.locate(t, y, &p0, h, d, i);
                self.segment = Some(Segment {
                    t0: t,
                    t1: t + h_event,
                    y0: y,
                    ks,
                    d,
                });
                (cur.t, cur.y, cur.h, cur.p) = (t + h_event, y_event, h, Some(p_event));
                if i == 0 {
                    self.stop(cur);
                }
                return;
            }
            self.counts[0] += 1;
            let grow = grow(err);
            // A step cut short at a kink keeps the proposal it was cut from.
            let next = if clipped && grow >= 1.0 {
                proposal.max(h * grow)
            } else {
                h * grow
            };
            self.segment = Some(Segment {
                t0: t,
                t1,
                y0: y,
                ks,
                d,
            });
            let p = if clipped { self.point(t1, y1, d) } else { p1 };
            (cur.t, cur.y, cur.h, cur.p) = (t1, y1, next.max(1e-9), Some(p));
            return;
        }
    }

    /// The velocity reached zero: stick, or move off in the direction of the push.
    fn stop(&self, cur: &mut Cursor) {
        cur.y[1] = 0.0;
        cur.p = None;
        let (margin, push) = self.breakaway_margin(cur.t, cur.y[0]);
        cur.d = if margin > 0.0 { push } else { 0.0 };
    }

    /// Illinois iteration on the step length for event `i`, which crosses within `h`: the
    /// shortest step that ends past it (within `EVENT_WIDTH_S`), its end state, the
    /// right-hand side there and its stages.
    fn locate(
        &mut self,
        t: f64,
        y: [f64; 2],
        p0: &Point,
        h: f64,
        d: f64,
        i: usize,
    ) -> (f64, [f64; 2], Point, [[f64; 2]; 4]) {
        let (y_hi, _, k_hi) = self.step(t, y, p0, h, d);
        let p_hi = self.point(t + h, y_hi, d);
        let (hi, last, iterations) = illinois(
            (0.0, h),
            (p0.events[i], p_hi.events[i]),
            EVENT_WIDTH_S,
            |g0, g1| crossed(g0, g1, i),
            |mid| {
                let (ym, _, km) = self.step(t, y, p0, mid, d);
                let pm = self.point(t + mid, ym, d);
                (pm.events[i], (ym, pm, km))
            },
        );
        self.counts[2] += iterations;
        let (y_hi, p_hi, k_hi) = last.unwrap_or((y_hi, p_hi, k_hi));
        self.counts[0] += 1;
        (hi, y_hi, p_hi, k_hi)
    }
}

/// The factor a rejected step of scaled error `err` (above 1, or not a number) shrinks by:
/// `0.9 err^(-1/3)` within `[0.2, 0.9]`.
pub(crate) fn shrink(err: f64) -> f64 {
    if err.is_finite() {
        (0.9 * err.powf(-1.0 / 3.0)).clamp(0.2, 0.9)
    } else {
        0.2
    }
}

/// The factor the step after an accepted one of scaled error `err` grows by: `0.9
/// err^(-1/3)` within `[0.2, 5]`.
pub(crate) fn grow(err: f64) -> f64 {
    if err > 0.0 {
        (0.9 * err.powf(-1.0 / 3.0)).clamp(0.2, 5.0)
    } else {
        5.0
    }
}

/// Illinois iteration (regula falsi with the stale end's value halved) on the bracket
/// `(lo, hi)` of a crossing, with the values `(g_lo, g_hi)` at its ends: `probe(m)` gives
/// the value at `m` and what the caller keeps of that point, `crossed(g_lo, g)` whether `m`
/// is past the crossing. The bracket shrinks to `width` (at most 60 iterations). Returns
/// the end past the crossing, what `probe` gave there (none if the end never moved) and
/// the iterations.
pub(crate) fn illinois<P>(
    (mut lo, mut hi): (f64, f64),
    (mut glo, mut ghi): (f64, f64),
    width: f64,
    crossed: impl Fn(f64, f64) -> bool,
    mut probe: impl FnMut(f64) -> (f64, P),
) -> (f64, Option<P>, u64) {
    let mut side = 0i8;
    let mut iterations = 0;
    let mut last = None;
    while hi - lo > width && iterations < 60 {
        iterations += 1;
        let mid = (lo * ghi - hi * glo) / (ghi - glo);
        let mid = if mid > lo && mid < hi {
            mid
        } else {
            0.5 * (lo + hi)
        };
        let (g, kept) = probe(mid);
        if crossed(glo, g) {
            (hi, ghi, last) = (mid, g, Some(kept));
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
    (hi, last, iterations)
}

/// Whether event `i` crossed from `g0` to `g1` (the velocity event only downwards).
pub(crate) fn crossed(g0: f64, g1: f64, i: usize) -> bool {
    if i == 0 {
        g0 >= 0.0 && g1 < 0.0
    } else {
        (g0 < 0.0 && g1 >= 0.0) || (g0 > 0.0 && g1 <= 0.0)
    }
}

/// The event function that crossed first over a step (by linear interpolation), if any.
pub(crate) fn first_crossing<const E: usize>(g0: &[f64; E], g1: &[f64; E]) -> Option<usize> {
    let mut first: Option<(usize, f64)> = None;
    for i in 0..E {
        if crossed(g0[i], g1[i], i) {
            let theta = g0[i] / (g0[i] - g1[i]);
            if first.is_none_or(|(_, best)| theta < best) {
                first = Some((i, theta));
            }
        }
    }
    first.map(|(i, _)| i)
}

#[cfg(test)]
mod tests {
    use super::{dense, ros34pw2, ros34pw2_step};

    /// The forced oscillator `x'' = -x + cos(2t)` from rest, solved exactly:
    /// `x = (cos t - cos 2t) / 3`.
    fn exact(t: f64) -> [f64; 2] {
        [
            (t.cos() - (2.0 * t).cos()) / 3.0,
            (-t.sin() + 2.0 * (2.0 * t).sin()) / 3.0,
        ]
    }

    fn rhs(t: f64, y: [f64; 2]) -> [f64; 2] {
        [y[1], -y[0] + (2.0 * t).cos()]
    }

    /// Global error at t = 1 of `n` equal steps with the Jacobian approximation `jac`.
    fn global_error(n: usize, jac: [f64; 2]) -> f64 {
        let h = 1.0 / n as f64;
        let mut y = [0.0, 0.0];
        for k in 0..n {
            let t = k as f64 * h;
            y = ros34pw2_step(t, y, rhs(t, y), jac, h, rhs).0;
        }
        let e = exact(1.0);
        (y[0] - e[0]).abs().max((y[1] - e[1]).abs())
    }

    #[test]
    fn tableau_meets_the_order_conditions_it_is_cited_for() {
        use ros34pw2::*;
        let b = B;
        // beta_i = sum_j (a_ij + gamma_ij), j < i.
        let beta = [0.0, A21 + G21, A31 + A32 + G31 + G32, 1.0 + G41 + G42 + G43];
        let sum: f64 = b.iter().sum();
        assert!((sum - 1.0).abs() < 1e-14);
        let second: f64 = b.iter().zip(&beta).map(|(b, beta)| b * beta).sum();
        assert!((second - (0.5 - GAMMA)).abs() < 1e-14);
        let embedded: f64 = B2.iter().sum();
        assert!((embedded - 1.0).abs() < 1e-14);
        // Stiffly accurate: b_j = a_4j + gamma_4j.
        assert!((B[2] - (1.0 + G43)).abs() < 1e-14);
        assert!((B[3] - GAMMA).abs() < 1e-15);
    }

    /// Third order on a non-autonomous problem with the exact Jacobian and with a wrong one
    /// (a W-method keeps its order for any approximation, the time column left out too):
    /// halving the step divides the global error by about 8.
    #[test]
    fn third_order_with_exact_and_approximate_jacobians() {
        for jac in [[-1.0, 0.0], [0.0, 0.0], [-3.0, 0.5]] {
            let (e1, e2) = (global_error(40, jac), global_error(80, jac));
            let order = (e1 / e2).log2();
            assert!(
                (2.8..3.4).contains(&order),
                "jac {jac:?}: order {order} ({e1:e}, {e2:e})"
            );
        }
    }

    /// On the stiff scalar test `v' = -L (v - cos t)` with L = 1e6 one step of 0.1 s from
    /// `v = 5` lands on the slow solution (L-stable: nothing of the fast mode's offset of 4 is
    /// left; the 1.2e-4 that is, is the time dependence the W-method leaves out of its
    /// Jacobian).
    #[test]
    fn damps_the_stiff_mode_in_one_step() {
        let l = 1e6;
        let f = |t: f64, y: [f64; 2]| [0.0, -l * (y[1] - t.cos())];
        let y0 = [0.0, 5.0];
        let (y1, ..) = ros34pw2_step(0.0, y0, f(0.0, y0), [0.0, -l], 0.1, f);
        assert!((y1[1] - 0.1f64.cos()).abs() < 1e-3, "{}", y1[1]);
    }

    /// The continuous extension ends on the step's solution and is third order inside: the
    /// error at the step's middle over one step from the exact state falls by about 16 (at
    /// least 8) when the step halves.
    #[test]
    fn dense_output_ends_on_the_step_and_is_third_order() {
        let mid_error = |h: f64| {
            let t0 = 0.4;
            let y0 = exact(t0);
            let (y1, _, ks) = ros34pw2_step(t0, y0, rhs(t0, y0), [-1.0, 0.0], h, rhs);
            let end = dense(1.0, y0, &ks);
            assert!((end[0] - y1[0]).abs() < 1e-15 && (end[1] - y1[1]).abs() < 1e-15);
            let (m, e) = (dense(0.5, y0, &ks), exact(t0 + 0.5 * h));
            (m[0] - e[0]).abs().max((m[1] - e[1]).abs())
        };
        let ratio = mid_error(0.1) / mid_error(0.05);
        assert!(ratio > 8.0, "ratio {ratio}");
    }

    /// Across one step 100 times the fast mode's time constant the extension stays between
    /// the ends' values (a Hermite cubic through the end slopes would reach about -14 times
    /// the start's offset).
    #[test]
    fn dense_output_does_not_overshoot_a_damped_mode() {
        let l = 1e4;
        let f = |_: f64, y: [f64; 2]| [0.0, -l * y[1]];
        let y0 = [0.0, 1.0];
        let (_, _, ks) = ros34pw2_step(0.0, y0, f(0.0, y0), [0.0, -l], 0.01, f);
        for i in 1..10 {
            let v = dense(i as f64 / 10.0, y0, &ks)[1];
            assert!(v.abs() <= 1.0, "theta {}: {v}", i as f64 / 10.0);
        }
    }
}
