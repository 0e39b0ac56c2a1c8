//! What a run cost and what it could have done: the air it let into the chambers, and the
//! time-optimal bound of its move, both written into `metrics.json` beside the other metrics
//! (`air_used_l`, `time_optimal_bound_s`).
//!
//! ## Air used
//!
//! Isothermal chambers (air at 20 °C throughout; the moves are slow against the heat exchange
//! of a 9.3 mm glass bore, and the thesis gives no temperatures). The air in chamber `i` is
//! `n_i = (P_i + P_atm) V_i / (R T)` with `P_i` gauge, `V_1 = V_0 + A_1 x`,
//! `V_2 = V_0 + A_2 (L - x)` (`L` the stroke, `V_0` a dead volume at each end). A 3-way
//! regulator either fills or exhausts a chamber, so between two trace rows air came in where
//! `(P_i + P_atm) V_i` grew. The air used is that growth summed over both chambers and the whole
//! run, expressed as free air at `P_atm` = 101.325 kPa and 20 °C, in litres (the "standard
//! litres" of compressor ratings):
//!
//! ```text
//! air_used_l = 1000 / P_atm * sum_k sum_i max(0, (P_i + P_atm) V_i |_k - (P_i + P_atm) V_i |_{k-1})
//! ```
//!
//! The first row is compared with the rig at rest with both chambers vented at its position.
//! `V_0` is not in the thesis (ports and tubes); [`DEAD_VOLUME_M3`] is 0 here, so the figure
//! is the cylinder's own swept air: lines would add `P V_line / P_atm` per fill. Sampled at the
//! trace's rate (1 kHz), a fill and an exhaust within one period cancel; a 3-way valve does not
//! do both at once.
//!
//! ## Time-optimal bound
//!
//! [`pneubench_core::bound`] (bang-bang rest to rest with the maximum forces, the friction,
//! the valve's lags and dead time), from the initial position to the final target, for
//! set-point moves; `None` for a sine.

use crate::trace::TraceRow;
use pneubench_core::bound::BoundModel;
use pneubench_core::rig::{RigParameters, ValveKind};

/// Atmospheric pressure, Pa.
pub const ATMOSPHERE_PA: f64 = 101_325.0;
/// Dead volume at each end of the cylinder, m³ (not given by the thesis: 0, the swept volume
/// only).
pub const DEAD_VOLUME_M3: f64 = 0.0;

/// The free air let into the chambers over `rows`, litres at 101.325 kPa and 20 °C (module
/// documentation), for a cylinder `rig` with `dead_volume_m3` at each end.
pub fn air_used_l(rows: &[TraceRow], rig: &RigParameters, dead_volume_m3: f64) -> f64 {
    let (a1, a2, stroke) = (rig.bore_area_m2(), rig.rod_side_area_m2(), rig.stroke_m);
    let content = |p1: f64, p2: f64, x: f64| {
        [
            (p1 + ATMOSPHERE_PA) * (dead_volume_m3 + a1 * x),
            (p2 + ATMOSPHERE_PA) * (dead_volume_m3 + a2 * (stroke - x)),
        ]
    };
    let Some(first) = rows.first() else {
        return 0.0;
    };
    let mut previous = content(0.0, 0.0, first.x_m);
    let mut let_in_pa_m3 = 0.0;
    for row in rows {
        let now = content(row.p1_pa, row.p2_pa, row.x_m);
        for (n, p) in now.iter().zip(previous) {
            let_in_pa_m3 += (n - p).max(0.0);
        }
        previous = now;
    }
    1000.0 * let_in_pa_m3 / ATMOSPHERE_PA
}

/// The plant's numbers the bound needs, in the plant's own directions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoundPlant {
    /// Geometry and the supply's maximum pressure.
    pub rig: RigParameters,
    /// Moving plus added mass, kg.
    pub mass_kg: f64,
    /// Viscous friction forward and backward, damper included, N s/m.
    pub viscous_ns_per_m: [f64; 2],
    /// Coulomb friction forward and backward, N.
    pub coulomb_n: [f64; 2],
    /// Static friction forward and backward, N.
    pub static_n: [f64; 2],
    /// Constant-force spring, N (positive pulls toward 0).
    pub spring_force_n: f64,
    /// Valve model.
    pub valve: ValveKind,
    /// Valve static gain.
    pub valve_gain: f64,
    /// Valve time constant, s.
    pub valve_time_constant_s: f64,
    /// Valve dead time, s (a second lag for the second-order model; the delay from vent for
    /// `vent_dead_time`).
    pub valve_dead_time_s: f64,
    /// `vent_dead_time`: the exhausting time constant, s.
    pub valve_exhaust_time_constant_s: f64,
    /// `vent_dead_time`: the line delay always in the loop, s.
    pub valve_line_delay_s: f64,
}

