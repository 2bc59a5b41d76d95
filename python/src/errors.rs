//! The exception tree under `metampc.MetampcError`, and the mapping of Rust errors onto it.
//!
//! ```text
//! MetampcError(Exception)
//! +-- BadInputError(MetampcError, ValueError)       wrong shapes, dtypes, NaN/inf, empty batches
//! +-- ConfigurationError(MetampcError, ValueError)  settings out of range, invalid architectures
//! +-- SolverError(MetampcError, RuntimeError)       a solve that could not produce a result
//! +-- WeightsFileError(MetampcError, ValueError)    unreadable, corrupted or mismatched weights
//! +-- MetampcIOError(MetampcError, OSError)         the file system said no
//! +-- ConcurrentUseError(MetampcError, RuntimeError) one object used from two threads at once
//! ```
//! The classes are made with `type(name, bases, ns)` at import so that each is both a
//! `MetampcError` and the matching builtin (`except ValueError` keeps working).

use std::sync::mpsc;
use std::time::Duration;

use metampc::core::ErrorKind;
use metampc::core::interrupt::{Flag, Interrupt};
use metampc::nn::NnError;
use pyo3::exceptions::{PyException, PyKeyboardInterrupt, PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyTuple, PyType};

/// Which class of the tree an error belongs to.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Kind {
    BadInput,
    Configuration,
    Solver,
    WeightsFile,
    Io,
    ConcurrentUse,
}

static CLASSES: PyOnceLock<[Py<PyType>; 7]> = PyOnceLock::new();

fn classes<'py>(py: Python<'py>) -> PyResult<&'py [Py<PyType>; 7]> {
    CLASSES.get_or_try_init(py, || {
        let builtins = py.import("builtins")?;
        let type_fn = builtins.getattr("type")?;
        let make = |name: &str, bases: Bound<'_, PyTuple>, doc: &str| -> PyResult<Py<PyType>> {
            let ns = PyDict::new(py);
            ns.set_item("__module__", "metampc")?;
            ns.set_item("__doc__", doc)?;
            Ok(type_fn.call1((name, bases, ns))?.cast_into::<PyType>()?.unbind())
        };
        let base =
            make("MetampcError", PyTuple::new(py, [py.get_type::<PyException>()])?, "Base of every metampc error.")?;
        let with = |other: Bound<'py, PyType>| PyTuple::new(py, [base.bind(py).clone(), other]);
        Ok([
            make("BadInputError", with(py.get_type::<PyValueError>())?, "Input of the wrong shape, dtype or value.")?,
            make("ConfigurationError", with(py.get_type::<PyValueError>())?, "A setting out of its valid range.")?,
            make("SolverError", with(py.get_type::<PyRuntimeError>())?, "A solve that could not produce a result.")?,
            make("WeightsFileError", with(py.get_type::<PyValueError>())?, "Weights that cannot be read or used.")?,
            make("MetampcIOError", with(py.get_type::<PyOSError>())?, "A file-system failure.")?,
            make(
                "ConcurrentUseError",
                with(py.get_type::<PyRuntimeError>())?,
                "One object used from two threads at once: use one object per thread.",
            )?,
            base,
        ])
    })
}

/// Adds the classes to the extension module.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    let c = classes(py)?;
    for (name, class) in [
        "BadInputError",
        "ConfigurationError",
        "SolverError",
        "WeightsFileError",
        "MetampcIOError",
        "ConcurrentUseError",
        "MetampcError",
    ]
    .iter()
    .zip(c.iter())
    {
        m.add(*name, class.bind(py))?;
    }
    Ok(())
}

/// A Python exception of `kind` with `message`.
pub(crate) fn error(kind: Kind, message: impl Into<String>) -> PyErr {
    let message = message.into();
    Python::attach(|py| match classes(py) {
        Ok(c) => {
            let index = kind as usize;
            PyErr::from_type(c[index].bind(py).clone(), message)
        }
        Err(e) => e,
    })
}

/// The error of a second thread reaching an object another thread is using.
fn concurrent_use<T>(slf: &Bound<'_, T>, how: &str) -> PyErr {
    let class = slf.as_any().get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "object".into());
    error(
        Kind::ConcurrentUse,
        format!(
            "this {class} is {how} by another thread (its call releases the GIL): a {class} serves \
             one thread at a time; use one {class} per thread, or a lock around the shared one"
        ),
    )
}

