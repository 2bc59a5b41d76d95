//! Cancellation of the long computations (training, meta-training, data collection, the
//! experiments): the caller hands in an [`Interrupt`] and the long loops ask it, between units
//! of work that take well under 100 ms, whether to stop; if so they return [`Interrupted`]
//! (composed into each crate's error enum) and leave nothing half-written: files are only ever
//! written by a safe replace, and a meta-training restarts from its last checkpoint.
//!
//! Asking is cheap (an atomic load for a [`Flag`], a clock read for a [`Deadline`]), so loops
//! ask once per iteration. Whoever owns the flag decides when to set it: the Python bindings
//! set it from the calling thread when Python reports a signal (Ctrl-C), the command-line tools
//! never do. A [`Deadline`] is the same question asked of the clock: the MPC's step budget
//! stops a linearization with it.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Whether the computation should stop. Implementations must be cheap and callable from any
/// thread (the parallel stages ask from their worker threads).
pub trait Interrupt: Sync {
    /// `true` once the caller asked the computation to stop.
    fn requested(&self) -> bool;

    /// `Err(Interrupted)` once [`Interrupt::requested`].
    fn check(&self) -> Result<(), Interrupted> {
        if self.requested() { Err(Interrupted) } else { Ok(()) }
    }
}

/// Never interrupts: the default of every computation that takes no [`Interrupt`].
#[derive(Clone, Copy, Debug, Default)]
pub struct Never;

impl Interrupt for Never {
    fn requested(&self) -> bool {
        false
    }
}

/// An interrupt set once, from any thread, by whoever owns it.
#[derive(Debug, Default)]
pub struct Flag(AtomicBool);

impl Flag {
    /// A flag not set.
    pub fn new() -> Self {
        Self::default()
    }

    /// Asks the computations that poll this flag to stop.
    pub fn set(&self) {
        self.0.store(true, Ordering::Release);
    }
}

impl Interrupt for Flag {
    fn requested(&self) -> bool {
        self.0.load(Ordering::Acquire)
    }
}

/// Interrupts once the monotonic clock reaches an instant (never, for `None`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Deadline(pub Option<Instant>);

impl Deadline {
    /// `seconds` from now; none for an infinite `seconds` or one past what `Instant` can hold.
    /// `seconds` must not be negative or NaN (callers validate their settings): those give none.
    pub fn after(seconds: f64) -> Self {
        Self::after_from(Instant::now(), seconds)
    }

    /// `seconds` after `start` (see [`Deadline::after`]).
    pub fn after_from(start: Instant, seconds: f64) -> Self {
        Self(Duration::try_from_secs_f64(seconds).ok().and_then(|d| start.checked_add(d)))
    }

    /// The earlier of the two (none only if both are none).
    pub fn min(self, other: Deadline) -> Self {
        match (self.0, other.0) {
            (Some(a), Some(b)) => Self(Some(a.min(b))),
            (a, b) => Self(a.or(b)),
        }
    }

    /// Whether the deadline has passed.
    pub fn passed(&self) -> bool {
        self.0.is_some_and(|d| Instant::now() >= d)
    }

    /// Seconds left (0 once passed, infinite for none).
    pub fn remaining(&self) -> f64 {
        self.0.map_or(f64::INFINITY, |d| d.saturating_duration_since(Instant::now()).as_secs_f64())
    }
}

impl Interrupt for Deadline {
    fn requested(&self) -> bool {
        self.passed()
    }
}

/// A computation stopped because its caller asked it to (see [`Interrupt`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("interrupted: the computation was stopped at the caller's request before it finished")]
pub struct Interrupted;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_flag_interrupts_once_set_and_never_does_not() {
        let flag = Flag::new();
        assert_eq!(flag.check(), Ok(()));
        std::thread::scope(|s| {
            s.spawn(|| flag.set());
        });
        assert!(flag.requested());
        assert_eq!(flag.check(), Err(Interrupted));
        assert_eq!(Never.check(), Ok(()));
        let dynamic: &dyn Interrupt = &flag;
        assert!(dynamic.check().is_err());
    }

    #[test]
    fn a_deadline_interrupts_once_passed_and_saturates_instead_of_overflowing() {
        let start = Instant::now();
        let soon = Deadline::after_from(start, 0.05);
        assert_eq!(soon.0, Some(start + Duration::from_millis(50)));
        assert!(Deadline::after_from(start, 0.0).passed());
        assert_eq!(Deadline::after(f64::INFINITY), Deadline(None));
        assert_eq!(Deadline::after(1e300), Deadline(None), "past what Instant holds");
        assert_eq!(Deadline::after(f64::NAN), Deadline(None));
        assert_eq!(Deadline(None).remaining(), f64::INFINITY);
        assert!(!Deadline(None).passed() && Deadline(None).check().is_ok());
        let later = Deadline::after_from(start, 10.0);
        assert_eq!(soon.min(later), soon);
        assert_eq!(later.min(Deadline(None)), later);
        assert_eq!(Deadline(None).min(soon), soon);
        assert!(later.remaining() > 9.0 && later.remaining() <= 10.0);
        while !soon.passed() {
            std::hint::spin_loop();
        }
        assert_eq!(soon.check(), Err(Interrupted));
        assert_eq!(soon.remaining(), 0.0);
    }
}
