//! Sizes from callers and files are bounded before anything is allocated (issue 22): each case
//! here aborted the process (allocation failure) or hung before.

use std::collections::HashMap;

use metampc_core::LimitExceeded;
use metampc_nn::{
    Activation, Adam, AdamConfig, Architecture, FineTuner, Loss, Maml, MamlConfig, Mlp, NnError, Samples, io,
};
use safetensors::tensor::{Dtype, TensorView};

fn limit(e: NnError) -> LimitExceeded {
    match e {
        NnError::Limit(l) => l,
        other => panic!("expected a LimitExceeded, got {other}"),
    }
}

#[test]
fn huge_layers_and_deep_networks_are_refused() {
    assert_eq!(
        limit(Mlp::<f64>::new(&[3, 1_000_000_000, 2], Activation::Relu, 0).unwrap_err()).limit,
        "MAX_LAYER_WIDTH"
    );
    assert_eq!(limit(Mlp::<f64>::new(&[3, usize::MAX, 2], Activation::Relu, 0).unwrap_err()).limit, "MAX_LAYER_WIDTH");
    assert_eq!(limit(Mlp::<f64>::new(&[8, 60_000, 60_000, 3], Activation::Relu, 0).unwrap_err()).limit, "MAX_PARAMS");
    assert_eq!(limit(Architecture::new(&[2; 100], Activation::Relu).unwrap_err()).limit, "MAX_LAYERS");
    let arch = Architecture::new(&[3, 64, 2], Activation::Relu).unwrap();
    assert_eq!(limit(arch.check_batch(1 << 40).unwrap_err()).limit, "MAX_ELEMENTS");
    assert!(arch.check_batch(1000).is_ok());
}

/// A small file whose metadata claims a huge architecture, or one that disagrees with its
/// tensors.
fn forged(layer_sizes: &str, format: Option<&str>) -> Vec<u8> {
    let w = vec![0u8; 8 * 2 * 3];
    let b = vec![0u8; 8 * 2];
    let views = vec![
        ("0.weight".to_string(), TensorView::new(Dtype::F64, vec![2, 3], &w).unwrap()),
        ("0.bias".to_string(), TensorView::new(Dtype::F64, vec![2], &b).unwrap()),
    ];
    let mut meta = HashMap::from([
        ("layer_sizes".to_string(), layer_sizes.to_string()),
        ("activation".to_string(), "relu".to_string()),
    ]);
    if let Some(f) = format {
        meta.insert("format".into(), f.into());
    }
    safetensors::serialize(views, Some(meta)).unwrap()
}

#[test]
fn file_metadata_is_checked_before_allocation() {
    assert!(io::from_bytes(&forged("[3, 2]", None)).is_ok());
    assert!(io::from_bytes(&forged("[3, 2]", Some(io::FORMAT))).is_ok());
    let e = limit(io::from_bytes(&forged("[8, 1000000, 1000000, 1000000, 3]", None)).unwrap_err());
    assert_eq!(e.limit, "MAX_LAYER_WIDTH");
    let e = io::from_bytes(&forged("[3, 18446744073709551615, 2]", None)).unwrap_err();
    assert!(matches!(e, NnError::Limit(_)), "{e}");
    // Within the limits but not what the tensors hold: refused before the 8 MB vector exists.
    let e = io::from_bytes(&forged("[3, 1000, 2]", None)).unwrap_err();
    assert!(matches!(e, NnError::InvalidWeights(_) | NnError::ArchitectureMismatch { .. }), "{e}");
    let e = io::from_bytes(&forged("[3, 2]", Some("metampc-mlp/2"))).unwrap_err();
    assert!(e.to_string().contains("metampc-mlp/2"), "{e}");
}

