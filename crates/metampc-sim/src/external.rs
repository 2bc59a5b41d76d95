//! Plants whose physics lives outside the crate: a user's simulator (MuJoCo, PyBullet, a
//! gymnasium environment) behind the same bookkeeping as the built-in plants.
//!
//! A [`Simulator`] only moves its own state: [`Simulator::reset`] puts it in `x0`,
//! [`Simulator::advance`] holds an input for one control period, [`Simulator::read_state`]
//! reports the true state in the controller's coordinates. [`ExternalPlant`] adds what every
//! plant of the crate does, so that a setting means the same on every backend: the input is
//! checked (finite, right length) and saturated to the actuator limits, the measurement is the
//! read state plus the settings' seeded Gaussian noise, and a state read back non-finite or
//! outside the episode box ends the episode with an [`EpisodeStatus`]. A simulator that fails
//! (an exception, a state of the wrong length) returns a [`SimError`], which the plant passes on
//! unchanged; nothing panics.
//!
//! The simulator chooses its own physics steps; [`PlantSettings::substeps`] is handed to
//! whoever builds it (the experiments' plant factories), and [`ExternalPlant::new`] refuses a
//! simulator whose control period differs from the settings'.

use metampc_core::InvalidSetting;

use crate::error::{Result, SimError};
use crate::plant::{Plant, PlantCore, PlantSettings, StepOutcome, delegate_core};

/// A simulated system driven at the control rate, without noise, saturation or episode limits
/// (those are [`ExternalPlant`]'s).
pub trait Simulator: Send {
    /// The simulator's control period in seconds (the time one [`Simulator::advance`] covers).
    fn control_period(&self) -> f64;
    /// Puts the simulator in state `x0` (finite, of the plant's state dimension).
    fn reset(&mut self, x0: &[f64]) -> Result<()>;
    /// Holds `u` (finite, within the actuator limits) for one control period.
    fn advance(&mut self, u: &[f64]) -> Result<()>;
    /// Writes the true state into `out` (its length is the state dimension); non-finite values
    /// are allowed and end the episode.
    fn read_state(&mut self, out: &mut [f64]) -> Result<()>;
}

/// The largest state or input dimension an external plant accepts (checked before anything is
/// allocated).
pub const MAX_DIM: usize = 4096;

/// A [`Simulator`] with the bookkeeping of the crate's plants (module docs).
pub struct ExternalPlant<S: Simulator> {
    simulator: S,
    core: PlantCore,
}

impl<S: Simulator> ExternalPlant<S> {
    /// A plant of `n` states driving `simulator`, with actuator limits `[lower, upper]`
    /// (infinite where there are none). Refuses bounds of different lengths or crossed, and a
    /// simulator whose control period is not `settings.control_period()` (relative 1e-9).
    pub fn new(simulator: S, n: usize, lower: Vec<f64>, upper: Vec<f64>, settings: PlantSettings) -> Result<Self> {
        if lower.len() != upper.len() || lower.is_empty() {
            return Err(SimError::from(InvalidSetting::new(
                "input bounds",
                format!("need as many lower as upper bounds, at least one (got {} and {})", lower.len(), upper.len()),
            )));
        }
        if lower.iter().zip(&upper).any(|(lo, hi)| lo.is_nan() || hi.is_nan() || lo > hi) {
            return Err(SimError::from(InvalidSetting::new("input bounds", "need lower <= upper, no NaN")));
        }
        if n == 0 || n > MAX_DIM || lower.len() > MAX_DIM {
            return Err(SimError::from(InvalidSetting::new(
                "dimensions",
                format!("{n} states and {} inputs: need 1 to {MAX_DIM} of each", lower.len()),
            )));
        }
        let (theirs, ours) = (simulator.control_period(), settings.control_period());
        if !(theirs.is_finite() && (theirs - ours).abs() <= 1e-9 * ours) {
            return Err(SimError::from(InvalidSetting::new(
                "control_period",
                format!("the simulator steps {theirs} s per control step, the experiment {ours} s"),
            )));
        }
        let core = PlantCore::new(settings, n, lower, upper)?;
        Ok(Self { simulator, core })
    }

    /// The simulator.
    pub fn simulator(&self) -> &S {
        &self.simulator
    }

    /// Reads the simulator's state into the plant's.
    fn read(&mut self) -> Result<()> {
        let mut state = std::mem::take(&mut self.core.state);
        let read = self.simulator.read_state(&mut state);
        self.core.state = state;
        read
    }
}

