//! Shared foundations of metampc.
//!
//! Only what every other crate needs and nothing that knows about learning, control or simulation:
//! a portable, seedable random number generator ([`Rng`]) whose streams are identical on every
//! machine and independent of thread scheduling, so that "the same seeds give the same numbers"
//! holds for network initialization, MAML task splits, measurement noise and trial sampling alike.

mod rng;

pub use rng::{Rng, derive_seed};
