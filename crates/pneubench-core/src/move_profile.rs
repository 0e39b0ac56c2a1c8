//! The set-point move profile of the predicting schemes (psmc, dsmc; not in the thesis): a step
//! is tracked as a time-optimal-shaped move instead of as a jump.
//!
//! A step asks for the whole error at once. A linear sliding surface then brings the error in at
//! its slow pole (dsmc's default surface: about 4.6 rad/s, so 1.4 s from 69.85 mm to the
//! 0.1 mm band, 13 times the time-optimal bound), and a faster surface overshoots once the force
//! saturates. The classic cure of servo drives (the proximate time-optimal servo's idea,
//! Workman 1987; a trapezoidal velocity profile, the move of a point-to-point drive) is to
//! hand the law a path it can follow: accelerate at `A`, cruise at `V`, brake at `A`, arriving
//! with zero speed. The predicting schemes track a path to within a few hundredths of a
//! millimetre (README "Reference preview"), so the move ends in the band.
//!
//! **The path** (distance `D = |x_1 - x_0|`, direction `s = sign(x_1 - x_0)`, local time `r`
//! from the move's start; all SI). Four pieces of constant acceleration: accelerate at `A` to
//! the peak `v_p`, cruise, brake at `A` to the landing speed `v_l`, and land: brake from `v_l`
//! to rest at the constant `a_l = v_l^2 / (2 d_l)` over the last `d_l`. Without a landing
//! (`v_l = d_l = 0`, the default) it is the trapezoid, braking at `A` to rest:
//!
//! ```text
//! R   = D - d_l                                    (what the first three pieces cover)
//! v_p = max(v_l, min(V, sqrt(A R + v_l^2 / 2)))    (peak)
//! t_a = v_p / A,   t_c = (R - (v_p^2 - v_l^2 / 2) / A) / v_p,   t_b = (v_p - v_l) / A
//! t_l = 2 d_l / v_l,   a_l = v_l^2 / (2 d_l)
//! x, v, P of each piece: x_0 + v_0 u + a u^2 / 2,  v_0 + a u,  P_0 + x_0 u + v_0 u^2 / 2 + a u^3 / 6
//! ```
//!
//! A move no longer than `d_l`, or one whose landing would brake harder than `A`, has no
//! landing. **Why a landing** (`move_landing_speed_mps`, `move_landing_m`): braking at `A`
//! right down to rest asks the law to place the piston with the force the model says friction
//! and the valve take. With the friction 40 % off the model, or a dead time 10 ms longer, that
//! force is wrong by a few tenths of a newton for the last few tens of milliseconds, and the
//! move ends a millimetre short or past. Over a landing of 3 mm from 20 mm/s (0.3 s) the mass
//! and friction estimates ([`crate::mass_estimate`]) and the dead-time estimate
//! ([`crate::dead_time_estimate`]) have converged before the end, and the little speed left
//! costs little if the force is still off (README "A robust recipe").
//!
//! held at 0 before, the reference being `x_0 + s x`. The path covers `D - delta` and the
//! reference then holds the target itself: the approach margin `delta` (default one count,
//! [`APPROACH_M`]) makes the move arrive from short of the target. A path that ended on the
//! target exactly left the piston landing one or two counts past it in some cases of the
//! control campaign (the law tracks the braking with a lead of a few micrometres); from one
//! count short it lands within one count, short or past. It is read through the
//! same window mean as the preview of a point list ([`crate::trajectory`]): the mean over
//! `[r - h, r + h]`, from the path's exact antiderivative `P(r) = integral_0^r x`, so the
//! acceleration's jumps become ramps of jerk `A / 2h` that a lagging valve can follow, and the
//! mean's velocity and acceleration are its exact derivatives.
//!
//! **The hold** (`move_hold_s`, `move_hold_band_m`; off by default). Landed, the piston
//! rests on static friction a count or two from the target, and the law goes on reading the
//! same count: its command wanders with the sensor noise, the lines' pressure waves and its
//! own estimates, by a few tenths of a newton over seconds, until a crest breaks the piston
//! free and it slides past (the robust recipe's late overshoots, 1 to 3 s after the band:
//! two counts on 5 m lines and on the second-order valve). An in-position hold, as servo
//! drives have: once the encoder has read the same count for `hold_s`, within `hold_band_m`
//! of a reference at rest (now and as far ahead as the law reads it: the dead time and the
//! preview), the board commands the pressure force it measures that tick, less
//! half the law's static friction in the direction of the target, instead of the law's,
//! until the count changes, the piston is outside the band, or the reference, now or ahead,
//! moves. The measured force holds the piston, but it may be the force that is about
//! to break it free (a piston stuck short of the target is pushed toward it): half the
//! static friction back from it is still inside the static band, from its edge or from its
//! middle, and far from breaking free either way. The law, its
//! predictor and its estimates run on, fed the held command.
//!
//! **When the move starts.** The predicting schemes read the reference one dead time `t0`
//! ahead. The move's window mean starts to rise `h` before its start, so the path starts at
//! `t_step + t0 + h` in that time: the law's reference leaves the old set-point at the step's
//! time and no earlier, and the commands it sends then act `t0` later.
//!
//! **Choosing `A` and `V`** ([`MoveProfile`]; README "Move profile, mass estimate, measured
//! force" gives a recipe and its figures): `A` well inside what the valve's force gives the
//! heaviest mass the law must move, and `V` where the viscous friction `c V` still leaves force
//! to brake. A load the law does not know makes a path it cannot follow until dsmc's mass
//! estimate ([`crate::mass_estimate`]) has it. A zero acceleration or speed turns the profile
//! off (steps are jumps, as for every other scheme).

