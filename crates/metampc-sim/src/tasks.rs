//! Task distributions and initial-state distributions of docs/protocol.md (experiments), and trial seeds.
//!
//! A *task* is a plant with particular physical parameters. The families are:
//! - cart-pole: all three parameters (`m_c`, `m_p`, `l`) scaled together by a ratio in
//!   `[0.75, 2.0]` of the nominal model (grid: `linspace(0.75, 2.0, 10)`);
//! - quadrotor: mass and inertia scaled separately by ratios in `[0.75, 2.0]` of the nominal
//!   (grid: 10 x 10 = 100 tasks);
//! - Van der Pol: `mu in {0.0, 0.1, ..., 1.0}`.
//!
//! Families come as grids or as uniform random samples of the ratio ranges. A [`Trial`] seed
//! names everything random about one trial (its initial state, its measurement noise, its
//! sampled task) through independent streams, so a seed reproduces the same trial on every
//! machine and in any order of execution.

use metampc_core::{Rng, derive_seed};
use metampc_dynamics::{CartPoleParams, QuadrotorParams};

/// `count` evenly spaced values from `start` to `end` inclusive (numpy's `linspace`).
pub fn linspace(start: f64, end: f64, count: usize) -> Vec<f64> {
    match count {
        0 => Vec::new(),
        1 => vec![start],
        _ => (0..count).map(|i| start + (end - start) * i as f64 / (count - 1) as f64).collect(),
    }
}

/// How a family's tasks are chosen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TaskSampling {
    /// The paper's grid.
    Grid,
    /// `count` tasks with ratios drawn uniformly from the family's range.
    Uniform {
        /// Number of tasks.
        count: usize,
        /// Seed of the draw.
        seed: u64,
    },
}

/// Range of the task ratios of the paper's robot families.
pub const RATIO_RANGE: (f64, f64) = (0.75, 2.0);

/// The cart-pole family: the nominal parameters scaled by each ratio.
pub fn cartpole_tasks(sampling: TaskSampling) -> Vec<CartPoleParams> {
    let nominal = CartPoleParams::nominal();
    ratios(sampling, 10).into_iter().map(|r| nominal.scaled(r)).collect()
}

/// The quadrotor family: nominal mass and inertia scaled by `(r1, r2)`; the grid is the
/// 10 x 10 product of `linspace(0.75, 2.0, 10)` (mass ratio outer, inertia ratio inner).
pub fn quadrotor_tasks(sampling: TaskSampling) -> Vec<QuadrotorParams> {
    let nominal = QuadrotorParams::nominal();
    match sampling {
        TaskSampling::Grid => {
            let r = linspace(RATIO_RANGE.0, RATIO_RANGE.1, 10);
            r.iter().flat_map(|&r1| r.iter().map(move |&r2| nominal.scaled(r1, r2))).collect()
        }
        TaskSampling::Uniform { count, seed } => {
            let mut rng = Rng::from_stream(seed, &[streams::TASKS]);
            (0..count)
                .map(|_| {
                    let r1 = rng.uniform_in(RATIO_RANGE.0, RATIO_RANGE.1);
                    let r2 = rng.uniform_in(RATIO_RANGE.0, RATIO_RANGE.1);
                    nominal.scaled(r1, r2)
                })
                .collect()
        }
    }
}

/// The Van der Pol family: `mu in {0.0, 0.1, ..., 1.0}` (grid) or uniform in `[0, 1]`.
pub fn van_der_pol_tasks(sampling: TaskSampling) -> Vec<f64> {
    match sampling {
        TaskSampling::Grid => (0..=10).map(|i| i as f64 / 10.0).collect(),
        TaskSampling::Uniform { count, seed } => {
            let mut rng = Rng::from_stream(seed, &[streams::TASKS]);
            (0..count).map(|_| rng.uniform_in(0.0, 1.0)).collect()
        }
    }
}

fn ratios(sampling: TaskSampling, grid: usize) -> Vec<f64> {
    match sampling {
        TaskSampling::Grid => linspace(RATIO_RANGE.0, RATIO_RANGE.1, grid),
        TaskSampling::Uniform { count, seed } => {
            let mut rng = Rng::from_stream(seed, &[streams::TASKS]);
            (0..count).map(|_| rng.uniform_in(RATIO_RANGE.0, RATIO_RANGE.1)).collect()
        }
    }
}

/// A uniform distribution over a box of initial states.
#[derive(Clone, Debug, PartialEq)]
pub struct InitialStateDistribution {
    /// Lower corner.
    pub lower: Vec<f64>,
    /// Upper corner (equal to `lower` in a component for a fixed value).
    pub upper: Vec<f64>,
}

impl InitialStateDistribution {
    /// A draw from the stream `stream` (use [`Trial::initial_state`] for trials).
    pub fn sample_with(&self, rng: &mut Rng) -> Vec<f64> {
        self.lower
            .iter()
            .zip(&self.upper)
            .map(|(&lo, &hi)| if lo == hi { lo } else { rng.uniform_in(lo, hi) })
            .collect()
    }

    /// Cart-pole stabilization: `p ~ U(-2, 2)`, `p' ~ U(-0.1, 0.1)`, `th ~ U(-0.2, 0.2)`,
    /// `th' ~ U(-0.1, 0.1)`.
    pub fn cartpole_stabilization() -> Self {
        Self { lower: vec![-2.0, -0.1, -0.2, -0.1], upper: vec![2.0, 0.1, 0.2, 0.1] }
    }

