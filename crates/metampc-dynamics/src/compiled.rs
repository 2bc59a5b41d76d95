//! Models compiled to C: CasADi's generated code (or acados', which is CasADi's), loaded from a
//! shared library or compiled from a `.c` file, evaluated natively.
//!
//! A [`CompiledModel`] evaluates two functions of the library, both with inputs `(x, u)`:
//! - `function`: `(x, u) -> xdot`;
//! - `jacobian` (optional): `(x, u) -> (xdot, df/dx, df/du)` or `(x, u) -> (df/dx, df/du)`. The
//!   first form costs one call per linearization and shares the common subexpressions of `f`
//!   and its derivatives. Without it, the Jacobians are central differences of `function`,
//!   `2 (n + m)` more calls with steps `1e-6 max(1, |x_j|)` (about 1e-9 relative error: fine
//!   for a quick try, not for the MPC's exact linearization).
//!
//! CasADi stores matrices in compressed columns, and a Jacobian is usually sparse (a row of
//! `f` that is a velocity has one nonzero). The nonzeros of each output go into buffers sized at
//! construction and are scattered into the caller's dense row-major matrices through index
//! tables built there too (structural zeros written as 0), so an evaluation allocates nothing;
//! an output that is dense in the caller's order (a column vector `xdot`) is written in place.
//! Inputs must be dense: `x` is `n x 1` (or `1 x n`), `u` is `m x 1` (or `1 x m`; with `m = 0`
//! it may be left out).
//!
//! Every shape, count and pattern is checked against `n` and `m` when the model is built, with
//! a [`CompiledModelError`] naming the function, the argument and both shapes; a nonzero status
//! from the generated code, or a non-finite result, is an error of the evaluation.
//!
//! Threads: the model is `Send` and `Sync` (nothing is evaluated through `&self`); each instance
//! (and each clone) checks out its own CasADi memory and scratch, so instances on different
//! threads never share mutable state. The `unsafe` code is all in the private `ffi` module.
//!
//! [`compile_c`] turns a `.c` file into a shared library with the system C compiler, cached.

mod cache;
mod ffi;

use std::ffi::c_int;
use std::path::Path;
use std::sync::Arc;

use metampc_core::InvalidSetting;

pub use crate::compiled_types::{CompiledModelError, IntWidth};
use crate::dynamics::{Dynamics, MechanicalSystem};
use crate::error::{DynamicsError, Result, check_finite, check_len};
use ffi::{Bounds, Function, FunctionInstance, Library, Slot, Sparsity};

pub use cache::{COMPILE_FLAGS, CompileSettings, CompiledLibrary, Compiler, compile_c};

/// Largest state or input dimension a compiled model may declare (a bound checked before any
/// buffer is sized from it).
pub const MAX_COMPILED_DIM: usize = 4096;

/// What a [`CompiledModel`] loads: the dimensions and the names of the functions.
#[derive(Clone, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct CompiledModelSpec {
    /// State dimension `n`, in `1..=MAX_COMPILED_DIM`.
    pub state_dim: usize,
    /// Input dimension `m`, in `0..=MAX_COMPILED_DIM`.
    pub input_dim: usize,
    /// Name of `(x, u) -> xdot` in the library.
    pub function: String,
    /// Name of `(x, u) -> (xdot, df/dx, df/du)` or `(x, u) -> (df/dx, df/du)`; `None`: central
    /// differences of `function`.
    pub jacobian: Option<String>,
    /// Rows a residual network corrects ([`MechanicalSystem`]); `None`: the second half of the
    /// state.
    pub velocity_rows: Option<Vec<usize>>,
    /// The generated code's `casadi_int`.
    pub int_width: IntWidth,
}

impl CompiledModelSpec {
    /// `n` states, `m` inputs, `function` for `f`, no Jacobian function, CasADi's default width.
    pub fn new(state_dim: usize, input_dim: usize, function: impl Into<String>) -> Self {
        Self {
            state_dim,
            input_dim,
            function: function.into(),
            jacobian: None,
            velocity_rows: None,
            int_width: IntWidth::I64,
        }
    }
    /// With the Jacobian function `name`.
    pub fn with_jacobian(mut self, name: impl Into<String>) -> Self {
        self.jacobian = Some(name.into());
        self
    }
    /// With residual rows `rows`.
    pub fn with_velocity_rows(mut self, rows: Vec<usize>) -> Self {
        self.velocity_rows = Some(rows);
        self
    }

