//! Finite-difference checks of every derivative of the MLP, over random architectures,
//! activations and losses: parameter gradients, input gradients, the input Jacobian and
//! Hessian-vector products. Also checks the forward pass against a naive reference.

use crate::common;

use common::*;
use metampc_core::Rng;
use metampc_nn::{Activation, Architecture, Loss, Mlp, Workspace};
use proptest::prelude::*;

const H: f64 = 1e-6;
const TOL: f64 = 1e-6;
/// ReLU samples whose pre-activations come closer than this to zero are skipped: a central
/// difference straddling the kink does not estimate the derivative.
const KINK_MARGIN: f64 = 1e-4;

#[derive(Debug, Clone)]
struct Case {
    sizes: Vec<usize>,
    activation: Activation,
    batch: usize,
    seed: u64,
}

fn case() -> impl Strategy<Value = Case> {
    (1usize..6, prop::collection::vec(1usize..9, 0..4), 1usize..5, 0usize..4, 1usize..7, any::<u64>()).prop_map(
        |(n_in, hidden, n_out, act, batch, seed)| {
            let mut sizes = vec![n_in];
            sizes.extend(hidden);
            sizes.push(n_out);
            Case { sizes, activation: ACTIVATIONS[act], batch, seed }
        },
    )
}

struct Setup {
    mlp: Mlp,
    ws: Workspace,
    x: Vec<f64>,
    y: Vec<f64>,
}

fn setup(c: &Case) -> Setup {
    let mlp = Mlp::new(&c.sizes, c.activation, c.seed).unwrap();
    let mut rng = Rng::new(c.seed ^ 0x5eed);
    let x = random_vec(&mut rng, c.batch * c.sizes[0], 1.0);
    let y = random_vec(&mut rng, c.batch * c.sizes[c.sizes.len() - 1], 1.0);
    let ws = mlp.workspace(c.batch);
    Setup { mlp, ws, x, y }
}

fn near_kink(arch: &Architecture, params: &[f64], x: &[f64]) -> bool {
    arch.activation() == Activation::Relu
        && x.chunks(arch.input_dim()).any(|row| naive_forward(arch, params, row).1 < KINK_MARGIN)
}