impl<S: Simulator> Plant for ExternalPlant<S> {
    fn state_dim(&self) -> usize {
        self.core.state.len()
    }
    fn input_dim(&self) -> usize {
        self.core.input.len()
    }
    fn reset(&mut self, x0: &[f64]) -> Result<()> {
        self.core.start(x0)?;
        self.simulator.reset(x0)?;
        // The simulator's own view of where it starts (a joint limit may move it).
        self.read()?;
        self.core.start_from_current();
        Ok(())
    }
    fn step(&mut self, u: &[f64]) -> Result<StepOutcome> {
        let saturated = self.core.take_input(u)?;
        self.simulator.advance(&self.core.input)?;
        self.read()?;
        Ok(self.core.finish_step(saturated))
    }
    delegate_core!();
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::EpisodeStatus;

    /// A double integrator at 50 Hz that can be told to fail.
    struct Cart {
        x: [f64; 2],
        poison_after: Option<usize>,
        steps: usize,
        short_state: bool,
    }

    impl Simulator for Cart {
        fn control_period(&self) -> f64 {
            0.02
        }
        fn reset(&mut self, x0: &[f64]) -> Result<()> {
            self.x.copy_from_slice(x0);
            self.steps = 0;
            Ok(())
        }
        fn advance(&mut self, u: &[f64]) -> Result<()> {
            self.x[0] += 0.02 * self.x[1];
            self.x[1] += 0.02 * u[0];
            self.steps += 1;
            if self.poison_after.is_some_and(|k| self.steps >= k) {
                self.x[1] = f64::NAN;
            }
            Ok(())
        }
        fn read_state(&mut self, out: &mut [f64]) -> Result<()> {
            if self.short_state {
                return Err(SimError::from(metampc_core::LengthMismatch { what: "state", expected: 2, actual: 1 }));
            }
            out.copy_from_slice(&self.x);
            Ok(())
        }
    }

    fn cart(poison_after: Option<usize>) -> Cart {
        Cart { x: [0.0; 2], poison_after, steps: 0, short_state: false }
    }

    fn plant(sim: Cart, settings: PlantSettings) -> ExternalPlant<Cart> {
        ExternalPlant::new(sim, 2, vec![-1.0], vec![1.0], settings).unwrap()
    }

    #[test]
    fn saturates_counts_time_and_reads_back_the_simulator() {
        let mut p = plant(cart(None), PlantSettings::default());
        p.reset(&[0.5, 0.0]).unwrap();
        let o = p.step(&[3.0]).unwrap();
        assert!(o.saturated && o.status.is_running());
        assert_eq!(p.state(), &[0.5, 0.02]);
        assert!((p.time() - 0.02).abs() < 1e-15);
        assert!(matches!(p.step(&[f64::NAN]), Err(SimError::NonFinite(_))));
        assert!(matches!(p.step(&[0.0, 0.0]), Err(SimError::ShapeMismatch(_))));
    }

    #[test]
    fn a_nan_from_the_simulator_ends_the_episode_and_further_steps_are_refused() {
        let mut p = plant(cart(Some(2)), PlantSettings::default());
        p.reset(&[0.0, 0.0]).unwrap();
        assert!(p.step(&[0.1]).unwrap().status.is_running());
        assert_eq!(p.step(&[0.1]).unwrap().status, EpisodeStatus::NonFinite { component: 1 });
        assert!(matches!(p.step(&[0.1]), Err(SimError::EpisodeOver(_))));
        // A reset starts a new episode.
        p.reset(&[0.0, 0.0]).unwrap();
        assert!(p.status().is_running());
    }

    #[test]
    fn the_episode_box_and_the_noise_apply_as_on_the_built_in_plants() {
        let settings = PlantSettings {
            noise_std: vec![0.1, 0.0],
            noise_seed: 3,
            state_lower: vec![-1.0, -10.0],
            state_upper: vec![1.0, 10.0],
            ..PlantSettings::default()
        };
        let mut p = plant(cart(None), settings);
        p.reset(&[0.99, 1.0]).unwrap();
        let mut y = [0.0; 2];
        p.measure(&mut y).unwrap();
        assert_ne!(y[0], 0.99);
        assert_eq!(y[1], 1.0);
        assert_eq!(p.step(&[1.0]).unwrap().status, EpisodeStatus::OutOfBounds { component: 0, value: 0.99 + 0.02 });
    }

    #[test]
    fn simulator_errors_pass_through_and_bad_setups_are_refused() {
        let mut p = plant(Cart { short_state: true, ..cart(None) }, PlantSettings::default());
        assert!(matches!(p.reset(&[0.0, 0.0]), Err(SimError::ShapeMismatch(_))));
        let at_100_hz = PlantSettings { control_rate: 100.0, ..PlantSettings::default() };
        assert!(matches!(
            ExternalPlant::new(cart(None), 2, vec![-1.0], vec![1.0], at_100_hz),
            Err(SimError::InvalidSetting(_))
        ));
        let crossed = ExternalPlant::new(cart(None), 2, vec![1.0], vec![-1.0], PlantSettings::default());
        assert!(matches!(crossed, Err(SimError::InvalidSetting(_))));
    }
}