use crate::trajectory::ReferenceState;

/// The largest move acceleration a config or the board takes, m/s^2 (a hundred times the
/// thesis rig's bare-piston maximum).
pub const MAX_ACCELERATION_MPS2: f64 = 1.0e4;

/// The largest move speed a config or the board takes, m/s.
pub const MAX_SPEED_MPS: f64 = 10.0;

/// Default approach margin, m ([`MoveProfile::approach_m`]): one count of the thesis's 2000
/// counts per inch.
pub const APPROACH_M: f64 = 1.27e-5;

/// The largest approach margin a config or the board takes, m.
pub const MAX_APPROACH_M: f64 = 1e-3;

/// The longest landing a config or the board takes, m.
pub const MAX_LANDING_M: f64 = 0.1;

/// The move profile's limits ([`crate::predictor::Predictor::move_profile`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MoveProfile {
    /// The path's acceleration and braking `A`, m/s^2 (0: off).
    pub acceleration_mps2: f64,
    /// The path's cruising speed `V`, m/s (0: off).
    pub speed_mps: f64,
    /// The approach margin `delta`, m: the path ends this far short of the target, which the
    /// reference then holds (module documentation).
    pub approach_m: f64,
    /// The landing speed `v_l`, m/s (0: no landing): the path brakes to it at `A` and then
    /// lands at the gentler constant deceleration `v_l^2 / (2 d_l)` over its last
    /// `landing_m` (module documentation). At most `V`.
    pub landing_speed_mps: f64,
    /// The landing distance `d_l`, m (0: no landing).
    pub landing_m: f64,
    /// The hold's stillness, s (0: no hold): once the encoder has read the same count this
    /// long within [`MoveProfile::hold_band_m`] of a resting reference, the board holds the
    /// force the chambers then give (module documentation, "The hold").
    pub hold_s: f64,
    /// The hold's band, m: how near the resting reference the piston must stand for the hold
    /// to take it, and how far the reference may move before the hold lets go.
    pub hold_band_m: f64,
}

/// The longest hold stillness a config or the board takes, s.
pub const MAX_HOLD_S: f64 = 10.0;

/// The widest hold band a config or the board takes, m.
pub const MAX_HOLD_BAND_M: f64 = 1e-3;

impl Default for MoveProfile {
    fn default() -> Self {
        Self::OFF
    }
}

/// The path of one move in its own direction: up to four pieces of constant acceleration
/// (accelerate, cruise, brake, land), each with its start's position, velocity and
/// antiderivative (module documentation).
#[derive(Debug, Clone, Copy)]
struct Path {
    distance_m: f64,
    /// Each piece's `(duration, acceleration, x, v, P)` at its start.
    pieces: [(f64, f64, f64, f64, f64); 4],
    total_s: f64,
    area_end: f64,
}

