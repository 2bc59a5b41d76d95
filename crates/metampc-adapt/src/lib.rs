//! Online adaptation for metampc, the method of the paper assembled.
//!
//! - [`Labeler`] and [`SampleBuffer`]: residual labels from measured states (backward-difference
//!   acceleration minus the nominal one, paired with the pre-step state) in a ring buffer.
//! - [`Adapter`]: `E` full-batch Adam steps on the last `K` samples every `T_update` (or every
//!   step), inline or on a background thread, with guards that discard a bad update and keep
//!   the last good weights.
//! - [`AdaptiveController`]: the RTI solver over `nominal + MLP` with an adapter, in the paper's
//!   three variants ([`Variant`]).

mod adapter;
mod controller;
mod error;
mod label;

pub use adapter::{
    AdaptationEvent, Adapter, AdapterConfig, AdapterStats, LabelPairing, UpdateMode, UpdateOutcome, UpdateReport,
    UpdateSchedule,
};
pub use controller::{AdaptiveController, ControlReport, ControllerSettings, ModelInUse, Variant};
pub use error::{AdaptError, Result};
pub use label::{Labeler, SampleBuffer};
