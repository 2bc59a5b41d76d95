//! Shared test helpers: a naive reference MLP and random data.

#![allow(dead_code, missing_docs)]

use metampc_core::Rng;
use metampc_nn::{Activation, Architecture};

/// Straightforward loops, no kernels: the reference forward pass. Returns the outputs and the
/// smallest |pre-activation| over hidden units (how close a ReLU sample is to a kink).
pub fn naive_forward(arch: &Architecture, params: &[f64], x: &[f64]) -> (Vec<f64>, f64) {
    let sizes = arch.sizes();
    let mut a = x.to_vec();
    let mut closest_kink = f64::INFINITY;
    for l in 0..arch.num_layers() {
        let (fan_in, fan_out) = (sizes[l], sizes[l + 1]);
        let w = &params[arch.weight_range(l)];
        let b = &params[arch.bias_range(l)];
        let mut z = vec![0.0; fan_out];
        for o in 0..fan_out {
            z[o] = b[o] + (0..fan_in).map(|i| w[o * fan_in + i] * a[i]).sum::<f64>();
        }
        if l + 1 < arch.num_layers() {
            closest_kink = z.iter().fold(closest_kink, |m, v| m.min(v.abs()));
            a = z.iter().map(|&v| arch.activation().value(v)).collect();
        } else {
            a = z;
        }
    }
    (a, closest_kink)
}

pub fn random_vec(rng: &mut Rng, n: usize, scale: f64) -> Vec<f64> {
    (0..n).map(|_| scale * rng.normal()).collect()
}

pub const ACTIVATIONS: [Activation; 4] = [Activation::Relu, Activation::Tanh, Activation::Silu, Activation::Softplus];

/// Relative agreement: |a - b| <= tol * max(1, |b|).
pub fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * b.abs().max(1.0)
}
