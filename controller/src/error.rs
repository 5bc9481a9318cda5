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

/// Whether `a` and `b` hold the same doubles bit for bit (a restored copy of
/// what the settings fix must be that, not merely close).
pub fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

/// A number for a message: plain where that is short, else in exponent form
/// (`1e300`, not three hundred digits).
fn show(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && a.is_finite() && !(1e-6..1e9).contains(&a) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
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

/// Upper bound of every cost weight and slack penalty: far above any tuning
/// (the paper's largest is 1e7), low enough that a cost of states of 1e4 stays
/// finite.
pub const MAX_WEIGHT: f64 = 1e12;

/// Upper bound of the feedback gains (the defaults are at most 5e3).
pub const MAX_GAIN: f64 = 1e9;

/// `value` must lie in `(0, hi]`. Every setting has an upper bound: an
/// unbounded one let `1e300` through to overflow in the solver.
pub fn positive(field: &str, value: f64, hi: f64) -> Result<(), ConfigError> {
    if value.is_finite() && value > 0.0 && value <= hi {
        Ok(())
    } else {
        Err(ConfigError::new(
            field,
            format!("must be in (0, {}], got {}", show(hi), show(value)),
        ))
    }
}

/// `value` must lie in `[0, hi]`.
pub fn non_negative(field: &str, value: f64, hi: f64) -> Result<(), ConfigError> {
    in_range(field, value, 0.0, hi)
}

/// `value` must lie in the closed interval `[lo, hi]` (finite bounds; a NaN or
/// infinite value is refused with the range in the message).
pub fn in_range(field: &str, value: f64, lo: f64, hi: f64) -> Result<(), ConfigError> {
    if value.is_finite() && (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(ConfigError::new(
            field,
            format!(
                "must be in [{}, {}], got {}",
                show(lo),
                show(hi),
                show(value)
            ),
        ))
    }
}

/// `value` must lie in the open interval `(lo, hi)`.
pub fn in_open_range(field: &str, value: f64, lo: f64, hi: f64) -> Result<(), ConfigError> {
    if value.is_finite() && value > lo && value < hi {
        Ok(())
    } else {
        Err(ConfigError::new(
            field,
            format!(
                "must be in ({}, {}), got {}",
                show(lo),
                show(hi),
                show(value)
            ),
        ))
    }
}

/// Every entry of `values` must lie in `(0, hi]` (diagonal weights, for example).
pub fn all_positive(field: &str, values: &[f64], hi: f64) -> Result<(), ConfigError> {
    for (i, &v) in values.iter().enumerate() {
        positive(&format!("{field}[{i}]"), v, hi)?;
    }
    Ok(())
}

/// Every entry of `values` must lie in `[0, hi]`.
pub fn all_non_negative(field: &str, values: &[f64], hi: f64) -> Result<(), ConfigError> {
    for (i, &v) in values.iter().enumerate() {
        non_negative(&format!("{field}[{i}]"), v, hi)?;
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
        let e = positive("mass", -1.0, 1e7).unwrap_err().within("model");
        assert_eq!(e.field, "model.mass");
        assert_eq!(
            e.to_string(),
            "invalid `model.mass`: must be in (0, 10000000], got -1"
        );
        // Non-finite values and values past the upper bound are told the range too.
        for (v, shown) in [(f64::NAN, "NaN"), (f64::INFINITY, "inf"), (1e300, "1e300")] {
            let e = positive("u_max", v, 1e6).unwrap_err();
            assert_eq!(e.message, format!("must be in (0, 1000000], got {shown}"));
        }
        let e = positive("w", -2.5e-9, 1e12).unwrap_err();
        assert_eq!(e.message, "must be in (0, 1e12], got -2.5e-9");
        let e = in_range("sigma", f64::NAN, 0.0, 1.0).unwrap_err();
        assert_eq!(e.message, "must be in [0, 1], got NaN");
        let e = all_positive("q", &[1.0, 0.0], 1e12).unwrap_err();
        assert_eq!(e.field, "q[1]");
        assert!(int_in_range("n", 0, 1, 100).is_err());
        assert!(in_open_range("g", 1.0, 0.0, 1.0).is_err());
        assert!(in_open_range("g", f64::NAN, 0.0, 1.0).is_err());
        assert!(non_negative("d", 0.0, 1.0).is_ok());
        assert!(non_negative("d", 1.5, 1.0).is_err());
    }
}
