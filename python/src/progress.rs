//! The `progress=` argument of the long-running functions: `False` (nothing), `True` (a tqdm bar
//! per stage, `metampc.progress.TqdmProgress`), or any callable `(stage, done, total, metrics)`
//! with an optional `message(text)` attribute. Reports arrive from the Rust worker threads,
//! each taking the GIL for the call; messages go through Python too, so they show in Jupyter
//! where the extension's stderr does not.

use std::sync::Mutex;

use metampc::experiments::progress::{Progress, Quiet};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Progress handed to a Python callable. The first exception it raises stops the reports and
/// is raised once the computation returns ([`ProgressArg::finish`]).
pub(crate) struct PyProgress {
    update: Py<PyAny>,
    message: Option<Py<PyAny>>,
    error: Mutex<Option<PyErr>>,
}

impl PyProgress {
    fn failed(&self) -> bool {
        self.error.lock().map_or(true, |e| e.is_some())
    }
    fn keep(&self, result: PyResult<Py<PyAny>>) {
        if let (Err(e), Ok(mut slot)) = (result, self.error.lock()) {
            slot.get_or_insert(e);
        }
    }
}

impl Progress for PyProgress {
    fn update(&self, stage: &str, done: u64, total: u64, metrics: &[(&str, f64)]) {
        if self.failed() {
            return;
        }
        Python::attach(|py| {
            let m = PyDict::new(py);
            for (name, value) in metrics {
                if let Err(e) = m.set_item(*name, *value) {
                    return self.keep(Err(e));
                }
            }
            self.keep(self.update.call1(py, (stage, done, total, m)));
        });
    }
    fn message(&self, text: &str) {
        if self.failed() {
            return;
        }
        Python::attach(|py| match &self.message {
            Some(f) => self.keep(f.call1(py, (text,))),
            None => {
                let printed = py.import("sys").and_then(|sys| sys.getattr("stderr")).and_then(|err| {
                    err.call_method1("write", (format!("{text}\n"),))?;
                    Ok(err.unbind())
                });
                self.keep(printed);
            }
        });
    }
}

/// What `progress=` asked for.
pub(crate) enum ProgressArg {
    Quiet(Quiet),
    Python(PyProgress),
}

impl ProgressArg {
    /// `False`: nothing; `True`: tqdm bars; a callable: that; `None`: `default_on` says which
    /// of the first two.
    pub(crate) fn new<'py>(py: Python<'py>, obj: Option<&Bound<'py, PyAny>>, default_on: bool) -> PyResult<Self> {
        let bars = |py: Python<'py>| py.import("metampc.progress")?.getattr("TqdmProgress")?.call0();
        let callable = match obj.filter(|o| !o.is_none()).map(|o| (o, o.extract::<bool>())) {
            None if default_on => bars(py)?,
            None | Some((_, Ok(false))) => return Ok(ProgressArg::Quiet(Quiet)),
            Some((_, Ok(true))) => bars(py)?,
            Some((obj, Err(_))) if obj.is_callable() => obj.clone(),
            Some((obj, Err(_))) => {
                let got = obj.get_type().name()?;
                return Err(crate::errors::bad_input(format!(
                    "progress: expected a bool or a callable (stage, done, total, metrics), got {got}"
                )));
            }
        };
        let message = callable.getattr("message").ok().filter(|m| m.is_callable()).map(Bound::unbind);
        Ok(ProgressArg::Python(PyProgress { update: callable.unbind(), message, error: Mutex::new(None) }))
    }

    /// Where the reports go.
    pub(crate) fn sink(&self) -> &dyn Progress {
        match self {
            ProgressArg::Quiet(q) => q,
            ProgressArg::Python(p) => p,
        }
    }

    /// The exception the callable raised, if it did.
    pub(crate) fn finish(self) -> PyResult<()> {
        match self {
            ProgressArg::Python(p) => match p.error.into_inner() {
                Ok(Some(e)) => Err(e),
                _ => Ok(()),
            },
            ProgressArg::Quiet(_) => Ok(()),
        }
    }
}