fn loss_at(arch: &Architecture, ws: &mut Workspace, params: &[f64], x: &[f64], y: &[f64], loss: Loss) -> f64 {
    arch.loss(params, ws, x, y, loss).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, .. ProptestConfig::default() })]

    #[test]
    fn forward_matches_naive_reference(c in case()) {
        let Setup { mlp, mut ws, x, .. } = setup(&c);
        let n_out = *c.sizes.last().unwrap();
        let mut out = vec![0.0; c.batch * n_out];
        mlp.forward(&mut ws, &x, &mut out).unwrap();
        for (b, row) in x.chunks(c.sizes[0]).enumerate() {
            let (reference, _) = naive_forward(mlp.architecture(), mlp.params(), row);
            for o in 0..n_out {
                prop_assert!(close(out[b * n_out + o], reference[o], 1e-12), "sample {b} output {o}");
            }
        }
    }

    #[test]
    fn parameter_gradient_matches_finite_differences(c in case(), huber in any::<bool>()) {
        let Setup { mlp, mut ws, x, y } = setup(&c);
        let arch = mlp.architecture().clone();
        prop_assume!(!near_kink(&arch, mlp.params(), &x));
        let loss = if huber { Loss::Huber { delta: 0.5 } } else { Loss::Mse };
        let mut grad = vec![0.0; arch.num_params()];
        mlp.loss_and_gradient(&mut ws, &x, &y, loss, &mut grad).unwrap();
        let mut p = mlp.params().to_vec();
        for i in 0..arch.num_params() {
            let orig = p[i];
            p[i] = orig + H;
            let up = loss_at(&arch, &mut ws, &p, &x, &y, loss);
            p[i] = orig - H;
            let down = loss_at(&arch, &mut ws, &p, &x, &y, loss);
            p[i] = orig;
            let fd = (up - down) / (2.0 * H);
            prop_assert!(close(grad[i], fd, TOL), "param {i}: analytic {} vs fd {fd}", grad[i]);
        }
    }

    #[test]
    fn backward_input_gradient_matches_finite_differences(c in case()) {
        let Setup { mlp, mut ws, x, y } = setup(&c);
        let arch = mlp.architecture().clone();
        prop_assume!(!near_kink(&arch, mlp.params(), &x));
        // L = sum(y_hat * w) with a fixed random w: dL/dy_hat = w.
        let n_out = arch.output_dim();
        let mut out = vec![0.0; c.batch * n_out];
        mlp.forward(&mut ws, &x, &mut out).unwrap();
        let mut param_grad = vec![0.0; arch.num_params()];
        let mut input_grad = vec![0.0; x.len()];
        mlp.backward(&mut ws, &y, &mut param_grad, Some(&mut input_grad)).unwrap();
        let objective = |ws: &mut Workspace, params: &[f64], xs: &[f64]| {
            let mut o = vec![0.0; c.batch * n_out];
            arch.forward(params, ws, xs, &mut o).unwrap();
            o.iter().zip(&y).map(|(a, b)| a * b).sum::<f64>()
        };
        let mut xs = x.clone();
        for i in 0..xs.len() {
            let orig = xs[i];
            xs[i] = orig + H;
            let up = objective(&mut ws, mlp.params(), &xs);
            xs[i] = orig - H;
            let down = objective(&mut ws, mlp.params(), &xs);
            xs[i] = orig;
            let fd = (up - down) / (2.0 * H);
            prop_assert!(close(input_grad[i], fd, TOL), "input {i}: {} vs {fd}", input_grad[i]);
        }
        // The parameter gradient of the same objective.
        let mut p = mlp.params().to_vec();
        for i in (0..p.len()).step_by(3) {
            let orig = p[i];
            p[i] = orig + H;
            let up = objective(&mut ws, &p, &x);
            p[i] = orig - H;
            let down = objective(&mut ws, &p, &x);
            p[i] = orig;
            prop_assert!(close(param_grad[i], (up - down) / (2.0 * H), TOL), "param {i}");
        }
    }

    #[test]
    fn input_jacobian_matches_finite_differences(c in case()) {
        let Setup { mlp, mut ws, x, .. } = setup(&c);
        let arch = mlp.architecture().clone();
        let x0 = &x[..arch.input_dim()];
        prop_assume!(!near_kink(&arch, mlp.params(), x0));
        let (n_in, n_out) = (arch.input_dim(), arch.output_dim());
        let mut jac = vec![0.0; n_out * n_in];
        let mut y0 = vec![0.0; n_out];
        mlp.input_jacobian(&mut ws, x0, Some(&mut y0), &mut jac).unwrap();
        let (reference, _) = naive_forward(&arch, mlp.params(), x0);
        for o in 0..n_out {
            prop_assert!(close(y0[o], reference[o], 1e-12));
        }
        let mut xs = x0.to_vec();
        for i in 0..n_in {
            let orig = xs[i];
            xs[i] = orig + H;
            let (up, _) = naive_forward(&arch, mlp.params(), &xs);
            xs[i] = orig - H;
            let (down, _) = naive_forward(&arch, mlp.params(), &xs);
            xs[i] = orig;
            for o in 0..n_out {
                let fd = (up[o] - down[o]) / (2.0 * H);
                prop_assert!(close(jac[o * n_in + i], fd, TOL), "d y{o} / d x{i}: {} vs {fd}", jac[o * n_in + i]);
            }
        }
    }

    #[test]
    fn batched_input_jacobians_equal_the_single_sample_ones(c in case()) {
        let Setup { mlp, mut ws, x, .. } = setup(&c);
        let arch = mlp.architecture().clone();
        let (n_in, n_out) = (arch.input_dim(), arch.output_dim());
        let mut jacs = vec![0.0; c.batch * n_out * n_in];
        let mut ys = vec![0.0; c.batch * n_out];
        mlp.input_jacobians(&mut ws, &x, Some(&mut ys), &mut jacs).unwrap();
        for b in 0..c.batch {
            let mut jac = vec![0.0; n_out * n_in];
            let mut y = vec![0.0; n_out];
            mlp.input_jacobian(&mut ws, &x[b * n_in..(b + 1) * n_in], Some(&mut y), &mut jac).unwrap();
            for (single, batched) in jac.iter().zip(&jacs[b * n_out * n_in..(b + 1) * n_out * n_in]) {
                prop_assert!(close(*single, *batched, 1e-12));
            }
            for o in 0..n_out {
                prop_assert!(close(y[o], ys[b * n_out + o], 1e-12));
            }
        }
    }

    #[test]
    fn hessian_vector_product_matches_finite_differences(c in case(), huber in any::<bool>()) {
        let Setup { mlp, mut ws, x, y } = setup(&c);
        let arch = mlp.architecture().clone();
        prop_assume!(!near_kink(&arch, mlp.params(), &x));
        let loss = if huber { Loss::Huber { delta: 0.5 } } else { Loss::Mse };
        let mut rng = Rng::new(c.seed.wrapping_add(11));
        let v = random_vec(&mut rng, arch.num_params(), 1.0);
        let mut hv = vec![0.0; arch.num_params()];
        mlp.hessian_vector_product(&mut ws, &x, &y, loss, &v, &mut hv).unwrap();
        let grad_at = |ws: &mut Workspace, shift: f64| {
            let p: Vec<f64> = mlp.params().iter().zip(&v).map(|(a, b)| a + shift * b).collect();
            let mut g = vec![0.0; p.len()];
            arch.loss_and_gradient(&p, ws, &x, &y, loss, &mut g).unwrap();
            g
        };
        // Stay on one side of every kink (ReLU, Huber) for the shifted points.
        let shifted_up: Vec<f64> = mlp.params().iter().zip(&v).map(|(a, b)| a + H * b).collect();
        let shifted_down: Vec<f64> = mlp.params().iter().zip(&v).map(|(a, b)| a - H * b).collect();
        prop_assume!(!near_kink(&arch, &shifted_up, &x) && !near_kink(&arch, &shifted_down, &x));
        if huber {
            let mut out = vec![0.0; y.len()];
            mlp.forward(&mut ws, &x, &mut out).unwrap();
            prop_assume!(out.iter().zip(&y).all(|(a, b)| ((a - b).abs() - 0.5).abs() > 1e-3));
        }
        let up = grad_at(&mut ws, H);
        let down = grad_at(&mut ws, -H);
        for i in 0..hv.len() {
            let fd = (up[i] - down[i]) / (2.0 * H);
            prop_assert!(close(hv[i], fd, 1e-5), "Hv[{i}]: {} vs {fd}", hv[i]);
        }
    }
}

