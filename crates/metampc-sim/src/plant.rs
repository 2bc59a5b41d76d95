//! The plant interface and the machinery every plant shares.
//!
//! A plant is stepped at the control rate: [`Plant::step`] holds the input for one control
//! period (zero-order hold) while the physics advances `substeps` times, so inputs switch exactly
//! at control instants. Inputs beyond the actuator limits are saturated (and the saturation
//! reported); a NaN or infinite input is an error. [`Plant::measure`] returns the true state plus
//! seeded Gaussian noise with a per-component standard deviation. A state that becomes
//! non-finite or leaves the episode box ends the episode with a status, never a panic.

use metampc_core::Rng;
use metampc_core::{InvalidSetting, LengthMismatch};

use crate::error::{Result, SimError, check_vector};

/// Timing, noise and episode limits of a plant.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct PlantSettings {
    /// Control rate in Hz (inputs are held for `1 / control_rate`).
    pub control_rate: f64,
    /// Physics steps per control period (physics rate = `control_rate * substeps`).
    pub substeps: usize,
    /// Standard deviation of the measurement noise, per state component (empty for none).
    pub noise_std: Vec<f64>,
    /// Seed of the measurement noise.
    pub noise_seed: u64,
    /// The episode ends when a state component leaves `[lower, upper]` (empty for no box).
    pub state_lower: Vec<f64>,
    /// Upper corner of the episode box.
    pub state_upper: Vec<f64>,
}

impl Default for PlantSettings {
    /// 50 Hz control, 250 Hz physics (5 substeps), no noise, no episode box.
    fn default() -> Self {
        Self {
            control_rate: 50.0,
            substeps: 5,
            noise_std: Vec::new(),
            noise_seed: 0,
            state_lower: Vec::new(),
            state_upper: Vec::new(),
        }
    }
}

impl PlantSettings {
    /// Control period in seconds.
    pub fn control_period(&self) -> f64 {
        1.0 / self.control_rate
    }
    /// Physics step in seconds.
    pub fn physics_step(&self) -> f64 {
        self.control_period() / self.substeps as f64
    }
    /// Physics rate in Hz.
    pub fn physics_rate(&self) -> f64 {
        self.control_rate * self.substeps as f64
    }
    pub(crate) fn validate(&self, n: usize) -> Result<()> {
        if !(self.control_rate.is_finite() && self.control_rate > 0.0) {
            return Err(SimError::from(InvalidSetting::new(
                "control_rate",
                format!("{} must be positive", self.control_rate),
            )));
        }
        if self.substeps == 0 {
            return Err(SimError::from(InvalidSetting::new("substeps", "must be at least 1")));
        }
        metampc_core::limits::substeps("substeps", self.substeps)?;
        if !self.noise_std.is_empty() {
            if self.noise_std.len() != n {
                return Err(SimError::from(LengthMismatch {
                    what: "noise_std",
                    expected: n,
                    actual: self.noise_std.len(),
                }));
            }
            if self.noise_std.iter().any(|s| !(s.is_finite() && *s >= 0.0)) {
                return Err(SimError::from(InvalidSetting::new("noise_std", "must be finite and >= 0")));
            }
        }
        if self.state_lower.len() != self.state_upper.len()
            || (!self.state_lower.is_empty() && self.state_lower.len() != n)
        {
            return Err(SimError::from(InvalidSetting::new(
                "state box",
                format!("needs {n} lower and {n} upper bounds or none"),
            )));
        }
        check_interval("state box", &self.state_lower, &self.state_upper)
    }
}

/// `Err` unless every `[lower[i], upper[i]]` is an interval: no NaN, `lower <= upper`, and not
/// empty at infinity.
pub(crate) fn check_interval(what: &'static str, lower: &[f64], upper: &[f64]) -> Result<()> {
    for (i, (&lo, &hi)) in lower.iter().zip(upper).enumerate() {
        if !(lo <= hi) || lo == f64::INFINITY || hi == f64::NEG_INFINITY {
            return Err(SimError::from(InvalidSetting::new(what, format!("[{lo}, {hi}] at {i} is not an interval"))));
        }
    }
    Ok(())
}

/// Why an episode ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum EpisodeStatus {
    /// Still running.
    Running,
    /// A state component became NaN or infinite.
    NonFinite {
        /// The component.
        component: usize,
    },
    /// A state component left the episode box.
    OutOfBounds {
        /// The component.
        component: usize,
        /// Its value.
        value: f64,
    },
}

impl EpisodeStatus {
    /// Whether the episode goes on.
    pub fn is_running(&self) -> bool {
        matches!(self, EpisodeStatus::Running)
    }
}

/// What one control step did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepOutcome {
    /// Whether any input component was saturated to the actuator limits.
    pub saturated: bool,
    /// The episode's status after the step.
    pub status: EpisodeStatus,
}

