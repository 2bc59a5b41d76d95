//! Neural-core benchmarks on the quadrotor residual network [8, 64, 64, 64, 3], one thread.
//! Ids: `nn/forward_1`, `nn/dense_64x64_batch256` (one layer on a large batch: the GEMM-bound
//! case), `nn/jacobian_1`, `nn/finetune_update`, `nn/maml_step` in float64 on the path the
//! kernels pick on this CPU, and the same ids under `nn_avx2/...` and `nn_baseline/...` for every
//! slower path the CPU also has (forced with `metampc::nn::simd::force_path`; the results are
//! bitwise the same on every path). The groups `nn_f32`, `nn_f32_avx2`, `nn_f32_baseline` run
//! the same workloads with float32 networks (`Mlp::<f32>`), so f32 against f64 is a same-run
//! ratio.
//!
//! Before the benchmarks, the peak FMA rate of every path is measured in this process, per
//! dtype; after each group, each benchmark's median is printed with its GFLOP/s (dense-product
//! flops counted by the kernels themselves) and its fraction of that peak.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use metampc::nn::Real;
use metampc::nn::SimdPath;
use metampc::nn::simd::count_gemm_flops;
use metampc::prelude::*;

const SIZES: [usize; 5] = [8, 64, 64, 64, 3];

/// The median of a finished benchmark in seconds, from the estimates criterion writes.
fn criterion_median(group: &str, id: &str) -> Option<f64> {
    let root = std::env::var_os("CRITERION_HOME").map(std::path::PathBuf::from).unwrap_or_else(|| {
        let target = std::env::var_os("CARGO_TARGET_DIR").map(std::path::PathBuf::from);
        target.unwrap_or_else(|| std::path::PathBuf::from("target")).join("criterion")
    });
    let text = std::fs::read_to_string(root.join(group).join(id).join("new").join("estimates.json")).ok()?;
    let value: serde_json::Value = serde_json::from_str(&text).ok()?;
    Some(value["median"]["point_estimate"].as_f64()? * 1e-9)
}

fn random_rows<T: Real>(rng: &mut Rng, rows: usize, cols: usize) -> Vec<T> {
    (0..rows * cols).map(|_| T::from_f64(rng.normal())).collect()
}

fn bench_nn(c: &mut Criterion) {
    let auto = SimdPath::detected();
    let paths: Vec<SimdPath> = SimdPath::ALL.into_iter().filter(|p| p.is_available()).collect();
    bench_dtype::<f64>(c, "nn", auto, &paths);
    bench_dtype::<f32>(c, "nn_f32", auto, &paths);
    metampc::nn::simd::force_path(None).unwrap();
}

/// Every path in `T`: the groups `{prefix}` (the detected path) and `{prefix}_{path}`.
fn bench_dtype<T: Real>(c: &mut Criterion, prefix: &str, auto: SimdPath, paths: &[SimdPath]) {
    let peaks: Vec<(SimdPath, f64)> =
        paths.iter().map(|&p| (p, metampc::nn::simd::peak_fma_gflops_in::<T>(p, 0.5).unwrap())).collect();
    for (path, peak) in &peaks {
        println!("peak FMA rate, {path}, {}: {peak:.1} GFLOP/s (one core, this process)", T::DTYPE);
    }
    for (path, peak) in peaks {
        metampc::nn::simd::force_path(Some(path)).unwrap();
        let group = if path == auto { prefix.to_string() } else { format!("{prefix}_{path}") };
        bench_path::<T>(c, &group, path, peak);
    }
}

