//! Open-loop pressure programs for identification experiments (run by the board's `olrn`).
//!
//! One chamber follows the program's pressure; the other is vented. Three kinds:
//!
//! - step: `from_pa` until `change_s`, then `to_pa`;
//! - ramp: linear from `from_pa` at 0 to `to_pa` at `duration_s` (held after);
//! - PRBS: a pseudo-random binary sequence between `from_pa` (bit 0) and `to_pa` (bit 1), one
//!   bit every `change_s`, from the PRBS-9 generator x^9 + x^5 + 1 started at state 0x1ff
//!   (period 511 bits); bit `n` is the generator's most significant bit after `n` shifts.

use crate::code::UnknownCode;

/// Which chamber a program drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Chamber {
    /// Chamber 1 (the bore side: pressure extends the rod).
    One,
    /// Chamber 2 (the rod side: pressure retracts the rod).
    Two,
}

impl Chamber {
    /// The wire code (1, 2).
    pub fn code(self) -> u8 {
        match self {
            Chamber::One => 1,
            Chamber::Two => 2,
        }
    }
}

impl TryFrom<u8> for Chamber {
    type Error = UnknownCode;

    fn try_from(code: u8) -> Result<Self, UnknownCode> {
        match code {
            1 => Ok(Chamber::One),
            2 => Ok(Chamber::Two),
            _ => Err(UnknownCode::new("chamber", code)),
        }
    }
}

/// The shape of a program's pressure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ProgramKind {
    /// A step from `from_pa` to `to_pa` at `change_s`.
    Step,
    /// A ramp from `from_pa` to `to_pa` over the duration.
    Ramp,
    /// PRBS-9 between `from_pa` and `to_pa`, one bit every `change_s`.
    Prbs,
}

impl ProgramKind {
    /// The wire code (1 step, 2 ramp, 3 PRBS).
    pub fn code(self) -> u8 {
        match self {
            ProgramKind::Step => 1,
            ProgramKind::Ramp => 2,
            ProgramKind::Prbs => 3,
        }
    }
}

impl TryFrom<u8> for ProgramKind {
    type Error = UnknownCode;

    fn try_from(code: u8) -> Result<Self, UnknownCode> {
        match code {
            1 => Ok(ProgramKind::Step),
            2 => Ok(ProgramKind::Ramp),
            3 => Ok(ProgramKind::Prbs),
            _ => Err(UnknownCode::new("open-loop program kind", code)),
        }
    }
}

/// An open-loop pressure program for identification experiments.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OpenLoopProgram {
    /// Chamber driven; the other is vented.
    pub chamber: Chamber,
    /// The program's shape.
    pub kind: ProgramKind,
    /// Pressure at the start (PRBS: bit 0), Pa.
    pub from_pa: f64,
    /// Pressure after the step, at the end of the ramp (PRBS: bit 1), Pa.
    pub to_pa: f64,
    /// Step time (PRBS: bit time), s.
    pub change_s: f64,
    /// Length of the program, s.
    pub duration_s: f64,
}

impl OpenLoopProgram {
    /// The chamber pressures at `t_s`, Pa ([chamber 1, chamber 2]).
    pub fn pressures_at(&self, t_s: f64) -> [f64; 2] {
        let p = match self.kind {
            ProgramKind::Prbs => {
                let bits = if self.change_s > 0.0 {
                    libm::floor(t_s / self.change_s) as u32
                } else {
                    0
                };
                if prbs9_bit(bits) {
                    self.to_pa
                } else {
                    self.from_pa
                }
            }
            ProgramKind::Step => {
                if t_s >= self.change_s {
                    self.to_pa
                } else {
                    self.from_pa
                }
            }
            ProgramKind::Ramp => {
                let fraction = if self.duration_s > 0.0 {
                    (t_s / self.duration_s).clamp(0.0, 1.0)
                } else {
                    1.0
                };
                self.from_pa + (self.to_pa - self.from_pa) * fraction
            }
        };
        match self.chamber {
            Chamber::One => [p, 0.0],
            Chamber::Two => [0.0, p],
        }
    }
}

/// Bit `n` of the PRBS-9 sequence (x^9 + x^5 + 1) from state 0x1ff; period 511.
pub fn prbs9_bit(n: u32) -> bool {
    let mut state: u16 = 0x1ff;
    for _ in 0..n % 511 {
        let feedback = ((state >> 8) ^ (state >> 4)) & 1;
        state = ((state << 1) | feedback) & 0x1ff;
    }
    state & 0x100 != 0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_round_trip_and_unknown_codes_are_errors() {
        for c in [Chamber::One, Chamber::Two] {
            assert_eq!(Chamber::try_from(c.code()), Ok(c));
        }
        for k in [ProgramKind::Step, ProgramKind::Ramp, ProgramKind::Prbs] {
            assert_eq!(ProgramKind::try_from(k.code()), Ok(k));
        }
        assert!(Chamber::try_from(0).is_err() && Chamber::try_from(3).is_err());
        assert!(ProgramKind::try_from(0).is_err() && ProgramKind::try_from(4).is_err());
    }

    /// A maximal-length 9-bit LFSR: period 511, 256 ones and 255 zeros per period.
    #[test]
    fn prbs9_is_maximal_length() {
        let ones = (0..511).filter(|&n| prbs9_bit(n)).count();
        assert_eq!(ones, 256);
        assert!((0..511).all(|n| prbs9_bit(n) == prbs9_bit(n + 511)));
    }

    #[test]
    fn step_and_ramp_shapes() {
        let step = OpenLoopProgram {
            chamber: Chamber::Two,
            kind: ProgramKind::Step,
            from_pa: 1e5,
            to_pa: 3e5,
            change_s: 0.5,
            duration_s: 1.0,
        };
        assert_eq!(step.pressures_at(0.49), [0.0, 1e5]);
        assert_eq!(step.pressures_at(0.5), [0.0, 3e5]);
        let ramp = OpenLoopProgram {
            chamber: Chamber::One,
            kind: ProgramKind::Ramp,
            ..step
        };
        assert_eq!(ramp.pressures_at(0.5), [2e5, 0.0]);
        assert_eq!(ramp.pressures_at(2.0), [3e5, 0.0]);
    }
}