impl Path {
    fn new(profile: &MoveProfile, distance_m: f64) -> Self {
        let a = profile.acceleration_mps2;
        let (v_l, d_l) = profile.landing();
        // A move no longer than the landing, or a landing that would brake harder than `A`,
        // has none: the plain trapezoid.
        let (v_l, d_l) = if d_l > 0.0 && distance_m > d_l && v_l * v_l / (2.0 * d_l) < a {
            (v_l, d_l)
        } else {
            (0.0, 0.0)
        };
        let rest = distance_m - d_l;
        let peak = profile
            .speed_mps
            .min(libm::sqrt(rest * a + 0.5 * v_l * v_l))
            .max(v_l);
        let t_a = peak / a;
        let t_c = if peak > 0.0 {
            ((rest - (peak * peak - 0.5 * v_l * v_l) / a) / peak).max(0.0)
        } else {
            0.0
        };
        let t_b = (peak - v_l) / a;
        let (t_l, a_l) = if v_l > 0.0 {
            (2.0 * d_l / v_l, -v_l * v_l / (2.0 * d_l))
        } else {
            (0.0, 0.0)
        };
        let mut pieces = [(0.0, 0.0, 0.0, 0.0, 0.0); 4];
        let (mut x, mut v, mut area, mut total) = (0.0, 0.0, 0.0, 0.0);
        for (piece, (d, acc)) in
            pieces
                .iter_mut()
                .zip([(t_a, a), (t_c, 0.0), (t_b, -a), (t_l, a_l)])
        {
            *piece = (d, acc, x, v, area);
            area += x * d + 0.5 * v * d * d + acc * d * d * d / 6.0;
            x += v * d + 0.5 * acc * d * d;
            v += acc * d;
            total += d;
        }
        Self {
            distance_m,
            pieces,
            total_s: total,
            area_end: area,
        }
    }

    /// `(x, v, a, P)` at local time `r`.
    fn at(&self, r: f64) -> (f64, f64, f64, f64) {
        if r <= 0.0 {
            return (0.0, 0.0, 0.0, 0.0);
        }
        if r >= self.total_s {
            return (
                self.distance_m,
                0.0,
                0.0,
                self.area_end + self.distance_m * (r - self.total_s),
            );
        }
        let (mut begin, mut last) = (0.0, self.pieces[3]);
        for piece in self.pieces {
            if r < begin + piece.0 {
                last = piece;
                break;
            }
            begin += piece.0;
        }
        let (_, acc, x0, v0, p0) = last;
        let u = (r - begin).max(0.0);
        (
            x0 + v0 * u + 0.5 * acc * u * u,
            v0 + acc * u,
            acc,
            p0 + x0 * u + 0.5 * v0 * u * u + acc * u * u * u / 6.0,
        )
    }
}

impl MoveProfile {
    /// The profile off (steps are jumps), with the default approach margin.
    pub const OFF: Self = Self {
        acceleration_mps2: 0.0,
        speed_mps: 0.0,
        approach_m: APPROACH_M,
        landing_speed_mps: 0.0,
        landing_m: 0.0,
        hold_s: 0.0,
        hold_band_m: 0.0,
    };

    /// Whether the profile holds a landed piston ([`MoveProfile::hold_s`] and
    /// [`MoveProfile::hold_band_m`] above 0; module documentation, "The hold").
    pub fn holds(&self) -> bool {
        self.is_on() && self.hold_s > 0.0 && self.hold_band_m > 0.0
    }

    /// Whether the profile shapes steps (both limits above 0 and finite).
    pub fn is_on(&self) -> bool {
        self.acceleration_mps2 > 0.0
            && self.speed_mps > 0.0
            && self.acceleration_mps2.is_finite()
            && self.speed_mps.is_finite()
    }

    /// The approach margin in use, m: [`MoveProfile::approach_m`] where it is above 0 and
    /// finite, 0 otherwise.
    fn approach(&self) -> f64 {
        if self.approach_m > 0.0 && self.approach_m.is_finite() {
            self.approach_m
        } else {
            0.0
        }
    }

    /// The landing in use, `(v_l, d_l)`: both where both are above 0 and finite, `v_l` at
    /// most `V`; `(0, 0)` otherwise.
    fn landing(&self) -> (f64, f64) {
        let usable = |x: f64| x > 0.0 && x.is_finite();
        if usable(self.landing_speed_mps) && usable(self.landing_m) {
            (self.landing_speed_mps.min(self.speed_mps), self.landing_m)
        } else {
            (0.0, 0.0)
        }
    }

    /// The time the path of a move over `distance_m` takes (the approach margin short of
    /// it), s (0 when the profile is off).
    pub fn duration_s(&self, distance_m: f64) -> f64 {
        if self.is_on() && distance_m > 0.0 && distance_m.is_finite() {
            Path::new(self, (distance_m - self.approach()).max(0.0)).total_s
        } else {
            0.0
        }
    }

