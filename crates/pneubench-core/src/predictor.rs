//! A state predictor for a valve dead time always in the loop (the predictor scheme,
//! [`crate::control::Scheme::Psmc`]).
//!
//! The law's model of the plant (eq. 3.8 with the valve of eq. 3.9, SI):
//!
//! ```text
//! m x'' = f - mu_v x' - mu_c sign(x')          (piston; stuck while x' = 0 and |f| <= mu_c)
//! tau f' = u(t - t0) - f                       (valve: first-order lag after a dead time t0)
//! ```
//!
//! `u` is the force the board commanded (the pressures it wrote, as `P1 A1 - P2 A2`), held over
//! each period `T`; `t0 = d T`. Each tick `k`, in order:
//!
//! 1. **Observer** (model-based, on the encoder): the estimate `(x^, v^)` propagated over the
//!    last period with the model is corrected by the innovation `r = x_k - x^`:
//!    `x^ += T l1 r`, `v^ += T l2 r`, with `l1 = 2 w`, `l2 = w^2` (a critically damped
//!    second-order error dynamics of bandwidth `w`, [`Predictor::observer_bandwidth_rad_s`]).
//!    It replaces the one-period difference (12.7 mm/s quantum), whose noise a prediction over
//!    30 ms would turn into 0.14 mm per count.
//! 2. **Prediction** (the state predictor of Manitius and Olbrot, 1979, in discrete form): from
//!    `(x^, v^, f_k)` the model is rolled forward over the `d` commands already sent and not yet
//!    acting, `u_{k-d} .. u_{k-1}`, to `(x_p, v_p)` at `t_k + t0`: the state the command computed
//!    now will meet when it arrives. The law closes its sliding surface on that state, against
//!    the reference at `t_k + t0`.
//! 3. After the command `u_k` is written ([`Predictor::push`]): `(x^, v^, f)` are advanced over
//!    `[t_k, t_k + T)` with the command acting then (`u_{k-d}`), and `u_k` joins the queue.
//!
//! Per period the lag is exact for a held input, `f_{k+1} = u + (f_k - u) rho`,
//! `rho = exp(-T / tau)`, with the mean force over the period `u + (f_k - u)(tau/T)(1 - rho)`
//! driving the piston, exact for a constant force against viscous friction.
//! Where the
//! piston's speed reaches zero within the period (at `t1`, solved from the same exact
//! solution), it stops there; it moves off again the other way for the rest of the period only
//! where the drive exceeds the hold (Coulomb friction, or static friction where the model
//! holds it), against the friction of the new direction. (A model that stopped the piston for
//! the whole period at every reversal lost up to `F T / m` of speed each time, 0.12 m/s for
//! 31 N on 0.268 kg: under a chattering command the observer's velocity then read about 0 while
//! the piston moved at 25 mm/s, and psmc with the extended observer limit-cycled by 4 mm on the
//! 10 mm/s ramp.)
//!
//! **The extended observer** ([`Predictor::extended`], the `observer` velocity estimator,
//! [`crate::estimator::VelocityEstimator::Observer`]) adds a lumped disturbance force `d` to
//! the model, `m x'' = f + d - mu_v x' - mu_c sign(x')`, `d' = 0`: what the model misses (a
//! load the law does not know, friction beyond its model, the valve's error). Step 1 then
//! corrects three states, `x^ += T l1 r`, `v^ += T l2 r`, `d^ += T l3 r`, with `l1 = 3 w`,
//! `l2 = 3 w^2`, `l3 = m w^3`: the error dynamics `(s + w)^3` of a bandwidth-parameterised
//! extended state observer (Z. Gao, "Scaling and bandwidth-parameterization based controller
//! tuning", American Control Conference 2003, pp. 4989-4996), here on the model with the valve
//! lag and the dead time, where Gao's observer takes the input as acting at once. `d^` is
//! held over the prediction and over each period's propagation. This is a Luenberger observer
//! with its poles placed, not a Kalman filter: the encoder's noise is a bounded quantization
//! (`q/2`), not white, and the disturbance a step or a slow drift, so a bandwidth is the one
//! parameter a user can reason about (the steady-state Kalman gain of a random-walk
//! disturbance has the same structure). Up to
//! [`MAX_DELAY_TICKS`] periods of dead time; no allocation; non-finite inputs leave the state
//! as it was and return the measured position.

use crate::control::{LawModel, MeasuredState, sign};
use crate::mass_estimate::MassEstimate;
use crate::move_profile::MoveProfile;
use crate::trajectory::{ReferenceState, Trajectory};

/// The longest dead time the predictor holds, in control periods.
pub const MAX_DELAY_TICKS: usize = 128;