/// The benchmarks on the path forced by the caller; prints each median against `peak`.
fn bench_path<T: Real>(c: &mut Criterion, group_name: &str, path: SimdPath, peak: f64) {
    let mlp = Mlp::<T>::new(&SIZES, Activation::Relu, 0).unwrap();
    let mut rng = Rng::new(1);
    let mut group = c.benchmark_group(group_name);
    let mut flops: Vec<(&str, u64)> = Vec::new();

    let x = random_rows(&mut rng, 1, 8);
    let mut ws = mlp.workspace(1);
    let mut y = vec![T::ZERO; 3];
    flops.push(("forward_1", count_gemm_flops(|| mlp.forward(&mut ws, &x, &mut y).unwrap()).1));
    group.bench_function("forward_1", |b| b.iter(|| mlp.forward(&mut ws, black_box(&x), &mut y).unwrap()));

    // GEMM-bound: one 64 -> 64 layer on a batch of 256 (2.1 MFLOP of products, 16 k elementwise).
    let dense = Mlp::<T>::new(&[64, 64], Activation::Relu, 3).unwrap();
    let xd = random_rows(&mut rng, 256, 64);
    let mut wsd = dense.workspace(256);
    let mut yd = vec![T::ZERO; 256 * 64];
    flops.push(("dense_64x64_batch256", count_gemm_flops(|| dense.forward(&mut wsd, &xd, &mut yd).unwrap()).1));
    group.bench_function("dense_64x64_batch256", |b| {
        b.iter(|| dense.forward(&mut wsd, black_box(&xd), &mut yd).unwrap())
    });

    let mut jac = vec![T::ZERO; 3 * 8];
    flops.push(("jacobian_1", count_gemm_flops(|| mlp.input_jacobian(&mut ws, &x, None, &mut jac).unwrap()).1));
    group.bench_function("jacobian_1", |b| {
        b.iter(|| mlp.input_jacobian(&mut ws, black_box(&x), Some(&mut y), &mut jac).unwrap())
    });

    // 20 full-batch Adam steps on K = 20 samples (MSE): one online adaptation update.
    let inputs = random_rows(&mut rng, 20, 8);
    let targets = random_rows(&mut rng, 20, 3);
    let mut tuner = FineTuner::new(mlp.architecture(), 20, Loss::Mse);
    let mut net = mlp.clone();
    let mut adam = Adam::<T>::new(AdamConfig::default()).unwrap();
    let (_, count) = count_gemm_flops(|| tuner.fit(&mut net, &mut adam, Samples::new(&inputs, &targets), 20).unwrap());
    flops.push(("finetune_update", count));
    group.bench_function("finetune_update", |b| {
        b.iter(|| {
            net.set_params(mlp.params()).unwrap();
            adam.reset();
            tuner.fit(&mut net, &mut adam, Samples::new(&inputs, &targets), 20).unwrap()
        })
    });

    // One second-order MAML step: 10 tasks, K = 20 support + 20 query, one inner step.
    let sets_data: Vec<[Vec<T>; 4]> = (0..10)
        .map(|_| {
            [
                random_rows(&mut rng, 20, 8),
                random_rows(&mut rng, 20, 3),
                random_rows(&mut rng, 20, 8),
                random_rows(&mut rng, 20, 3),
            ]
        })
        .collect();
    let sets: Vec<SupportQuery<'_, T>> = sets_data
        .iter()
        .map(|[sx, sy, qx, qy]| SupportQuery { support: Samples::new(sx, sy), query: Samples::new(qx, qy) })
        .collect();
    let config = MamlConfig { threads: 1, tasks_per_batch: 10, ..MamlConfig::default() };
    let mut maml = Maml::<T>::new(mlp.architecture(), config).unwrap();
    let mut meta = mlp.clone();
    flops.push(("maml_step", count_gemm_flops(|| maml.meta_step_with_sets(&mut meta, &sets).unwrap()).1));
    group.bench_function("maml_step", |b| b.iter(|| maml.meta_step_with_sets(&mut meta, black_box(&sets)).unwrap()));
    group.finish();
    for (name, count) in flops {
        if let Some(median) = criterion_median(group_name, name) {
            let gflops = count as f64 / median * 1e-9;
            println!(
                "{group_name}/{name} [{path}]: median {:.3} us, {:.2} MFLOP, {gflops:.1} GFLOP/s = {:.0} % of the {peak:.1} GFLOP/s peak",
                median * 1e6,
                count as f64 * 1e-6,
                100.0 * gflops / peak
            );
        }
    }
}

criterion_group!(benches, bench_nn);
criterion_main!(benches);