/// A simulated system stepped at the control rate.
pub trait Plant: Send {
    /// State dimension.
    fn state_dim(&self) -> usize;
    /// Input dimension.
    fn input_dim(&self) -> usize;
    /// Actuator limits `(lower, upper)` (infinite where there are none).
    fn input_bounds(&self) -> (&[f64], &[f64]);
    /// Puts the plant in state `x0` at time zero and restarts the episode (the noise stream
    /// continues; see [`Plant::reseed_noise`]).
    fn reset(&mut self, x0: &[f64]) -> Result<()>;
    /// Holds `u` (saturated) for one control period.
    fn step(&mut self, u: &[f64]) -> Result<StepOutcome>;
    /// The true state.
    fn state(&self) -> &[f64];
    /// The state plus seeded Gaussian noise, into `out`.
    fn measure(&mut self, out: &mut [f64]) -> Result<()>;
    /// Time since the last reset, in seconds.
    fn time(&self) -> f64;
    /// The plant's settings.
    fn settings(&self) -> &PlantSettings;
    /// Restarts the measurement noise stream from `seed`.
    fn reseed_noise(&mut self, seed: u64);
    /// The status of the current episode.
    fn status(&self) -> EpisodeStatus;
}

/// State, clock, noise, saturation and episode bookkeeping shared by the plants.
#[derive(Clone, Debug)]
pub(crate) struct PlantCore {
    pub settings: PlantSettings,
    pub state: Vec<f64>,
    pub steps: u64,
    pub status: EpisodeStatus,
    pub input: Vec<f64>,
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
    rng: Rng,
}

impl PlantCore {
    pub fn new(settings: PlantSettings, n: usize, lower: Vec<f64>, upper: Vec<f64>) -> Result<Self> {
        metampc_core::limits::dim("state_dim", n)?;
        metampc_core::limits::dim("input_dim", lower.len())?;
        settings.validate(n)?;
        if lower.len() != upper.len() {
            return Err(SimError::from(LengthMismatch {
                what: "input upper bounds",
                expected: lower.len(),
                actual: upper.len(),
            }));
        }
        check_interval("input bounds", &lower, &upper)?;
        let rng = Rng::new(settings.noise_seed);
        let m = lower.len();
        Ok(Self {
            settings,
            state: vec![0.0; n],
            steps: 0,
            status: EpisodeStatus::Running,
            input: vec![0.0; m],
            lower,
            upper,
            rng,
        })
    }

    pub fn start(&mut self, x0: &[f64]) -> Result<()> {
        check_vector("x0", x0, self.state.len())?;
        self.state.copy_from_slice(x0);
        self.steps = 0;
        self.status = EpisodeStatus::Running;
        self.check_state();
        Ok(())
    }

    /// Restarts the episode from the state as it is now (an external simulator's own view of
    /// where it starts).
    pub fn start_from_current(&mut self) {
        self.status = EpisodeStatus::Running;
        self.check_state();
    }

    /// Validates and saturates `u` into `self.input`; reports whether it was saturated.
    pub fn take_input(&mut self, u: &[f64]) -> Result<bool> {
        if !self.status.is_running() {
            return Err(SimError::EpisodeOver(format!("{:?}", self.status)));
        }
        check_vector("u", u, self.input.len())?;
        let mut saturated = false;
        for ((dst, &v), (&lo, &hi)) in self.input.iter_mut().zip(u).zip(self.lower.iter().zip(&self.upper)) {
            let c = v.clamp(lo, hi);
            saturated |= c != v;
            *dst = c;
        }
        Ok(saturated)
    }

    /// After the physics advanced: count the step and check the state.
    pub fn finish_step(&mut self, saturated: bool) -> StepOutcome {
        self.steps += 1;
        self.check_state();
        StepOutcome { saturated, status: self.status }
    }

    fn check_state(&mut self) {
        if let Some(component) = self.state.iter().position(|v| !v.is_finite()) {
            self.status = EpisodeStatus::NonFinite { component };
            return;
        }
        let (lo, hi) = (&self.settings.state_lower, &self.settings.state_upper);
        for (component, &value) in self.state.iter().enumerate() {
            if !lo.is_empty() && (value < lo[component] || value > hi[component]) {
                self.status = EpisodeStatus::OutOfBounds { component, value };
                return;
            }
        }
    }

    pub fn measure(&mut self, out: &mut [f64]) -> Result<()> {
        if out.len() != self.state.len() {
            return Err(SimError::from(LengthMismatch {
                what: "measurement",
                expected: self.state.len(),
                actual: out.len(),
            }));
        }
        out.copy_from_slice(&self.state);
        if !self.settings.noise_std.is_empty() {
            for (o, &s) in out.iter_mut().zip(&self.settings.noise_std) {
                *o += s * self.rng.normal();
            }
        }
        Ok(())
    }

    pub fn time(&self) -> f64 {
        self.steps as f64 * self.settings.control_period()
    }

    pub fn reseed(&mut self, seed: u64) {
        self.settings.noise_seed = seed;
        self.rng = Rng::new(seed);
    }
}

/// Implements the bookkeeping methods of [`Plant`] by delegating to a `core: PlantCore` field.
macro_rules! delegate_core {
    () => {
        fn input_bounds(&self) -> (&[f64], &[f64]) {
            (&self.core.lower, &self.core.upper)
        }
        fn state(&self) -> &[f64] {
            &self.core.state
        }
        fn measure(&mut self, out: &mut [f64]) -> $crate::error::Result<()> {
            self.core.measure(out)
        }
        fn time(&self) -> f64 {
            self.core.time()
        }
        fn settings(&self) -> &$crate::plant::PlantSettings {
            &self.core.settings
        }
        fn reseed_noise(&mut self, seed: u64) {
            self.core.reseed(seed)
        }
        fn status(&self) -> $crate::plant::EpisodeStatus {
            self.core.status
        }
    };
}
pub(crate) use delegate_core;