/// `&mut self` of a method, or [`Kind::ConcurrentUse`] when another thread holds the object
/// (pyo3's own error would be an untyped "Already borrowed").
pub(crate) fn exclusive<'py, T: pyo3::PyClass<Frozen = pyo3::pyclass::boolean_struct::False>>(
    slf: &Bound<'py, T>,
) -> PyResult<PyRefMut<'py, T>> {
    slf.try_borrow_mut().map_err(|_| concurrent_use(slf, "in use"))
}

/// `&self` of a method, or [`Kind::ConcurrentUse`] when another thread is changing the object.
pub(crate) fn shared<'py, T: pyo3::PyClass>(slf: &Bound<'py, T>) -> PyResult<PyRef<'py, T>> {
    slf.try_borrow().map_err(|_| concurrent_use(slf, "being changed"))
}

/// A method's body run on `&mut self` borrowed by [`exclusive`]; a closure, so that the body's
/// early `return`s stay inside the borrow.
pub(crate) fn with_mut<T: pyo3::PyClass<Frozen = pyo3::pyclass::boolean_struct::False>, R>(
    slf: &Bound<'_, T>,
    body: impl FnOnce(&mut T) -> PyResult<R>,
) -> PyResult<R> {
    body(&mut *exclusive(slf)?)
}

/// [`with_mut`] for a body that cannot fail.
pub(crate) fn map_mut<T: pyo3::PyClass<Frozen = pyo3::pyclass::boolean_struct::False>, R>(
    slf: &Bound<'_, T>,
    body: impl FnOnce(&mut T) -> R,
) -> PyResult<R> {
    Ok(body(&mut *exclusive(slf)?))
}

/// A method's body run on `&self` borrowed by [`shared`].
pub(crate) fn with_ref<T: pyo3::PyClass, R>(slf: &Bound<'_, T>, body: impl FnOnce(&T) -> PyResult<R>) -> PyResult<R> {
    body(&*shared(slf)?)
}

/// [`with_ref`] for a body that cannot fail.
pub(crate) fn map_ref<T: pyo3::PyClass, R>(slf: &Bound<'_, T>, body: impl FnOnce(&T) -> R) -> PyResult<R> {
    Ok(body(&*shared(slf)?))
}

/// Shorthand for a [`Kind::BadInput`] error.
pub(crate) fn bad_input(message: impl Into<String>) -> PyErr {
    error(Kind::BadInput, message)
}

/// Shorthand for a [`Kind::Configuration`] error.
pub(crate) fn config_error(message: impl Into<String>) -> PyErr {
    error(Kind::Configuration, message)
}

/// A metampc error of `kind` as its class of the tree; an interruption as `KeyboardInterrupt`.
/// Every crate's `kind()` names each of its variants, and this match each kind, so a new
/// variant or kind cannot reach Python unmapped: it does not compile.
pub(crate) fn of_kind(kind: ErrorKind, message: String) -> PyErr {
    let class = match kind {
        ErrorKind::Interrupted => return PyKeyboardInterrupt::new_err(message),
        ErrorKind::BadInput => Kind::BadInput,
        ErrorKind::Configuration => Kind::Configuration,
        ErrorKind::Solver => Kind::Solver,
        ErrorKind::WeightsFile => Kind::WeightsFile,
        ErrorKind::Io => Kind::Io,
    };
    error(class, message)
}

/// Maps the dynamics errors onto the tree.
pub(crate) fn dynamics_error(e: metampc::dynamics::DynamicsError) -> PyErr {
    of_kind(e.kind(), e.to_string())
}

/// Maps the MPC errors onto the tree.
pub(crate) fn mpc_error(e: metampc::mpc::MpcError) -> PyErr {
    of_kind(e.kind(), e.to_string())
}

/// Maps the plant errors onto the tree.
pub(crate) fn sim_error(e: metampc::sim::SimError) -> PyErr {
    of_kind(e.kind(), e.to_string())
}

