//! `f32` networks against the same networks in `f64`, within first-order rounding-error bounds.
//!
//! Each computed sum of `n` products in `f32` differs from the exact sum by at most
//! `gamma_n = n u / (1 - n u)` times the sum of the absolute terms (Higham, *Accuracy and
//! Stability of Numerical Algorithms*, 3.1), with `u = 2^-24`. The absolute terms of every sum
//! of a pass are what the pass computes on the *magnitude network*: the same architecture with
//! ReLU (the identity there, since every pre-activation is positive), weights `|theta|`, inputs
//! `|x|` and output gradients `|dL/dy|`. A pass through `L` layers accumulates the errors of each
//! layer's sums (at most `fan_in + 1` terms each, propagated by factors that the magnitude
//! network bounds, since `|tanh'| <= 1`), so each output of an `f32` pass lies within
//! `C N u M` of the `f64` one, with `M` the magnitude network's output, `N` the sum of the layers'
//! `fan_in + 1`, and `C = 4` covering the activations' own rounding and the forward errors that
//! reach the backward pass through `tanh'` (`|tanh''| <= 0.77`). The `f64` pass is exact by
//! comparison (its error is `2^-29` times smaller). A kernel that dropped a term, used a wrong
//! constant or rounded through the wrong type would miss these bounds by orders of magnitude.

use metampc_core::Rng;
use metampc_nn::{
    Activation, Adam, AdamConfig, FineTuner, Loss, Maml, MamlConfig, Mlp, Optimizer, Samples, SupportQuery, io,
};

const SIZES: [usize; 5] = [8, 64, 64, 64, 3];
const BATCH: usize = 20;
const U: f64 = f32::EPSILON as f64 / 2.0;

/// `N`: the terms of one sum per layer (`fan_in` products and the bias), over all layers.
fn terms(sizes: &[usize]) -> f64 {
    sizes.windows(2).map(|w| (w[0] + 1) as f64).sum()
}

fn bound(magnitude: f64) -> f64 {
    4.0 * terms(&SIZES) * U * magnitude
}

/// Normal numbers rounded to `f32`, and their exact `f64` values.
fn data(seed: u64, count: usize, scale: f64) -> (Vec<f32>, Vec<f64>) {
    let mut rng = Rng::new(seed);
    let single: Vec<f32> = (0..count).map(|_| (scale * rng.normal()) as f32).collect();
    let double = single.iter().map(|&v| f64::from(v)).collect();
    (single, double)
}

/// The network in both dtypes with the same (f32-representable) weights, and its magnitude net.
fn networks(activation: Activation, seed: u64) -> (Mlp<f32>, Mlp<f64>, Mlp<f64>) {
    let single = Mlp::<f32>::new(&SIZES, activation, seed).unwrap();
    let widened: Vec<f64> = single.params().iter().map(|&v| f64::from(v)).collect();
    let double = Mlp::from_params(single.architecture().clone(), widened.clone()).unwrap();
    let arch = metampc_nn::Architecture::new(&SIZES, Activation::Relu).unwrap();
    let magnitude = Mlp::from_params(arch, widened.iter().map(|v| v.abs()).collect()).unwrap();
    (single, double, magnitude)
}

fn abs(values: &[f64]) -> Vec<f64> {
    values.iter().map(|v| v.abs()).collect()
}

/// Every entry of `single` within `bound(magnitude)` of `double`; returns the largest ratio of
/// the error to its bound (for the headroom the assertion messages show).
fn assert_within(what: &str, single: &[f32], double: &[f64], magnitude: &[f64]) -> f64 {
    assert_eq!(single.len(), double.len());
    let mut worst: f64 = 0.0;
    for (i, ((&s, &d), &m)) in single.iter().zip(double).zip(magnitude).enumerate() {
        let (error, allowed) = ((f64::from(s) - d).abs(), bound(m));
        assert!(error <= allowed, "{what}[{i}]: f32 {s} vs f64 {d}: error {error:e} > bound {allowed:e}");
        worst = worst.max(error / allowed);
    }
    worst
}

#[test]
fn forward_passes_agree_within_the_rounding_bound() {
    for activation in [Activation::Tanh, Activation::Relu] {
        let (single, double, magnitude) = networks(activation, 1);
        let (x32, x64) = data(2, BATCH * SIZES[0], 1.0);
        let mut y32 = vec![0.0f32; BATCH * 3];
        let mut y64 = vec![0.0; BATCH * 3];
        let mut m = vec![0.0; BATCH * 3];
        single.forward(&mut single.workspace(BATCH), &x32, &mut y32).unwrap();
        double.forward(&mut double.workspace(BATCH), &x64, &mut y64).unwrap();
        magnitude.forward(&mut magnitude.workspace(BATCH), &abs(&x64), &mut m).unwrap();
        assert_within("outputs", &y32, &y64, &m);
        // The f32 pass really rounds in f32: it is not the f64 result rounded once at the end.
        assert!(y32.iter().zip(&y64).any(|(&s, &d)| s != d as f32), "{activation}: f32 outputs are rounded f64 ones");
    }
}

