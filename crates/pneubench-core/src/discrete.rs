//! The discrete-time sliding-mode scheme ([`crate::control::Scheme::Dsmc`], not in the thesis):
//! a reaching law imposed on the sampled model, valve lag included, one period at a time.
//!
//! The thesis's laws are continuous designs sampled at 1 kHz; inside their boundary layers the
//! loop gain per period is above the discrete stability limit (SPEC-NOTES section 3) and only
//! the valve lag filters the chatter. Here the law is designed on the discrete model itself.
//!
//! **Model** (the law's [`LawModel`], eq. 3.8, with the valve of eq. 3.9 and a lumped
//! disturbance force `d` the caller may know, 0 from the predictor, all SI), per period `T` with the command `u` held:
//!
//! ```text
//! f_{k+1} = u + (f_k - u) rho,                  rho = exp(-T / tau)   (first-order valve lag)
//! f_mean  = u + (f_k - u) gamma,                gamma = (tau / T)(1 - rho)
//! m v' = f_mean + d - mu_v v - F_f             (exact over the period for a constant force)
//! F_f = mu_c w + (1 - |w|) mu_s sat(e_k / e_b + x_d'_k / v_f),    w = sat(v_k / v_f)
//! ```
//!
//! The friction `F_f`, held over the period, is Coulomb's against the motion while sliding
//! and, below `v_f` ([`FRICTION_SPEED_MPS`]), blends into static friction `mu_s` against the
//! motion toward the target, turning over `e_b` ([`BREAKAWAY_ERROR_M`]): at rest the law
//! commands what breaks the piston free (`mu_s`, [`DiscreteDesign::static_friction_n`]) once the
//! error is two counts, and nothing jumps (continuous in `v` and `e`). The state `(x, v, f, d)` is the
//! one the [`Predictor`](crate::predictor::Predictor) predicts one dead time ahead
//! ([`Predictor::predict_state`](crate::predictor::Predictor::predict_state)): its observer
//! corrects position and velocity from the encoder, and it rolls the model over
//! the commands already sent, so a dead time always in the loop drops out of the design
//! (Manitius and Olbrot 1979). With no dead time it is the observer alone.
//!
//! **Surface** (relative degree one through the lag: the force is a state):
//!
//! ```text
//! sigma = (e'' + 2 zeta_s lambda e' + lambda^2 e) / lambda,   e = x_d - x,
//! e'' = x_d'' - a,   a = (f + d - mu_v v - F_f) / m
//! ```
//!
//! On `sigma = 0` the error obeys `e'' + 2 zeta_s lambda e' + lambda^2 e = 0`: no overshoot for
//! `zeta_s >= 1`. Dividing by `lambda` gives `sigma` the units of the thesis's `s` (m/s).
//!
//! **Reaching law** (Gao, Wang and Homaifa, "Discrete-time variable structure control
//! systems", IEEE Trans. Industrial Electronics 42(2), 1995, eq. 10), with the sign function
//! replaced by `sat(sigma / phi)`:
//!
//! ```text
//! sigma_{k+1} = (1 - q T) sigma_k - eps T sat(sigma_k / phi)
//! ```
//!
//! `sigma_{k+1}` is affine in `u_k` on the model (the period's `x`, `v`, `f` all are), so the
//! law solves for `u_k` exactly: `u_k = (sigma* - sigma(0)) / (sigma(1) - sigma(0))`. Stable by
//! construction: with `0 < q T < 1` and `phi >= eps T / (1 - q T)` (enforced: the law uses the
//! larger of the two) `|sigma|` shrinks every period on the model and never changes sign inside
//! the layer, where the continuous laws' `k T / (m d)` of 5 to 9 exceeds 2. Outside the layer
//! it falls by at least `eps T` a period (Gao's reaching condition); inside it decays
//! geometrically by `1 - q T - eps T / phi`.
//!
//! Gains ([`SlidingModeGains`] fields, the config keys of `[controller]`): `lambda` the
//! surface's bandwidth (1/s), `exponent` its damping ratio `zeta_s`, `k` the rate `q` (1/s,
//! `q T < 1`), `zeta` the constant rate `eps` (m/s^2), `boundary` the layer `phi` (m/s). No
//! allocation; non-finite inputs give `u = 0` with [`LawOutput::invalid_input`].