impl BoundPlant {
    /// The bound's model for a move in `direction` (+1 extends, -1 retracts).
    pub fn model(&self, direction: f64) -> BoundModel {
        let pressure = self.rig.max_pressure_pa * self.valve_gain.clamp(0.0, 1.0);
        let (extend, retract) = (
            pressure * self.rig.bore_area_m2(),
            pressure * self.rig.rod_side_area_m2(),
        );
        let side = usize::from(direction < 0.0);
        let (lags_s, dead_time_s) = match self.valve {
            ValveKind::Ideal => ([0.0, 0.0], 0.0),
            ValveKind::Fopdt => ([self.valve_time_constant_s, 0.0], self.valve_dead_time_s),
            ValveKind::SecondOrder => ([self.valve_time_constant_s, self.valve_dead_time_s], 0.0),
            // From rest both chambers are vented: the first force waits for the line and the
            // reopening; the braking chamber's can be commanded early (hidden), so only the
            // shorter lag is kept (a lower bound stays one).
            ValveKind::VentDeadTime => (
                [
                    self.valve_time_constant_s
                        .min(self.valve_exhaust_time_constant_s),
                    0.0,
                ],
                self.valve_dead_time_s + self.valve_line_delay_s,
            ),
        };
        let (accelerate_force_n, brake_force_n) = if side == 0 {
            (extend, retract)
        } else {
            (retract, extend)
        };
        BoundModel {
            mass_kg: self.mass_kg,
            accelerate_force_n,
            brake_force_n,
            viscous_ns_per_m: self.viscous_ns_per_m[side],
            coulomb_n: self.coulomb_n[side],
            static_n: self.static_n[side],
            constant_force_n: if side == 0 {
                -self.spring_force_n
            } else {
                self.spring_force_n
            },
            lags_s,
            dead_time_s,
        }
    }

    /// The time-optimal bound of a rest-to-rest move from `from_m` to `to_m`, s.
    ///
    /// The bound is a pure function of the plant's numbers and the move, and every run of a
    /// case (each seed of a campaign, each candidate of a tune: the gains do not enter it)
    /// asks for the same one, so the latest few are kept in a process-wide memo keyed by the
    /// bits of the model and the distance: a repeat costs a comparison instead of the search,
    /// and gives the same bits.
    pub fn time_optimal_s(&self, from_m: f64, to_m: f64) -> Option<f64> {
        let distance = to_m - from_m;
        let direction = if distance < 0.0 { -1.0 } else { 1.0 };
        let model = self.model(direction);
        let key = memo_key(&model, distance.abs());
        let lock = || BOUND_MEMO.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(found) = lock().find(&key) {
            return found;
        }
        // Computed outside the lock: other threads go on meanwhile.
        let bound = model.time_optimal_s(distance.abs());
        lock().insert(key, bound);
        bound
    }
}

/// How many bounds [`BoundPlant::time_optimal_s`] keeps (a campaign's cases are run case by
/// case or a few at once on the worker threads).
const MEMO_SLOTS: usize = 16;

/// The bits of a bound's inputs.
type MemoKey = [u64; 11];

fn memo_key(m: &BoundModel, distance_m: f64) -> MemoKey {
    [
        m.mass_kg,
        m.accelerate_force_n,
        m.brake_force_n,
        m.viscous_ns_per_m,
        m.coulomb_n,
        m.static_n,
        m.constant_force_n,
        m.lags_s[0],
        m.lags_s[1],
        m.dead_time_s,
        distance_m,
    ]
    .map(f64::to_bits)
}

/// The latest bounds, oldest overwritten first.
struct BoundMemo {
    entries: [Option<(MemoKey, Option<f64>)>; MEMO_SLOTS],
    next: usize,
}

impl BoundMemo {
    fn find(&self, key: &MemoKey) -> Option<Option<f64>> {
        self.entries
            .iter()
            .flatten()
            .find(|(k, _)| k == key)
            .map(|&(_, bound)| bound)
    }

