//! The input checks every crate makes, and their errors: one place for "a setting out of range",
//! "a buffer of the wrong length" and "a NaN where a number belongs", so that each crate's error
//! enum composes them with `#[from]` instead of declaring its own.
//!
//! A finiteness check names the index of the first offending entry: `x[index]` of the argument
//! as given, so a caller can point at it.

use crate::real::Real;
use crate::simd::{Kernel, active_path, run_on};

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
/// and NaN for NaN or infinity, and NaN survives the sums. Long slices (parameter and gradient
/// vectors, checked on every optimizer step) run on the widest instruction set the CPU has.
pub fn all_finite<T: Real>(values: &[T]) -> bool {
    if values.len() < DISPATCH_FROM {
        return AllFinite(values).run();
    }
    run_on(active_path(), AllFinite(values))
}

/// Below this length the scan costs less than choosing an instruction set for it.
const DISPATCH_FROM: usize = 256;

/// The scan of [`all_finite`], with sixteen independent sums so that the adds' latency is hidden.
struct AllFinite<'a, T>(&'a [T]);

impl<T: Real> Kernel for AllFinite<'_, T> {
    type Output = bool;
    #[inline(always)]
    fn run(self) -> bool {
        const LANES: usize = 16;
        let mut acc = [T::ZERO; LANES];
        let chunks = self.0.chunks_exact(LANES);
        let tail = chunks.remainder();
        for chunk in chunks {
            for j in 0..LANES {
                acc[j] += chunk[j] * T::ZERO;
            }
        }
        acc.iter().chain(tail).all(|v| v.is_finite())
    }
}

/// Copies `src` into `dst` and checks it in the same pass: `Err` naming the first non-finite
/// entry of `src` (then `dst` holds the copy all the same). For inputs that are copied anyway,
/// such as a batch into a network's workspace: one read of them instead of two.
///
/// # Panics
/// If the lengths differ (a caller's bug, not bad input).
pub fn copy_checked<T: Real>(what: &'static str, src: &[T], dst: &mut [T]) -> Result<(), NonFinite> {
    assert_eq!(src.len(), dst.len(), "copy_checked: lengths differ");
    let finite = if src.len() < DISPATCH_FROM {
        CopyFinite { src, dst }.run()
    } else {
        run_on(active_path(), CopyFinite { src, dst })
    };
    if finite { Ok(()) } else { check_finite(what, src) }
}

/// The pass of [`copy_checked`]: [`AllFinite`]'s sums over the values as they are copied.
struct CopyFinite<'a, 'b, T> {
    src: &'a [T],
    dst: &'b mut [T],
}

impl<T: Real> Kernel for CopyFinite<'_, '_, T> {
    type Output = bool;
    #[inline(always)]
    fn run(self) -> bool {
        const LANES: usize = 16;
        let mut acc = [T::ZERO; LANES];
        let chunks = self.src.chunks_exact(LANES);
        let tail = chunks.remainder();
        let mut out = self.dst.chunks_exact_mut(LANES);
        for (chunk, out) in chunks.zip(&mut out) {
            out.copy_from_slice(chunk);
            for j in 0..LANES {
                acc[j] += chunk[j] * T::ZERO;
            }
        }
        out.into_remainder().copy_from_slice(tail);
        acc.iter().chain(tail).all(|v| v.is_finite())
    }
}

/// `Err` naming the first non-finite entry of `values`.
pub fn check_finite<T: Real>(what: &'static str, values: &[T]) -> Result<(), NonFinite> {
    if all_finite(values) {
        return Ok(());
    }
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(NonFinite { what, index }),
        None => Ok(()),
    }
}

/// `Err` unless `values` holds exactly `expected` entries.
pub fn check_len<T>(what: &'static str, values: &[T], expected: usize) -> Result<(), LengthMismatch> {
    if values.len() == expected { Ok(()) } else { Err(LengthMismatch { what, expected, actual: values.len() }) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn copy_checked_copies_and_names_the_first_bad_index() {
        for len in [0, 5, 16, 300, 1000] {
            let src: Vec<f64> = (0..len).map(|i| i as f64 - 7.5).collect();
            let mut dst = vec![f64::NAN; len];
            assert_eq!(copy_checked("x", &src, &mut dst), Ok(()));
            assert_eq!(src, dst);
            if len > 3 {
                let mut bad = src.clone();
                bad[len - 2] = f64::INFINITY;
                bad[len - 1] = f64::NAN;
                assert_eq!(copy_checked("x", &bad, &mut dst), Err(NonFinite { what: "x", index: len - 2 }));
                assert_eq!(dst[len - 3], bad[len - 3]);
            }
        }
    }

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

    /// The dispatched scan (long slices) finds a single bad entry anywhere, on every path.
    #[test]
    fn long_scans_find_every_bad_entry_on_every_path() {
        use crate::simd::SimdPath;
        let n = 1_000;
        for path in SimdPath::ALL.into_iter().filter(|p| p.is_available()) {
            let mut v: Vec<f64> = (0..n).map(|i| (i as f64 - 500.0) * 1e300).collect();
            assert!(run_on(path, AllFinite(&v)), "{path}: all finite");
            for bad in [0, 15, 16, 500, n - 9, n - 1] {
                for value in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                    v[bad] = value;
                    assert!(!run_on(path, AllFinite(&v)), "{path}: {value} at {bad}");
                    v[bad] = 1.0;
                }
            }
        }
        let mut v = vec![1.0; n];
        v[777] = f64::NAN;
        assert_eq!(check_finite("p", &v), Err(NonFinite { what: "p", index: 777 }));
    }
}
