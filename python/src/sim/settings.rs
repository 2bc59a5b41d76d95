//! `PlantSettings`, and what a plant step reports: `EpisodeStatus`, `StepOutcome`.

// Enum members are named in Python's UPPER_CASE style.
#![allow(non_camel_case_types, clippy::upper_case_acronyms)]

use metampc::sim::{EpisodeStatus, PlantSettings};
use pyo3::prelude::*;

use crate::convert::{py_bool, py_opt};

py_settings! {
    /// Timing, noise and episode limits of a plant. Checked when a plant is built with them. A
    /// value, as every settings class: its fields are read-only, and `replace(**changes)` returns a
    /// copy with some of them changed.
    ///
    /// Arguments:
    ///     control_rate: Control steps per second (Hz), > 0. Default 50.
    ///     substeps: Physics steps per control period, >= 1 (physics at `control_rate * substeps`
    ///         Hz). Default 5 (250 Hz).
    ///     noise_std: Standard deviation of the Gaussian measurement noise per state component, in
    ///         the state's units, >= 0. Default none.
    ///     noise_seed: Seed of the measurement noise. Default 0.
    ///     state_lower: Lower corner of the episode box; leaving it ends the episode
    ///         (`OUT_OF_BOUNDS`). Default none.
    ///     state_upper: Upper corner of the episode box, given with `state_lower`. Default none.
    ///
    /// Raises:
    ///     TypeError: If an argument has the wrong type.
    "PlantSettings": PyPlantSettings(PlantSettings) {
        default: PlantSettings::default(),
        fields {
            /// Control rate in Hz.
            control_rate: f64,
            /// Physics steps per control period.
            substeps: usize,
            /// Measurement noise standard deviation per state component (empty: none).
            noise_std: Vec<f64>,
            /// Seed of the measurement noise.
            noise_seed: u64,
            /// Lower corner of the episode box (empty: none).
            state_lower: Vec<f64>,
            /// Upper corner of the episode box.
            state_upper: Vec<f64>,
        }
        repr(s) {
            let p = &s.inner;
            format!(
                "PlantSettings(control_rate={}, substeps={}, noise_std={:?}, noise_seed={})",
                p.control_rate, p.substeps, p.noise_std, p.noise_seed
            )
        };
        /// The stub's types of the members (see `crate::stub`).
        #[classattr]
        fn _stub_types() -> Vec<(&'static str, &'static str)> {
            vec![
                ("control_period", "float"),
            ]
        }
        /// Control period in seconds.
        #[getter]
        fn control_period(&self) -> f64 {
            1.0 / self.inner.control_rate
        }
    }
}

mirror_enum! {
    /// Why an episode ended (`StepOutcome.status`, `Plant.status`).
    "EpisodeStatus": PyEpisodeStatus {
        /// The episode goes on.
        RUNNING,
        /// A state component became NaN or infinite.
        NON_FINITE,
        /// A state component left the episode box of `PlantSettings`.
        OUT_OF_BOUNDS,
    }
}

py_report! {
    /// What one plant step did.
    "StepOutcome": PyStepOutcome {
        /// Whether the input was saturated to the actuator limits.
        saturated: bool,
        /// The episode's status after the step.
        status: PyEpisodeStatus,
        /// The offending state component, if the episode ended.
        component: Option<usize>,
        /// Its value, if it left the box.
        value: Option<f64>,
    }
    repr(s) format!(
        "StepOutcome(saturated={}, status={}, component={})",
        py_bool(s.saturated),
        s.status.name(),
        py_opt(s.component)
    );
    /// The stub's types of the members (see `crate::stub`).
    #[classattr]
    fn _stub_types() -> Vec<(&'static str, &'static str)> {
        vec![
            ("running", "bool"),
        ]
    }
    /// Whether the episode goes on.
    #[getter]
    fn running(&self) -> bool {
        self.status == PyEpisodeStatus::RUNNING
    }
}

pub(super) fn outcome(saturated: bool, status: EpisodeStatus) -> PyStepOutcome {
    let (status, component, value) = match status {
        EpisodeStatus::Running => (PyEpisodeStatus::RUNNING, None, None),
        EpisodeStatus::NonFinite { component } => (PyEpisodeStatus::NON_FINITE, Some(component), None),
        EpisodeStatus::OutOfBounds { component, value } => {
            (PyEpisodeStatus::OUT_OF_BOUNDS, Some(component), Some(value))
        }
    };
    PyStepOutcome { saturated, status, component, value }
}
