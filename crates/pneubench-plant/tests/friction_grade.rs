//! Friction graded along the stroke (thesis section 5.3) against its analytic solution: a
//! coast-down against Coulomb friction `F0 + k x` and no viscous friction is a harmonic motion
//! about `-F0 / k` until it stops, `m x'' = -(F0 + k x)`:
//! `x(t) = -F0/k + (x0 + F0/k) cos(w t) + (v0 / w) sin(w t)`, `w = sqrt(k / m)`, stopping where
//! `x' = 0`, at `x* = -F0/k + sqrt((x0 + F0/k)^2 + (v0 / w)^2)`; then held if static friction
//! there holds.

use pneubench_plant::{FrictionParameters, Plant, PlantParameters};

#[test]
fn graded_coulomb_coast_down_is_harmonic_until_it_stops() {
    let (m, f0, k, x0, v0) = (0.268, 0.8, 40.0, 0.02, 0.3);
    for backward in [false, true] {
        let mut p = PlantParameters::thesis();
        p.friction = FrictionParameters::symmetric(0.0, f0, f0 + 0.1);
        p.friction.position_slope_n_per_m = k;
        // Backward: start at the mirror position moving toward the cap, friction then falls
        // with x; x' = -v, the same equation in the distance travelled, with the grade's sign
        // flipped: F0 + k x = (F0 + k x0) - k s.
        let (start, speed) = if backward { (0.09, -v0) } else { (x0, v0) };
        let mut plant = Plant::new(p, 1e-3, start);
        plant.set_velocity_mps(speed);
        let w = (k / m).sqrt();
        for n in 1..=400 {
            plant.advance_exact([0.0; 2], 1e-3, 1e-12, true);
            let t = n as f64 * 1e-3;
            let s = plant.state();
            if backward {
                // m s'' = -(F0 + k (start - s)) = -(F0 + k start) + k s: hyperbolic in s.
                let a = (f0 + k * start) / k;
                let s_t = a - a * (w * t).cosh() + (v0 / w) * (w * t).sinh();
                let v_t = -a * w * (w * t).sinh() + v0 * (w * t).cosh();
                if v_t > 0.0 {
                    assert!((s.position_m - (start - s_t)).abs() < 1e-9, "back t = {t}");
                } else {
                    assert!(s.stuck);
                }
            } else {
                let c = x0 + f0 / k;
                let v_t = -c * w * (w * t).sin() + v0 * (w * t).cos();
                let x_t = -f0 / k + c * (w * t).cos() + (v0 / w) * (w * t).sin();
                if v_t > 0.0 && w * t < std::f64::consts::PI {
                    assert!((s.position_m - x_t).abs() < 1e-9, "t = {t}");
                } else {
                    let stop = -f0 / k + (c * c + (v0 / w).powi(2)).sqrt();
                    assert!(s.stuck && (s.position_m - stop).abs() < 1e-9, "t = {t}");
                }
            }
        }
        assert!(plant.adaptive_segments() > 0);
    }
}
