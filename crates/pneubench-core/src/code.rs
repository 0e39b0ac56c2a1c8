//! Wire codes of the core's enums (`TryFrom<u8>`): an unknown byte is an error, never a
//! default.

use crate::control::Scheme;
use crate::supervisor::FaultCode;

/// A byte that is no code of the enum it was read as.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UnknownCode {
    /// What the byte was read as (`scheme`, `fault code`, ...).
    pub what: &'static str,
    /// The byte.
    pub code: u8,
}

impl UnknownCode {
    /// An unknown `code` of `what`.
    pub const fn new(what: &'static str, code: u8) -> Self {
        Self { what, code }
    }
}

impl core::fmt::Display for UnknownCode {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{} is no {} code", self.code, self.what)
    }
}

impl core::error::Error for UnknownCode {}

impl TryFrom<u8> for Scheme {
    type Error = UnknownCode;

    /// The scheme of its number (the thesis's 1, 2, 3; 4 the predictor scheme;
    /// [`Scheme::number`]).
    fn try_from(code: u8) -> Result<Self, UnknownCode> {
        Scheme::EVERY
            .into_iter()
            .find(|s| s.number() == code)
            .ok_or(UnknownCode::new("scheme", code))
    }
}

impl TryFrom<u8> for FaultCode {
    type Error = UnknownCode;

    /// The fault of its code (0 is [`FaultCode::None`], 1 to 12 the faults).
    fn try_from(code: u8) -> Result<Self, UnknownCode> {
        if code == FaultCode::None as u8 {
            return Ok(FaultCode::None);
        }
        FaultCode::ALL
            .into_iter()
            .find(|c| *c as u8 == code)
            .ok_or(UnknownCode::new("fault", code))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_code_round_trips_and_the_rest_are_errors() {
        for byte in 0..=255u8 {
            match Scheme::try_from(byte) {
                Ok(s) => assert_eq!(s.number(), byte),
                Err(e) => assert!(!(1..=4).contains(&byte) && e.code == byte),
            }
            match FaultCode::try_from(byte) {
                Ok(c) => assert_eq!(c as u8, byte),
                Err(e) => assert!(byte > 11 && e.what == "fault"),
            }
        }
    }
}
