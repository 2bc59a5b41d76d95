//! `CompiledModel` on generated C: a hand-written pendulum in CasADi's convention (every shape,
//! width and failure the loader must handle) and CasADi's own code for the built-in cart-pole and
//! quadrotor (`tests/data/*_casadi.c`, made by `python/tools/gen_casadi_testdata.py`), checked
//! against the built-in models. Needs a C compiler (`cc` or `$CC`), as the feature does.

use std::path::{Path, PathBuf};

use metampc_dynamics::compiled::{CompiledLibrary, Compiler, compile_c};
use metampc_dynamics::{
    CartPole, CartPoleParams, CompileSettings, CompiledModel, CompiledModelError, CompiledModelSpec, Dynamics,
    DynamicsError, IntWidth, MechanicalSystem, Quadrotor, QuadrotorParams, ResidualDynamics, Rk4,
};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(name)
}

/// A fresh cache directory per test (tests run in parallel).
fn cache(test: &str) -> CompileSettings {
    let dir = std::env::temp_dir().join(format!("metampc-compiled-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    CompileSettings::new(dir)
}

fn pendulum_source() -> Vec<u8> {
    std::fs::read(data("pendulum_handwritten.c")).unwrap()
}

fn build(source: &[u8], test: &str) -> CompiledLibrary {
    compile_c(source, "pendulum", &cache(test), &|| false).unwrap()
}

fn open(lib: &Path, spec: CompiledModelSpec) -> Result<CompiledModel, CompiledModelError> {
    CompiledModel::open(lib, &spec).map_err(|e| match e {
        DynamicsError::Compiled(e) => e,
        other => panic!("not a compiled-model error: {other}"),
    })
}

/// The pendulum of the C file, in Rust.
fn pendulum(x: &[f64], u: &[f64]) -> ([f64; 2], [f64; 4], [f64; 2]) {
    let (g_over_l, b, k) = (19.62, 0.1, 2.0);
    ([x[1], -g_over_l * x[0].sin() - b * x[1] + k * u[0]], [0.0, 1.0, -g_over_l * x[0].cos(), -b], [0.0, k])
}

fn eval_all<D: Dynamics>(model: &mut D, x: &[f64], u: &[f64]) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let (n, m) = (model.state_dim(), model.input_dim());
    let (mut f, mut a, mut b) = (vec![f64::NAN; n], vec![f64::NAN; n * n], vec![f64::NAN; n * m]);
    model.eval_with_jacobians(x, u, &mut f, &mut a, &mut b).unwrap();
    let mut f_only = vec![f64::NAN; n];
    model.eval(x, u, &mut f_only).unwrap();
    assert_eq!(f, f_only, "eval and eval_with_jacobians disagree");
    (f, a, b)
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(p, q)| (p - q).abs()).fold(0.0, f64::max)
}

const POINTS: [([f64; 2], f64); 3] = [([0.3, -1.2], 0.7), ([-2.5, 0.4], -1.0), ([3.0, 2.0], 0.0)];

#[test]
fn pendulum_values_and_sparse_jacobians_match_the_analytic_model() {
    let lib = build(&pendulum_source(), "analytic");
    for jacobian in ["pend_jac3", "pend_jac2"] {
        let mut model = open(&lib.path, CompiledModelSpec::new(2, 1, "pend").with_jacobian(jacobian)).unwrap();
        assert!(model.has_compiled_jacobian());
        assert_eq!(model.velocity_rows(), &[1]);
        for (x, u) in POINTS {
            let (f, a, b) = eval_all(&mut model, &x, &[u]);
            let (fe, ae, be) = pendulum(&x, &[u]);
            assert!(max_diff(&f, &fe) < 1e-12, "{jacobian}: f {f:?} vs {fe:?}");
            // The structural zeros of the sparse patterns must come out as zeros (the buffers
            // started as NaN).
            assert!(max_diff(&a, &ae) < 1e-12, "{jacobian}: A {a:?} vs {ae:?}");
            assert!(max_diff(&b, &be) < 1e-12, "{jacobian}: B {b:?} vs {be:?}");
        }
    }
}

