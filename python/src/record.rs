//! Bindings of the MCAP recorder (`metampc_record::Recorder`), so a closed loop run from Python
//! (your own robot) is recorded in the same format as the paper's experiments.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Mutex;

use metampc::record::Recorder;
use pyo3::prelude::*;

use crate::convert::vector;
use crate::errors::{Kind, bad_input, error, record_error};

/// An MCAP recording of a closed loop, as `run_paper(record_dir=...)` writes them (Foxglove reads
/// it; `read_recording` reads it back): channels `/plant/state`, `/control`, `/reference`,
/// `/mpc/prediction`, ... with JSON messages, stamped with the controller's time. Use it as a
/// context manager, or call `close()`; a recorder that is dropped is closed too.
///
/// Threads: one Recorder serves one thread at a time. Its long calls release the GIL, so another
/// thread calling it, or reading it, while such a call runs gets `ConcurrentUseError`; give each
/// thread its own Recorder, or put a lock around a shared one.
///
/// Arguments:
///     path: The `.mcap` file (created or truncated; missing directories are made).
///     metadata: Text pairs for the file's metadata record (e.g. system, variant, seed). Default
///         none.
///
/// Raises:
///     MetampcIOError: If the file cannot be created.
#[pyclass(module = "metampc._metampc", name = "Recorder")]
pub struct PyRecorder {
    inner: Mutex<Option<Recorder>>,
    path: PathBuf,
}

impl PyRecorder {
    fn with(&self, f: impl FnOnce(&mut Recorder) -> metampc::record::Result<()>) -> PyResult<()> {
        let mut guard = self.inner.lock().map_err(|_| error(Kind::Io, "the recorder was poisoned by a panic"))?;
        match guard.as_mut() {
            Some(r) => f(r).map_err(record_error),
            None => Err(bad_input(format!("the recording {} is closed", self.path.display()))),
        }
    }
}

fn time(t: f64) -> PyResult<f64> {
    if !(t.is_finite() && t >= 0.0) {
        return Err(bad_input(format!("t: expected a finite time >= 0, got {t}")));
    }
    Ok(t)
}