    fn insert(&mut self, key: MemoKey, bound: Option<f64>) {
        if self.find(&key).is_none() {
            self.entries[self.next] = Some((key, bound));
            self.next = (self.next + 1) % MEMO_SLOTS;
        }
    }
}

static BOUND_MEMO: std::sync::Mutex<BoundMemo> = std::sync::Mutex::new(BoundMemo {
    entries: [None; MEMO_SLOTS],
    next: 0,
});

#[cfg(test)]
mod tests {
    use super::*;

    /// The memo gives what the search gives, bit for bit, for plants and moves that differ
    /// in one number, asked in turn and again after more than the memo holds.
    #[test]
    fn the_memo_gives_the_search_bit_for_bit() {
        let base = plant();
        let mut cases = Vec::new();
        for i in 0..(MEMO_SLOTS + 4) {
            let mut p = base;
            p.mass_kg *= 1.0 + 0.01 * i as f64;
            cases.push((p, 0.0, 0.0381));
            cases.push((p, 0.0381, 0.0));
        }
        let mut spring = base;
        spring.spring_force_n = 0.5;
        cases.push((spring, 0.0, 0.0381));
        cases.push((base, 0.01, 0.0381));
        for _ in 0..2 {
            for (p, from, to) in &cases {
                let distance: f64 = to - from;
                let direction = if distance < 0.0 { -1.0 } else { 1.0 };
                let direct = p.model(direction).time_optimal_s(distance.abs());
                let memo = p.time_optimal_s(*from, *to);
                assert!(direct.is_some());
                assert_eq!(memo.map(f64::to_bits), direct.map(f64::to_bits));
            }
        }
        // Distinct inputs gave distinct bounds (the key told them apart).
        let forward = |p: &BoundPlant| p.time_optimal_s(0.0, 0.0381).unwrap();
        assert_ne!(forward(&cases[0].0), forward(&cases[2].0));
        assert_ne!(forward(&base), forward(&spring));
    }

    fn row(x_m: f64, p1_pa: f64, p2_pa: f64) -> TraceRow {
        TraceRow {
            x_m,
            p1_pa,
            p2_pa,
            ..TraceRow::default()
        }
    }

    /// Filling chamber 1 at a fixed piston to P lets in `P V / P_atm`; venting it again lets
    /// nothing in; moving the piston at constant pressure lets in `(P + P_atm) A dx / P_atm`.
    #[test]
    fn air_of_a_fill_a_vent_and_a_move() {
        let rig = RigParameters::THESIS;
        let x = 0.05;
        let p = 300_000.0;
        let rows = [row(x, 0.0, 0.0), row(x, p, 0.0), row(x, 0.0, 0.0)];
        let fill = 1000.0 * p * rig.bore_area_m2() * x / ATMOSPHERE_PA;
        assert!((air_used_l(&rows, &rig, 0.0) - fill).abs() < 1e-12);
        let moved = [row(x, p, 0.0), row(x + 0.01, p, 0.0)];
        let expected = 1000.0 * (p * rig.bore_area_m2() * x) / ATMOSPHERE_PA
            + 1000.0 * (p + ATMOSPHERE_PA) * rig.bore_area_m2() * 0.01 / ATMOSPHERE_PA;
        assert!((air_used_l(&moved, &rig, 0.0) - expected).abs() < 1e-12);
        assert_eq!(air_used_l(&[], &rig, 0.0), 0.0);
    }

    /// The thesis rig with the fopdt valve (20 ms lag, 30 ms dead time).
    fn plant() -> BoundPlant {
        BoundPlant {
            rig: RigParameters::THESIS,
            mass_kg: 0.268,
            viscous_ns_per_m: [22.8; 2],
            coulomb_n: [0.8; 2],
            static_n: [0.9; 2],
            spring_force_n: 0.0,
            valve: ValveKind::Fopdt,
            valve_gain: 1.0,
            valve_time_constant_s: 0.02,
            valve_dead_time_s: 0.03,
            valve_exhaust_time_constant_s: 0.02,
            valve_line_delay_s: 0.0,
        }
    }

    #[test]
    fn bound_of_the_thesis_rig_both_ways() {
        let plant = plant();
        let forward = plant.time_optimal_s(0.0, 0.0381).unwrap();
        assert!((forward - 0.0872).abs() < 3e-4, "{forward}");
        // Backward the rod side accelerates (smaller area) and the bore brakes: slower.
        let backward = plant.time_optimal_s(0.0381, 0.0).unwrap();
        assert!(backward > forward);
    }
}
