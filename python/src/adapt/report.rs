//! What the adapter and the controller report: `UpdateOutcome`, `UpdateReport`,
//! `AdaptationEvent`, `AdapterStats`, `ModelInUse`, `ControlReport`.

// Enum members are named in Python's UPPER_CASE style.
#![allow(non_camel_case_types, clippy::upper_case_acronyms)]

use metampc::adapt::{self as adapt, AdaptationEvent, ModelInUse, UpdateOutcome};
use pyo3::prelude::*;

use crate::convert::py_bool;
use crate::mpc::{PyQpFailure, PyStepReport};

mirror_enum! {
    /// How an update ended (`UpdateReport.outcome`).
    "UpdateOutcome": PyUpdateOutcome <=> UpdateOutcome {
        /// The new weights were kept.
        ACCEPTED = Accepted,
        /// A loss or gradient was not finite; the last good weights were kept.
        REJECTED_NON_FINITE = RejectedNonFinite,
        /// The batch loss grew by more than `max_loss_ratio`; the last good weights
        /// were kept.
        REJECTED_WORSE = RejectedWorse,
    }
}

py_report! {
    /// One fine-tuning update.
    "UpdateReport": PyUpdateReport from adapt::UpdateReport {
        /// Batch loss before the update.
        loss_before: f64,
        /// Batch loss after it.
        loss_after: f64,
        /// Samples in the batch.
        samples: usize,
        /// Adam steps taken.
        epochs: usize,
        /// How it ended.
        outcome: PyUpdateOutcome,
        /// Controller time (s) of the step whose samples it used.
        time: f64,
    }
    repr(s) format!(
        "UpdateReport(loss_before={:.4e}, loss_after={:.4e}, samples={}, accepted={})",
        s.loss_before,
        s.loss_after,
        s.samples,
        py_bool(s.outcome == PyUpdateOutcome::ACCEPTED)
    );
}

py_report! {
    /// What the adapter did in one control step.
    "AdaptationEvent": PyAdaptationEvent {
        /// New weights reached the controller at the start of this step.
        weights_arrived: bool,
        /// An update that finished this step.
        update: Option<PyUpdateReport>,
        /// A background update started this step.
        update_started: bool,
    }
    repr(s) format!(
        "AdaptationEvent(weights_arrived={}, update={}, update_started={})",
        py_bool(s.weights_arrived),
        s.update.map_or("None".into(), |u| u.__repr__()),
        py_bool(s.update_started)
    );
}

impl From<AdaptationEvent> for PyAdaptationEvent {
    fn from(e: AdaptationEvent) -> Self {
        Self { weights_arrived: e.weights_arrived, update: e.update.map(Into::into), update_started: e.update_started }
    }
}

py_report! {
    /// Counts of an adapter's updates.
    "AdapterStats": PyAdapterStats from adapt::AdapterStats {
        /// Updates that finished.
        updates: u64,
        /// Updates kept.
        accepted: u64,
        /// Updates discarded for a non-finite loss or gradient.
        rejected_non_finite: u64,
        /// Updates discarded for making the loss worse.
        rejected_worse: u64,
        /// Due updates not started because the worker was busy.
        skipped_busy: u64,
        /// New weights handed over.
        weights_delivered: u64,
    }
    repr(s) format!(
        "AdapterStats(updates={}, accepted={}, rejected_non_finite={}, rejected_worse={}, skipped_busy={})",
        s.updates, s.accepted, s.rejected_non_finite, s.rejected_worse, s.skipped_busy
    );
}

mirror_enum! {
    /// Which model produced a control step's input (`ControlReport.model`).
    "ModelInUse": PyModelInUse <=> ModelInUse {
        /// The nominal model plus the residual network.
        LEARNED = Learned,
        /// The nominal model alone: the nominal variant, or a learned one that degraded after
        /// its own model failed (until new weights arrive).
        NOMINAL = Nominal,
    }
}

py_report! {
    /// What one step of an `AdaptiveController` did.
    "ControlReport": PyControlReport {
        /// The MPC step that produced the input.
        mpc: PyStepReport,
        /// The adaptation.
        adaptation: PyAdaptationEvent,
        /// The model of that MPC step.
        model: PyModelInUse,
        /// Why the learned model's step failed, when this step degraded to the nominal model.
        learned_failure: Option<PyQpFailure>,
    }
    repr(s) format!("ControlReport(mpc={}, adaptation={})", s.mpc.__repr__(), s.adaptation.__repr__());
}
