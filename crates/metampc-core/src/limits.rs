//! The documented limits on every size that comes from a caller, a config or a file.
//!
//! Each size is checked against one of these constants *before* anything is allocated or looped
//! over, so that a hostile or corrupt input gets a [`LimitExceeded`] naming the limit instead of
//! an allocation failure (an abort), a wrapped multiplication or a loop that never ends. The
//! limits are far above anything the paper or a real controller needs (the paper's largest
//! network has 9 091 parameters, its longest episode 1 000 steps) and far below what would
//! exhaust a machine: one buffer is capped at [`MAX_ELEMENTS`] numbers (1 GiB of `f64`).
//!
//! | constant | bounds |
//! |---|---|
//! | [`MAX_LAYER_WIDTH`] | units in one layer of an MLP, widths of datasets |
//! | [`MAX_LAYERS`] | linear layers of an MLP |
//! | [`MAX_PARAMS`] | parameters of an MLP |
//! | [`MAX_DIM`] | state, input and output dimensions of models, plants and problems |
//! | [`MAX_HORIZON`] | shooting intervals of an MPC problem |
//! | [`MAX_SUBSTEPS`] | RK4 substeps per step |
//! | [`MAX_STEPS`] | simulated steps of an episode or a data collection (`duration / dt`) |
//! | [`MAX_ITERATIONS`] | optimizer steps, epochs, meta-iterations, solver iterations |
//! | [`MAX_COUNT`] | trials, tasks, tasks per batch, samples per set, sweep points |
//! | [`MAX_THREADS`] | worker threads |
//! | [`MAX_ELEMENTS`] | numbers in one buffer (capacity x width, horizon x dimension, ...) |
//! | [`MAX_FILE_BYTES`] | bytes of a weights file, dataset, checkpoint or recording read back |

/// Units in one layer of an MLP, and the width of a dataset's rows.
pub const MAX_LAYER_WIDTH: usize = 65_536;
/// Linear layers of an MLP.
pub const MAX_LAYERS: usize = 64;
/// Parameters of an MLP (512 MiB of `f64`).
pub const MAX_PARAMS: usize = 1 << 26;
/// State, input and output dimensions of models, plants and optimal control problems.
pub const MAX_DIM: usize = 1_024;
/// Shooting intervals of an optimal control problem.
pub const MAX_HORIZON: usize = 10_000;
/// RK4 substeps per integration step or shooting interval.
pub const MAX_SUBSTEPS: usize = 10_000;
/// Simulated steps of one episode or data collection: `duration / dt` must not exceed it.
pub const MAX_STEPS: usize = 10_000_000;
/// Optimizer steps, epochs, meta-iterations and solver iterations of one call.
pub const MAX_ITERATIONS: usize = 10_000_000;
/// Trials, tasks, tasks per batch, samples per set, sweep points.
pub const MAX_COUNT: usize = 1_000_000;
/// Worker threads of a pool.
pub const MAX_THREADS: usize = 1_024;
/// Numbers in one buffer (1 GiB of `f64`): capacity times width, horizon times dimension.
pub const MAX_ELEMENTS: usize = 1 << 27;

/// Bytes of one file read back (4 GiB).
pub const MAX_FILE_BYTES: u64 = 1 << 32;

/// A size above its documented limit.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("`{what}` = {value} exceeds the limit {limit} = {max} (see metampc_core::limits)")]
pub struct LimitExceeded {
    /// Which size.
    pub what: &'static str,
    /// The value given, as text (it may not fit a `usize`, or be a ratio such as `duration / dt`).
    pub value: String,
    /// Name of the limit's constant, e.g. `MAX_LAYER_WIDTH`.
    pub limit: &'static str,
    /// The limit's value.
    pub max: usize,
}

/// `Err` when `value > max`. `limit` names the constant, e.g. `at_most("steps", s, "MAX_ITERATIONS",
/// MAX_ITERATIONS)`; the shorthands below fill it in.
pub fn at_most(what: &'static str, value: usize, limit: &'static str, max: usize) -> Result<usize, LimitExceeded> {
    if value <= max { Ok(value) } else { Err(LimitExceeded { what, value: value.to_string(), limit, max }) }
}