    /// Quadrotor stabilization: `x ~ U(-1, 1)`, `z ~ U(0.5, 1.5)`, `th ~ U(-0.2, 0.2)`,
    /// velocities `~ U(-0.1, 0.1)`.
    pub fn quadrotor_stabilization() -> Self {
        Self { lower: vec![-1.0, -0.1, 0.5, -0.1, -0.2, -0.1], upper: vec![1.0, 0.1, 1.5, 0.1, 0.2, 0.1] }
    }

    /// Quadrotor circle tracking: the paper gives no initial-state distribution, so metampc
    /// starts each trial near the circle's first point `(0.5, 1)`: positions `+-0.1`, angle
    /// `+-0.1`, velocities `+-0.1`.
    pub fn quadrotor_tracking() -> Self {
        Self { lower: vec![0.4, -0.1, 0.9, -0.1, -0.1, -0.1], upper: vec![0.6, 0.1, 1.1, 0.1, 0.1, 0.1] }
    }

    /// Van der Pol meta-training episodes: `x0 ~ U(-2, 2)^2`.
    pub fn van_der_pol_training() -> Self {
        Self { lower: vec![-2.0, -2.0], upper: vec![2.0, 2.0] }
    }

    /// Van der Pol prediction test: fixed `x0 = [0.5, 0.5]`.
    pub fn van_der_pol_test() -> Self {
        Self { lower: vec![0.5, 0.5], upper: vec![0.5, 0.5] }
    }
}

/// Stream indices under a trial seed.
pub mod streams {
    /// The initial state.
    pub const INITIAL_STATE: u64 = 0;
    /// The measurement noise.
    pub const NOISE: u64 = 1;
    /// A sampled task (uniform families).
    pub const TASKS: u64 = 2;
    /// A freshly initialized network.
    pub const NETWORK: u64 = 3;
}

/// Everything random about one trial, named by its seed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Trial {
    /// The trial's seed (the paper's trials use seeds `1..=count`).
    pub seed: u64,
}

impl Trial {
    /// Trial `seed`.
    pub fn new(seed: u64) -> Self {
        Self { seed }
    }
    /// The trial's initial state drawn from `distribution`.
    pub fn initial_state(&self, distribution: &InitialStateDistribution) -> Vec<f64> {
        distribution.sample_with(&mut Rng::from_stream(self.seed, &[streams::INITIAL_STATE]))
    }
    /// Seed of the trial's measurement noise.
    pub fn noise_seed(&self) -> u64 {
        derive_seed(self.seed, &[streams::NOISE])
    }
    /// Seed of the trial's freshly initialized network.
    pub fn network_seed(&self) -> u64 {
        derive_seed(self.seed, &[streams::NETWORK])
    }
    /// Seed of the trial's sampled task.
    pub fn task_seed(&self) -> u64 {
        derive_seed(self.seed, &[streams::TASKS])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grids_are_the_specs() {
        let cart = cartpole_tasks(TaskSampling::Grid);
        assert_eq!(cart.len(), 10);
        let nominal = CartPoleParams::nominal();
        assert!((cart[0].cart_mass - 0.75 * nominal.cart_mass).abs() < 1e-15);
        assert!((cart[9].half_length - 2.0 * nominal.half_length).abs() < 1e-15);
        let quad = quadrotor_tasks(TaskSampling::Grid);
        assert_eq!(quad.len(), 100);
        assert!((quad[0].mass - 0.75 * 0.66 * 0.027).abs() < 1e-15);
        assert!((quad[99].inertia - 2.0 * 0.8 * 1.4e-5).abs() < 1e-18);
        assert!((quad[9].mass - quad[0].mass).abs() < 1e-18, "inertia varies fastest");
        assert_eq!(van_der_pol_tasks(TaskSampling::Grid), vec![0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]);
    }

    #[test]
    fn uniform_families_stay_in_range_and_are_seeded() {
        let a = cartpole_tasks(TaskSampling::Uniform { count: 50, seed: 3 });
        let b = cartpole_tasks(TaskSampling::Uniform { count: 50, seed: 3 });
        assert_eq!(a, b);
        let nominal = CartPoleParams::nominal();
        for t in &a {
            let r = t.cart_mass / nominal.cart_mass;
            assert!((0.75..=2.0).contains(&r));
            assert!((t.pole_mass / nominal.pole_mass - r).abs() < 1e-12);
        }
        assert_ne!(a, cartpole_tasks(TaskSampling::Uniform { count: 50, seed: 4 }));
        assert!(
            quadrotor_tasks(TaskSampling::Uniform { count: 20, seed: 1 }).iter().all(|q| q.mass >= 0.75 * 0.66 * 0.027)
        );
    }

    #[test]
    fn trials_reproduce_their_initial_states() {
        let d = InitialStateDistribution::cartpole_stabilization();
        let a = Trial::new(17).initial_state(&d);
        assert_eq!(a, Trial::new(17).initial_state(&d));
        assert_ne!(a, Trial::new(18).initial_state(&d));
        for (i, v) in a.iter().enumerate() {
            assert!(d.lower[i] <= *v && *v <= d.upper[i]);
        }
        assert_eq!(Trial::new(5).initial_state(&InitialStateDistribution::van_der_pol_test()), vec![0.5, 0.5]);
        let t = Trial::new(9);
        assert_ne!(t.noise_seed(), t.network_seed());
    }
}