    /// Checks the dimensions, names and rows; returns the velocity rows.
    pub fn validate(&self) -> Result<Vec<usize>> {
        let (n, m) = (self.state_dim, self.input_dim);
        if n == 0 || n > MAX_COMPILED_DIM {
            return Err(InvalidSetting::value("state_dim", n, &format!("must be in 1..={MAX_COMPILED_DIM}")).into());
        }
        if m > MAX_COMPILED_DIM {
            return Err(InvalidSetting::value("input_dim", m, &format!("must be at most {MAX_COMPILED_DIM}")).into());
        }
        for (what, name) in [("function", Some(&self.function)), ("jacobian", self.jacobian.as_ref())] {
            if let Some(name) = name
                && (name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_'))
            {
                return Err(InvalidSetting::new(what, format!("{name:?} is not a C identifier")).into());
            }
        }
        let rows = self.velocity_rows.clone().unwrap_or_else(|| (n / 2..n).collect());
        let mut sorted = rows.clone();
        sorted.sort_unstable();
        sorted.dedup();
        if rows.is_empty() || sorted.len() != rows.len() || rows.iter().any(|&r| r >= n) {
            return Err(
                InvalidSetting::new("velocity_rows", format!("{rows:?} must be distinct indices below {n}")).into()
            );
        }
        Ok(rows)
    }
}

/// Where the nonzeros of one output go in the caller's dense row-major buffer.
#[derive(Clone, Debug)]
enum Scatter {
    /// The pattern is dense in the caller's order: written in place.
    Direct,
    /// Nonzero `k` goes to index `to[k]`; the other entries are structural zeros.
    Indices(Vec<usize>),
}

impl Scatter {
    /// For a pattern of shape `rows x cols` into a row-major `rows x cols` buffer (`transpose`:
    /// the pattern is `cols x rows`, e.g. a row vector for a column).
    fn new(sp: &Sparsity, transpose: bool) -> Self {
        let cols = if transpose { sp.nrow } else { sp.ncol };
        let mut to = Vec::with_capacity(sp.nnz());
        for j in 0..sp.ncol {
            for k in sp.colind[j]..sp.colind[j + 1] {
                let (r, c) = if transpose { (j, sp.row[k]) } else { (sp.row[k], j) };
                to.push(r * cols + c);
            }
        }
        if to.len() == sp.nrow * sp.ncol && to.iter().enumerate().all(|(k, &i)| k == i) {
            Scatter::Direct
        } else {
            Scatter::Indices(to)
        }
    }

    /// The buffer the function writes into: the caller's, or the scratch.
    fn target<'a>(&self, out: &'a mut [f64], scratch: &'a mut [f64]) -> &'a mut [f64] {
        match self {
            Scatter::Direct => out,
            Scatter::Indices(_) => scratch,
        }
    }