/// The predictor's valve model, observer and state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Predictor {
    /// The valve's lag the law assumes, tau, s.
    pub valve_time_constant_s: f64,
    /// Dead time the law assumes, in control periods (at most [`MAX_DELAY_TICKS`] - 1).
    pub dead_time_ticks: usize,
    /// Control period T, s.
    pub period_s: f64,
    /// Observer bandwidth w, rad/s.
    pub observer_bandwidth_rad_s: f64,
    /// Static friction the discrete-time scheme assumes at rest, N ([`crate::discrete`]; the
    /// predictor's own model, and so the predictor scheme, ignore it). Default: the thesis's
    /// 0.9 N.
    pub static_friction_n: f64,
    history: [f64; MAX_DELAY_TICKS],
    head: usize,
    force_n: f64,
    position_m: f64,
    velocity_mps: f64,
    initialised: bool,
    holds_static: bool,
    /// Whether the observer carries the disturbance state (module documentation; default
    /// false: the two-state observer).
    pub extended: bool,
    /// Half-width `h` of the reference preview, s (module documentation; default
    /// [`PREVIEW_S`]; 0: the reference one dead time ahead as sampled).
    pub preview_s: f64,
    /// The set-point move profile ([`crate::move_profile`]; default off): a step is tracked as
    /// a path of bounded acceleration and speed.
    pub move_profile: MoveProfile,
    /// The on-line mass estimate of the discrete-time scheme ([`crate::mass_estimate`];
    /// default off: the law's model mass).
    pub mass: MassEstimate,
    /// Whether the discrete-time scheme's force state is the measured pressure force
    /// ([`Predictor::set_force`]) instead of the valve model's (default false).
    pub measured_force: bool,
    disturbance_n: f64,
    /// The dead time in use where an estimate replaces [`Predictor::dead_time_ticks`]
    /// ([`Predictor::set_estimated_dead_time`]; cleared by [`Predictor::reset`]).
    estimated_ticks: Option<usize>,
    memo: PeriodMemo,
}

/// The last [`Period`] that [`Predictor::push`] computed and the bits of what it was computed
/// from (the period, the lag, the model's mass and viscous friction): every tick pushes, and
/// the model changes only where an estimate moves it. A cache, not state: it compares equal
/// whatever it holds.
#[derive(Debug, Clone, Copy, Default)]
struct PeriodMemo {
    key: Option<[u64; 4]>,
    period: Period,
}

impl PartialEq for PeriodMemo {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

/// The exponentials of one period of the predictor's model and of the discrete-time scheme's
/// ([`Period::of`]).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Period {
    /// The valve lag's `rho = exp(-T / tau)` (0 without a lag).
    pub(crate) rho: f64,
    /// The viscous decay over `T` ([`viscous_decay`]).
    pub(crate) decay: f64,
}

impl Period {
    /// The exponentials of a period `period_s` through a valve lag `tau_s` for a model (once
    /// for every period they serve).
    pub(crate) fn of(period_s: f64, tau_s: f64, model: &LawModel) -> Self {
        Self {
            rho: lag_rho(period_s, tau_s),
            decay: viscous_decay(model, period_s),
        }
    }
}

/// The valve lag's decay over a period, `rho = exp(-T / tau)` (0 without a lag).
pub(crate) fn lag_rho(period_s: f64, tau_s: f64) -> f64 {
    if tau_s > 0.0 {
        libm::exp(-period_s / tau_s)
    } else {
        0.0
    }
}

/// The full state predicted one dead time ahead ([`Predictor::predict_state`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PredictedState {
    /// Position, m.
    pub position_m: f64,
    /// Velocity, m/s.
    pub velocity_mps: f64,
    /// The valve's force (the lag's output), N.
    pub force_n: f64,
    /// A lumped disturbance force the model adds to the valve's (held over the prediction),
    /// N; 0 from [`Predictor::predict_state`].
    pub disturbance_n: f64,
}

/// The gate of the measured force ([`Predictor::set_force`]), N: a difference from the valve
/// model's force within it is the sensors' (a step of the thesis's 10-bit pressure sensors is
/// 673 Pa, 0.046 N on the bore; with 300 Pa of noise on each chamber the pressure force reads
/// within about 0.1 N); beyond it, the valve not doing what the model says (a dead time on
/// reopening from vent, a line). Taking the measured force whole left the final approach
/// two to three counts past the target on three of the control campaign's rigs; gated at
/// 0.25 N, none.
pub const MEASURED_FORCE_GATE_N: f64 = 0.25;

/// Default static friction of [`Predictor::static_friction_n`], N (thesis section 4.6).
pub const STATIC_FRICTION_N: f64 = 0.9;

/// Below this speed a predictor driven through [`Predictor::predict_state`] takes its model's
/// piston as at rest, m/s (0.1 mm/s).
pub const REST_SPEED_MPS: f64 = 1e-4;

/// Default half-width of the reference preview, s ([`Predictor::preview_s`]): the thesis
/// valve's 20 ms lag, the time the valve's force takes to follow a command, so that the
/// acceleration a corner asks for, `V / 2h`, is spread over twice it.
pub const PREVIEW_S: f64 = 0.02;

/// The longest reference preview, s (one second: a window far longer than any valve's delay
/// would cut a point list's corners by metres).
pub const MAX_PREVIEW_S: f64 = 1.0;

