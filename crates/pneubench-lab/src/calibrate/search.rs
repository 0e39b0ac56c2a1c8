//! The deterministic, bounded search over a candidate's free parameters.
//!
//! The parameters are searched in the unit cube (each mapped to its bounds on its own scale,
//! [`super::candidates::FreeParameter::value_at`]). With `budget` evaluations:
//!
//! 1. the start;
//! 2. a space-filling design of `min(budget / 3, 4 + 4 k)` points (a Halton sequence in bases
//!    2, 3, 5, ..., its first point shifted by a seeded offset, a Cranley-Patterson rotation,
//!    so that the seed changes the design and the design is the same for the same seed);
//! 3. a compass search from the best point so far: steps of `h` (first 1/4) along each axis, in
//!    order, + then -, moving to the first point that lowers the loss; when no step does, `h`
//!    halves; it stops at `h < 1/512` or when the budget is spent.
//!
//! The loss has flat stretches and jumps (the pattern counts, quantised positions): the design
//! keeps the search from the nearest plateau, the compass search needs no gradient. Ties keep
//! the earlier point. Everything is sequential over points (each point's runs are parallel),
//! so a rerun evaluates the same points in the same order: bit-identical.

use pneubench_core::rng::PortableRng;

/// The first primes: the Halton bases (one per free parameter; at most
/// [`super::candidates::MAX_FREE`]).
const PRIMES: [u32; 8] = [2, 3, 5, 7, 11, 13, 17, 19];

/// Smallest compass step.
const MIN_STEP: f64 = 1.0 / 512.0;

fn radical_inverse(mut index: u64, base: u32) -> f64 {
    let (mut result, mut f) = (0.0, 1.0 / f64::from(base));
    while index > 0 {
        result += f * (index % u64::from(base)) as f64;
        index /= u64::from(base);
        f /= f64::from(base);
    }
    result
}

/// The best point found and how many evaluations it took.
#[derive(Debug, Clone, PartialEq)]
pub struct Found {
    /// The best point, in the unit cube.
    pub unit: Vec<f64>,
    /// Its loss.
    pub loss: f64,
    /// Evaluations made.
    pub evaluations: usize,
}

/// Minimises `f` over the unit cube of `start.len()` dimensions within `budget` evaluations
/// (at least 1), starting at `start`. `f` returns `Err` to stop the search (an interruption).
pub fn minimise<E>(
    start: &[f64],
    budget: usize,
    seed: u64,
    f: &mut dyn FnMut(&[f64]) -> Result<f64, E>,
) -> Result<Found, E> {
    let k = start.len();
    let budget = budget.max(1);
    let mut evaluations = 0usize;
    let mut eval = |p: &[f64], evaluations: &mut usize| -> Result<f64, E> {
        *evaluations += 1;
        let value = f(p)?;
        Ok(if value.is_finite() { value } else { f64::MAX })
    };
    let mut best = start.to_vec();
    let mut best_loss = eval(&best, &mut evaluations)?;
    if k == 0 {
        return Ok(Found {
            unit: best,
            loss: best_loss,
            evaluations,
        });
    }
    let mut rng = PortableRng::seed_from_u64(seed);
    let shift: Vec<f64> = (0..k).map(|_| rng.next_f64()).collect();
    let design = (budget / 3).min(4 + 4 * k);
    for i in 0..design {
        if evaluations >= budget {
            break;
        }
        let point: Vec<f64> = (0..k)
            .map(|d| (radical_inverse(i as u64 + 1, PRIMES[d]) + shift[d]).fract())
            .collect();
        let value = eval(&point, &mut evaluations)?;
        if value < best_loss {
            best_loss = value;
            best = point;
        }
    }
    let mut step = 0.25;
    while evaluations < budget && step >= MIN_STEP {
        let mut moved = false;
        'axes: for d in 0..k {
            for sign in [1.0, -1.0] {
                if evaluations >= budget {
                    break 'axes;
                }
                let mut point = best.clone();
                point[d] = (point[d] + sign * step).clamp(0.0, 1.0);
                if point[d] == best[d] {
                    continue;
                }
                let value = eval(&point, &mut evaluations)?;
                if value < best_loss {
                    best_loss = value;
                    best = point;
                    moved = true;
                    break 'axes;
                }
            }
        }
        if !moved {
            step /= 2.0;
        }
    }
    Ok(Found {
        unit: best,
        loss: best_loss,
        evaluations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_minimum_of_a_bowl_within_the_budget() {
        let mut f =
            |p: &[f64]| -> Result<f64, ()> { Ok((p[0] - 0.3).powi(2) + (p[1] - 0.8).powi(2)) };
        let found = minimise(&[0.5, 0.5], 200, 7, &mut f).unwrap();
        assert!(found.evaluations <= 200);
        assert!((found.unit[0] - 0.3).abs() < 0.01, "{found:?}");
        assert!((found.unit[1] - 0.8).abs() < 0.01, "{found:?}");
    }

    #[test]
    fn the_same_seed_gives_the_same_points_and_a_budget_is_kept() {
        let run = |seed| {
            let mut seen = Vec::new();
            let mut f = |p: &[f64]| -> Result<f64, ()> {
                seen.push(p.to_vec());
                Ok((p[0] - 0.61).abs())
            };
            let found = minimise(&[0.0], 9, seed, &mut f).unwrap();
            (found, seen)
        };
        let (a, seen_a) = run(3);
        let (b, seen_b) = run(3);
        assert_eq!(seen_a, seen_b);
        assert_eq!(a, b);
        assert_eq!(seen_a.len(), 9);
        let (_, seen_c) = run(4);
        assert_ne!(seen_a, seen_c);
    }

    #[test]
    fn no_free_parameter_is_one_evaluation() {
        let mut f = |_: &[f64]| -> Result<f64, ()> { Ok(1.0) };
        let found = minimise(&[], 50, 1, &mut f).unwrap();
        assert_eq!(found.evaluations, 1);
    }
}
