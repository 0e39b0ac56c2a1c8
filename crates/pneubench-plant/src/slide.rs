//! The sliding segments of the exact step ([`crate::exact`]): on the free stroke in closed
//! form, elsewhere by the adaptive integrator ([`crate::adaptive`]). Each runs from a piece
//! time `t` to the first of: a stop (the velocity reaching 0), an edge (a stroke end, the
//! back-cap zone's edge), the piece's end, and returns the time it used.

use crate::Plant;
use crate::adaptive::{self, MAX_EVENTS};
use crate::exact::integral;
use crate::expsum::{ExpSum, bracketed_root};

impl Plant {
    /// Slides in `s` from piece time `t` on the free stroke, in closed form, to the first of:
    /// a stop, an edge, the piece's end. Returns the time used.
    pub(crate) fn slide_closed_form(
        &mut self,
        piston: &ExpSum,
        t: f64,
        h: f64,
        s: f64,
        clamp_n: f64,
    ) -> f64 {
        let p = &self.parameters;
        let (x0, v0) = (self.state.position_m, self.state.velocity_mps);
        let m = p.total_mass_kg();
        let c = p.friction.viscous_ns_per_m(s) + p.damper_ns_per_m;
        let f_o =
            -p.spring_force_n + self.external_force_n - s * (p.friction.coulomb_n(s, x0) + clamp_n);
        let forcing = piston.shifted(t).plus_scaled(1.0, &ExpSum::constant(f_o));
        let mut velocity = ExpSum::new();
        let mut particular = 0.0;
        for (f, l) in forcing.terms() {
            let vj = f / (c - m * l);
            velocity.add(vj, l);
            particular += vj;
        }
        velocity.add(v0 - particular, c / m);
        let position = |tau: f64| {
            x0 + velocity
                .terms()
                .map(|(vj, l)| vj * integral(l, tau))
                .sum::<f64>()
        };
        let rem = h - t;
        // The stop: s v(t) reaching 0. Most sliding ticks cannot: a lower bound over the
        // piece (each term at its smaller end) settles it without a zero search.
        let forward = ExpSum::new().plus_scaled(s, &velocity);
        let (mut lower, mut size) = (0.0, 0.0);
        for (c, r) in forward.terms() {
            size += c.abs();
            lower += if r == 0.0 || c < 0.0 {
                c
            } else {
                c * self
                    .tick
                    .as_ref()
                    .map_or((-r * rem).exp(), |k| k.decay(r, rem))
            };
        }
        let stop = if lower > 1e-12 * size {
            None
        } else {
            forward.first_negative(0.0, rem)
        };
        let until = stop.unwrap_or(rem);
        if let Some(edge) = self.edge_ahead(x0, s) {
            let x_end = position(until);
            if s * (x_end - edge) >= 0.0 {
                let tau = bracketed_root(
                    |tau| (position(tau) - edge, velocity.eval(tau)),
                    0.0,
                    until,
                    x0 - edge,
                );
                self.state.position_m = edge;
                self.state.velocity_mps = velocity.eval(tau);
                if self.state.velocity_mps * s <= 0.0 {
                    self.state.velocity_mps = 0.0;
                    self.state.stuck = true;
                }
                return tau.max(f64::MIN_POSITIVE);
            }
        }
        self.state.position_m = position(until);
        if stop.is_some() {
            self.state.velocity_mps = 0.0;
            self.state.stuck = true;
        } else {
            self.state.velocity_mps = velocity.eval(until);
        }
        until
    }

    /// The same as [`Self::slide_closed_form`] for any sliding segment, adaptively.
    pub(crate) fn slide_adaptive(
        &mut self,
        piston: &ExpSum,
        t: f64,
        h: f64,
        s: f64,
        clamp_n: f64,
        tolerance: f64,
    ) -> f64 {
        let p = self.parameters;
        let (x0, v0) = (self.state.position_m, self.state.velocity_mps);
        let m = p.total_mass_kg();
        let c = p.friction.viscous_ns_per_m(s) + p.damper_ns_per_m;
        let constant = -p.spring_force_n + self.external_force_n;
        let this = &*self;
        let accel = |tt: f64, x: f64, v: f64| {
            (piston.eval(tt) + constant + this.end_stop_force_n(x, v) + this.trapped_force_n(x)
                - s * (p.friction.coulomb_n(s, x) + clamp_n)
                - c * v)
                / m
        };
        let stroke = p.rig.stroke_m;
        let edge = self.edge_ahead(x0, s);
        let (k, cs) = (p.end_stop_stiffness_n_per_m, p.end_stop_damping_ns_per_m);
        let events = |_: f64, x: f64, v: f64| {
            let mut g = [1.0; MAX_EVENTS];
            g[0] = s * v;
            if let Some(e) = edge {
                g[1] = s * (e - x);
            }
            g[2] = cushion_kink((k, cs), stroke, x, v);
            g
        };
        let end = adaptive::integrate(accel, events, 3, (t, x0, v0), h, tolerance);
        self.state.position_m = end.x_m;
        self.state.velocity_mps = end.v_mps;
        match end.event {
            Some(0) => {
                self.state.velocity_mps = 0.0;
                self.state.stuck = true;
            }
            Some(1) => {
                if let Some(e) = edge {
                    self.state.position_m = e;
                }
            }
            _ => {}
        }
        (end.t_s - t).max(f64::MIN_POSITIVE)
    }
}

/// The cushion's kink as an event function: where its damper would pull, its force is 0
/// (`k` and `cs` the end stop's stiffness and damping; 1 outside the cushions).
pub(crate) fn cushion_kink((k, cs): (f64, f64), stroke: f64, x: f64, v: f64) -> f64 {
    if x < 0.0 {
        -k * x - cs * v
    } else if x > stroke {
        k * (x - stroke) + cs * v
    } else {
        1.0
    }
}