/// Default observer bandwidth, rad/s.
pub const OBSERVER_BANDWIDTH_RAD_S: f64 = 120.0;

/// The piston's position and speed after `t` from `(x, v)` under a constant net force `net_n`
/// against the model's viscous friction (exact; no Coulomb friction, no stop).
pub(crate) fn motion(model: &LawModel, x: f64, v: f64, net_n: f64, t: f64) -> (f64, f64) {
    motion_with(model, x, v, net_n, t, viscous_decay(model, t))
}

/// `exp(-c t / m)`, the viscous decay of [`motion`] over `t` (1 without viscous friction).
#[inline]
pub(crate) fn viscous_decay(model: &LawModel, t: f64) -> f64 {
    let (m, c) = (model.mass_kg, model.viscous_friction_ns_per_m);
    if c > 0.0 {
        libm::exp(-(c / m) * t)
    } else {
        1.0
    }
}

/// [`motion`] with its decay over `t` given ([`viscous_decay`]): the same bits, for a caller
/// that steps many periods of the same length.
#[inline]
pub(crate) fn motion_with(
    model: &LawModel,
    x: f64,
    v: f64,
    net_n: f64,
    t: f64,
    decay: f64,
) -> (f64, f64) {
    let (m, c) = (model.mass_kg, model.viscous_friction_ns_per_m);
    if c > 0.0 {
        let beta = c / m;
        let terminal = net_n / c;
        (
            x + terminal * t + (v - terminal) * (1.0 - decay) / beta,
            terminal + (v - terminal) * decay,
        )
    } else {
        (x + v * t + 0.5 * net_n / m * t * t, v + net_n / m * t)
    }
}

impl Predictor {
    /// A predictor for a valve with lag `valve_time_constant_s` and dead time `dead_time_s`
    /// (rounded to periods, at most [`MAX_DELAY_TICKS`] - 1) at a control period `period_s`.
    pub fn new(valve_time_constant_s: f64, dead_time_s: f64, period_s: f64) -> Self {
        let ticks = if period_s > 0.0 && dead_time_s.is_finite() && dead_time_s > 0.0 {
            libm::round(dead_time_s / period_s).min((MAX_DELAY_TICKS - 1) as f64) as usize
        } else {
            0
        };
        Self {
            valve_time_constant_s: if valve_time_constant_s.is_finite() {
                valve_time_constant_s.max(0.0)
            } else {
                0.0
            },
            dead_time_ticks: ticks,
            period_s,
            observer_bandwidth_rad_s: OBSERVER_BANDWIDTH_RAD_S,
            static_friction_n: STATIC_FRICTION_N,
            history: [0.0; MAX_DELAY_TICKS],
            head: 0,
            force_n: 0.0,
            position_m: 0.0,
            velocity_mps: 0.0,
            initialised: false,
            holds_static: false,
            extended: false,
            preview_s: PREVIEW_S,
            move_profile: MoveProfile::OFF,
            mass: MassEstimate::from_times(
                false,
                crate::mass_estimate::DEFAULT_WINDOW_S,
                crate::mass_estimate::DEFAULT_MEMORY_S,
                period_s,
            ),
            measured_force: false,
            disturbance_n: 0.0,
            estimated_ticks: None,
            memo: PeriodMemo::default(),
        }
    }

    /// The dead time the law assumes, s.
    pub fn dead_time_s(&self) -> f64 {
        self.delay() as f64 * self.period_s
    }

    /// The static friction the discrete-time scheme and this model's piston at rest assume,
    /// N: [`Predictor::static_friction_n`] shifted by what the friction estimate learnt
    /// ([`MassEstimate::static_shift_n`]; 0 with it off).
    pub fn static_friction_in_use_n(&self) -> f64 {
        self.static_friction_n + self.mass.static_shift_n()
    }

    /// Replaces the dead time in use by an estimate, periods ([`crate::dead_time_estimate`]);
    /// `None` goes back to [`Predictor::dead_time_ticks`]. The commands already queued serve
    /// the new dead time at once.
    pub fn set_estimated_dead_time(&mut self, ticks: Option<usize>) {
        self.estimated_ticks = ticks;
    }

    /// The reference a predicting scheme tracks at `ahead_s` (a tick's time plus the dead
    /// time): the mean over `[ahead_s - h, ahead_s + h]`, and a step, where the move profile
    /// is on, as its move ([`crate::move_profile`]: the path starts at the step's time plus
    /// `t0 + h`).
    pub fn reference(&self, trajectory: &Trajectory<'_>, ahead_s: f64) -> ReferenceState {
        let h = self.preview_s;
        match *trajectory {
            Trajectory::Step {
                initial_m,
                target_m,
                start_s,
            } if self.move_profile.is_on() => {
                let start = start_s + self.dead_time_s() + h.max(0.0);
                self.move_profile
                    .sample_mean(initial_m, target_m, start, ahead_s, h)
            }
            _ => trajectory.sample_mean(ahead_s, h),
        }
    }

