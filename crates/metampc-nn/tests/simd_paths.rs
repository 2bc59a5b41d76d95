//! Every instruction set the kernels are compiled for gives the same bits: a full fine-tune
//! update (forward, backward, Adam), a second-order MAML step (Hessian-vector products), and
//! the input Jacobians, in `f64` and in `f32`, run with each path this CPU has forced in turn,
//! against the baseline.
//! (One test in its own binary: forcing a path is process-wide.)

use metampc_core::Real;
use metampc_nn::simd::{self, force_path};
use metampc_nn::{
    Activation, Adam, AdamConfig, FineTuner, Loss, Maml, MamlConfig, Mlp, Samples, SimdPath, SupportQuery,
};

fn rows<T: Real>(seed: u64, count: usize) -> Vec<T> {
    let mut rng = metampc_core::Rng::new(seed);
    (0..count).map(|_| T::from_f64(rng.normal())).collect()
}

/// The bits of everything the three workloads produce, in both dtypes.
fn workloads() -> Vec<u64> {
    let mut bits = workloads_in::<f64>();
    bits.extend(workloads_in::<f32>());
    bits
}

fn workloads_in<T: Real>() -> Vec<u64> {
    let mlp = Mlp::<T>::new(&[8, 64, 64, 64, 3], Activation::Tanh, 3).unwrap();
    let (x, y) = (rows(1, 20 * 8), rows(2, 20 * 3));
    let mut out = Vec::new();

    let mut net = mlp.clone();
    let mut adam = Adam::new(AdamConfig::with_lr(1e-3)).unwrap();
    let mut tuner = FineTuner::new(mlp.architecture(), 20, Loss::Mse);
    tuner.fit(&mut net, &mut adam, Samples::new(&x, &y), 20).unwrap();
    out.extend(net.params().iter().map(|v| v.to_f64().to_bits()));

    let sets_data: Vec<[Vec<T>; 4]> =
        (0..4).map(|t| [rows(10 + t, 160), rows(20 + t, 60), rows(30 + t, 160), rows(40 + t, 60)]).collect();
    let sets: Vec<SupportQuery<'_, T>> = sets_data
        .iter()
        .map(|[sx, sy, qx, qy]| SupportQuery { support: Samples::new(sx, sy), query: Samples::new(qx, qy) })
        .collect();
    let mut maml =
        Maml::new(mlp.architecture(), MamlConfig { threads: 1, tasks_per_batch: 4, ..MamlConfig::default() }).unwrap();
    let mut meta = mlp.clone();
    maml.meta_step_with_sets(&mut meta, &sets).unwrap();
    out.extend(meta.params().iter().map(|v| v.to_f64().to_bits()));

    let mut ws = mlp.workspace(20);
    let mut jac = vec![T::ZERO; 20 * 3 * 8];
    mlp.input_jacobians(&mut ws, &x, None, &mut jac).unwrap();
    out.extend(jac.iter().map(|v| v.to_f64().to_bits()));
    out
}

#[test]
fn every_path_gives_the_baseline_bits_and_unavailable_paths_are_refused() {
    force_path(Some(SimdPath::Baseline)).unwrap();
    assert_eq!(simd::active_path(), SimdPath::Baseline);
    let reference = workloads();
    for path in SimdPath::ALL {
        if !path.is_available() {
            assert!(force_path(Some(path)).is_err());
            continue;
        }
        force_path(Some(path)).unwrap();
        assert_eq!(simd::active_path(), path);
        let bits = workloads();
        let first = bits.iter().zip(&reference).position(|(a, b)| a != b);
        assert_eq!(first, None, "{path}: first differing value at {first:?}");
    }
    force_path(None).unwrap();
    if std::env::var_os("METAMPC_SIMD").is_none() {
        assert_eq!(simd::active_path(), SimdPath::detected());
    }
    assert_eq!(SimdPath::from_name(" AVX2 "), Some(SimdPath::Avx2Fma));
    assert_eq!(SimdPath::from_name("sse"), None);
}