#[test]
fn gradients_and_input_jacobians_agree_within_the_rounding_bound() {
    let (single, double, magnitude) = networks(Activation::Tanh, 3);
    let (x32, x64) = data(4, BATCH * SIZES[0], 1.0);
    let (g32, g64) = data(5, BATCH * 3, 1.0);
    let p = double.params().len();
    let (mut ws32, mut ws64, mut wsm) = (single.workspace(BATCH), double.workspace(BATCH), magnitude.workspace(BATCH));
    let (mut y32, mut y64, mut ym) = (vec![0.0f32; BATCH * 3], vec![0.0; BATCH * 3], vec![0.0; BATCH * 3]);
    single.forward(&mut ws32, &x32, &mut y32).unwrap();
    double.forward(&mut ws64, &x64, &mut y64).unwrap();
    magnitude.forward(&mut wsm, &abs(&x64), &mut ym).unwrap();
    let (mut dp32, mut dp64, mut dpm) = (vec![0.0f32; p], vec![0.0; p], vec![0.0; p]);
    let n_in = BATCH * SIZES[0];
    let (mut dx32, mut dx64, mut dxm) = (vec![0.0f32; n_in], vec![0.0; n_in], vec![0.0; n_in]);
    single.backward(&mut ws32, &g32, &mut dp32, Some(&mut dx32)).unwrap();
    double.backward(&mut ws64, &g64, &mut dp64, Some(&mut dx64)).unwrap();
    magnitude.backward(&mut wsm, &abs(&g64), &mut dpm, Some(&mut dxm)).unwrap();
    assert_within("parameter gradient", &dp32, &dp64, &dpm);
    assert_within("input gradient", &dx32, &dx64, &dxm);

    let jac_len = BATCH * 3 * SIZES[0];
    let (mut j32, mut j64, mut jm) = (vec![0.0f32; jac_len], vec![0.0; jac_len], vec![0.0; jac_len]);
    single.input_jacobians(&mut ws32, &x32, None, &mut j32).unwrap();
    double.input_jacobians(&mut ws64, &x64, None, &mut j64).unwrap();
    magnitude.input_jacobians(&mut wsm, &abs(&x64), None, &mut jm).unwrap();
    assert_within("input Jacobians", &j32, &j64, &jm);
}

/// ReLU's Hessian-vector product has no `sigma''` term, so the magnitude network (with
/// direction `|v|` and targets `-|t|`, which make every `|y - t|` an upper bound) bounds every
/// sum of the R-operator passes. The samples stay clear of the kinks, where `f32` and `f64`
/// could pick different sides.
#[test]
fn hessian_vector_products_agree_within_the_rounding_bound() {
    let (single, double, magnitude) = networks(Activation::Relu, 6);
    let (x32, x64) = data(7, BATCH * SIZES[0], 1.0);
    let (t32, t64) = data(8, BATCH * 3, 1.0);
    let p = double.params().len();
    let (v32, v64) = data(9, p, 0.1);
    let (mut h32, mut h64, mut hm) = (vec![0.0f32; p], vec![0.0; p], vec![0.0; p]);
    let l32 =
        single.hessian_vector_product(&mut single.workspace(BATCH), &x32, &t32, Loss::Mse, &v32, &mut h32).unwrap();
    let l64 =
        double.hessian_vector_product(&mut double.workspace(BATCH), &x64, &t64, Loss::Mse, &v64, &mut h64).unwrap();
    let targets_m: Vec<f64> = t64.iter().map(|t| -t.abs()).collect();
    let lm = magnitude
        .hessian_vector_product(&mut magnitude.workspace(BATCH), &abs(&x64), &targets_m, Loss::Mse, &abs(&v64), &mut hm)
        .unwrap();
    assert!((f64::from(l32) - l64).abs() <= bound(lm), "loss {l32} vs {l64}");
    assert_within("Hessian-vector product", &h32, &h64, &hm);
}