    /// The predictor scheme's reference at tick time `t_s` (module documentation): the mean
    /// over `[t_s + t0 - h, t_s + t0 + h]` ([`Predictor::reference`]), its acceleration read a
    /// valve lag further ahead where the preview is on; the reference at `t_s + t0` as sampled
    /// with `h = 0`.
    pub fn previewed(&self, trajectory: &Trajectory<'_>, t_s: f64) -> ReferenceState {
        let ahead = t_s + self.dead_time_s();
        let mean = self.reference(trajectory, ahead);
        if self.preview_s > 0.0 && self.valve_time_constant_s > 0.0 {
            let lagged = self.reference(trajectory, ahead + self.valve_time_constant_s);
            ReferenceState {
                acceleration_mps2: lagged.acceleration_mps2,
                ..mean
            }
        } else {
            mean
        }
    }

    /// Forgets the state (valves vented, piston at rest where it will next be read).
    pub fn reset(&mut self) {
        let mut mass = self.mass;
        mass.reset();
        *self = Self {
            mass,
            observer_bandwidth_rad_s: self.observer_bandwidth_rad_s,
            static_friction_n: self.static_friction_n,
            extended: self.extended,
            preview_s: self.preview_s,
            move_profile: self.move_profile,
            measured_force: self.measured_force,
            dead_time_ticks: self.dead_time_ticks,
            ..Self::new(self.valve_time_constant_s, 0.0, self.period_s)
        };
    }

    /// The observer's estimate now: position, m, and velocity, m/s.
    pub fn estimate(&self) -> MeasuredState {
        MeasuredState {
            position_m: self.position_m,
            velocity_mps: self.velocity_mps,
        }
    }

    /// The extended observer's disturbance estimate, N (0 unless [`Predictor::extended`]).
    pub fn disturbance_n(&self) -> f64 {
        self.disturbance_n
    }

    fn delay(&self) -> usize {
        self.estimated_ticks
            .unwrap_or(self.dead_time_ticks)
            .min(MAX_DELAY_TICKS - 1)
    }

    /// The command acting `j` periods from now (`j < d`): `u_{k + j - d}`.
    fn queued(&self, j: usize) -> f64 {
        let index = (self.head + MAX_DELAY_TICKS + j - self.delay()) % MAX_DELAY_TICKS;
        self.history.get(index).copied().unwrap_or(0.0)
    }

    /// The period's constants of [`Predictor::advance`] for a model: the valve lag's `rho`
    /// and the viscous decay (their exponentials, once for every period they serve).
    fn period(&self, model: &LawModel) -> Period {
        Period::of(self.period_s, self.valve_time_constant_s, model)
    }

    /// One period of the model from `(x, v, f)` with `u` acting: the new `(x, v, f)`
    /// (`k` from [`Predictor::period`] for the same model).
    fn advance(
        &self,
        k: &Period,
        model: &LawModel,
        state: (f64, f64, f64),
        u: f64,
    ) -> (f64, f64, f64) {
        let (x, v, f) = state;
        let t = self.period_s;
        let tau = self.valve_time_constant_s;
        let (f_next, f_mean) = if tau > 0.0 {
            let rho = k.rho;
            (u + (f - u) * rho, u + (f - u) * (tau / t) * (1.0 - rho))
        } else {
            (u, u)
        };
        let LawModel {
            mass_kg: m,
            viscous_friction_ns_per_m: c,
            coulomb_friction_n: mu_c,
        } = *model;
        let push = if self.extended {
            f_mean + self.disturbance_n
        } else {
            f_mean
        };
        // At rest the piston breaks free beyond static friction where the predictor models it
        // (driven through predict_state), beyond Coulomb friction otherwise.
        // There a speed below REST_SPEED_MPS counts as rest: the observer's corrections leave
        // a held piston's estimate a little off zero.
        let (hold, at_rest) = if self.holds_static || self.extended {
            (
                self.static_friction_in_use_n().max(mu_c),
                libm::fabs(v) < REST_SPEED_MPS,
            )
        } else {
            (mu_c, v == 0.0)
        };
        if at_rest && libm::fabs(push) <= hold {
            return (x, 0.0, f_next);
        }
        let dir = if v != 0.0 { sign(v) } else { sign(push) };
        let glide = |x: f64, v: f64, net: f64, t: f64| motion(model, x, v, net, t);
        let net = push - dir * mu_c;
        let (x_next, v_next) = motion_with(model, x, v, net, t, k.decay);
        if sign(v_next) != -dir {
            return (x_next, v_next, f_next);
        }
        // Friction stops the piston at t1 within the period; it moves off again the other way
        // only where the drive exceeds the hold.
        let t1 = if c > 0.0 {
            let terminal = net / c;
            -libm::log(terminal / (terminal - v)) * m / c
        } else {
            -v * m / net
        };
        let t1 = if t1.is_finite() { t1.clamp(0.0, t) } else { t };
        let (x1, _) = glide(x, v, net, t1);
        if libm::fabs(push) <= hold || t1 >= t {
            return (x1, 0.0, f_next);
        }
        let back = sign(push);
        let (x2, v2) = glide(x1, 0.0, push - back * mu_c, t - t1);
        (x2, v2, f_next)
    }

