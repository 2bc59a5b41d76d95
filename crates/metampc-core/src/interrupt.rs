//! Cancellation of the long computations (training, meta-training, data collection, the
//! experiments): the caller hands in an [`Interrupt`] and the long loops ask it, between units
//! of work that take well under 100 ms, whether to stop; if so they return [`Interrupted`]
//! (composed into each crate's error enum) and leave nothing half-written: files are only ever
//! written by a safe replace, and a meta-training restarts from its last checkpoint.
//!
//! Asking is cheap (an atomic load for a [`Flag`]), so loops ask once per iteration. Whoever
//! owns the flag decides when to set it: the Python bindings set it from the calling thread
//! when Python reports a signal (Ctrl-C), the command-line tools never do.

use std::sync::atomic::{AtomicBool, Ordering};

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
}