use crate::control::{LawModel, LawOutput, SlidingModeGains, sat};
use crate::predictor::{Period, PredictedState};
use crate::trajectory::ReferenceState;

/// The valve lag and control period the law is designed for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiscreteDesign {
    /// Valve lag tau, s (0: the force follows the command within the period).
    pub valve_time_constant_s: f64,
    /// Control period T, s.
    pub period_s: f64,
    /// Static friction at rest, N (at least the model's Coulomb friction; less is read as
    /// equal to it).
    pub static_friction_n: f64,
}

/// The one-period model of the module's documentation: `(x, v, f)` after `T` with `u` acting.
#[cfg(test)]
fn step(
    design: &DiscreteDesign,
    model: &LawModel,
    state: &PredictedState,
    friction: f64,
    u: f64,
) -> (f64, f64, f64) {
    step_with(&period(design, model), design, model, state, friction, u)
}

/// The period's exponentials of the design: the predictor's own ([`Period::of`]).
fn period(design: &DiscreteDesign, model: &LawModel) -> Period {
    Period::of(design.period_s, design.valve_time_constant_s, model)
}

/// [`step`] with its period's exponentials given ([`period`]): the same bits.
fn step_with(
    k: &Period,
    design: &DiscreteDesign,
    model: &LawModel,
    state: &PredictedState,
    friction: f64,
    u: f64,
) -> (f64, f64, f64) {
    let t = design.period_s;
    let tau = design.valve_time_constant_s;
    let f = state.force_n;
    let (f_next, f_mean) = if tau > 0.0 {
        let rho = k.rho;
        (u + (f - u) * rho, u + (f - u) * (tau / t) * (1.0 - rho))
    } else {
        (u, u)
    };
    let net = f_mean + state.disturbance_n - friction;
    let (x, v) =
        crate::predictor::motion_with(model, state.position_m, state.velocity_mps, net, t, k.decay);
    (x, v, f_next)
}

/// Speed below which the law's friction blends from sliding to resting, m/s.
pub const FRICTION_SPEED_MPS: f64 = 0.002;

/// Position error over which the resting friction's direction turns, m (two counts of the
/// thesis's 2000 counts per inch).
pub const BREAKAWAY_ERROR_M: f64 = 2.54e-5;

/// The friction force the law assumes, N: with `w = sat(v / v_f)` ([`FRICTION_SPEED_MPS`])
/// and `r = 1 - |w|`, `mu_c w + r mu_s sat(e / e_b + x_d' / v_f)` ([`BREAKAWAY_ERROR_M`]):
/// Coulomb friction against the motion while sliding; at rest static friction `mu_s` against
/// the motion toward the target (or along a moving reference), so that the command at rest
/// breaks the piston free once the error is two counts or the reference moves. Continuous in
/// `v` and `e`: a friction that jumped with the sign of a velocity near 0 would jump the
/// one-period solution by `2 mu_c / (1 - gamma)` (about 64 N through a 20 ms lag at 1 kHz).
fn friction_n(
    model: &LawModel,
    design: &DiscreteDesign,
    v: f64,
    reference_velocity_mps: f64,
    error_m: f64,
) -> f64 {
    let w = sat(v / FRICTION_SPEED_MPS);
    let rest = 1.0 - libm::fabs(w);
    let mu_s = design.static_friction_n.max(model.coulomb_friction_n);
    let toward = sat(error_m / BREAKAWAY_ERROR_M + reference_velocity_mps / FRICTION_SPEED_MPS);
    model.coulomb_friction_n * w + rest * mu_s * toward
}

/// The model's acceleration, m/s^2: `(f + d - mu_v v - friction) / m`.
fn acceleration(model: &LawModel, v: f64, force_n: f64, disturbance_n: f64, friction: f64) -> f64 {
    (force_n + disturbance_n - model.viscous_friction_ns_per_m * v - friction) / model.mass_kg
}

/// `sigma` of the module's documentation for a state `(x, v, f)` against `reference`.
fn surface(gains: &SlidingModeGains, reference: &ReferenceState, x: f64, v: f64, a: f64) -> f64 {
    let lambda = gains.lambda;
    let e = reference.position_m - x;
    let e_rate = reference.velocity_mps - v;
    let e_acc = reference.acceleration_mps2 - a;
    (e_acc + 2.0 * gains.exponent * lambda * e_rate + lambda * lambda * e) / lambda
}