    /// Step 1 alone: corrects the observer with the encoder's `position_m` and returns its
    /// estimate now (the `observer` velocity estimator of a scheme that does not predict).
    /// Non-finite positions leave the state as it was.
    pub fn observe(&mut self, position_m: f64, model: &LawModel) -> MeasuredState {
        if !position_m.is_finite() {
            return self.estimate();
        }
        let w = self.observer_bandwidth_rad_s;
        if !self.initialised {
            self.position_m = position_m;
            self.velocity_mps = 0.0;
            self.disturbance_n = 0.0;
            self.initialised = true;
        } else if self.extended {
            let r = position_m - self.position_m;
            let t = self.period_s;
            self.position_m += t * 3.0 * w * r;
            self.velocity_mps += t * 3.0 * w * w * r;
            self.disturbance_n += t * model.mass_kg * w * w * w * r;
        } else {
            let r = position_m - self.position_m;
            self.position_m += self.period_s * 2.0 * w * r;
            self.velocity_mps += self.period_s * w * w * r;
        }
        self.estimate()
    }

    /// Takes the estimate now from outside (Levant's differentiator,
    /// [`crate::estimator::Differentiator`]) in place of step 1: the prediction starts from it,
    /// and the period's propagation ([`Predictor::push`]) too, until the next one replaces it.
    pub fn set_estimate(&mut self, estimate: &MeasuredState) {
        if estimate.position_m.is_finite() && estimate.velocity_mps.is_finite() {
            self.position_m = estimate.position_m;
            self.velocity_mps = estimate.velocity_mps;
            self.initialised = true;
        }
    }

    /// Steps 1 and 2 of the module documentation: corrects the observer with the encoder's
    /// `position_m` and returns the state predicted one dead time ahead.
    pub fn predict(&mut self, position_m: f64, model: &LawModel) -> MeasuredState {
        if !position_m.is_finite() {
            return MeasuredState {
                position_m,
                velocity_mps: 0.0,
            };
        }
        self.observe(position_m, model);
        self.roll(model)
    }

    /// Step 2 alone, from the estimate as it stands (after [`Predictor::observe`] or
    /// [`Predictor::set_estimate`]): the state one dead time ahead.
    pub fn roll(&self, model: &LawModel) -> MeasuredState {
        let mut state = (self.position_m, self.velocity_mps, self.force_n);
        let k = self.period(model);
        for j in 0..self.delay() {
            state = self.advance(&k, model, state, self.queued(j));
        }
        MeasuredState {
            position_m: state.0,
            velocity_mps: state.1,
        }
    }

    /// Steps 1 and 2 as [`Predictor::predict`], returning the whole predicted state: the valve's
    /// force one dead time ahead too (the discrete-time scheme, [`crate::discrete`], designs
    /// its command on it). From the first call on (until [`Predictor::reset`]) the model's
    /// piston at rest holds until the drive exceeds [`Predictor::static_friction_n`] (or the
    /// Coulomb friction, if larger), as the plant's does; [`Predictor::predict`] alone keeps
    /// the Coulomb threshold.
    pub fn predict_state(&mut self, position_m: f64, model: &LawModel) -> PredictedState {
        self.holds_static = true;
        if !position_m.is_finite() {
            return PredictedState {
                position_m,
                ..PredictedState::default()
            };
        }
        self.observe(position_m, model);
        self.roll_state(model)
    }

    /// Step 2 alone as [`Predictor::roll`], returning the whole predicted state (with the
    /// extended observer's disturbance, 0 otherwise). The static-friction hold of
    /// [`Predictor::predict_state`] applies once that has been called.
    pub fn roll_state(&self, model: &LawModel) -> PredictedState {
        let mut state = (self.position_m, self.velocity_mps, self.force_n);
        let k = self.period(model);
        for j in 0..self.delay() {
            state = self.advance(&k, model, state, self.queued(j));
        }
        PredictedState {
            position_m: state.0,
            velocity_mps: state.1,
            force_n: state.2,
            disturbance_n: if self.extended {
                self.disturbance_n
            } else {
                0.0
            },
        }
    }

    /// Corrects the valve's force now toward a measured one, N (the pressure force of the
    /// chamber sensors, where [`Predictor::measured_force`] is on): the part of the difference
    /// beyond [`MEASURED_FORCE_GATE_N`] either way is taken, the rest (the sensors' noise and
    /// quantization) left to the model. Non-finite values are ignored.
    pub fn set_force(&mut self, force_n: f64) {
        if force_n.is_finite() {
            let d = force_n - self.force_n;
            let g = MEASURED_FORCE_GATE_N;
            self.force_n += if d > g {
                d - g
            } else if d < -g {
                d + g
            } else {
                0.0
            };
        }
    }

