//! Parameter errors and checks: the ground floor every part of the physics reports bad input
//! with. The library's top-level error, which wraps this one, is [`crate::workflow::error::Error`].

use thiserror::Error;

/// A parameter outside its allowed range.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("parameter `{name}` = {value} is not allowed: {allowed}")]
pub struct ParamError {
    /// The parameter's name as the user writes it (with its unit suffix).
    pub name: String,
    /// The offending value, as written.
    pub value: String,
    /// What would be valid, e.g. "must be > 0 and < outer_radius_nm = 11.5".
    pub allowed: String,
}

impl ParamError {
    /// A parameter error for `name` with value `value` and the valid range `allowed`.
    pub fn new(
        name: impl Into<String>,
        value: impl std::fmt::Display,
        allowed: impl Into<String>,
    ) -> Self {
        ParamError {
            name: name.into(),
            value: value.to_string(),
            allowed: allowed.into(),
        }
    }
}

/// Checks that `value` is finite and strictly positive.
pub fn require_positive(name: &str, value: f64) -> Result<f64, ParamError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(ParamError::new(name, value, "must be a finite number > 0"))
    }
}

/// Checks that `value` is finite and not negative.
pub fn require_non_negative(name: &str, value: f64) -> Result<f64, ParamError> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(ParamError::new(name, value, "must be a finite number >= 0"))
    }
}
