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
