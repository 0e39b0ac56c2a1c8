//! The exact step's pieces for the valve whose dead time applies only on reopening from vent
//! (model in [`crate::valve`]): a piece of a tick (targets held) is split where a vented valve
//! reopens, so that each sub-piece has one exponential per chamber, which
//! [`Plant::exact_piece`] solves in closed form.
//!
//! Per chamber, over a sub-piece of length `h` with the target `u` held:
//!
//! - vented and `u > P_v`: the reopening count runs, `timer += h`; the sub-piece ends where
//!   the count reaches the dead time, `h = t_d - timer` (exactly, not rounded to a step), and
//!   the valve is regulating from there on;
//! - vented and `u <= P_v`: the count restarts at 0;
//! - regulating under a vent command (`u <= P_v`) with its pressure below `P_v` at the
//!   sub-piece's end: vented. The pressure law does not change at that crossing (it is the same
//!   exponential toward 0 with the exhaust lag), and the count can only start with a new
//!   target, at a piece boundary, so checking at the end is exact.

use crate::Plant;
use crate::exact::Piece;

impl Plant {
    /// One piece of a tick with the vent valve: split at the reopenings, each sub-piece exact.
    pub(crate) fn vent_piece(&mut self, piece: Piece, tolerance: f64, closed_form: bool) {
        let mut done = 0.0;
        // At most one reopening per valve, and one more pass to finish the piece.
        for _ in 0..6 {
            let rem = piece.length_s - done;
            if rem <= 0.0 {
                break;
            }
            let mut split = rem;
            let mut left = [f64::INFINITY; 2];
            for (i, valve) in self.valves.iter().enumerate() {
                if !valve.stuck && valve.vented && piece.targets[i] > valve.vent_pa {
                    left[i] = (valve.second_s - valve.vent_timer_s).max(0.0);
                    split = split.min(left[i]);
                }
            }
            if split > 0.0 {
                self.exact_piece(
                    Piece {
                        start_s: piece.start_s + done,
                        length_s: split,
                        ..piece
                    },
                    tolerance,
                    closed_form,
                );
            }
            for (i, valve) in self.valves.iter_mut().enumerate() {
                let demand = piece.targets[i] > valve.vent_pa;
                if valve.stuck {
                    continue;
                }
                if valve.vented {
                    if !demand {
                        valve.vent_timer_s = 0.0;
                    } else if left[i] <= split {
                        valve.vented = false;
                    } else {
                        valve.vent_timer_s += split;
                    }
                } else if !demand && valve.output_pa < valve.vent_pa {
                    valve.vented = true;
                    valve.vent_timer_s = 0.0;
                }
            }
            done += split;
        }
    }
}
