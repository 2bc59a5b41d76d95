//! `Dataset`, the data collection of each system, and `meta_train` on a dataset.

use std::path::PathBuf;

use metampc::experiments::dataset::{self, CollectionConfig, Dataset, TaskSamples, VanDerPolCollection};
use metampc::experiments::metatrain::{self, MetaTrainingConfig};
use metampc::experiments::paper::PaperConfig;
use metampc::experiments::progress::{Interruptible, Quiet};
use metampc::experiments::systems::{CartPoleRobot, QuadrotorRobot, QuadrotorTask, Robot};
use metampc::sim::tasks::{self, TaskSampling};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use serde::Serialize;
use serde::de::DeserializeOwned;

use super::{configure, from_python, path_or};
use crate::convert::{expect_rows, matrix, to_matrix};
use crate::errors::{bad_input, config_error, experiment_error};
use crate::errors::{detach, detach_interruptible};
use crate::nn::PyMlp;
use crate::progress::ProgressArg;

/// A meta-training dataset: per task, network inputs `[x; u]` and residual targets. Stored as
/// one safetensors file (format `metampc-dataset/1`, readable with
/// `safetensors.numpy.load_file`). `len(dataset)` is the number of tasks.
///
/// Threads: one Dataset serves one thread at a time. Its long calls release the GIL, so another
/// thread calling it, or reading it, while such a call runs gets `ConcurrentUseError`; give each
/// thread its own Dataset, or put a lock around a shared one.
///
/// Arguments:
///     system: Which system the data are of (`"cartpole"`, `"quadrotor"`, `"vanderpol"` pick
///         the study's MAML settings in `meta_train`; any other name is allowed).
///     tasks: `[(inputs (k, input_dim), targets (k, target_dim)), ...]`, at least one task,
///         each with at least one sample and the same widths.
///     descriptions: One text per task (e.g. its parameters as JSON). Default empty.
///
/// Raises:
///     BadInputError: If there is no task, a task has no sample, or a shape or dtype is wrong.
#[pyclass(module = "metampc._metampc", name = "Dataset")]
pub struct PyDataset {
    inner: Dataset,
}

