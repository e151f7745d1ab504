//! Units. whirl computes in CGS throughout, as the paper does (cm, g, s, dyne, poise).
//! User-facing parameters carry their unit in their name (`_nm`, `_s`, `_dyne`, ...) and are
//! converted here, once, at the boundary.

/// Centimetres per nanometre.
pub const CM_PER_NM: f64 = 1e-7;

/// Converts nanometres to centimetres.
pub fn nm(x_nm: f64) -> f64 {
    x_nm * CM_PER_NM
}

/// Converts centimetres to nanometres.
pub fn to_nm(x_cm: f64) -> f64 {
    x_cm / CM_PER_NM
}

/// A parameter's value for the texts (ids, statuses, reports): exponent form to 12 significant
/// digits, trailing zeros dropped, so a bisection's midpoint reads `6.25e-12`, not the
/// `6.2499999999999994e-12` its sum's rounding leaves.
pub fn value_text(v: f64) -> String {
    let s = format!("{v:.11e}");
    match s.split_once('e') {
        Some((mantissa, exponent)) if mantissa.contains('.') => {
            let mantissa = mantissa.trim_end_matches('0').trim_end_matches('.');
            format!("{mantissa}e{exponent}")
        }
        _ => s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_value_text_drops_the_rounding_noise_of_a_midpoint_and_keeps_its_digits() {
        assert_eq!(value_text(0.5 * (5e-12 + 7.5e-12)), "6.25e-12");
        assert_eq!(value_text(1.8595000000000003e-12), "1.8595e-12");
        assert_eq!(value_text(1.779875e-12), "1.779875e-12");
        assert_eq!(value_text(2.0), "2e0");
        assert_eq!(value_text(-0.0086), "-8.6e-3");
        // Twelve significant digits: the midpoints of 30 halvings of a bracket stay apart.
        let (a, b) = (1.228e-12, 1.228e-12 * (1.0 + 2f64.powi(-30)));
        assert_ne!(value_text(a), value_text(0.5 * (a + b)));
        assert_eq!(value_text(f64::NAN), "NaN");
    }
}
