//! Units at the edges. pneubench is SI inside; the thesis speaks in inches and psi.

/// Metres in one inch (exact).
pub const METRES_PER_INCH: f64 = 0.0254;
/// Pascals in one psi (exact to the definition 1 lbf/in²).
pub const PASCALS_PER_PSI: f64 = 6_894.757_293_168_361;
/// Millimetres in one metre.
pub const MM_PER_M: f64 = 1000.0;

/// Inches to metres.
pub fn inch_to_m(inch: f64) -> f64 {
    inch * METRES_PER_INCH
}

/// Metres to inches.
pub fn m_to_inch(m: f64) -> f64 {
    m / METRES_PER_INCH
}

/// psi to pascals.
pub fn psi_to_pa(psi: f64) -> f64 {
    psi * PASCALS_PER_PSI
}

/// Pascals to psi.
pub fn pa_to_psi(pa: f64) -> f64 {
    pa / PASCALS_PER_PSI
}

/// Millimetres to metres.
pub fn mm_to_m(mm: f64) -> f64 {
    mm / MM_PER_M
}

/// Metres to millimetres.
pub fn m_to_mm(m: f64) -> f64 {
    m * MM_PER_M
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thesis_steps_in_mm() {
        assert!((m_to_mm(inch_to_m(0.25)) - 6.35).abs() < 1e-12);
        assert!((m_to_mm(inch_to_m(1.5)) - 38.1).abs() < 1e-12);
        assert!((m_to_mm(inch_to_m(2.75)) - 69.85).abs() < 1e-12);
    }

    #[test]
    fn hundred_psi_is_689_kpa() {
        assert!((psi_to_pa(100.0) - 689_475.7).abs() < 0.1);
        assert!((pa_to_psi(psi_to_pa(35.0)) - 35.0).abs() < 1e-12);
    }
}
