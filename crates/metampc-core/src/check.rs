//! The input checks every crate makes, and their errors: one place for "a setting out of range",
//! "a buffer of the wrong length" and "a NaN where a number belongs", so that each crate's error
//! enum composes them with `#[from]` instead of declaring its own.
//!
//! A finiteness check names the index of the first offending entry: `x[index]` of the argument
//! as given, so a caller can point at it.

/// A setting outside its valid range.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("invalid setting `{name}`: {reason}")]
pub struct InvalidSetting {
    /// Name of the setting.
    pub name: &'static str,
    /// Why it is refused, with the value where that helps.
    pub reason: String,
}

impl InvalidSetting {
    /// `name` refused for `reason`.
    pub fn new(name: &'static str, reason: impl Into<String>) -> Self {
        Self { name, reason: reason.into() }
    }
    /// `name = value` refused: the reason reads `"{value} {rule}"` (e.g. `"-1 must be positive"`).
    pub fn value(name: &'static str, value: impl std::fmt::Display, rule: &str) -> Self {
        Self { name, reason: format!("{value} {rule}") }
    }
}

/// A buffer of the wrong length.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{what}: expected length {expected}, got {actual}")]
pub struct LengthMismatch {
    /// Which argument.
    pub what: &'static str,
    /// Length needed.
    pub expected: usize,
    /// Length given.
    pub actual: usize,
}

/// A NaN or infinity where only finite numbers make sense.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{what} contains a non-finite value (NaN or inf) at index {index}")]
pub struct NonFinite {
    /// Which argument.
    pub what: &'static str,
    /// Position of the first non-finite entry in that argument.
    pub index: usize,
}

/// True when every entry is finite. Branch-free so it vectorizes: `x * 0` is 0 for finite `x`
/// and NaN for NaN or infinity, and NaN survives the sums.
pub fn all_finite(values: &[f64]) -> bool {
    let mut acc = [0.0f64; 8];
    let chunks = values.chunks_exact(8);
    let tail = chunks.remainder();
    for chunk in chunks {
        for j in 0..8 {
            acc[j] += chunk[j] * 0.0;
        }
    }
    acc.iter().chain(tail).all(|v| v.is_finite())
}

/// `Err` naming the first non-finite entry of `values`.
pub fn check_finite(what: &'static str, values: &[f64]) -> Result<(), NonFinite> {
    if all_finite(values) {
        return Ok(());
    }
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(NonFinite { what, index }),
        None => Ok(()),
    }
}

/// `Err` unless `values` holds exactly `expected` entries.
pub fn check_len(what: &'static str, values: &[f64], expected: usize) -> Result<(), LengthMismatch> {
    if values.len() == expected { Ok(()) } else { Err(LengthMismatch { what, expected, actual: values.len() }) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checks_name_the_argument_and_the_first_bad_index() {
        let mut v = vec![0.0; 19];
        assert!(check_finite("x", &v).is_ok());
        v[17] = f64::NAN;
        v[18] = f64::INFINITY;
        assert_eq!(check_finite("x", &v), Err(NonFinite { what: "x", index: 17 }));
        v[3] = f64::NEG_INFINITY;
        assert_eq!(check_finite("x", &v).unwrap_err().index, 3);
        assert_eq!(check_len("u", &v, 4), Err(LengthMismatch { what: "u", expected: 4, actual: 19 }));
        assert!(check_len("u", &v, 19).is_ok());
        assert_eq!(
            InvalidSetting::value("lr", -1.0, "must be positive").to_string(),
            "invalid setting `lr`: -1 must be positive"
        );
    }
}