#[test]
fn central_differences_without_a_jacobian_function_and_row_vector_outputs() {
    let lib = build(&pendulum_source(), "differences");
    for function in ["pend", "pend_row"] {
        let mut model = open(&lib.path, CompiledModelSpec::new(2, 1, function)).unwrap();
        assert!(!model.has_compiled_jacobian());
        for (x, u) in POINTS {
            let (f, a, b) = eval_all(&mut model, &x, &[u]);
            let (fe, ae, be) = pendulum(&x, &[u]);
            assert!(max_diff(&f, &fe) < 1e-12, "{function}");
            assert!(max_diff(&a, &ae) < 1e-7, "{function}: A {a:?} vs {ae:?}");
            assert!(max_diff(&b, &be) < 1e-7, "{function}: B {b:?} vs {be:?}");
        }
    }
}

#[test]
fn the_32_bit_width_loads_when_declared_and_a_wrong_width_is_refused() {
    let mut source = b"#define casadi_int int\n".to_vec();
    source.extend(pendulum_source());
    let narrow = build(&source, "width32");
    let wide = build(&pendulum_source(), "width64");
    let spec = CompiledModelSpec::new(2, 1, "pend").with_jacobian("pend_jac3");
    let mut model = open(&narrow.path, CompiledModelSpec { int_width: IntWidth::I32, ..spec.clone() }).unwrap();
    let (x, u) = POINTS[0];
    let (f, a, _) = eval_all(&mut model, &x, &[u]);
    let (fe, ae, _) = pendulum(&x, &[u]);
    assert!(max_diff(&f, &fe) < 1e-12 && max_diff(&a, &ae) < 1e-12);
    let err = open(&narrow.path, spec.clone()).unwrap_err();
    assert!(matches!(err, CompiledModelError::IntWidth { declared: IntWidth::I64, .. }), "{err}");
    let err = open(&wide.path, CompiledModelSpec { int_width: IntWidth::I32, ..spec }).unwrap_err();
    assert!(matches!(err, CompiledModelError::IntWidth { declared: IntWidth::I32, .. }), "{err}");
}

#[test]
fn wrong_shapes_counts_and_names_are_refused_with_what_is_wrong() {
    let lib = build(&pendulum_source(), "shapes");
    let err = open(&lib.path, CompiledModelSpec::new(2, 1, "three_inputs")).unwrap_err();
    assert!(matches!(&err, CompiledModelError::Count { what: "inputs", actual: 3, .. }), "{err}");
    let err = open(&lib.path, CompiledModelSpec::new(2, 1, "two_outputs")).unwrap_err();
    assert!(matches!(&err, CompiledModelError::Count { what: "outputs", actual: 2, .. }), "{err}");
    let err = open(&lib.path, CompiledModelSpec::new(2, 1, "x_of_three")).unwrap_err();
    assert!(matches!(&err, CompiledModelError::Shape { actual: (3, 1), .. }), "{err}");
    assert!(err.to_string().contains("input 0 (x)"), "{err}");
    let err = open(&lib.path, CompiledModelSpec::new(2, 1, "u_of_two")).unwrap_err();
    assert!(err.to_string().contains("input 1 (u)") && err.to_string().contains("2 x 1"), "{err}");
    let err = open(&lib.path, CompiledModelSpec::new(2, 1, "sparse_x")).unwrap_err();
    assert!(matches!(&err, CompiledModelError::NotDense { nnz: 1, size: 2, .. }), "{err}");
    let err = open(&lib.path, CompiledModelSpec::new(2, 1, "xdot_of_three")).unwrap_err();
    assert!(err.to_string().contains("output 0 (xdot)"), "{err}");
    // The state dimension the caller declares is checked too.
    let err = open(&lib.path, CompiledModelSpec::new(3, 1, "pend")).unwrap_err();
    assert!(matches!(&err, CompiledModelError::Shape { actual: (2, 1), .. }), "{err}");
    // A Jacobian function that is the value function (one output) is refused.
    let err = open(&lib.path, CompiledModelSpec::new(2, 1, "pend").with_jacobian("pend")).unwrap_err();
    assert!(matches!(&err, CompiledModelError::Count { what: "outputs", .. }), "{err}");
    assert!(err.to_string().contains("3 or 2"), "{err}");
    let err = open(&lib.path, CompiledModelSpec::new(2, 1, "no_such_function")).unwrap_err();
    assert!(matches!(&err, CompiledModelError::MissingSymbol { symbol, .. } if symbol == "no_such_function"), "{err}");
    let err = open(Path::new("/nonexistent/model.so"), CompiledModelSpec::new(2, 1, "pend")).unwrap_err();
    assert!(matches!(&err, CompiledModelError::Load { .. }), "{err}");
    // Settings are checked before anything is loaded.
    let refused = |spec: CompiledModelSpec| {
        matches!(CompiledModel::open(&lib.path, &spec), Err(DynamicsError::InvalidSetting(_)))
    };
    assert!(refused(CompiledModelSpec::new(0, 1, "pend")));
    assert!(refused(CompiledModelSpec::new(1 << 20, 1, "pend")));
    assert!(refused(CompiledModelSpec::new(2, 1, "pend; rm")));
    assert!(refused(CompiledModelSpec::new(2, 1, "pend").with_velocity_rows(vec![2])));
}