    /// Moves the nonzeros from the scratch into `out` (nothing for `Direct`).
    fn finish(&self, out: &mut [f64], scratch: &[f64]) {
        if let Scatter::Indices(to) = self {
            out.fill(0.0);
            for (&i, &v) in to.iter().zip(scratch) {
                out[i] = v;
            }
        }
    }
}

fn vector_shape(d: usize) -> String {
    format!("{d} x 1 (or 1 x {d})")
}

/// Checks a shape against `rows x cols` (or its transpose for a vector) and returns whether it
/// is transposed.
fn expect_shape(
    sp: &Sparsity,
    rows: usize,
    cols: usize,
    vector: bool,
    function: &str,
    which: &str,
) -> std::result::Result<bool, CompiledModelError> {
    if sp.nrow == rows && sp.ncol == cols {
        return Ok(false);
    }
    if vector && sp.nrow == cols && sp.ncol == rows {
        return Ok(true);
    }
    // An empty vector's shape does not matter.
    if vector && rows * cols == 0 && sp.nrow * sp.ncol == 0 {
        return Ok(false);
    }
    let expected = if vector { vector_shape(rows) } else { format!("{rows} x {cols}") };
    Err(CompiledModelError::Shape {
        function: function.to_string(),
        which: which.to_string(),
        expected,
        actual: (sp.nrow, sp.ncol),
    })
}

fn check_inputs(f: &Function, n: usize, m: usize) -> std::result::Result<(), CompiledModelError> {
    for (i, (which, dim)) in [("input 0 (x)", n), ("input 1 (u)", m)].into_iter().enumerate().take(f.inputs_len()) {
        let sp = f.input(i);
        expect_shape(sp, dim, 1, true, f.name(), which)?;
        if !sp.is_dense() {
            return Err(CompiledModelError::NotDense {
                function: f.name().to_string(),
                which: which.to_string(),
                nnz: sp.nnz(),
                size: sp.nrow * sp.ncol,
            });
        }
    }
    Ok(())
}

/// The Jacobian function and where its outputs go.
struct JacobianEval {
    instance: FunctionInstance,
    /// Whether output 0 is `xdot` (then `df/dx`, `df/du` follow).
    with_value: bool,
    value: Scatter,
    dfdx: Scatter,
    dfdu: Scatter,
}

/// Scratch for the nonzeros of each output, and for central differences.
#[derive(Clone, Debug, Default)]
struct Scratch {
    value: Vec<f64>,
    dfdx: Vec<f64>,
    dfdu: Vec<f64>,
    x: Vec<f64>,
    u: Vec<f64>,
    up: Vec<f64>,
    down: Vec<f64>,
}

/// A model from generated C code: see the [module docs](self).
pub struct CompiledModel {
    spec: CompiledModelSpec,
    n: usize,
    m: usize,
    rows: Vec<usize>,
    f: FunctionInstance,
    f_value: Scatter,
    jacobian: Option<JacobianEval>,
    scratch: Scratch,
}

impl std::fmt::Debug for CompiledModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CompiledModel")
            .field("library", &self.library_path())
            .field("spec", &self.spec)
            .finish_non_exhaustive()
    }
}

impl CompiledModel {
    /// Loads the functions of `spec` from the shared library at `library` and checks them.
    pub fn open(library: &Path, spec: &CompiledModelSpec) -> Result<Self> {
        let rows = spec.validate()?;
        let lib = Library::open(library)?;
        Self::build(&lib, spec, rows)
    }

    /// Compiles the C file `source` (cached, see [`compile_c`]) and loads `spec` from it.
    pub fn from_c_file(source: &Path, spec: &CompiledModelSpec, settings: &CompileSettings) -> Result<Self> {
        let text =
            std::fs::read(source).map_err(|e| CompiledModelError::Io { path: source.to_path_buf(), source: e })?;
        let stem = source.file_stem().and_then(|s| s.to_str()).unwrap_or("model");
        let built = compile_c(&text, stem, settings, &|| false)?;
        Self::open(&built.path, spec)
    }