/// Maps the adapter errors onto the tree.
pub(crate) fn adapt_error(e: metampc::adapt::AdaptError) -> PyErr {
    of_kind(e.kind(), e.to_string())
}

/// Maps the experiment errors onto the tree.
pub(crate) fn experiment_error(e: metampc::experiments::ExperimentError) -> PyErr {
    of_kind(e.kind(), e.to_string())
}

/// Maps the recorder's errors onto the tree.
pub(crate) fn record_error(e: metampc::record::RecordError) -> PyErr {
    of_kind(e.kind(), e.to_string())
}

/// Maps the neural core's errors onto the tree.
pub(crate) fn nn_error(e: NnError) -> PyErr {
    of_kind(e.kind(), e.to_string())
}

/// How often the calling thread asks Python for signals while a long call runs.
const SIGNAL_POLL: Duration = Duration::from_millis(50);

/// Stack of the thread a long call runs on: that of a main thread, as before the calls moved.
const WORKER_STACK: usize = 8 << 20;

/// [`detach`] for the long calls (training, meta-training, data collection, the experiments):
/// `f` runs on a scoped thread with the GIL released while this thread waits for it, asking
/// Python for signals every [`SIGNAL_POLL`] (taking the GIL only for that). When a signal
/// handler raises (Ctrl-C: `KeyboardInterrupt`), the interrupt handed to `f` is set; the
/// computation stops at its next check (its loops ask between units of well under 100 ms) and
/// the handler's exception is raised, whatever `f` returned. Only the main thread receives
/// signals: from another Python thread the call runs to its end, like any Python code, and
/// the waiting thread never takes the GIL.
pub(crate) fn detach_interruptible<T, F>(py: Python<'_>, f: F) -> PyResult<T>
where
    F: Send + FnOnce(&dyn Interrupt) -> T,
    T: Send,
{
    let flag = Flag::new();
    // Python runs signal handlers on the main thread only: from another thread there is nothing
    // to ask, and asking would only take the GIL from the threads that run.
    let threading = py.import("threading")?;
    let on_main = threading.call_method0("current_thread")?.is(&threading.call_method0("main_thread")?);
    let (result, signal) = py.detach(|| {
        std::thread::scope(|scope| {
            let (done, finished) = mpsc::channel::<()>();
            let flag = &flag;
            let worker = std::thread::Builder::new().stack_size(WORKER_STACK).spawn_scoped(scope, move || {
                let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f(flag)));
                let _ = done.send(());
                result
            });
            let worker = match worker {
                Ok(w) => w,
                Err(e) => return (Err(Err(e)), None),
            };
            let mut signal = None;
            while let Err(mpsc::RecvTimeoutError::Timeout) = finished.recv_timeout(SIGNAL_POLL) {
                if on_main && signal.is_none() {
                    if let Err(e) = Python::attach(|py| py.check_signals()) {
                        flag.set();
                        signal = Some(e);
                    }
                }
            }
            (worker.join().map_err(Ok).and_then(|r| r.map_err(Ok)), signal)
        })
    });
    if let Some(e) = signal {
        return Err(e);
    }
    match result {
        Ok(value) => Ok(value),
        Err(Ok(panic)) => Err(panic_error(panic)),
        Err(Err(spawn)) => Err(error(Kind::Solver, format!("cannot start the worker thread: {spawn}"))),
    }
}

/// The `SolverError` a caught panic becomes.
fn panic_error(panic: Box<dyn std::any::Any + Send>) -> PyErr {
    let message = panic
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| panic.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into());
    error(Kind::Solver, format!("internal error (a bug in metampc, please report it): {message}"))
}

/// `py.detach(f)` (the GIL released) with the last-resort guard of the bindings: a panic in
/// the Rust code becomes a `SolverError` carrying its message instead of pyo3's
/// `PanicException`. No input should reach one (the fuzz in `tests/test_fuzz.py` checks that
/// none does); the guard keeps a missed case from looking like an interpreter failure.
pub(crate) fn detach<T, F>(py: Python<'_>, f: F) -> PyResult<T>
where
    F: Send + FnOnce() -> T,
    T: Send,
{
    py.detach(|| std::panic::catch_unwind(std::panic::AssertUnwindSafe(f))).map_err(panic_error)
}