#[test]
fn failing_status_and_nan_are_errors_of_the_evaluation() {
    let lib = build(&pendulum_source(), "failures");
    let mut model = open(&lib.path, CompiledModelSpec::new(2, 1, "fails")).unwrap();
    let mut f = [0.0; 2];
    model.eval(&[0.5, 0.0], &[0.0], &mut f).unwrap();
    let err = model.eval(&[1.5, 0.0], &[0.0], &mut f).unwrap_err();
    assert!(matches!(err, DynamicsError::Compiled(CompiledModelError::Evaluation { code: 3, .. })), "{err}");
    let mut model = open(&lib.path, CompiledModelSpec::new(2, 1, "gives_nan")).unwrap();
    model.eval(&[0.5, 0.0], &[0.0], &mut f).unwrap();
    let err = model.eval(&[-0.5, 0.0], &[0.0], &mut f).unwrap_err();
    assert!(matches!(err, DynamicsError::NonFinite(_)), "{err}");
    // Buffers of the wrong length are refused before the C code sees them.
    let err = model.eval(&[0.5], &[0.0], &mut f).unwrap_err();
    assert!(matches!(err, DynamicsError::ShapeMismatch(_)), "{err}");
}

#[test]
fn each_instance_checks_out_its_own_memory_and_threads_agree() {
    let lib = build(&pendulum_source(), "memories");
    let spec = CompiledModelSpec::new(2, 1, "pend").with_jacobian("pend_jac3");
    let mut counter = open(&lib.path, CompiledModelSpec::new(2, 1, "memories")).unwrap();
    let live = |counter: &mut CompiledModel| {
        let mut f = [0.0; 2];
        counter.eval(&[0.0, 0.0], &[0.0], &mut f).unwrap();
        f[0]
    };
    let base = live(&mut counter);
    let model = open(&lib.path, spec).unwrap();
    assert_eq!(live(&mut counter), base + 1.0);
    let copies: Vec<CompiledModel> = (0..3).map(|_| model.clone()).collect();
    assert_eq!(live(&mut counter), base + 4.0);
    let expected: Vec<_> = POINTS.iter().map(|(x, u)| pendulum(x, &[*u])).collect();
    std::thread::scope(|s| {
        for mut copy in copies {
            let expected = &expected;
            s.spawn(move || {
                for _ in 0..2000 {
                    for ((x, u), (fe, ae, be)) in POINTS.iter().zip(expected) {
                        let (f, a, b) = eval_all(&mut copy, x, &[*u]);
                        assert!(max_diff(&f, fe) < 1e-12 && max_diff(&a, ae) < 1e-12 && max_diff(&b, be) < 1e-12);
                    }
                }
            });
        }
    });
    // The copies were dropped with their threads: their memories are back.
    assert_eq!(live(&mut counter), base + 1.0);
    drop(model);
    assert_eq!(live(&mut counter), base);
}

