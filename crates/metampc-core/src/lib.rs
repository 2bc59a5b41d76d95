//! Shared foundations of metampc.
//!
//! Only what every other crate needs and nothing that knows about learning, control or simulation:
//! - the input checks and their errors ([`check`]), composed into each crate's error enum, and
//!   the kinds every error falls into ([`ErrorKind`]);
//! - the cancellation hook of the long computations ([`interrupt`]);
//! - atomic saves that replace only regular files, and the files' checksum ([`files`]);
//! - the documented limits on every size from a caller, a config or a file ([`limits`]);
//! - the one small dense product the models and the QP share ([`matmul`]);
//! - the two floating-point types the networks compute in ([`Real`], [`Dtype`]);
//! - the run-time choice of instruction set for the hot kernels ([`simd`]);
//! - a portable, seedable random number generator ([`Rng`]) whose streams are identical on every
//!   machine and independent of thread scheduling, so that "the same seeds give the same numbers"
//!   holds for network initialization, MAML task splits, measurement noise and trial sampling.

pub mod check;
pub mod files;
pub mod interrupt;
mod kind;
pub mod limits;
mod linalg;
pub mod real;
mod rng;
pub mod simd;

pub use check::{InvalidSetting, LengthMismatch, NonFinite, all_finite, check_finite, check_len, copy_checked};
pub use files::FileError;
pub use interrupt::{Deadline, Interrupt, Interrupted};
pub use kind::ErrorKind;
pub use limits::LimitExceeded;
pub use linalg::matmul;
pub use real::{Dtype, Real};
pub use rng::{Rng, derive_seed};