    fn build(lib: &Arc<Library>, spec: &CompiledModelSpec, rows: Vec<usize>) -> Result<Self> {
        let (n, m) = (spec.state_dim, spec.input_dim);
        let vector = |label, d: usize| Slot { label, max: (d.max(1), d.max(1)), expected: vector_shape(d) };
        let matrix = |label, r: usize, c: usize| Slot { label, max: (r, c.max(1)), expected: format!("{r} x {c}") };
        let two_inputs = [vector("x", n), vector("u", m)];
        let one_input = [vector("x", n)];
        let input_options: Vec<&[Slot]> = if m == 0 { vec![&two_inputs, &one_input] } else { vec![&two_inputs] };
        let f = Function::new(
            lib,
            &spec.function,
            spec.int_width,
            &Bounds { inputs: &input_options, outputs: &[&[vector("xdot", n)]] },
        )?;
        check_inputs(&f, n, m)?;
        let transposed = expect_shape(f.output(0), n, 1, true, f.name(), "output 0 (xdot)")?;
        let f_value = Scatter::new(f.output(0), transposed);
        let mut scratch = Scratch { value: vec![0.0; f.output(0).nnz()], ..Scratch::default() };
        let jacobian = match &spec.jacobian {
            None => {
                scratch.x = vec![0.0; n];
                scratch.u = vec![0.0; m];
                scratch.up = vec![0.0; n];
                scratch.down = vec![0.0; n];
                None
            }
            Some(name) => {
                let three = [vector("xdot", n), matrix("df/dx", n, n), matrix("df/du", n, m)];
                let two = [matrix("df/dx", n, n), matrix("df/du", n, m)];
                let j = Function::new(
                    lib,
                    name,
                    spec.int_width,
                    &Bounds { inputs: &input_options, outputs: &[&three, &two] },
                )?;
                check_inputs(&j, n, m)?;
                let with_value = j.outputs_len() == 3;
                let first = usize::from(with_value);
                let value = if with_value {
                    let t = expect_shape(j.output(0), n, 1, true, j.name(), "output 0 (xdot)")?;
                    scratch.value.resize(scratch.value.len().max(j.output(0).nnz()), 0.0);
                    Scatter::new(j.output(0), t)
                } else {
                    Scatter::Direct
                };
                expect_shape(j.output(first), n, n, false, j.name(), &format!("output {first} (df/dx)"))?;
                let b_which = format!("output {} (df/du)", first + 1);
                expect_shape(j.output(first + 1), n, m, m == 0, j.name(), &b_which)?;
                scratch.dfdx = vec![0.0; j.output(first).nnz()];
                scratch.dfdu = vec![0.0; j.output(first + 1).nnz()];
                let dfdx = Scatter::new(j.output(first), false);
                let dfdu = if m == 0 { Scatter::Indices(Vec::new()) } else { Scatter::new(j.output(first + 1), false) };
                Some(JacobianEval { instance: j.instance()?, with_value, value, dfdx, dfdu })
            }
        };
        Ok(Self { spec: spec.clone(), n, m, rows, f: f.instance()?, f_value, jacobian, scratch })
    }

    /// What it was loaded with.
    pub fn spec(&self) -> &CompiledModelSpec {
        &self.spec
    }
    /// The library it evaluates.
    pub fn library_path(&self) -> &Path {
        self.f.function().library().path()
    }
    /// Whether the Jacobians come from a compiled function (not central differences).
    pub fn has_compiled_jacobian(&self) -> bool {
        self.jacobian.is_some()
    }
    /// A copy with its own CasADi memory and scratch (what `Clone` does), or the generated
    /// code's error if it cannot provide another memory.
    pub fn try_clone(&self) -> Result<Self> {
        let jacobian = match &self.jacobian {
            None => None,
            Some(j) => Some(JacobianEval {
                instance: j.instance.function().instance()?,
                with_value: j.with_value,
                value: j.value.clone(),
                dfdx: j.dfdx.clone(),
                dfdu: j.dfdu.clone(),
            }),
        };
        Ok(Self {
            spec: self.spec.clone(),
            n: self.n,
            m: self.m,
            rows: self.rows.clone(),
            f: self.f.function().instance()?,
            f_value: self.f_value.clone(),
            jacobian,
            scratch: self.scratch.clone(),
        })
    }

    /// `f` into `xdot` through the value function.
    fn value(&mut self, x: &[f64], u: &[f64], xdot: &mut [f64]) -> Result<()> {
        let Self { f, f_value, scratch, m, .. } = self;
        let out = f_value.target(xdot, &mut scratch.value);
        let inputs = [Some(x), Some(u)];
        let inputs = if *m == 0 && f.function().inputs_len() == 1 { &inputs[..1] } else { &inputs[..] };
        f.call(inputs, &mut [Some(out)]).map_err(|code| evaluation(f, code))?;
        f_value.finish(xdot, &scratch.value);
        Ok(())
    }