#[test]
fn saves_replace_only_regular_files() {
    let mlp = Mlp::<f64>::new(&[3, 4, 2], Activation::Tanh, 1).unwrap();
    let dir = metampc_testing::scratch_dir("nn-limits");
    std::fs::create_dir_all(dir.join("sub")).unwrap();
    let e = io::save(&mlp, dir.join("sub")).unwrap_err();
    assert!(matches!(e, NnError::File(metampc_core::FileError::NotRegularFile { .. })), "{e}");
    let e = io::save(&mlp, "/dev/null").unwrap_err();
    assert!(matches!(e, NnError::File(metampc_core::FileError::NotRegularFile { .. })), "{e}");
    assert!(io::save(&mlp, dir.join("missing/w.safetensors")).is_err());
    io::save(&mlp, dir.join("w.safetensors")).unwrap();
    assert_eq!(io::load(dir.join("w.safetensors")).unwrap().params(), mlp.params());
    let names: Vec<String> =
        std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    assert!(names.iter().all(|n| !n.ends_with(".tmp")), "{names:?}");
    assert!(matches!(io::load("/dev/zero").unwrap_err(), NnError::File(_)));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn counts_and_threads_are_bounded() {
    let arch = Architecture::new(&[3, 8, 2], Activation::Relu).unwrap();
    let cfg = |f: &dyn Fn(&mut MamlConfig)| {
        let mut c = MamlConfig::default();
        f(&mut c);
        c
    };
    let e = Maml::<f64>::new(&arch, cfg(&|c| c.tasks_per_batch = 1_000_000_000)).unwrap_err();
    assert_eq!(limit(e).limit, "MAX_COUNT");
    let e = Maml::<f64>::new(&arch, cfg(&|c| c.threads = 1 << 63)).unwrap_err();
    assert_eq!(limit(e).limit, "MAX_THREADS");
    let e = Maml::<f64>::new(&arch, cfg(&|c| c.inner_steps = 1 << 40)).unwrap_err();
    assert_eq!(limit(e).limit, "MAX_ITERATIONS");
    let e = Maml::<f64>::new(
        &arch,
        cfg(&|c| {
            c.tasks_per_batch = 100_000;
            c.inner_steps = 100;
        }),
    )
    .unwrap_err();
    assert_eq!(limit(e).limit, "MAX_ELEMENTS");

    let mut mlp = Mlp::new(&[3, 8, 2], Activation::Relu, 0).unwrap();
    let before = mlp.params().to_vec();
    let (x, y) = (vec![0.1; 12], vec![0.2; 8]);
    let mut tuner = FineTuner::new(mlp.architecture(), 4, Loss::Mse);
    let mut adam = Adam::new(AdamConfig::with_lr(1e-3)).unwrap();
    let e = tuner.fit(&mut mlp, &mut adam, Samples::new(&x, &y), 1_000_000_000).unwrap_err();
    assert_eq!(limit(e).limit, "MAX_ITERATIONS");
    assert_eq!(mlp.params(), before.as_slice());
}

/// Steps with finite inputs whose result would overflow are refused, leaving everything as it
/// was (issue 22: 1e308 gradients at lr 1e10 wrote NaN and -inf into the parameters).
#[test]
fn overflowing_optimizer_steps_are_refused() {
    use metampc_nn::{Optimizer, Sgd, SgdConfig};
    let grads = vec![1e308, -1e308, 3.0];
    let mut adam = Adam::new(AdamConfig::with_lr(1e10)).unwrap();
    let mut params = vec![-1e308, 1e308, 1.0];
    let before = params.clone();
    assert!(matches!(adam.step(&mut params, &grads), Err(NnError::NonFiniteStep { .. })));
    assert_eq!(params, before);
    assert_eq!(adam.steps(), 0);
    // The same optimizer still takes ordinary steps, bit for bit as a fresh one.
    let (mut a, mut b) = (vec![0.5f64, -0.25, 1.0], vec![0.5f64, -0.25, 1.0]);
    let mut fresh = Adam::new(AdamConfig::with_lr(1e10)).unwrap();
    adam.step(&mut a, &[0.1, 0.2, -0.3]).unwrap();
    fresh.step(&mut b, &[0.1, 0.2, -0.3]).unwrap();
    assert_eq!(a, b);
    assert!(a.iter().all(|v| v.is_finite()));

    let mut sgd = Sgd::new(SgdConfig { lr: 1e10, momentum: 0.9, ..SgdConfig::default() }).unwrap();
    let mut params = vec![-1e308, 1e308, 1.0];
    assert!(matches!(sgd.step(&mut params, &grads), Err(NnError::NonFiniteStep { .. })));
    assert_eq!(params, before);
    let mut p = vec![1.0, 2.0, 3.0];
    sgd.step(&mut p, &[1.0, 1.0, 1.0]).unwrap();
    assert_eq!(p, vec![1.0 - 1e10, 2.0 - 1e10, 3.0 - 1e10]);
}