    /// The reference of the move from `initial_m` to `target_m` whose path starts at
    /// `start_s`, read at `t_s` through the window mean of half-width `half_width_s` (module
    /// documentation; `h <= 0` reads the path itself). The old set-point before the window
    /// reaches the path and the target, exactly, once it has passed it.
    pub fn sample_mean(
        &self,
        initial_m: f64,
        target_m: f64,
        start_s: f64,
        t_s: f64,
        half_width_s: f64,
    ) -> ReferenceState {
        let hold = |position_m| ReferenceState {
            position_m,
            ..ReferenceState::default()
        };
        let distance = libm::fabs(target_m - initial_m);
        let h = if half_width_s > 0.0 && half_width_s.is_finite() {
            half_width_s
        } else {
            0.0
        };
        let r = t_s - start_s;
        if !(distance > 0.0 && distance.is_finite() && r.is_finite()) || r + h <= 0.0 {
            return hold(initial_m);
        }
        let path = Path::new(self, (distance - self.approach()).max(0.0));
        if r - h >= path.total_s {
            return hold(target_m);
        }
        let s = if target_m > initial_m { 1.0 } else { -1.0 };
        let (x, v, a) = if h > 0.0 {
            let (lo, hi) = (path.at(r - h), path.at(r + h));
            (
                (hi.3 - lo.3) / (2.0 * h),
                (hi.0 - lo.0) / (2.0 * h),
                (hi.1 - lo.1) / (2.0 * h),
            )
        } else {
            let (x, v, a, _) = path.at(r);
            (x, v, a)
        };
        ReferenceState {
            position_m: initial_m + s * x,
            velocity_mps: s * v,
            acceleration_mps2: s * a,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PROFILE: MoveProfile = MoveProfile {
        acceleration_mps2: 10.0,
        speed_mps: 0.2,
        approach_m: 0.0,
        landing_speed_mps: 0.0,
        landing_m: 0.0,
        hold_s: 0.0,
        hold_band_m: 0.0,
    };

    /// The path's pieces: a cruise at `V` when the distance allows it (`D >= V^2 / A`), a
    /// triangle otherwise, each taking `T` of the module documentation; with a landing, the
    /// brake to `v_l` and the landing's `2 d_l / v_l`; continuous position, velocity and
    /// antiderivative; the antiderivative's slope is the position and the position's the
    /// velocity; the end is the distance at rest.
    #[test]
    fn the_path_is_continuous_and_takes_its_time() {
        let long = Path::new(&PROFILE, 0.05);
        assert!((long.total_s - (0.05 / 0.2 + 0.2 / 10.0)).abs() < 1e-15);
        assert!((long.pieces[1].3 - 0.2).abs() < 1e-15, "peak");
        let short = Path::new(&PROFILE, 0.002);
        assert!((short.total_s - 2.0 * libm::sqrt(0.002 / 10.0)).abs() < 1e-15);
        assert_eq!(short.pieces[1].0, 0.0, "no cruise");
        let landing = MoveProfile {
            landing_speed_mps: 0.02,
            landing_m: 0.003,
            ..PROFILE
        };
        let landed = Path::new(&landing, 0.05);
        // Accelerate 0.02 s, brake 0.018 s, land 0.3 s; the cruise covers the rest.
        let braking = (0.2 * 0.2 - 0.5 * 0.02 * 0.02) / 10.0;
        let cruise = (0.05 - 0.003 - braking) / 0.2;
        assert!((landed.total_s - (0.02 + cruise + 0.018 + 0.3)).abs() < 1e-12);
        assert!((landed.pieces[3].3 - 0.02).abs() < 1e-15, "lands from v_l");
        assert!((landed.pieces[3].1 + 0.02 * 0.02 / 0.006).abs() < 1e-15);
        let short_landing = Path::new(&landing, 0.004);
        assert!(short_landing.pieces[3].0 > 0.0 && short_landing.pieces[1].0 < 1e-12);
        // No longer than the landing, or a landing harder than A: the trapezoid.
        for (profile, d) in [
            (landing, 0.002),
            (
                MoveProfile {
                    landing_speed_mps: 0.2,
                    landing_m: 0.001,
                    ..PROFILE
                },
                0.05,
            ),
        ] {
            assert_eq!(Path::new(&profile, d).pieces[3].0, 0.0);
            assert!(
                (Path::new(&profile, d).total_s - Path::new(&PROFILE, d).total_s).abs() < 1e-15
            );
        }
        for path in [long, short, landed, short_landing] {
            let mut edge = 0.0;
            for piece in path.pieces {
                edge += piece.0;
                let (lo, hi) = (path.at(edge - 1e-12), path.at(edge + 1e-12));
                assert!((lo.0 - hi.0).abs() < 1e-12 && (lo.1 - hi.1).abs() < 1e-10);
                assert!((lo.3 - hi.3).abs() < 1e-12, "P jumps at {edge}");
            }
            assert!((edge - path.total_s).abs() < 1e-15);
            let end = path.at(path.total_s - 1e-12);
            assert!((end.0 - path.distance_m).abs() < 1e-12 && end.1.abs() < 1e-9);
            assert_eq!(path.at(path.total_s).0, path.distance_m);
            let d = 1e-7;
            for k in 1..200 {
                let r = path.total_s * f64::from(k) / 200.0 + 1e-4;
                let (lo, mid, hi) = (path.at(r - d), path.at(r), path.at(r + d));
                assert!(
                    ((hi.3 - lo.3) / (2.0 * d) - mid.0).abs() < 1e-9,
                    "P' at {r}"
                );
                assert!(
                    ((hi.0 - lo.0) / (2.0 * d) - mid.1).abs() < 1e-7,
                    "x' at {r}"
                );
                assert!(mid.1 >= -1e-12 && mid.1 <= 0.2 + 1e-12);
            }
        }
    }

    /// The window mean leaves the old set-point no earlier than the window reaches the path,
    /// holds the target exactly once past it, moves in the step's direction with its
    /// acceleration bounded by `A` and its velocity by `V`, and its velocity and acceleration
    /// are the derivatives of its position.
    #[test]
    fn the_mean_is_bounded_and_differentiable() {
        let (h, start) = (0.02, 0.5);
        for (x0, x1) in [(0.0, 0.0381), (0.06985, 0.01)] {
            let at = |t: f64| PROFILE.sample_mean(x0, x1, start, t, h);
            assert_eq!(at(start - h).position_m, x0);
            // (1e-9 s past the end, for the rounding of the pieces' sum.)
            let end = start + PROFILE.duration_s(libm::fabs(x1 - x0)) + h + 1e-9;
            assert_eq!(
                at(end),
                ReferenceState {
                    position_m: x1,
                    ..ReferenceState::default()
                }
            );
            let d = 1e-6;
            let mut t = start - h;
            while t < end {
                let (lo, mid, hi) = (at(t - d), at(t), at(t + d));
                assert!(mid.velocity_mps.abs() <= 0.2 + 1e-12);
                assert!(mid.acceleration_mps2.abs() <= 10.0 + 1e-9);
                assert!(mid.velocity_mps * (x1 - x0) >= 0.0, "reverses at {t}");
                assert!(
                    ((hi.position_m - lo.position_m) / (2.0 * d) - mid.velocity_mps).abs() < 1e-8
                );
                assert!(
                    ((hi.velocity_mps - lo.velocity_mps) / (2.0 * d) - mid.acceleration_mps2).abs()
                        < 1e-4
                );
                t += 0.00037;
            }
        }
        // With the approach margin the path ends one count short; then the target is held.
        let margin = MoveProfile {
            approach_m: APPROACH_M,
            ..PROFILE
        };
        let end = start + margin.duration_s(0.0381);
        let before = margin.sample_mean(0.0, 0.0381, start, end - 1e-9, 0.0);
        assert!((before.position_m - (0.0381 - APPROACH_M)).abs() < 1e-12);
        assert_eq!(
            margin
                .sample_mean(0.0, 0.0381, start, end + 1e-9, 0.0)
                .position_m,
            0.0381
        );
        assert_eq!(
            margin
                .sample_mean(0.0, 0.0381, start, end + h + 1e-9, h)
                .position_m,
            0.0381
        );
        // Off, or no distance: the set-point itself.
        let off = MoveProfile::default();
        assert!(!off.is_on());
        assert_eq!(
            PROFILE.sample_mean(0.01, 0.01, 0.0, 0.3, h).position_m,
            0.01
        );
        assert_eq!(
            PROFILE.sample_mean(0.0, 0.01, 0.0, 0.0, 0.0).position_m,
            0.0
        );
    }
}