    fn central_differences(&mut self, x: &[f64], u: &[f64], dfdx: &mut [f64], dfdu: &mut [f64]) -> Result<()> {
        let (n, m) = (self.n, self.m);
        let mut xs = std::mem::take(&mut self.scratch.x);
        let mut us = std::mem::take(&mut self.scratch.u);
        let mut up = std::mem::take(&mut self.scratch.up);
        let mut down = std::mem::take(&mut self.scratch.down);
        xs.copy_from_slice(x);
        us.copy_from_slice(u);
        let mut result = Ok(());
        for j in 0..n + m {
            let (v, h) =
                if j < n { (x[j], 1e-6 * x[j].abs().max(1.0)) } else { (u[j - n], 1e-6 * u[j - n].abs().max(1.0)) };
            let mut run = |model: &mut Self, p: f64, out: &mut [f64]| {
                if j < n {
                    xs[j] = p
                } else {
                    us[j - n] = p
                }
                let r = model.value(&xs, &us, out);
                if j < n {
                    xs[j] = v
                } else {
                    us[j - n] = v
                }
                r
            };
            result = run(self, v + h, &mut up).and_then(|()| run(self, v - h, &mut down));
            if result.is_err() {
                break;
            }
            for i in 0..n {
                let d = (up[i] - down[i]) / (2.0 * h);
                if j < n { dfdx[i * n + j] = d } else { dfdu[i * m + j - n] = d }
            }
        }
        self.scratch.x = xs;
        self.scratch.u = us;
        self.scratch.up = up;
        self.scratch.down = down;
        result
    }
}

impl Clone for CompiledModel {
    /// A copy with its own CasADi memory. Panics only if the generated code cannot provide a
    /// memory, which its `checkout` does only when `malloc` fails (where Rust itself aborts);
    /// [`CompiledModel::try_clone`] returns that as an error instead.
    fn clone(&self) -> Self {
        self.try_clone().expect("the compiled model could not check out a CasADi memory (out of memory)")
    }
}

fn evaluation(instance: &FunctionInstance, code: c_int) -> DynamicsError {
    CompiledModelError::Evaluation { function: instance.function().name().to_string(), code }.into()
}

impl Dynamics for CompiledModel {
    fn state_dim(&self) -> usize {
        self.n
    }
    fn input_dim(&self) -> usize {
        self.m
    }
    fn eval(&mut self, x: &[f64], u: &[f64], xdot: &mut [f64]) -> Result<()> {
        check_len("x", x, self.n)?;
        check_len("u", u, self.m)?;
        check_len("xdot", xdot, self.n)?;
        self.value(x, u, xdot)?;
        check_finite("xdot of the compiled model", xdot)
    }

    fn eval_with_jacobians(
        &mut self,
        x: &[f64],
        u: &[f64],
        xdot: &mut [f64],
        dfdx: &mut [f64],
        dfdu: &mut [f64],
    ) -> Result<()> {
        let (n, m) = (self.n, self.m);
        check_len("x", x, n)?;
        check_len("u", u, m)?;
        check_len("xdot", xdot, n)?;
        check_len("dfdx", dfdx, n * n)?;
        check_len("dfdu", dfdu, n * m)?;
        let Some(with_value) = self.jacobian.as_ref().map(|j| j.with_value) else {
            self.value(x, u, xdot)?;
            self.central_differences(x, u, dfdx, dfdu)?;
            check_finite("xdot of the compiled model", xdot)?;
            check_finite("df/dx of the compiled model", dfdx)?;
            return check_finite("df/du of the compiled model", dfdu);
        };
        if !with_value {
            self.value(x, u, xdot)?;
        }
        let Self { jacobian: Some(jac), scratch: s, .. } = self else { return Ok(()) };
        let inputs = [Some(x), Some(u)];
        let inputs = if m == 0 && jac.instance.function().inputs_len() == 1 { &inputs[..1] } else { &inputs[..] };
        let a = jac.dfdx.target(dfdx, &mut s.dfdx);
        let b = jac.dfdu.target(dfdu, &mut s.dfdu);
        let status = if jac.with_value {
            let v = jac.value.target(xdot, &mut s.value);
            jac.instance.call(inputs, &mut [Some(v), Some(a), Some(b)])
        } else {
            jac.instance.call(inputs, &mut [Some(a), Some(b)])
        };
        status.map_err(|code| evaluation(&jac.instance, code))?;
        if jac.with_value {
            jac.value.finish(xdot, &s.value);
        }
        jac.dfdx.finish(dfdx, &s.dfdx);
        jac.dfdu.finish(dfdu, &s.dfdu);
        check_finite("xdot of the compiled model", xdot)?;
        check_finite("df/dx of the compiled model", dfdx)?;
        check_finite("df/du of the compiled model", dfdu)
    }
}

impl MechanicalSystem for CompiledModel {
    fn velocity_rows(&self) -> &[usize] {
        &self.rows
    }
}