#[pymethods]
impl PyRecorder {
    /// The stub's types of the members (see `crate::stub`).
    #[classattr]
    fn _stub_types() -> Vec<(&'static str, &'static str)> {
        vec![
            ("__new__", "(path: str | os.PathLike[str], metadata: Mapping[str, str] | None) -> Recorder"),
            ("state", "(t: float, x: _ArrayLike) -> None"),
            ("control", "(t: float, u: _ArrayLike, saturated: bool) -> None"),
            ("reference", "(t: float, reference: _ArrayLike) -> None"),
            ("prediction", "(t: float, states: _ArrayLike, inputs: _ArrayLike) -> None"),
            ("close", "() -> None"),
            ("path", "str"),
            ("__enter__", "() -> Recorder"),
            ("__exit__", "(_kind: object, _value: object, _traceback: object) -> bool"),
        ]
    }
    #[new]
    #[pyo3(signature = (path, metadata = None))]
    fn new(path: PathBuf, metadata: Option<BTreeMap<String, String>>) -> PyResult<Self> {
        let recorder = Recorder::create(&path, &metadata.unwrap_or_default()).map_err(record_error)?;
        Ok(Self { inner: Mutex::new(Some(recorder)), path })
    }
    /// Records the true state at time `t` (s).
    ///
    /// Arguments:
    ///     t: Time (s), >= 0.
    ///     x: The state, 1-D.
    ///
    /// Raises:
    ///     BadInputError: If `t` or `x` is malformed, or the recording is closed.
    ///     MetampcIOError: If the file cannot be written.
    fn state(
        slf: &Bound<'_, Self>,
        #[pyo3(from_py_with = crate::convert::real)] t: f64,
        x: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        crate::errors::with_ref(slf, |this| -> PyResult<()> {
            let (t, x) = (time(t)?, vector(x, "x", None)?);
            this.with(|r| r.state(t, &x))
        })
    }
    /// Records the applied input at time `t` (s).
    ///
    /// Arguments:
    ///     t: Time (s), >= 0.
    ///     u: The input, 1-D.
    ///     saturated: Whether it hit a bound. Default False.
    ///
    /// Raises:
    ///     BadInputError: If `t` or `u` is malformed, or the recording is closed.
    ///     MetampcIOError: If the file cannot be written.
    #[pyo3(signature = (t, u, saturated = false))]
    fn control(
        slf: &Bound<'_, Self>,
        #[pyo3(from_py_with = crate::convert::real)] t: f64,
        u: &Bound<'_, PyAny>,
        saturated: bool,
    ) -> PyResult<()> {
        crate::errors::with_ref(slf, |this| -> PyResult<()> {
            let (t, u) = (time(t)?, vector(u, "u", None)?);
            this.with(|r| r.control(t, &u, saturated))
        })
    }
    /// Records the state reference (one state, or one per stage).
    ///
    /// Arguments:
    ///     t: Time (s), >= 0.
    ///     reference: Shape `(n,)` or `(stages, n)`.
    ///
    /// Raises:
    ///     BadInputError: If `t` or `reference` is malformed, or the recording is closed.
    ///     MetampcIOError: If the file cannot be written.
    fn reference(
        slf: &Bound<'_, Self>,
        #[pyo3(from_py_with = crate::convert::real)] t: f64,
        reference: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        crate::errors::with_ref(slf, |this| -> PyResult<()> {
            let t = time(t)?;
            let (flat, width) = flatten(reference, "reference")?;
            this.with(|r| r.reference(t, &flat, width))
        })
    }
    /// Records the MPC's plan.
    ///
    /// Arguments:
    ///     t: Time (s), >= 0.
    ///     states: Predicted states, shape `(N+1, n)`.
    ///     inputs: Planned inputs, shape `(N, m)`.
    ///
    /// Raises:
    ///     BadInputError: If an argument is malformed, or the recording is closed.
    ///     MetampcIOError: If the file cannot be written.
    fn prediction(
        slf: &Bound<'_, Self>,
        #[pyo3(from_py_with = crate::convert::real)] t: f64,
        states: &Bound<'_, PyAny>,
        inputs: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        crate::errors::with_ref(slf, |this| -> PyResult<()> {
            let t = time(t)?;
            let (xs, n) = flatten(states, "states")?;
            let (us, m) = flatten(inputs, "inputs")?;
            this.with(|r| r.prediction(t, &xs, n, &us, m))
        })
    }
    /// Finishes the file (summary and footer); later records raise. Closing twice is allowed.
    ///
    /// Raises:
    ///     MetampcIOError: If the file cannot be written.
    fn close(slf: &Bound<'_, Self>) -> PyResult<()> {
        crate::errors::with_ref(slf, |this| -> PyResult<()> {
            let mut guard = this.inner.lock().map_err(|_| error(Kind::Io, "the recorder was poisoned by a panic"))?;
            match guard.take() {
                Some(r) => r.finish().map_err(record_error),
                None => Ok(()),
            }
        })
    }
    /// The file.
    #[getter]
    fn path(slf: &Bound<'_, Self>) -> PyResult<String> {
        crate::errors::map_ref(slf, |this| -> String { this.path.display().to_string() })
    }
    fn __enter__(slf: Py<Self>) -> Py<Self> {
        slf
    }
    fn __exit__(
        slf: &Bound<'_, Self>,
        _kind: Option<&Bound<'_, PyAny>>,
        _value: Option<&Bound<'_, PyAny>>,
        _traceback: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<bool> {
        Self::close(slf)?;
        Ok(false)
    }
}

/// A 1-D or 2-D float array as row-major data and its row width.
fn flatten(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<(Vec<f64>, usize)> {
    if let Ok(v) = vector(obj, name, None) {
        let width = v.len();
        return Ok((v, width));
    }
    let m = crate::convert::matrix(obj, name, None)?;
    Ok((m.data, m.cols))
}

/// Registers the class of this module.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyRecorder>()?;
    Ok(())
}
