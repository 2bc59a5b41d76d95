//! Bindings of the compiled models (`metampc_dynamics::CompiledModel`): loading a shared library
//! or compiling a `.c` file of CasADi's calling convention into a `Dynamics`. The CasADi side
//! (code generation, the fallback without a compiler) is `metampc/casadi.py`.

use std::path::PathBuf;
use std::sync::Mutex;

use metampc::dynamics::compiled::{CompileSettings, Compiler, compile_c};
use metampc::dynamics::{CompiledModel, CompiledModelSpec, IntWidth};
use pyo3::prelude::*;

use crate::errors::{config_error, dynamics_error};

fn int_width(name: &str) -> PyResult<IntWidth> {
    match name {
        "i64" => Ok(IntWidth::I64),
        "i32" => Ok(IntWidth::I32),
        other => Err(config_error(format!("int_width: expected \"i64\" or \"i32\", got {other:?}"))),
    }
}

/// The model's description, as `Dynamics.from_library` and `Dynamics.from_c` take it.
pub(crate) fn spec(
    state_dim: usize,
    input_dim: usize,
    function: String,
    jacobian: Option<String>,
    velocity_rows: Option<Vec<usize>>,
    width: &str,
) -> PyResult<CompiledModelSpec> {
    Ok(CompiledModelSpec { state_dim, input_dim, function, jacobian, velocity_rows, int_width: int_width(width)? })
}

/// `Dynamics.from_library`: see its docs in `models.rs`.
pub(crate) fn from_library(py: Python<'_>, path: PathBuf, spec: &CompiledModelSpec) -> PyResult<CompiledModel> {
    py.detach(|| CompiledModel::open(&path, spec)).map_err(dynamics_error)
}

/// `Dynamics.from_c`: see its docs in `models.rs`. The compiler polls for Ctrl-C; an
/// interruption re-raises the `KeyboardInterrupt`.
pub(crate) fn from_c(
    py: Python<'_>,
    (source, name): (Vec<u8>, &str),
    spec: &CompiledModelSpec,
    cache_dir: PathBuf,
    compiler: Option<String>,
) -> PyResult<CompiledModel> {
    let settings = CompileSettings { compiler, ..CompileSettings::new(cache_dir) };
    let signal: Mutex<Option<PyErr>> = Mutex::new(None);
    let interrupted = || {
        Python::attach(|py| match py.check_signals() {
            Ok(()) => false,
            Err(e) => {
                if let Ok(mut slot) = signal.lock() {
                    slot.get_or_insert(e);
                }
                true
            }
        })
    };
    let built = py.detach(|| compile_c(&source, name, &settings, &interrupted));
    if let Some(e) = signal.into_inner().ok().flatten() {
        return Err(e);
    }
    let built = built.map_err(dynamics_error)?;
    from_library(py, built.path, spec)
}

/// The C compiler `compiler` names (`None`: `$CC`, else `cc`) and what its `--version` says;
/// raises `MetampcIOError` if there is none that runs.
#[pyfunction]
#[pyo3(signature = (compiler = None))]
fn _c_compiler(py: Python<'_>, compiler: Option<String>) -> PyResult<(String, String)> {
    let settings = CompileSettings { compiler, ..CompileSettings::new(".") };
    let found = py.detach(|| Compiler::find(&settings)).map_err(dynamics_error)?;
    Ok((found.display(), found.identity))
}

/// Registers the functions of this module.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // Private: set as an attribute, so that it stays out of the module's `__all__`.
    m.setattr("_c_compiler", wrap_pyfunction!(_c_compiler, m)?)?;
    crate::stub::add_types(m, &[("_c_compiler", "(compiler: str | None) -> tuple[str, str]")])?;
    Ok(())
}
