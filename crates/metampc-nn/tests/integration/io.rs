//! Weights on disk: round trip, metadata, and every way a file can be wrong.

use std::collections::HashMap;

use metampc_core::NonFinite;
use metampc_nn::{Activation, Mlp, NnError, io};
use safetensors::tensor::{Dtype, TensorView};

fn tmp(name: &str) -> std::path::PathBuf {
    metampc_testing::scratch_path("nn-io", name)
}

#[test]
fn round_trip_keeps_every_bit_and_the_metadata() {
    let mlp = Mlp::<f64>::new(&[5, 16, 16, 2], Activation::Silu, 3).unwrap();
    let path = tmp("round.safetensors");
    let extra = HashMap::from([("task".to_string(), "cartpole".to_string())]);
    io::save_with_metadata(&mlp, &path, &extra).unwrap();
    let (back, meta) = io::load_with_metadata(&path).unwrap();
    assert_eq!(back.architecture(), mlp.architecture());
    assert!(back.params().iter().zip(mlp.params()).all(|(a, b)| a.to_bits() == b.to_bits()));
    assert_eq!(meta.get("task").map(String::as_str), Some("cartpole"));
    let mut target = Mlp::<f64>::new(&[5, 16, 16, 2], Activation::Silu, 99).unwrap();
    io::load_into(&mut target, &path).unwrap();
    assert_eq!(target.params(), mlp.params());
}

#[test]
fn loading_into_a_different_architecture_is_refused() {
    let path = tmp("arch.safetensors");
    io::save(&Mlp::<f64>::new(&[5, 16, 2], Activation::Relu, 0).unwrap(), &path).unwrap();
    for (sizes, act) in [(&[5usize, 16, 3][..], Activation::Relu), (&[5, 16, 2][..], Activation::Tanh)] {
        let mut other = Mlp::<f64>::new(sizes, act, 1).unwrap();
        let before = other.params().to_vec();
        assert!(matches!(io::load_into(&mut other, &path), Err(NnError::ArchitectureMismatch { .. })));
        assert_eq!(other.params(), &before[..]);
    }
}

#[test]
fn truncated_corrupted_and_nan_files_are_refused() {
    let mlp = Mlp::new(&[3, 8, 1], Activation::Relu, 2).unwrap();
    let bytes = io::to_bytes(&mlp, &HashMap::new()).unwrap();
    for cut in [0, 4, 8, 20, bytes.len() / 2, bytes.len() - 1] {
        let err = io::from_bytes(&bytes[..cut]).unwrap_err();
        assert!(matches!(err, NnError::InvalidWeights(_)), "cut {cut}: {err}");
    }
    let mut corrupted = bytes.clone();
    let last = corrupted.len() - 3;
    corrupted[last] ^= 0x10;
    let err = io::from_bytes(&corrupted).unwrap_err();
    assert!(err.to_string().contains("checksum"), "{err}");
    // A NaN weight in a file without a checksum (as torch's save_file writes it).
    let mut params = mlp.params().to_vec();
    params[4] = f64::NAN;
    let le = |v: &[f64]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
    let arch = mlp.architecture();
    let buffers = [
        ("0.weight", vec![8, 3], le(&params[arch.weight_range(0)])),
        ("0.bias", vec![8], le(&params[arch.bias_range(0)])),
        ("2.weight", vec![1, 8], le(&params[arch.weight_range(1)])),
        ("2.bias", vec![1], le(&params[arch.bias_range(1)])),
    ];
    let views: Vec<_> = buffers
        .iter()
        .map(|(name, shape, bytes)| (*name, TensorView::new(Dtype::F64, shape.clone(), bytes).unwrap()))
        .collect();
    let metadata = HashMap::from([("activation".to_string(), "relu".to_string())]);
    let poisoned = safetensors::serialize(views, Some(metadata)).unwrap();
    let err = io::from_bytes(&poisoned).unwrap_err();
    assert!(matches!(err, NnError::NonFinite(NonFinite { index: 4, .. })), "{err}");
    assert!(matches!(io::load(tmp("missing.safetensors")), Err(NnError::Io { .. })));
}