#[pymethods]
impl PyDataset {
    /// The stub's types of the members (see `crate::stub`).
    #[classattr]
    fn _stub_types() -> Vec<(&'static str, &'static str)> {
        vec![
            (
                "__new__",
                "(system: str, tasks: Iterable[tuple[_ArrayLike, _ArrayLike]], descriptions: Sequence[str] | None) -> Dataset",
            ),
            ("load", "(path: str | os.PathLike[str]) -> Dataset"),
            ("save", "(path: str | os.PathLike[str]) -> None"),
            ("system", "str"),
            ("input_dim", "int"),
            ("target_dim", "int"),
            ("__len__", "() -> int"),
            ("total_samples", "int"),
            ("task", "(i: int) -> tuple[_F64Array, _F64Array]"),
            ("description", "(i: int) -> str"),
            ("config", "str"),
            ("fingerprint", "int"),
        ]
    }
    #[new]
    #[pyo3(signature = (system, tasks, descriptions = None))]
    fn new(system: String, tasks: &Bound<'_, PyAny>, descriptions: Option<Vec<String>>) -> PyResult<Self> {
        let mut out = Vec::new();
        let (mut input_dim, mut target_dim) = (None, None);
        for (i, item) in tasks.try_iter()?.enumerate() {
            let (x, y): (Bound<'_, PyAny>, Bound<'_, PyAny>) =
                item?.extract().map_err(|_| bad_input(format!("tasks[{i}]: expected (inputs, targets)")))?;
            let xm = matrix(&x, &format!("tasks[{i}] inputs"), input_dim)?;
            let ym = matrix(&y, &format!("tasks[{i}] targets"), target_dim)?;
            expect_rows(&ym, &format!("tasks[{i}] targets"), xm.rows)?;
            if xm.rows == 0 {
                return Err(bad_input(format!("tasks[{i}]: no samples")));
            }
            input_dim = Some(xm.cols);
            target_dim = Some(ym.cols);
            let description = descriptions.as_ref().and_then(|d| d.get(i).cloned()).unwrap_or_default();
            out.push(TaskSamples { description, inputs: xm.data, targets: ym.data });
        }
        if out.is_empty() {
            return Err(bad_input("tasks: expected at least one task"));
        }
        let inner = Dataset {
            system,
            input_dim: input_dim.unwrap_or(0),
            target_dim: target_dim.unwrap_or(0),
            tasks: out,
            config: String::new(),
        };
        inner.validate().map_err(|e| bad_input(e.to_string()))?;
        Ok(Self { inner })
    }
    /// Reads a dataset file written by `save`.
    ///
    /// Arguments:
    ///     path: The file.
    ///
    /// Raises:
    ///     MetampcIOError: If the file cannot be read.
    ///     WeightsFileError: If it is not a metampc dataset or is corrupted.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        Ok(Self { inner: detach(py, || Dataset::load(&path))?.map_err(experiment_error)? })
    }
    /// Writes the dataset as one safetensors file.
    ///
    /// Arguments:
    ///     path: The file to write.
    ///
    /// Raises:
    ///     MetampcIOError: If the file cannot be written.
    fn save(slf: &Bound<'_, Self>, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        crate::errors::with_ref(slf, |this| -> PyResult<()> {
            detach(py, || this.inner.save(&path))?.map_err(experiment_error)
        })
    }
    /// Which system the data are of.
    #[getter]
    fn system(&self) -> &str {
        &self.inner.system
    }
    /// Width of an input row.
    #[getter]
    fn input_dim(slf: &Bound<'_, Self>) -> PyResult<usize> {
        crate::errors::map_ref(slf, |this| -> usize { this.inner.input_dim })
    }
    /// Width of a target row.
    #[getter]
    fn target_dim(slf: &Bound<'_, Self>) -> PyResult<usize> {
        crate::errors::map_ref(slf, |this| -> usize { this.inner.target_dim })
    }
    /// Number of tasks.
    fn __len__(slf: &Bound<'_, Self>) -> PyResult<usize> {
        crate::errors::map_ref(slf, |this| -> usize { this.inner.tasks.len() })
    }
    /// Samples over all tasks.
    #[getter]
    fn total_samples(slf: &Bound<'_, Self>) -> PyResult<usize> {
        crate::errors::map_ref(slf, |this| -> usize { this.inner.total_samples() })
    }
    /// One task's samples.
    ///
    /// Arguments:
    ///     i: The task's index, below `len(dataset)`.
    ///
    /// Returns:
    ///     `(inputs (k, input_dim), targets (k, target_dim))`, copies.
    ///
    /// Raises:
    ///     BadInputError: If there is no task `i`.
    fn task<'py>(
        slf: &Bound<'_, Self>,
        py: Python<'py>,
        #[pyo3(from_py_with = crate::convert::count)] i: usize,
    ) -> PyResult<Bound<'py, PyTuple>> {
        crate::errors::with_ref(slf, |this| -> PyResult<Bound<'py, PyTuple>> {
            let t = this
                .inner
                .tasks
                .get(i)
                .ok_or_else(|| bad_input(format!("task {i}: the dataset has {}", this.inner.tasks.len())))?;
            let k = this.inner.samples(i);
            PyTuple::new(
                py,
                [
                    to_matrix(py, t.inputs.clone(), k, this.inner.input_dim)?,
                    to_matrix(py, t.targets.clone(), k, this.inner.target_dim)?,
                ],
            )
        })
    }
    /// The description of one task (e.g. its physical parameters as JSON).
    ///
    /// Arguments:
    ///     i: The task's index, below `len(dataset)`.
    ///
    /// Returns:
    ///     The text (empty if none was given).
    ///
    /// Raises:
    ///     BadInputError: If there is no task `i`.
    fn description(slf: &Bound<'_, Self>, #[pyo3(from_py_with = crate::convert::count)] i: usize) -> PyResult<String> {
        crate::errors::with_ref(slf, |this| -> PyResult<String> {
            this.inner
                .tasks
                .get(i)
                .map(|t| t.description.clone())
                .ok_or_else(|| bad_input(format!("task {i} does not exist")))
        })
    }
    /// The collection settings (JSON text).
    #[getter]
    fn config(&self) -> &str {
        &self.inner.config
    }
    /// A hash of the dataset's contents, what the meta-training cache keys on.
    #[getter]
    fn fingerprint(slf: &Bound<'_, Self>) -> PyResult<u64> {
        crate::errors::map_ref(slf, |this| -> u64 { this.inner.fingerprint() })
    }
    fn __repr__(slf: &Bound<'_, Self>) -> PyResult<String> {
        crate::errors::map_ref(slf, |this| -> String {
            format!(
                "Dataset(system={:?}, tasks={}, samples={}, input_dim={}, target_dim={})",
                this.inner.system,
                this.inner.tasks.len(),
                this.inner.total_samples(),
                this.inner.input_dim,
                this.inner.target_dim
            )
        })
    }
}