/// The command that brings `sigma` to `target` one period on, with friction acting against
/// `friction` held over the period: `sigma_{k+1}` is affine in `u` there, so two evaluations solve it.
fn solve(
    gains: &SlidingModeGains,
    model: &LawModel,
    design: &DiscreteDesign,
    state: &PredictedState,
    next: &ReferenceState,
    friction: f64,
    target: f64,
) -> (f64, f64, f64) {
    let k = period(design, model);
    let at = |u: f64| {
        let (x, v, f) = step_with(&k, design, model, state, friction, u);
        let a = acceleration(model, v, f, state.disturbance_n, friction);
        surface(gains, next, x, v, a)
    };
    let free = at(0.0);
    let slope = at(1.0) - free;
    let u = if slope != 0.0 {
        (target - free) / slope
    } else {
        0.0
    };
    (u, free, slope)
}

/// One period of the law: `state` is the state when this period's command starts to act,
/// `now` the reference then and `next` the reference one period later.
pub fn update(
    gains: &SlidingModeGains,
    model: &LawModel,
    design: &DiscreteDesign,
    state: &PredictedState,
    now: &ReferenceState,
    next: &ReferenceState,
) -> LawOutput {
    let inputs = [
        now.position_m,
        now.velocity_mps,
        now.acceleration_mps2,
        next.position_m,
        next.velocity_mps,
        next.acceleration_mps2,
        state.position_m,
        state.velocity_mps,
        state.force_n,
        state.disturbance_n,
        design.period_s,
        design.valve_time_constant_s,
    ];
    let invalid = LawOutput {
        invalid_input: true,
        ..LawOutput::default()
    };
    if inputs.iter().any(|v| !v.is_finite()) || design.period_s <= 0.0 || model.mass_kg <= 0.0 {
        return invalid;
    }
    let t = design.period_s;
    let v = state.velocity_mps;
    let friction = friction_n(
        model,
        design,
        v,
        now.velocity_mps,
        now.position_m - state.position_m,
    );
    let a_now = acceleration(model, v, state.force_n, state.disturbance_n, friction);
    let sigma_now = surface(gains, now, state.position_m, v, a_now);
    let decay = (1.0 - gains.k * t).clamp(0.0, 1.0);
    let eps_t = gains.zeta * t;
    let phi = gains.boundary.max(if decay > 0.0 {
        eps_t / decay
    } else {
        f64::INFINITY
    });
    let target = decay * sigma_now - eps_t * sat(sigma_now / phi);
    let (force_n, free, slope) = solve(gains, model, design, state, next, friction, target);
    if !force_n.is_finite() {
        return invalid;
    }
    let error_m = now.position_m - state.position_m;
    // The force that would hold sigma where it is, and the reaching part beside it.
    let equivalent_force_n = if slope != 0.0 {
        (sigma_now - free) / slope
    } else {
        0.0
    };
    LawOutput {
        force_n,
        sliding_variable: sigma_now,
        error_m,
        equivalent_force_n,
        switching_force_n: force_n - equivalent_force_n,
        in_boundary_layer: libm::fabs(sigma_now) < phi,
        invalid_input: false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::sign;

    const DESIGN: DiscreteDesign = DiscreteDesign {
        valve_time_constant_s: 0.02,
        period_s: 0.001,
        static_friction_n: 0.0,
    };

    fn gains() -> SlidingModeGains {
        SlidingModeGains {
            lambda: 25.0,
            k: 40.0,
            boundary: 0.01,
            exponent: 1.0,
            zeta: 0.5,
        }
    }

    /// On its own model (no friction, so the dynamics are affine everywhere), the closed loop
    /// follows Gao's reaching law exactly: `sigma_{k+1} = (1 - qT) sigma_k - eps T sat`.
    #[test]
    fn the_model_follows_the_reaching_law() {
        let model = LawModel {
            coulomb_friction_n: 0.0,
            ..LawModel::THESIS
        };
        let g = gains();
        let reference = ReferenceState {
            position_m: 0.01,
            ..ReferenceState::default()
        };
        let mut state = PredictedState::default();
        let mut sigma = f64::NAN;
        for k in 0..400 {
            let out = update(&g, &model, &DESIGN, &state, &reference, &reference);
            if k > 0 {
                let phi = g.boundary.max(g.zeta * 1e-3 / (1.0 - g.k * 1e-3));
                let expected = (1.0 - g.k * 1e-3) * sigma - g.zeta * 1e-3 * sat(sigma / phi);
                assert!(
                    (out.sliding_variable - expected).abs() < 1e-9 * (1.0 + expected.abs()),
                    "tick {k}: sigma {} expected {expected}",
                    out.sliding_variable
                );
            }
            sigma = out.sliding_variable;
            let (x, v, f) = step(&DESIGN, &model, &state, 0.0, out.force_n);
            state = PredictedState {
                position_m: x,
                velocity_mps: v,
                force_n: f,
                disturbance_n: 0.0,
            };
        }
        assert!(sigma.abs() < 1e-3 * 0.25, "sigma {sigma}");
    }

    /// With thesis friction and mass on the model (its piston held by Coulomb friction at
    /// rest), a 38.1 mm step approaches on the surface like a critically damped second-order
    /// system and stops inside the 0.1 mm band, short of the target (the law's friction fades
    /// below 2 mm/s, so friction ends the move), with no overshoot.
    #[test]
    fn a_step_on_the_model_settles_without_overshoot() {
        let model = LawModel::THESIS;
        let g = gains();
        let target = 0.0381;
        let reference = ReferenceState {
            position_m: target,
            ..ReferenceState::default()
        };
        let mut state = PredictedState::default();
        let mut peak: f64 = 0.0;
        for _ in 0..3000 {
            let out = update(&g, &model, &DESIGN, &state, &reference, &reference);
            let u = out.force_n.clamp(-40.0, 46.8);
            let dir = sign(state.velocity_mps);
            let dir = if dir != 0.0 { dir } else { sign(u) };
            let held = state.velocity_mps == 0.0 && libm::fabs(state.force_n) <= 0.8;
            let (x, v, f) = step(
                &DESIGN,
                &model,
                &state,
                if held { 0.0 } else { dir * 0.8 },
                u,
            );
            // Friction stops the piston, it does not reverse it.
            let stays = held && libm::fabs(f) <= 0.8;
            let v = if stays || (dir != 0.0 && sign(v) == -dir) {
                0.0
            } else {
                v
            };
            let x = if stays { state.position_m } else { x };
            state = PredictedState {
                position_m: x,
                velocity_mps: v,
                force_n: f,
                disturbance_n: 0.0,
            };
            peak = peak.max(state.position_m);
        }
        assert!(
            (state.position_m - target).abs() < 1e-4,
            "{}",
            state.position_m
        );
        assert_eq!(state.velocity_mps, 0.0);
        assert!(peak - target < 1.27e-5, "overshoot {} m", peak - target);
    }

    /// The law's friction is continuous in the velocity (no jump of the command through zero
    /// speed), Coulomb's while sliding, and at rest static friction toward the target from two
    /// counts of error on.
    #[test]
    fn friction_is_continuous_and_static_at_rest() {
        let design = DiscreteDesign {
            static_friction_n: 0.9,
            ..DESIGN
        };
        let model = LawModel::THESIS;
        let f = |v: f64, e: f64| friction_n(&model, &design, v, 0.0, e);
        assert_eq!(f(0.01, 0.0), 0.8);
        assert_eq!(f(-0.01, 1e-3), -0.8);
        assert!((f(0.0, 2.54e-5) - 0.9).abs() < 1e-12);
        assert!((f(0.0, -1e-3) + 0.9).abs() < 1e-12);
        for e in [-1e-3, -1e-5, 0.0, 1e-5, 1e-3] {
            assert!((f(1e-9, e) - f(-1e-9, e)).abs() < 1e-5, "jump at e = {e}");
        }
        // A reference moving forward turns the resting friction forward, whatever the error.
        assert!((friction_n(&model, &design, 0.0, 0.002, 0.0) - 0.9).abs() < 1e-12);
    }

    #[test]
    fn bad_inputs_give_no_force() {
        let reference = ReferenceState::default();
        let state = PredictedState {
            force_n: f64::NAN,
            ..PredictedState::default()
        };
        let out = update(
            &gains(),
            &LawModel::THESIS,
            &DESIGN,
            &state,
            &reference,
            &reference,
        );
        assert!(out.invalid_input && out.force_n == 0.0);
    }
}
