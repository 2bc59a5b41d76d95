//! `TaskSplit::Consecutive`: every meta-step's support is a run of consecutive samples inside
//! one episode and its query the run right after it, found by matching the step's meta-gradient
//! bit for bit against the explicit candidates; the random split stays what it was; bad episode
//! lengths are refused.

use metampc_core::Rng;
use metampc_nn::{Activation, Maml, MamlConfig, Mlp, NnError, Samples, SupportQuery, TaskSplit};

const EPISODE: usize = 7;
const EPISODES: usize = 3;
const K: usize = 2;

/// One task: `EPISODES` episodes of `EPISODE` samples, each sample's input distinct.
fn pool(rng: &mut Rng) -> (Vec<f64>, Vec<f64>) {
    let n = EPISODE * EPISODES;
    let x = (0..n * 3).map(|_| rng.uniform_in(-1.0, 1.0)).collect();
    let y = (0..n * 2).map(|_| rng.uniform_in(-1.0, 1.0)).collect();
    (x, y)
}

fn config(split: TaskSplit, seed: u64) -> MamlConfig {
    MamlConfig { support_size: K, query_size: K, tasks_per_batch: 1, threads: 1, seed, split, ..MamlConfig::default() }
}

/// The window of `2K` samples starting at `start`, as support and query sets.
fn window<'a>(x: &'a [f64], y: &'a [f64], start: usize) -> SupportQuery<'a> {
    let rows = |from: usize, to: usize| Samples::new(&x[from * 3..to * 3], &y[from * 2..to * 2]);
    SupportQuery { support: rows(start, start + K), query: rows(start + K, start + 2 * K) }
}

#[test]
fn consecutive_windows_stay_inside_one_episode() {
    let mut rng = Rng::new(11);
    let (x, y) = pool(&mut rng);
    let mlp = Mlp::new(&[3, 5, 2], Activation::Tanh, 4).unwrap();
    let split = TaskSplit::Consecutive { episode_len: EPISODE };
    let n = EPISODE * EPISODES;
    let mut starts = Vec::new();
    for seed in 0..40 {
        let mut net = mlp.clone();
        let theta = net.params().to_vec();
        let mut maml = Maml::new(net.architecture(), config(split, seed)).unwrap();
        maml.meta_step(&mut net, &[Samples::new(&x, &y)]).unwrap();
        let drawn = maml.last_meta_gradient().to_vec();
        // Every start of 2K consecutive samples in the pool, boundary-crossing ones included:
        // exactly one must give the step's meta-gradient, and it must not cross a boundary.
        let mut reference = Maml::new(net.architecture(), config(split, seed)).unwrap();
        let mut grad = vec![0.0; theta.len()];
        let matches: Vec<usize> = (0..=n - 2 * K)
            .filter(|&s| {
                reference.meta_gradient(&theta, &[window(&x, &y, s)], &mut grad).unwrap();
                grad == drawn
            })
            .collect();
        assert_eq!(matches.len(), 1, "seed {seed}: windows matching the step: {matches:?}");
        let start = matches[0];
        assert!(start % EPISODE + 2 * K <= EPISODE, "seed {seed}: window at {start} crosses an episode's end");
        starts.push(start);
    }
    starts.sort_unstable();
    starts.dedup();
    // 3 episodes x 4 starts each: the draws reach most of them and all three episodes.
    assert!(starts.len() >= 8, "too few distinct windows: {starts:?}");
    assert!((0..EPISODES).all(|e| starts.iter().any(|s| s / EPISODE == e)), "{starts:?}");
}

#[test]
fn the_random_split_is_not_consecutive() {
    // The default split is the paper's random one: over 40 draws, some support is not a run.
    let mut rng = Rng::new(12);
    let (x, y) = pool(&mut rng);
    let mlp = Mlp::new(&[3, 5, 2], Activation::Tanh, 4).unwrap();
    let n = EPISODE * EPISODES;
    let mut not_a_window = 0;
    for seed in 0..40 {
        let mut net = mlp.clone();
        let theta = net.params().to_vec();
        let mut maml = Maml::new(net.architecture(), config(TaskSplit::Random, seed)).unwrap();
        maml.meta_step(&mut net, &[Samples::new(&x, &y)]).unwrap();
        let drawn = maml.last_meta_gradient().to_vec();
        let mut reference = Maml::new(net.architecture(), config(TaskSplit::Random, seed)).unwrap();
        let mut grad = vec![0.0; theta.len()];
        let is_window = (0..=n - 2 * K).any(|s| {
            reference.meta_gradient(&theta, &[window(&x, &y, s)], &mut grad).unwrap();
            grad == drawn
        });
        not_a_window += usize::from(!is_window);
    }
    assert!(not_a_window > 30, "only {not_a_window} of 40 random splits were not consecutive windows");
}

#[test]
fn bad_episode_lengths_are_refused() {
    let mlp = Mlp::new(&[3, 5, 2], Activation::Tanh, 4).unwrap();
    // Shorter than a support and a query together.
    let short = Maml::<f64>::new(mlp.architecture(), config(TaskSplit::Consecutive { episode_len: 2 * K - 1 }, 0));
    assert!(matches!(short, Err(NnError::InvalidSetting(_))), "{short:?}");
    // A pool that is not whole episodes.
    let mut rng = Rng::new(13);
    let (x, y) = pool(&mut rng);
    let mut maml = Maml::new(mlp.architecture(), config(TaskSplit::Consecutive { episode_len: 5 }, 0)).unwrap();
    let mut net = mlp.clone();
    let err = maml.meta_step(&mut net, &[Samples::new(&x, &y)]).unwrap_err();
    assert!(err.to_string().contains("not whole episodes"), "{err}");
    assert_eq!(net.params(), mlp.params(), "a refused step leaves the weights alone");
}