    /// Puts the observer's piston at rest at the encoder's `position_m`: where the encoder has
    /// shown no count for longer than the observer's speed would have taken to move two (a
    /// model that slides where the piston sticks keeps the observer's speed off zero, and the
    /// law then waits for a motion that does not come). Non-finite positions are ignored.
    pub fn settle(&mut self, position_m: f64) {
        if position_m.is_finite() && self.initialised {
            self.position_m = position_m;
            self.velocity_mps = 0.0;
        }
    }

    /// The observer's speed now, m/s.
    pub fn velocity_mps(&self) -> f64 {
        self.velocity_mps
    }

    /// Marks the predictor as driven by the discrete-time scheme: its model's piston at rest
    /// holds up to the static friction ([`Predictor::predict_state`] does it too).
    pub fn hold_static(&mut self) {
        self.holds_static = true;
    }

    /// Step 3: the force `u_k` the board commanded this tick, N (0 while the valves vent).
    pub fn push(&mut self, force_n: f64, model: &LawModel) {
        let u = if force_n.is_finite() { force_n } else { 0.0 };
        let index = self.head % MAX_DELAY_TICKS;
        if let Some(slot) = self.history.get_mut(index) {
            *slot = u;
        }
        // With the new command stored, the one acting now is d entries back.
        let acting = {
            let back = (self.head + MAX_DELAY_TICKS - self.delay()) % MAX_DELAY_TICKS;
            self.history.get(back).copied().unwrap_or(0.0)
        };
        let key = [
            self.period_s.to_bits(),
            self.valve_time_constant_s.to_bits(),
            model.mass_kg.to_bits(),
            model.viscous_friction_ns_per_m.to_bits(),
        ];
        let k = match self.memo.key {
            Some(held) if held == key => self.memo.period,
            _ => {
                let k = self.period(model);
                self.memo = PeriodMemo {
                    key: Some(key),
                    period: k,
                };
                k
            }
        };
        if self.initialised {
            let (x, v, f) = self.advance(
                &k,
                model,
                (self.position_m, self.velocity_mps, self.force_n),
                acting,
            );
            self.position_m = x;
            self.velocity_mps = v;
            self.force_n = f;
        } else {
            let (.., f) = self.advance(&k, model, (0.0, 0.0, self.force_n), acting);
            self.force_n = f;
        }
        self.head = (self.head + 1) % MAX_DELAY_TICKS;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MODEL: LawModel = LawModel::THESIS;

    /// On a plant that is the law's model (the same lag, dead time, mass and friction, a
    /// perfect encoder), the prediction made at tick k is the state the plant reaches at
    /// k + d: the predictor removes the dead time exactly.
    #[test]
    fn prediction_on_the_model_is_the_future() {
        let period = 0.001;
        let mut predictor = Predictor::new(0.02, 0.03, period);
        let d = predictor.dead_time_ticks;
        assert_eq!(d, 30);
        // The plant: the predictor's own model, run apart with the same command queue.
        let plant = Predictor::new(0.02, 0.03, period);
        let mut state = (0.0, 0.0, 0.0);
        let mut queue = [0.0; 300];
        let mut positions = [0.0; 300];
        let mut predicted = [0.0; 300];
        for k in 0..250 {
            positions[k] = state.0;
            let p = predictor.predict(state.0, &MODEL);
            predicted[k] = p.position_m;
            // A push, a hold and a brake, well above friction.
            let u = match k {
                0..=59 => 20.0,
                60..=99 => 5.0,
                _ => -10.0,
            };
            if k < queue.len() {
                queue[k] = u;
            }
            predictor.push(u, &MODEL);
            let acting = if k >= d { queue[k - d] } else { 0.0 };
            state = plant.advance(&plant.period(&MODEL), &MODEL, state, acting);
        }
        for k in 1..200 {
            let error = (predicted[k] - positions[k + d]).abs();
            assert!(
                error < 1e-9,
                "tick {k}: predicted {} actual {}",
                predicted[k],
                positions[k + d]
            );
        }
        assert!(
            positions[230] > 0.01,
            "the piston moved: {}",
            positions[230]
        );
    }

    /// The full predicted state carries the valve's force one dead time ahead: with the
    /// piston held still (a perfect encoder at 0) and a constant command, the predicted force
    /// is the lag's response `u (1 - exp(-(t - t0) / tau))` at `t + t0`.
    #[test]
    fn predicted_force_is_the_lag_response_one_dead_time_ahead() {
        let mut predictor = Predictor::new(0.02, 0.03, 0.001);
        let held = LawModel {
            coulomb_friction_n: 1.0e3,
            ..MODEL
        };
        for k in 0..100 {
            let p = predictor.predict_state(0.0, &held);
            let ahead = (k + 30) as f64 * 0.001;
            let acting = ahead - 0.03;
            let expected = 10.0 * (1.0 - libm::exp(-acting / 0.02));
            assert!(
                (p.force_n - expected).abs() < 1e-9,
                "tick {k}: {p:?} {expected}"
            );
            assert_eq!(p.position_m, 0.0);
            predictor.push(10.0, &held);
        }
    }

    /// The observer follows a piston moving at constant speed from the encoder alone.
    #[test]
    fn observer_tracks_a_constant_speed() {
        let mut predictor = Predictor::new(0.0, 0.0, 0.001);
        let no_friction = LawModel {
            mass_kg: 1.0,
            viscous_friction_ns_per_m: 0.0,
            coulomb_friction_n: 0.0,
        };
        for k in 0..2000 {
            predictor.predict(0.05 * k as f64 * 0.001, &no_friction);
            predictor.push(0.0, &no_friction);
        }
        let estimate = predictor.estimate();
        assert!((estimate.velocity_mps - 0.05).abs() < 1e-6, "{estimate:?}");
    }

    /// The extended observer on a plant that is its model plus a constant force the model
    /// does not know (2 N, as an unmodelled load would push), read through the 2000 counts/in
    /// encoder: the disturbance estimate converges to the force and the velocity to the
    /// plant's, where the two-state observer keeps a velocity error.
    #[test]
    fn extended_observer_converges_to_an_unknown_force() {
        let count = 0.0254 / 2000.0;
        let run = |extended: bool| {
            let mut observer = Predictor::new(0.02, 0.03, 0.001);
            observer.extended = extended;
            let plant = Predictor::new(0.02, 0.03, 0.001);
            let d = observer.delay();
            let mut state = (0.0, 0.0, 0.0);
            let mut queue = [0.0; 2000];
            let (mut worst_d, mut worst_v) = (0.0f64, 0.0f64);
            for k in 0..1500 {
                let reading = libm::floor(state.0 / count) * count;
                let estimate = observer.observe(reading, &MODEL);
                // A slow push and pull well above friction, so the piston keeps moving.
                let u = 3.0 * libm::sin(k as f64 * 0.004);
                queue[k] = u;
                observer.push(u, &MODEL);
                let acting = if k >= d { queue[k - d] } else { 0.0 };
                if k >= 1000 {
                    worst_d = worst_d.max((observer.disturbance_n() - 2.0).abs());
                    worst_v = worst_v.max((estimate.velocity_mps - state.1).abs());
                }
                state = plant.advance(&plant.period(&MODEL), &MODEL, state, acting + 2.0);
            }
            (worst_d, worst_v)
        };
        let (worst_d, worst_v) = run(true);
        assert!(worst_d < 0.2, "disturbance off by {worst_d} N");
        assert!(worst_v < 0.004, "velocity off by {worst_v} m/s");
        let (_, plain_v) = run(false);
        assert!(plain_v > 2.0 * worst_v, "{plain_v} vs {worst_v}");
    }

    /// The discrete-time scheme on a plant that is its model without friction (lag 20 ms, a
    /// perfect encoder) along a 50 mm/s ramp, with the plant's dead time `dead_s` and the
    /// reference read `read_ahead_s` ahead with the preview `h`: the positions tick by tick.
    fn dsmc_ramp(dead_s: f64, read_ahead_s: f64, h: f64) -> [f64; 1500] {
        let model = LawModel {
            coulomb_friction_n: 0.0,
            ..MODEL
        };
        let gains = crate::control::GainPreset::Table4_1.gains(crate::control::Scheme::Dsmc);
        let design = crate::discrete::DiscreteDesign {
            valve_time_constant_s: 0.02,
            period_s: 0.001,
            static_friction_n: 0.0,
        };
        let points = [
            crate::trajectory::TrajectoryPoint {
                t_s: 0.2,
                position_m: 0.0,
            },
            crate::trajectory::TrajectoryPoint {
                t_s: 1.0,
                position_m: 0.04,
            },
        ];
        let ramp = Trajectory::Points(&points);
        let mut law = Predictor::new(0.02, dead_s, 0.001);
        law.static_friction_n = 0.0;
        let plant = Predictor::new(0.02, dead_s, 0.001);
        let d = plant.delay();
        let mut state = (0.0, 0.0, 0.0);
        let mut queue = [0.0; 1500];
        let mut positions = [0.0; 1500];
        for k in 0..1500 {
            positions[k] = state.0;
            let predicted = law.predict_state(state.0, &model);
            let t = k as f64 * 0.001 + read_ahead_s;
            let out = crate::discrete::update(
                &gains,
                &model,
                &design,
                &predicted,
                &ramp.sample_mean(t, h),
                &ramp.sample_mean(t + 0.001, h),
            );
            queue[k] = out.force_n;
            law.push(out.force_n, &model);
            let acting = if k >= d { queue[k - d] } else { 0.0 };
            state = plant.advance(&plant.period(&model), &model, state, acting);
        }
        positions
    }

    /// The reference preview's physics on the law's own model: reading the reference one
    /// dead time ahead shifts the response back by the dead time (the loop with 30 ms of dead
    /// time is the loop without it, tick for tick, where reading the reference now gives the
    /// delay-free response 30 ms late); the preview's mean blends the ramp's start, so the
    /// error through it stays near `V h / 4` where the bare corner leaves more than 0.3 mm
    /// (the surface's slow pole); and past the corner the ramp is tracked with no steady error
    /// (the model's feedforward of the ramp's velocity).
    #[test]
    fn the_preview_removes_the_dead_time_and_blends_a_ramp_start() {
        let h = PREVIEW_S;
        let free = dsmc_ramp(0.0, 0.0, h);
        let previewed = dsmc_ramp(0.03, 0.03, h);
        let late = dsmc_ramp(0.03, 0.0, h);
        // Along the ramp (its end stops the piston, where the model's friction-free stop
        // turns on the sign of a velocity near 0).
        for k in 0..1000 {
            assert!((previewed[k] - free[k]).abs() < 1e-9, "tick {k}");
            if k >= 30 {
                assert!((late[k] - free[k - 30]).abs() < 1e-9, "tick {k}");
            }
        }
        let error = |x: &[f64; 1500], k: usize| {
            let t = k as f64 * 0.001;
            let reference = if t <= 0.2 { 0.0 } else { 0.05 * (t - 0.2) };
            reference - x[k]
        };
        let worst = |x: &[f64; 1500], ticks: core::ops::Range<usize>| {
            ticks.map(|k| libm::fabs(error(x, k))).fold(0.0, f64::max)
        };
        // Through the corner: the blend's own V h / 4 (0.25 mm), and little more.
        assert!(
            worst(&free, 150..400) < 0.3e-3,
            "{}",
            worst(&free, 150..400)
        );
        // The bare corner: the whole velocity jump on the surface.
        let bare = dsmc_ramp(0.0, 0.0, 0.0);
        assert!(
            worst(&bare, 150..400) > 0.3e-3,
            "{}",
            worst(&bare, 150..400)
        );
        // Past the corner, before the end's blend: no steady error (under a micrometre from
        // 0.5 s after the corner), where the bare corner's error is still decaying.
        assert!(worst(&free, 700..975) < 1e-6, "{}", worst(&free, 700..975));
        assert!(worst(&free, 700..975) < 0.1 * worst(&bare, 700..975));
    }

    /// A push that reverses the piston within a period: the model stops it where its speed
    /// reaches zero (the exact solution against viscous and Coulomb friction) and moves it off
    /// the other way for the rest of the period, where a push within the friction leaves it
    /// stopped there.
    #[test]
    fn a_reversal_within_a_period_stops_and_moves_off_again() {
        let p = Predictor::new(0.0, 0.0, 0.001);
        let (m, c, mu) = (
            MODEL.mass_kg,
            MODEL.viscous_friction_ns_per_m,
            MODEL.coulomb_friction_n,
        );
        let exact = |x: f64, v: f64, net: f64, t: f64| {
            let (beta, terminal) = (c / m, net / c);
            let decay = libm::exp(-beta * t);
            (
                x + terminal * t + (v - terminal) * (1.0 - decay) / beta,
                terminal + (v - terminal) * decay,
            )
        };
        let (v0, u) = (0.02, -30.0);
        // Stopping against friction forward (net u - mu_c), moving off with it backward.
        let t1 = -libm::log((u - mu) / c / ((u - mu) / c - v0)) * m / c;
        assert!(t1 > 0.0 && t1 < 0.001, "{t1}");
        let (x1, v1) = exact(0.0, v0, u - mu, t1);
        assert!(v1.abs() < 1e-12);
        let (x2, v2) = exact(x1, 0.0, u + mu, 0.001 - t1);
        let (x, v, _) = p.advance(&p.period(&MODEL), &MODEL, (0.0, v0, 0.0), u);
        assert!((x - x2).abs() < 1e-15 && (v - v2).abs() < 1e-12, "{x} {v}");
        assert!(v < -0.05, "moved off the other way: {v}");
        // Within the friction, it stays where it stopped.
        let (x, v, _) = p.advance(&p.period(&MODEL), &MODEL, (0.0, 0.001, 0.0), -0.5);
        let t1 = -libm::log((-0.5 - mu) / c / ((-0.5 - mu) / c - 0.001)) * m / c;
        assert_eq!(v, 0.0);
        assert!((x - exact(0.0, 0.001, -0.5 - mu, t1).0).abs() < 1e-15);
    }

    #[test]
    fn bad_inputs_and_limits() {
        let mut predictor = Predictor::new(f64::NAN, 10.0, 0.001);
        assert_eq!(predictor.dead_time_ticks, MAX_DELAY_TICKS - 1);
        assert_eq!(predictor.valve_time_constant_s, 0.0);
        predictor.push(f64::INFINITY, &MODEL);
        let p = predictor.predict(f64::NAN, &MODEL);
        assert!(p.position_m.is_nan() && p.velocity_mps == 0.0);
        let p = predictor.predict(0.01, &MODEL);
        assert!(p.position_m.is_finite() && p.velocity_mps.is_finite());
        predictor.reset();
        assert_eq!(predictor.estimate(), MeasuredState::default());
    }
}