/// One Adam step in `f32` is torch's float32 update: every operation rounded to `f32`, the
/// constants rounded once from their `f64` values. Recomputed here entry by entry in `f32`.
#[test]
fn adam_steps_round_every_operation_to_f32() {
    let (mut p32, _) = data(10, 1000, 1.0);
    let (g32, _) = data(11, 1000, 1e-2);
    let config = AdamConfig { lr: 3e-3, weight_decay: 1e-2, ..AdamConfig::default() };
    let mut adam = Adam::<f32>::new(config).unwrap();
    let (mut m, mut v) = (vec![0.0f32; 1000], vec![0.0f32; 1000]);
    for step in 1..=3 {
        let before = p32.clone();
        adam.step(&mut p32, &g32).unwrap();
        let t = f64::from(step);
        let step_size = (config.lr / (1.0 - config.beta1.powf(t))) as f32;
        let inv_bc2 = (1.0 / (1.0 - config.beta2.powf(t)).sqrt()) as f32;
        let (w, b2, one_minus_b2) = ((1.0 - config.beta1) as f32, config.beta2 as f32, (1.0 - config.beta2) as f32);
        for i in 0..1000 {
            let g = g32[i] + config.weight_decay as f32 * before[i];
            m[i] += w * (g - m[i]);
            v[i] = v[i] * b2 + one_minus_b2 * g * g;
            let denom = v[i].sqrt() * inv_bc2 + config.eps as f32;
            let expected = before[i] + -step_size * m[i] / denom;
            assert_eq!(p32[i].to_bits(), expected.to_bits(), "step {step}, entry {i}");
        }
    }
    assert_eq!(adam.moments().0, &m[..]);
}

/// A fine-tune update and a second-order MAML step in `f32` land within a bound of the `f64`
/// ones: the relative error of `E` steps grows at most linearly in `E` while the steps are
/// small (`lr` times a bounded direction), so `E` times the one-pass bound on the weights.
#[test]
fn fine_tune_and_maml_in_f32_follow_f64() {
    let (single, double, _) = networks(Activation::Tanh, 12);
    let (x32, x64) = data(13, BATCH * SIZES[0], 1.0);
    let (t32, t64) = data(14, BATCH * 3, 0.5);
    let epochs = 20;
    let (mut n32, mut n64) = (single.clone(), double.clone());
    let mut tuner32 = FineTuner::<f32>::new(single.architecture(), BATCH, Loss::Mse);
    let mut tuner64 = FineTuner::<f64>::new(double.architecture(), BATCH, Loss::Mse);
    let mut adam32 = Adam::<f32>::new(AdamConfig::with_lr(1e-3)).unwrap();
    let mut adam64 = Adam::<f64>::new(AdamConfig::with_lr(1e-3)).unwrap();
    let r32 = tuner32.fit(&mut n32, &mut adam32, Samples::new(&x32, &t32), epochs).unwrap();
    let r64 = tuner64.fit(&mut n64, &mut adam64, Samples::new(&x64, &t64), epochs).unwrap();
    assert!(r32.loss_after < r32.loss_before);
    assert!((r32.loss_after - r64.loss_after).abs() <= 1e-4 * r64.loss_after, "{r32:?} vs {r64:?}");
    // Adam normalizes each step to about `lr`, so a weight's error is bounded by its rounding
    // (u |theta|) plus, per step, lr times the relative error of m / sqrt(v).
    for (i, (&a, &b)) in n32.params().iter().zip(n64.params()).enumerate() {
        let allowed = 4.0 * U * b.abs() + epochs as f64 * 1e-3 * 1e-2;
        assert!((f64::from(a) - b).abs() <= allowed, "weight {i}: {a} vs {b}");
    }

    let sets_data: Vec<[(Vec<f32>, Vec<f64>); 4]> = (0..3)
        .map(|t| [data(20 + t, 160, 1.0), data(30 + t, 60, 0.5), data(40 + t, 160, 1.0), data(50 + t, 60, 0.5)])
        .collect();
    let sets32: Vec<SupportQuery<'_, f32>> = sets_data
        .iter()
        .map(|[sx, sy, qx, qy]| SupportQuery { support: Samples::new(&sx.0, &sy.0), query: Samples::new(&qx.0, &qy.0) })
        .collect();
    let sets64: Vec<SupportQuery<'_, f64>> = sets_data
        .iter()
        .map(|[sx, sy, qx, qy]| SupportQuery { support: Samples::new(&sx.1, &sy.1), query: Samples::new(&qx.1, &qy.1) })
        .collect();
    let config = MamlConfig { threads: 1, ..MamlConfig::default() };
    let p = double.params().len();
    let (mut grad32, mut grad64) = (vec![0.0f32; p], vec![0.0; p]);
    let q32 = Maml::<f32>::new(single.architecture(), config)
        .unwrap()
        .meta_gradient(single.params(), &sets32, &mut grad32)
        .unwrap();
    let q64 = Maml::<f64>::new(double.architecture(), config)
        .unwrap()
        .meta_gradient(double.params(), &sets64, &mut grad64)
        .unwrap();
    assert!((q32 - q64).abs() <= 1e-4 * q64, "meta-objective {q32} vs {q64}");
    let scale = grad64.iter().fold(0.0f64, |m, g| m.max(g.abs()));
    for (i, (&a, &b)) in grad32.iter().zip(&grad64).enumerate() {
        // Three passes (support gradient, query gradient, Hessian-vector product), each within
        // the one-pass bound relative to the gradient's scale.
        let allowed = 3.0 * bound(scale);
        assert!((f64::from(a) - b).abs() <= allowed, "meta-gradient {i}: {a} vs {b} (allowed {allowed:e})");
    }
}