#[test]
fn the_cache_reuses_intact_libraries_and_rebuilds_corrupted_or_stale_ones() {
    let settings = cache("cache");
    let source = pendulum_source();
    let spec = CompiledModelSpec::new(2, 1, "pend").with_jacobian("pend_jac3");
    let first = compile_c(&source, "pendulum", &settings, &|| false).unwrap();
    assert!(first.rebuilt);
    let again = compile_c(&source, "pendulum", &settings, &|| false).unwrap();
    assert_eq!(again, CompiledLibrary { path: first.path.clone(), rebuilt: false });
    let check = first.path.with_extension("so.check");
    let evaluates = |lib: &CompiledLibrary| {
        let mut model = open(&lib.path, spec.clone()).unwrap();
        let (x, u) = POINTS[1];
        let (f, _, _) = eval_all(&mut model, &x, &[u]);
        assert!(max_diff(&f, &pendulum(&x, &[u]).0) < 1e-12);
    };
    evaluates(&again);
    // Files are replaced by rename, never written in place: a loaded library stays intact.
    let replace = |path: &Path, bytes: &[u8]| {
        let tmp = path.with_extension("replacement");
        std::fs::write(&tmp, bytes).unwrap();
        std::fs::rename(&tmp, path).unwrap();
    };
    // A truncated library.
    let bytes = std::fs::read(&first.path).unwrap();
    replace(&first.path, &bytes[..bytes.len() / 2]);
    let rebuilt = compile_c(&source, "pendulum", &settings, &|| false).unwrap();
    assert!(rebuilt.rebuilt, "a truncated library was taken from the cache");
    evaluates(&rebuilt);
    // One flipped byte.
    let mut bytes = std::fs::read(&first.path).unwrap();
    let middle = bytes.len() / 2;
    bytes[middle] ^= 0x40;
    replace(&first.path, &bytes);
    assert!(compile_c(&source, "pendulum", &settings, &|| false).unwrap().rebuilt, "a corrupted library was reused");
    // A stale library: another build under this name with a record that vouches for it.
    let other = compile_c(b"int other_function(void) { return 1; }\n", "other", &settings, &|| false).unwrap();
    replace(&first.path, &std::fs::read(&other.path).unwrap());
    let other_check = other.path.with_extension("so.check");
    replace(&check, &std::fs::read(&other_check).unwrap());
    let fixed = compile_c(&source, "pendulum", &settings, &|| false).unwrap();
    assert!(fixed.rebuilt, "a stale library was reused");
    evaluates(&fixed);
    // A missing record.
    std::fs::remove_file(&check).unwrap();
    assert!(compile_c(&source, "pendulum", &settings, &|| false).unwrap().rebuilt);
    assert!(!compile_c(&source, "pendulum", &settings, &|| false).unwrap().rebuilt);
    // No temporary files are left behind.
    let leftovers: Vec<_> = std::fs::read_dir(&settings.cache_dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|name| name.contains(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

#[test]
fn a_missing_or_failing_compiler_and_an_interruption_are_typed_errors() {
    let settings = CompileSettings { compiler: Some("/nonexistent/bin/cc".into()), ..cache("compiler") };
    let err = compile_c(&pendulum_source(), "pendulum", &settings, &|| false).unwrap_err();
    assert!(matches!(err, DynamicsError::Compiled(CompiledModelError::CompilerNotFound { .. })), "{err}");
    // `false` runs but rejects `--version`.
    let settings = CompileSettings { compiler: Some("false".into()), ..cache("compiler") };
    let err = Compiler::find(&settings).unwrap_err();
    assert!(matches!(err, DynamicsError::Compiled(CompiledModelError::CompilerNotFound { .. })), "{err}");
    let settings = cache("compiler");
    let err = compile_c(b"this is not C\n", "broken", &settings, &|| false).unwrap_err();
    match err {
        DynamicsError::Compiled(CompiledModelError::CompileFailed { stderr, name, .. }) => {
            assert_eq!(name, "broken");
            assert!(!stderr.is_empty());
        }
        other => panic!("{other}"),
    }
    let err = compile_c(&pendulum_source(), "pendulum", &settings, &|| true).unwrap_err();
    assert!(matches!(err, DynamicsError::Compiled(CompiledModelError::Interrupted)), "{err}");
    let bad = CompileSettings { timeout_seconds: 0.0, ..settings };
    assert!(matches!(compile_c(b"", "x", &bad, &|| false), Err(DynamicsError::InvalidSetting(_))));
}

#[test]
fn the_compiled_model_is_a_nominal_model_for_the_residual_and_for_rk4() {
    let lib = build(&pendulum_source(), "residual");
    let model = open(&lib.path, CompiledModelSpec::new(2, 1, "pend").with_jacobian("pend_jac3")).unwrap();
    let mlp = metampc_nn::Mlp::<f64>::new(&[3, 8, 1], metampc_nn::Activation::Tanh, 4).unwrap();
    let mut residual = ResidualDynamics::on_velocity_rows(model, mlp.clone()).unwrap();
    // The same residual on a pendulum implemented in Rust by a callable-free twin: the compiled
    // model's value and Jacobians, checked above, plus the network's; compared through RK4.
    let mut rk4 = Rk4::new(2, 1, 2, 1).unwrap();
    let (x, u) = ([0.4, -0.3], [0.2]);
    let (mut next, mut a, mut b) = ([0.0; 2], [0.0; 4], [0.0; 2]);
    rk4.step_with_sensitivities(&mut residual, &x, &u, 0.05, &mut next, &mut a, &mut b).unwrap();
    // Finite differences of the discrete map.
    let h = 1e-6;
    for j in 0..3 {
        let (mut xp, mut xm, mut up, mut um) = (x, x, u, u);
        if j < 2 {
            xp[j] += h;
            xm[j] -= h;
        } else {
            up[0] += h;
            um[0] -= h;
        }
        let (mut np, mut nm) = ([0.0; 2], [0.0; 2]);
        rk4.step(&mut residual, &xp, &up, 0.05, &mut np).unwrap();
        rk4.step(&mut residual, &xm, &um, 0.05, &mut nm).unwrap();
        for i in 0..2 {
            let fd = (np[i] - nm[i]) / (2.0 * h);
            let exact = if j < 2 { a[i * 2 + j] } else { b[i] };
            assert!((fd - exact).abs() < 1e-7, "d next[{i}] / d[{j}]: {fd} vs {exact}");
        }
    }
}

/// The CasADi-generated cart-pole and quadrotor against the built-in models: both compute the
/// same expressions, so values and Jacobians agree to rounding.
#[test]
fn casadi_generated_cartpole_and_quadrotor_match_the_built_in_models() {
    let settings = cache("casadi");
    let mut cart = CompiledModel::from_c_file(
        &data("cartpole_casadi.c"),
        &CompiledModelSpec::new(4, 1, "metampc_f").with_jacobian("metampc_f_jac").with_velocity_rows(vec![1, 3]),
        &settings,
    )
    .unwrap();
    let mut builtin = CartPole::new(CartPoleParams::nominal()).unwrap();
    let mut quad = CompiledModel::from_c_file(
        &data("quadrotor_casadi.c"),
        &CompiledModelSpec::new(6, 2, "metampc_f").with_jacobian("metampc_f_jac").with_velocity_rows(vec![1, 3, 5]),
        &settings,
    )
    .unwrap();
    let mut quad_builtin = Quadrotor::new(QuadrotorParams::nominal()).unwrap();
    let mut rng = metampc_core::Rng::new(11);
    for _ in 0..200 {
        let x: Vec<f64> = (0..4).map(|_| rng.uniform_in(-3.0, 3.0)).collect();
        let u = [rng.uniform_in(-10.0, 10.0)];
        let (f, a, b) = eval_all(&mut cart, &x, &u);
        let (fe, ae, be) = eval_all(&mut builtin, &x, &u);
        let scale = 1.0 + fe.iter().chain(&ae).chain(&be).fold(0.0f64, |s, v| s.max(v.abs()));
        assert!(max_diff(&f, &fe) <= 1e-12 * scale, "cart-pole f at {x:?}: {f:?} vs {fe:?}");
        assert!(max_diff(&a, &ae) <= 1e-12 * scale, "cart-pole A at {x:?}");
        assert!(max_diff(&b, &be) <= 1e-12 * scale, "cart-pole B at {x:?}");

        let x: Vec<f64> = (0..6).map(|_| rng.uniform_in(-3.0, 3.0)).collect();
        let u = [rng.uniform_in(0.05, 0.3), rng.uniform_in(0.05, 0.3)];
        let (f, a, b) = eval_all(&mut quad, &x, &u);
        let (fe, ae, be) = eval_all(&mut quad_builtin, &x, &u);
        let scale = 1.0 + fe.iter().chain(&ae).chain(&be).fold(0.0f64, |s, v| s.max(v.abs()));
        assert!(max_diff(&f, &fe) <= 1e-12 * scale, "quadrotor f at {x:?}: {f:?} vs {fe:?}");
        assert!(max_diff(&a, &ae) <= 1e-12 * scale, "quadrotor A at {x:?}");
        assert!(max_diff(&b, &be) <= 1e-12 * scale, "quadrotor B at {x:?}");
    }
}