macro_rules! shorthand {
    ($(#[$doc:meta])* $name:ident, $limit:ident) => {
        $(#[$doc])*
        pub fn $name(what: &'static str, value: usize) -> Result<usize, LimitExceeded> {
            at_most(what, value, stringify!($limit), $limit)
        }
    };
}

shorthand!(
    /// `value <= MAX_LAYER_WIDTH`.
    width, MAX_LAYER_WIDTH
);
shorthand!(
    /// `value <= MAX_DIM`.
    dim, MAX_DIM
);
shorthand!(
    /// `value <= MAX_HORIZON`.
    horizon, MAX_HORIZON
);
shorthand!(
    /// `value <= MAX_SUBSTEPS`.
    substeps, MAX_SUBSTEPS
);
shorthand!(
    /// `value <= MAX_STEPS`.
    steps, MAX_STEPS
);
shorthand!(
    /// `value <= MAX_ITERATIONS`.
    iterations, MAX_ITERATIONS
);
shorthand!(
    /// `value <= MAX_COUNT`.
    count, MAX_COUNT
);
shorthand!(
    /// `value <= MAX_THREADS`.
    threads, MAX_THREADS
);

/// The product of `factors` (capacity x width, say), `Err` when it exceeds [`MAX_ELEMENTS`] or
/// overflows: the size of a buffer checked before it is allocated.
pub fn elements(what: &'static str, factors: &[usize]) -> Result<usize, LimitExceeded> {
    let mut product: usize = 1;
    for &f in factors {
        match product.checked_mul(f) {
            Some(p) if p <= MAX_ELEMENTS => product = p,
            _ => {
                let text = factors.iter().map(|f| f.to_string()).collect::<Vec<_>>().join(" x ");
                // A zero factor later on makes the product 0: still a valid (empty) buffer.
                if factors.contains(&0) {
                    return Ok(0);
                }
                return Err(LimitExceeded { what, value: text, limit: "MAX_ELEMENTS", max: MAX_ELEMENTS });
            }
        }
    }
    Ok(product)
}

/// The number of steps of `dt` in `duration`, `ceil(duration / dt)` rounded to the nearest whole
/// number when within 1e-9 of it (so 5 s at 0.05 s is 100 steps), checked against
/// [`MAX_STEPS`]. Both must be finite, `duration >= 0` and `dt > 0`; a violation is reported as
/// a [`LimitExceeded`] whose value names the ratio.
pub fn steps_in(what: &'static str, duration: f64, dt: f64) -> Result<usize, LimitExceeded> {
    let ratio = duration / dt;
    let refuse =
        || LimitExceeded { what, value: format!("{duration} / {dt} = {ratio}"), limit: "MAX_STEPS", max: MAX_STEPS };
    if !(duration.is_finite() && dt.is_finite() && duration >= 0.0 && dt > 0.0 && ratio.is_finite()) {
        return Err(refuse());
    }
    if ratio > MAX_STEPS as f64 + 1.0 {
        return Err(refuse());
    }
    let nearest = ratio.round();
    let steps = if (ratio - nearest).abs() <= 1e-9 * nearest.max(1.0) { nearest } else { ratio.ceil() };
    if steps > MAX_STEPS as f64 {
        return Err(refuse());
    }
    Ok(steps as usize)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limits_name_the_size_and_the_constant() {
        assert_eq!(width("layer_sizes[1]", 65_536), Ok(65_536));
        let e = width("layer_sizes[1]", 1_000_000_000).unwrap_err();
        assert_eq!(e.limit, "MAX_LAYER_WIDTH");
        assert_eq!(
            e.to_string(),
            "`layer_sizes[1]` = 1000000000 exceeds the limit MAX_LAYER_WIDTH = 65536 (see metampc_core::limits)"
        );
        assert_eq!(threads("threads", 1 << 63).unwrap_err().limit, "MAX_THREADS");
        assert_eq!(count("tasks_per_batch", 1_000_000_000).unwrap_err().limit, "MAX_COUNT");
    }

    #[test]
    fn element_counts_refuse_overflow_and_large_products() {
        assert_eq!(elements("buffer", &[200, 11]), Ok(2_200));
        assert_eq!(elements("buffer", &[]), Ok(1));
        assert_eq!(elements("buffer", &[usize::MAX, 0]), Ok(0));
        assert!(elements("buffer", &[1_000_000_000_000, 11]).is_err());
        assert!(elements("buffer", &[usize::MAX, usize::MAX]).is_err());
        assert!(elements("buffer", &[MAX_ELEMENTS, 2]).is_err());
    }

    #[test]
    fn step_counts_refuse_huge_negative_and_non_finite_ratios() {
        assert_eq!(steps_in("duration", 5.0, 0.05), Ok(100));
        assert_eq!(steps_in("duration", 0.0, 0.05), Ok(0));
        assert_eq!(steps_in("duration", 0.12, 0.05), Ok(3));
        for (d, dt) in [(1e308, 0.05), (10.0, 1e-9), (-1.0, 0.05), (f64::NAN, 0.05), (1.0, 0.0), (1.0, -0.1)] {
            let e = steps_in("duration", d, dt).unwrap_err();
            assert_eq!(e.limit, "MAX_STEPS", "{d} / {dt}");
        }
        assert_eq!(steps_in("duration", f64::INFINITY, 0.05).unwrap_err().limit, "MAX_STEPS");
    }
}