/// Weights in either dtype read back in either: an `f32` network saves F32 tensors and reloads
/// bit for bit; an `f64` network reads them exactly; an F64 file rounds to nearest into `f32`.
#[test]
fn weights_files_cross_dtypes() {
    let dir = metampc_testing::scratch_dir("nn-float32-io");
    let single = Mlp::<f32>::new(&SIZES, Activation::Silu, 15).unwrap();
    let path = dir.join("single.safetensors");
    io::save(&single, &path).unwrap();
    let back = io::load_as::<f32>(&path).unwrap();
    assert_eq!(back, single);
    let widened = io::load(&path).unwrap();
    assert!(widened.params().iter().zip(single.params()).all(|(&w, &s)| w == f64::from(s)));

    let double = Mlp::<f64>::new(&SIZES, Activation::Silu, 16).unwrap();
    let path64 = dir.join("double.safetensors");
    io::save(&double, &path64).unwrap();
    let narrowed = io::load_as::<f32>(&path64).unwrap();
    assert!(narrowed.params().iter().zip(double.params()).all(|(&n, &d)| n == d as f32));

    // The checksum covers the F32 payload: one flipped bit is refused.
    let mut bytes = std::fs::read(&path).unwrap();
    let last = bytes.len() - 3;
    bytes[last] ^= 0x10;
    let err = io::from_bytes_as::<f32>(&bytes).unwrap_err();
    assert!(err.to_string().contains("checksum"), "{err}");
}

/// The same seeds give the same `f32` meta-step on any thread count.
#[test]
fn f32_maml_is_independent_of_the_thread_count() {
    let (single, _, _) = networks(Activation::Tanh, 17);
    let pool: Vec<(Vec<f32>, Vec<f64>)> = (0..6).map(|t| data(60 + t, 400, 1.0)).collect();
    let targets: Vec<(Vec<f32>, Vec<f64>)> = (0..6).map(|t| data(70 + t, 150, 0.5)).collect();
    let tasks: Vec<Samples<'_, f32>> = pool.iter().zip(&targets).map(|(x, y)| Samples::new(&x.0, &y.0)).collect();
    let run = |threads: usize| {
        let config = MamlConfig { threads, tasks_per_batch: 4, seed: 5, ..MamlConfig::default() };
        let mut maml = Maml::<f32>::new(single.architecture(), config).unwrap();
        let mut net = single.clone();
        for _ in 0..3 {
            maml.meta_step(&mut net, &tasks).unwrap();
        }
        net.params().iter().map(|v| v.to_bits()).collect::<Vec<u32>>()
    };
    let one = run(1);
    assert_eq!(one, run(2));
    assert_eq!(one, run(3));
}

/// An `f32` network widened to `f64` and narrowed back is bit for bit itself (the widening is
/// exact); narrowing an `f64` network rounds each weight to nearest; a weight beyond `f32`'s
/// range is refused as non-finite instead of becoming an infinity.
#[test]
fn networks_convert_between_dtypes() {
    let single = Mlp::<f32>::new(&SIZES, Activation::Tanh, 18).unwrap();
    let widened = single.to_dtype::<f64>().unwrap();
    assert!(widened.params().iter().zip(single.params()).all(|(&w, &s)| w == f64::from(s)));
    assert_eq!(widened.to_dtype::<f32>().unwrap(), single);
    let double = Mlp::<f64>::new(&SIZES, Activation::Tanh, 19).unwrap();
    let narrowed = double.to_dtype::<f32>().unwrap();
    assert!(narrowed.params().iter().zip(double.params()).all(|(&n, &d)| n == d as f32));
    assert_eq!(double.to_dtype::<f64>().unwrap().params(), double.params());
    let mut huge = double.clone();
    huge.params_mut()[7] = 1e39;
    let err = huge.to_dtype::<f32>().unwrap_err();
    assert!(matches!(err, metampc_nn::NnError::NonFinite(_)), "{err}");
}