#[test]
fn l1_gradient_matches_finite_differences_on_a_fixed_network() {
    let mlp = Mlp::new(&[3, 6, 2], Activation::Tanh, 4).unwrap();
    let mut rng = Rng::new(9);
    let x = random_vec(&mut rng, 12, 1.0);
    let y = random_vec(&mut rng, 8, 1.0);
    let mut ws = mlp.workspace(4);
    let mut grad = vec![0.0; mlp.architecture().num_params()];
    mlp.loss_and_gradient(&mut ws, &x, &y, Loss::L1, &mut grad).unwrap();
    let arch = mlp.architecture().clone();
    let mut p = mlp.params().to_vec();
    for i in 0..p.len() {
        let orig = p[i];
        p[i] = orig + H;
        let up = arch.loss(&p, &mut ws, &x, &y, Loss::L1).unwrap();
        p[i] = orig - H;
        let down = arch.loss(&p, &mut ws, &x, &y, Loss::L1).unwrap();
        p[i] = orig;
        assert!(close(grad[i], (up - down) / (2.0 * H), TOL), "param {i}");
    }
}

#[test]
fn parameter_layout_is_torch_state_dict_order() {
    // [2, 3, 1]: W0 (3x2) = 6, b0 = 3, W1 (1x3) = 3, b1 = 1.
    let arch = Architecture::new(&[2, 3, 1], Activation::Relu).unwrap();
    assert_eq!(arch.num_params(), 13);
    assert_eq!(arch.weight_range(0), 0..6);
    assert_eq!(arch.bias_range(0), 6..9);
    assert_eq!(arch.weight_range(1), 9..12);
    assert_eq!(arch.bias_range(1), 12..13);
    // y = W1 relu(W0 x + b0) + b1 with W0 rows [1, 0], [0, 1], [1, 1].
    let params = vec![1.0, 0.0, 0.0, 1.0, 1.0, 1.0, 0.0, 0.0, -10.0, 1.0, 2.0, 3.0, 0.5];
    let mlp = Mlp::from_params(arch, params).unwrap();
    let mut ws = mlp.workspace(1);
    let mut y = [0.0];
    mlp.forward(&mut ws, &[2.0, 3.0], &mut y).unwrap();
    // hidden = relu([2, 3, 5 - 10]) = [2, 3, 0]; y = 2 + 6 + 0 + 0.5.
    assert_eq!(y[0], 8.5);
}

#[test]
fn initialization_is_seeded_and_bounded_like_nn_linear() {
    let a = Mlp::<f64>::new(&[8, 64, 3], Activation::Relu, 7).unwrap();
    let b = Mlp::<f64>::new(&[8, 64, 3], Activation::Relu, 7).unwrap();
    let c = Mlp::<f64>::new(&[8, 64, 3], Activation::Relu, 8).unwrap();
    assert_eq!(a.params(), b.params());
    assert_ne!(a.params(), c.params());
    let arch = a.architecture();
    for (l, fan_in) in [(0usize, 8.0f64), (1, 64.0)] {
        let bound = 1.0 / fan_in.sqrt();
        let w = &a.params()[arch.weight_range(l)];
        assert!(w.iter().all(|v| v.abs() <= bound));
        // Uniform on [-bound, bound]: the largest magnitude is close to the bound.
        assert!(w.iter().fold(0.0f64, |m, v| m.max(v.abs())) > 0.9 * bound);
        assert!(a.params()[arch.bias_range(l)].iter().all(|v| v.abs() <= bound));
    }
}
