//! Typed errors and the validation helpers every settings struct uses.
//!
//! A configuration error always names the offending field (as a dotted path,
//! e.g. `nmpc.horizon`) and states the allowed range, so a user can fix the
//! file without reading the code.

use std::fmt;

/// A setting outside its allowed range.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigError {
    /// Dotted path of the field, e.g. `model.mass` or `nmpc.q[3]`.
    pub field: String,
    /// What is wrong and what is allowed.
    pub message: String,
}

impl ConfigError {
    pub fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            message: message.into(),
        }
    }

    /// Prefix the field with the name of the enclosing section.
    pub fn within(mut self, section: &str) -> Self {
        self.field = format!("{section}.{}", self.field);
        self
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "invalid `{}`: {}", self.field, self.message)
    }
}

impl std::error::Error for ConfigError {}

/// Errors of the library's fallible operations.
#[derive(Debug, Clone, PartialEq)]
pub enum Error {
    /// A setting is out of range.
    Config(ConfigError),
    /// A planning or optimisation problem has no solution (message says which constraint).
    Infeasible(String),
    /// A numerical solver failed (status or non-finite numbers).
    Solver(String),
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Config(e) => e.fmt(f),
            Error::Infeasible(m) => write!(f, "infeasible: {m}"),
            Error::Solver(m) => write!(f, "solver failure: {m}"),
        }
    }
}

impl std::error::Error for Error {}

impl From<ConfigError> for Error {
    fn from(e: ConfigError) -> Self {
        Error::Config(e)
    }
}

/// The first of `rules` (a field and whether its rule holds) that fails, as an
/// error naming the field with `message`; `Ok` if all hold. For the checks of
/// restored run-time memory, where each rule is one invariant of a run.
pub fn first_broken<F: Into<String>>(
    rules: impl IntoIterator<Item = (F, bool)>,
    message: &str,
) -> Result<(), ConfigError> {
    match rules.into_iter().find(|(_, ok)| !ok) {
        Some((field, _)) => Err(ConfigError::new(field, message)),
        None => Ok(()),
    }
}

/// Whether every entry is finite (restored states and times).
pub fn all_finite(values: &[f64]) -> bool {
    values.iter().all(|v| v.is_finite())
}

/// `value` must be finite.
pub fn finite(field: &str, value: f64) -> Result<(), ConfigError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(ConfigError::new(
            field,
            format!("must be finite, got {value}"),
        ))
    }
}

/// `value` must be finite and > 0.
pub fn positive(field: &str, value: f64) -> Result<(), ConfigError> {
    finite(field, value)?;
    if value > 0.0 {
        Ok(())
    } else {
        Err(ConfigError::new(field, format!("must be > 0, got {value}")))
    }
}

/// `value` must be finite and >= 0.
pub fn non_negative(field: &str, value: f64) -> Result<(), ConfigError> {
    finite(field, value)?;
    if value >= 0.0 {
        Ok(())
    } else {
        Err(ConfigError::new(
            field,
            format!("must be >= 0, got {value}"),
        ))
    }
}

/// `value` must lie in the closed interval `[lo, hi]`.
pub fn in_range(field: &str, value: f64, lo: f64, hi: f64) -> Result<(), ConfigError> {
    finite(field, value)?;
    if (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(ConfigError::new(
            field,
            format!("must be in [{lo}, {hi}], got {value}"),
        ))
    }
}

/// `value` must lie in the open interval `(lo, hi)`.
pub fn in_open_range(field: &str, value: f64, lo: f64, hi: f64) -> Result<(), ConfigError> {
    finite(field, value)?;
    if value > lo && value < hi {
        Ok(())
    } else {
        Err(ConfigError::new(
            field,
            format!("must be in ({lo}, {hi}), got {value}"),
        ))
    }
}

/// Every entry of `values` must be finite and > 0 (diagonal weights, for example).
pub fn all_positive(field: &str, values: &[f64]) -> Result<(), ConfigError> {
    for (i, &v) in values.iter().enumerate() {
        positive(&format!("{field}[{i}]"), v)?;
    }
    Ok(())
}

/// Every entry of `values` must be finite and >= 0.
pub fn all_non_negative(field: &str, values: &[f64]) -> Result<(), ConfigError> {
    for (i, &v) in values.iter().enumerate() {
        non_negative(&format!("{field}[{i}]"), v)?;
    }
    Ok(())
}

/// Integer `value` must lie in `[lo, hi]`.
pub fn int_in_range(field: &str, value: usize, lo: usize, hi: usize) -> Result<(), ConfigError> {
    if (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(ConfigError::new(field, int_range_message(lo, hi, value)))
    }
}

/// [`int_in_range`]'s message, for a value that cannot reach it: a signed
/// integer from outside (an FMU parameter) that would wrap as a `usize`.
pub fn int_range_message(lo: usize, hi: usize, value: impl std::fmt::Display) -> String {
    format!("must be an integer in [{lo}, {hi}], got {value}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_field_and_range() {
        let e = positive("mass", -1.0).unwrap_err().within("model");
        assert_eq!(e.field, "model.mass");
        assert_eq!(e.to_string(), "invalid `model.mass`: must be > 0, got -1");
        let e = in_range("sigma", f64::NAN, 0.0, 1.0).unwrap_err();
        assert!(e.message.contains("finite"));
        let e = all_positive("q", &[1.0, 0.0]).unwrap_err();
        assert_eq!(e.field, "q[1]");
        assert!(int_in_range("n", 0, 1, 100).is_err());
        assert!(in_open_range("g", 1.0, 0.0, 1.0).is_err());
        assert!(non_negative("d", 0.0).is_ok());
    }
}