fn params_from<T: Serialize + DeserializeOwned>(list: Option<&Bound<'_, PyAny>>) -> PyResult<Option<Vec<T>>> {
    match list {
        None => Ok(None),
        Some(l) => metampc::experiments::validate::from_value_strict(from_python(l)?)
            .map(Some)
            .map_err(|e| config_error(format!("tasks: {e}"))),
    }
}

/// A robot's data collection on `tasks` (Python dicts, or `grid` when None) under the
/// overrides `config` of `defaults`, with the GIL released and Ctrl-C answered.
fn collect_robot<R: Robot>(
    py: Python<'_>,
    robot: &R,
    (defaults, config): (CollectionConfig, Option<&Bound<'_, PyAny>>),
    tasks: Option<&Bound<'_, PyAny>>,
    grid: fn(TaskSampling) -> Vec<R::Params>,
) -> PyResult<PyDataset>
where
    R::Params: DeserializeOwned,
{
    let config: CollectionConfig = configure(defaults, config)?;
    let tasks = params_from(tasks)?.unwrap_or_else(|| grid(TaskSampling::Grid));
    let inner = detach_interruptible(py, |stop| {
        dataset::collect_robot(robot, &tasks, &config, &Interruptible { progress: &Quiet, interrupt: stop })
    })?
    .map_err(experiment_error)?;
    Ok(PyDataset { inner })
}

/// Collects cart-pole meta-training data: for each task, episodes of the rapier plant under
/// the nominal MPC from random initial states, labelled as the online adapter labels.
///
/// Arguments:
///     config: Overrides of `paper_config()["cartpole_data"]`. Default none.
///     tasks: A list of dicts as `cartpole_tasks()` returns. Default the paper's grid.
///
/// Returns:
///     The `Dataset`.
///
/// Raises:
///     ConfigurationError: If `config` or `tasks` has an unknown key or a value out of range.
#[pyfunction]
#[pyo3(signature = (config = None, tasks = None))]
pub(super) fn collect_cartpole_dataset(
    py: Python<'_>,
    config: Option<&Bound<'_, PyAny>>,
    tasks: Option<&Bound<'_, PyAny>>,
) -> PyResult<PyDataset> {
    let config = (PaperConfig::default().cartpole_data, config);
    collect_robot(py, &CartPoleRobot, config, tasks, tasks::cartpole_tasks)
}

/// Collects quadrotor meta-training data: for each task, stabilization episodes of the rapier
/// plant under the nominal MPC from random initial states, labelled as online.
///
/// Arguments:
///     config: Overrides of `paper_config()["quadrotor_data"]`. Default none.
///     tasks: A list of dicts as `quadrotor_tasks()` returns. Default the paper's 10 x 10 grid.
///
/// Returns:
///     The `Dataset`.
///
/// Raises:
///     ConfigurationError: If `config` or `tasks` has an unknown key or a value out of range.
#[pyfunction]
#[pyo3(signature = (config = None, tasks = None))]
pub(super) fn collect_quadrotor_dataset(
    py: Python<'_>,
    config: Option<&Bound<'_, PyAny>>,
    tasks: Option<&Bound<'_, PyAny>>,
) -> PyResult<PyDataset> {
    let robot = QuadrotorRobot { task: QuadrotorTask::Stabilize };
    let config = (PaperConfig::default().quadrotor_data, config);
    collect_robot(py, &robot, config, tasks, tasks::quadrotor_tasks)
}

/// Collects the Van der Pol meta-training data: trajectories of each `mu` of the task family.
///
/// Arguments:
///     config: Overrides of `paper_config()["vdp_data"]`. Default none.
///
/// Returns:
///     The `Dataset`.
///
/// Raises:
///     ConfigurationError: If `config` has an unknown key or a value out of its range.
#[pyfunction]
#[pyo3(signature = (config = None))]
pub(super) fn collect_van_der_pol_dataset(py: Python<'_>, config: Option<&Bound<'_, PyAny>>) -> PyResult<PyDataset> {
    let config: VanDerPolCollection = configure(VanDerPolCollection::default(), config)?;
    let d = detach_interruptible(py, |stop| dataset::collect_van_der_pol_interruptible(&config, stop))?
        .map_err(experiment_error)?;
    Ok(PyDataset { inner: d })
}

/// MAML over `dataset`, cached: the weights are stored in `cache_dir` under `name` and a key
/// of the dataset and settings, and re-running with unchanged inputs loads them instead of
/// training. An interrupted training resumes from its last checkpoint (every tenth of the run)
/// to the same weights; a corrupt or foreign checkpoint is reported and ignored.
///
/// Arguments:
///     name: The cache entry's name (a file-name stem).
///     dataset: The tasks to meta-train on.
///     config: Overrides of the study's MAML settings for the dataset's system
///         (`paper_config()["cartpole_meta"]`, `["quadrotor_meta"]` or `["vdp_meta"]`; the
///         cart-pole's for other systems). Default none.
///     cache_dir: The cache. Default `results/cache`.
///     progress: `False` (the default here), `True` (tqdm bars) or a callable.
///
/// Returns:
///     `(mlp, info)` with `info = {"cached", "path", "final_meta_loss", "seconds",
///     "resumed_from"}`.
///
/// Raises:
///     ConfigurationError: If `config` has an unknown key or a value out of its range, or does
///         not fit the dataset's widths.
///     MetampcIOError: If the cache cannot be read or written.
///     WeightsFileError: If a cached weights file is corrupted.
#[pyfunction]
#[pyo3(signature = (name, dataset, config = None, cache_dir = None, progress = None))]
pub(super) fn meta_train<'py>(
    py: Python<'py>,
    name: &str,
    dataset: &Bound<'_, PyDataset>,
    config: Option<&Bound<'py, PyAny>>,
    cache_dir: Option<PathBuf>,
    progress: Option<&Bound<'py, PyAny>>,
) -> PyResult<(PyMlp, Bound<'py, PyDict>)> {
    let dataset = crate::errors::shared(dataset)?;
    let dataset = &*dataset;
    let defaults = PaperConfig::default();
    let base: MetaTrainingConfig = match dataset.inner.system.as_str() {
        "quadrotor" => defaults.quadrotor_meta,
        "vanderpol" => defaults.vdp_meta,
        _ => defaults.cartpole_meta,
    };
    let config = configure(base, config)?;
    let cache = path_or(cache_dir);
    let data = &dataset.inner;
    let progress = ProgressArg::new(py, progress, false)?;
    let sink = progress.sink();
    let out = detach_interruptible(py, |stop| {
        metatrain::meta_train(name, data, &config, &cache, &Interruptible { progress: sink, interrupt: stop })
    })?;
    progress.finish()?;
    let out = out.map_err(experiment_error)?;
    let d = PyDict::new(py);
    d.set_item("cached", out.cached)?;
    d.set_item("path", out.path.display().to_string())?;
    d.set_item("final_meta_loss", out.final_meta_loss)?;
    d.set_item("seconds", out.seconds)?;
    d.set_item("resumed_from", out.resumed_from)?;
    Ok((PyMlp::wrap(out.mlp), d))
}
