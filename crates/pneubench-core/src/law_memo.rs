//! A one-entry memo of the sliding-mode law, for the board loop.
//!
//! [`SlidingModeLaw::update`] is a pure function of the law (scheme, gains, model), the
//! reference and the measured state. On a rig at rest against a held reference (the settled
//! part of a set-point move: the encoder count does not change, the backward-difference
//! velocity is exactly 0, the reference is constant) every tick evaluates it on the same
//! arguments, and scheme 2 pays a `pow` each time. The memo keeps the last arguments and their
//! output and returns that output when the next call's arguments are the same, compared bit for
//! bit (so `0.0` and `-0.0`, or two NaN payloads, count as different): the result is the
//! law's own, bit for bit, in every case; only the evaluation is skipped.
//!
//! The law itself is compared with `==` (its gains and model are finite, validated numbers;
//! a change of any of them misses the memo).

use crate::control::{LawOutput, MeasuredState, SlidingModeLaw};
use crate::trajectory::ReferenceState;

/// The last call of the law and its output. Equality ignores it (it is a cache, not part of
/// the state of whoever holds it: two loops that differ only in their memo behave the same).
#[derive(Debug, Clone, Copy, Default)]
pub struct LawMemo {
    last: Option<(SlidingModeLaw, [u64; 5], LawOutput)>,
}

impl PartialEq for LawMemo {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

/// The arguments of one call, as bits.
fn key(reference: &ReferenceState, measured: &MeasuredState) -> [u64; 5] {
    [
        reference.position_m.to_bits(),
        reference.velocity_mps.to_bits(),
        reference.acceleration_mps2.to_bits(),
        measured.position_m.to_bits(),
        measured.velocity_mps.to_bits(),
    ]
}

impl LawMemo {
    /// An empty memo.
    pub const fn new() -> Self {
        Self { last: None }
    }

    /// `law.update(reference, measured)`: the output kept from the last call when the law and
    /// the arguments are the same, the law evaluated (and kept) otherwise.
    pub fn update(
        &mut self,
        law: &SlidingModeLaw,
        reference: &ReferenceState,
        measured: &MeasuredState,
    ) -> LawOutput {
        let key = key(reference, measured);
        if let Some((l, k, out)) = &self.last {
            // Element by element (the array's `==` is a call to memcmp).
            let same = k.iter().zip(&key).all(|(a, b)| a == b);
            if same && l == law {
                return *out;
            }
        }
        let out = law.update(reference, measured);
        self.last = Some((*law, key, out));
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::{GainPreset, LawModel, Scheme};

    fn law(scheme: Scheme) -> SlidingModeLaw {
        SlidingModeLaw::new(scheme, GainPreset::Table4_1.gains(scheme), LawModel::THESIS)
    }

    /// Over repeated, changing and sign-of-zero arguments the memo returns the law's output
    /// bit for bit.
    #[test]
    fn the_memo_is_the_law_bit_for_bit() {
        let mut memo = LawMemo::new();
        let mut calls = 0;
        for scheme in Scheme::ALL {
            for law in [law(scheme), {
                let mut l = law(scheme);
                l.gains.k *= 1.5;
                l
            }] {
                for i in 0..60 {
                    // Runs of equal arguments, then a change; velocity 0.0 and -0.0 alternate.
                    let x = 0.03 + f64::from(i / 4) * 1e-4;
                    let v = if i % 8 < 4 { 0.0 } else { -0.0 };
                    let reference = ReferenceState {
                        position_m: 0.0381,
                        velocity_mps: 0.0,
                        acceleration_mps2: 0.0,
                    };
                    let measured = MeasuredState {
                        position_m: x,
                        velocity_mps: v,
                    };
                    let want = law.update(&reference, &measured);
                    let got = memo.update(&law, &reference, &measured);
                    calls += 1;
                    assert_eq!(
                        [want.force_n, want.sliding_variable, want.switching_force_n]
                            .map(f64::to_bits),
                        [got.force_n, got.sliding_variable, got.switching_force_n]
                            .map(f64::to_bits),
                        "{scheme:?} at {i}"
                    );
                    assert_eq!(want, got);
                }
            }
        }
        assert!(calls > 0);
        assert_eq!(LawMemo::new(), memo);
    }
}
