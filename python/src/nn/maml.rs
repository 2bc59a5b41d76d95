//! `Maml`, its `MamlOrder` and `MetaStepReport`.

use metampc::nn::{
    self as nn, AdamConfig, Architecture, Dtype, Maml, MamlConfig, MamlOrder, Mlp, Samples, SupportQuery, TaskSplit,
};
use pyo3::prelude::*;

use super::dtype::{ByDtype, Family, NetReal, dispatch, with_dtype};
use super::loss::loss_arg;
use super::network::PyMlp;
use crate::convert::{Float, expect_rows, matrix_of, to_vector, vector_of};
use crate::errors::detach;
use crate::errors::{bad_input, config_error, nn_error};

mirror_enum! {
    /// Order of the MAML meta-gradient. Where an order is expected, `"second"` or `"first"` is
    /// accepted too.
    "MamlOrder": PyMamlOrder <=> MamlOrder {
        /// Exact: differentiates through the inner gradient steps (Hessian-vector products).
        /// The default.
        SECOND = Second,
        /// First-order MAML: the query gradient at the adapted weights, about half the cost.
        FIRST = First,
    }
}

fn order_arg(obj: &Bound<'_, PyAny>) -> PyResult<MamlOrder> {
    if let Ok(o) = obj.extract::<PyMamlOrder>() {
        return Ok(o.into());
    }
    match obj.extract::<String>().ok().as_deref() {
        Some("second") => Ok(MamlOrder::Second),
        Some("first") => Ok(MamlOrder::First),
        _ => Err(config_error("order: expected MamlOrder.SECOND/FIRST or 'second'/'first'")),
    }
}

py_report! {
    /// What one MAML meta-step did.
    "MetaStepReport": MetaStepReport from nn::MetaStepReport {
        /// Meta-iterations done, this one included.
        iteration: u64,
        /// Mean query loss after adaptation (the meta-objective before the step).
        query_loss: f64,
        /// Mean support loss before adaptation.
        support_loss: f64,
        /// Norm of the meta-gradient.
        grad_norm: f64,
        /// Tasks in the meta-batch.
        tasks: usize,
    }
    repr(s) format!(
        "MetaStepReport(iteration={}, query_loss={:.6e}, support_loss={:.6e}, grad_norm={:.3e}, tasks={})",
        s.iteration, s.query_loss, s.support_loss, s.grad_norm, s.tasks
    );
}

/// Model-agnostic meta-learning (Finn et al. 2017) with an Adam outer loop, exact second order by
/// default. Each meta-iteration adapts a copy of the weights to each task's support set with
/// `inner_steps` SGD steps of `inner_lr`, and steps the weights along the gradient of the mean
/// query loss after adaptation. Tasks run in parallel; the result does not depend on the number
/// of threads.
///
/// Threads: one Maml serves one thread at a time. Its long calls release the GIL, so another
/// thread calling it, or reading it, while such a call runs gets `ConcurrentUseError`; give each
/// thread its own Maml, or put a lock around a shared one.
///
/// Dtype: a Maml computes in the dtype of the `mlp` it is made with, and meta-trains networks
/// of that dtype only, on arrays of that dtype.
///
/// Arguments:
///     mlp: A network of the architecture and dtype to meta-train (its weights are not read
///         here).
///     inner_lr: The adaptation learning rate (alpha), >= 0. Default 1e-2.
///     inner_steps: Adaptation steps per task, >= 1. Default 1.
///     order: `MamlOrder` or its name. Default `MamlOrder.SECOND`.
///     loss: A `Loss` or its name. Default MSE.
///     support_size: Samples per support set (K), >= 1. Default 20.
///     query_size: Samples per query set, >= 1. Default 20.
///     tasks_per_batch: Tasks sampled per meta-iteration; 0 takes every task. Default 0.
///     outer_lr: The meta learning rate (beta) of the outer Adam, >= 0. Default 1e-3.
///     seed: Seed of the task and sample sampling. Default 0.
///     threads: Worker threads; 0 uses rayon's global pool. Default 0.
///     consecutive_episode_len: None draws each task's support and query sets at random from
///         its whole pool (the paper's). A number `n` takes the support as `support_size`
///         consecutive rows of one episode and the query as the `query_size` rows after them,
///         the way online adaptation fits the newest samples and is used on the next states;
///         each pool must then be whole episodes of `n` rows in time order, and
///         `n >= support_size + query_size`. Default None.
///
/// Raises:
///     ConfigurationError: If a setting is out of its range or the order or loss is unknown.
#[pyclass(module = "metampc._metampc", name = "Maml")]
pub struct PyMaml {
    inner: ByDtype<Mamls>,
    arch: Architecture,
}

/// `Maml<T>`: what a `Maml` holds.
pub(crate) struct Mamls;
impl Family for Mamls {
    type Of<T: Float> = Maml<T>;
}

/// The remedy for a Maml given a network or arrays of the other dtype.
fn maml_fix(held: Dtype) -> String {
    format!("meta-train a {held} network (mlp.astype(\"{held}\")), or make a Maml of the other dtype")
}

/// Requires `arch` to be `expected`, the meta-learner's.
fn check(expected: &Architecture, arch: &Architecture) -> PyResult<()> {
    if arch != expected {
        return Err(bad_input(format!("mlp: expected architecture {}, got {}", expected.describe(), arch.describe())));
    }
    Ok(())
}

/// The Rust meta-learner in `T`, or the error that it is of the other dtype.
fn typed<T: NetReal>(inner: &mut ByDtype<Mamls>) -> PyResult<&mut Maml<T>> {
    inner.get_mut::<T>("this Maml", maml_fix)
}

/// Each item of `items` (`what[i]`) as the arrays of `T` that `names` name, in pairs of inputs
/// `(rows, input_dim)` and targets `(rows, output_dim)` with equal rows.
fn task_arrays<T: NetReal>(
    arch: &Architecture,
    items: &Bound<'_, PyAny>,
    what: &str,
    names: &[&str],
) -> PyResult<Vec<Vec<Vec<T>>>> {
    let mut out = Vec::new();
    for (i, item) in items.try_iter()?.enumerate() {
        let parts: Vec<Bound<'_, PyAny>> = item?.try_iter()?.collect::<PyResult<_>>()?;
        if parts.len() != names.len() {
            return Err(bad_input(format!("{what}[{i}]: expected ({})", names.join(", "))));
        }
        let mut arrays = Vec::with_capacity(names.len());
        for (pair, names) in parts.chunks(2).zip(names.chunks(2)) {
            let x = matrix_of::<T>(&pair[0], names[0], Some(arch.input_dim()))?;
            let y = matrix_of::<T>(&pair[1], names[1], Some(arch.output_dim()))?;
            expect_rows(&y, names[1], x.rows)?;
            arrays.extend([x.data, y.data]);
        }
        out.push(arrays);
    }
    Ok(out)
}

/// `(support_x, support_y, query_x, query_y)` of each task, arrays of `T`.
fn sets<T: NetReal>(arch: &Architecture, sets: &Bound<'_, PyAny>) -> PyResult<Vec<Vec<Vec<T>>>> {
    task_arrays(arch, sets, "sets", &["support_x", "support_y", "query_x", "query_y"])
}

fn views<T>(sets: &[Vec<Vec<T>>]) -> Vec<SupportQuery<'_, T>> {
    sets.iter()
        .map(|s| SupportQuery { support: Samples::new(&s[0], &s[1]), query: Samples::new(&s[2], &s[3]) })
        .collect()
}

/// The bodies of `Maml`'s methods, generic over the dtype (the network's, or the Maml's for
/// `meta_gradient`); a network of the other dtype than the Maml's is refused before its arrays
/// are read.
fn meta_step<T: NetReal>(
    inner: &mut ByDtype<Mamls>,
    arch: &Architecture,
    py: Python<'_>,
    mlp: &mut Mlp<T>,
    tasks: &Bound<'_, PyAny>,
) -> PyResult<MetaStepReport> {
    check(arch, mlp.architecture())?;
    let maml = typed::<T>(inner)?;
    let pools = task_arrays::<T>(arch, tasks, "tasks", &["task x", "task y"])?;
    let samples: Vec<Samples<'_, T>> = pools.iter().map(|p| Samples::new(&p[0], &p[1])).collect();
    Ok(detach(py, || maml.meta_step(mlp, &samples))?.map_err(nn_error)?.into())
}

fn meta_step_with_sets<T: NetReal>(
    inner: &mut ByDtype<Mamls>,
    arch: &Architecture,
    py: Python<'_>,
    mlp: &mut Mlp<T>,
    sets_arg: &Bound<'_, PyAny>,
) -> PyResult<MetaStepReport> {
    check(arch, mlp.architecture())?;
    let maml = typed::<T>(inner)?;
    let data = sets::<T>(arch, sets_arg)?;
    let sets = views(&data);
    Ok(detach(py, || maml.meta_step_with_sets(mlp, &sets))?.map_err(nn_error)?.into())
}

fn meta_gradient<'py, T: NetReal>(
    maml: &mut Maml<T>,
    arch: &Architecture,
    py: Python<'py>,
    params: &Bound<'py, PyAny>,
    sets_arg: &Bound<'py, PyAny>,
) -> PyResult<(f64, Bound<'py, PyAny>)> {
    let p = vector_of::<T>(params, "params", Some(arch.num_params()))?;
    let data = sets::<T>(arch, sets_arg)?;
    let sets = views(&data);
    let mut grad = vec![T::ZERO; p.len()];
    let value = detach(py, || maml.meta_gradient(&p, &sets, &mut grad))?.map_err(nn_error)?;
    Ok((value, to_vector(py, grad).into_any()))
}

#[pymethods]
impl PyMaml {
    /// The stub's types of the members (see `crate::stub`).
    #[classattr]
    fn _stub_types() -> Vec<(&'static str, &'static str)> {
        vec![
            (
                "__new__",
                "(mlp: Mlp, inner_lr: float, inner_steps: int, order: MamlOrder | str | None, loss: _LossLike | None, support_size: int, query_size: int, tasks_per_batch: int, outer_lr: float, seed: int, threads: int, consecutive_episode_len: int | None) -> Maml",
            ),
            ("meta_step", "(mlp: Mlp, tasks: Iterable[tuple[_ArrayLike, _ArrayLike]]) -> MetaStepReport"),
            (
                "meta_step_with_sets",
                "(mlp: Mlp, sets: Iterable[tuple[_ArrayLike, _ArrayLike, _ArrayLike, _ArrayLike]]) -> MetaStepReport",
            ),
            (
                "meta_gradient",
                "(params: _ArrayLike, sets: Iterable[tuple[_ArrayLike, _ArrayLike, _ArrayLike, _ArrayLike]]) -> tuple[float, _FloatArray]",
            ),
            ("iteration", "int"),
            ("reset", "() -> None"),
        ]
    }
    #[new]
    #[pyo3(signature = (
        mlp, inner_lr = 1e-2, inner_steps = 1, order = None, loss = None, support_size = 20, query_size = 20,
        tasks_per_batch = 0, outer_lr = 1e-3, seed = 0, threads = 0, consecutive_episode_len = None
    ))]
    #[expect(clippy::too_many_arguments, reason = "the keyword arguments of the Python signature")]
    fn new(
        mlp: &Bound<'_, PyMlp>,
        #[pyo3(from_py_with = crate::convert::real)] inner_lr: f64,
        #[pyo3(from_py_with = crate::convert::count)] inner_steps: usize,
        order: Option<&Bound<'_, PyAny>>,
        loss: Option<&Bound<'_, PyAny>>,
        #[pyo3(from_py_with = crate::convert::count)] support_size: usize,
        #[pyo3(from_py_with = crate::convert::count)] query_size: usize,
        #[pyo3(from_py_with = crate::convert::count)] tasks_per_batch: usize,
        #[pyo3(from_py_with = crate::convert::real)] outer_lr: f64,
        #[pyo3(from_py_with = crate::convert::seed)] seed: u64,
        #[pyo3(from_py_with = crate::convert::count)] threads: usize,
        #[pyo3(from_py_with = crate::convert::count_or_none)] consecutive_episode_len: Option<usize>,
    ) -> PyResult<Self> {
        let mlp = crate::errors::shared(mlp)?;
        let mlp = &*mlp;
        let config = MamlConfig {
            inner_lr,
            inner_steps,
            order: order.map(order_arg).transpose()?.unwrap_or_default(),
            loss: loss.map(loss_arg).transpose()?.unwrap_or_default(),
            support_size,
            query_size,
            tasks_per_batch,
            outer: AdamConfig::with_lr(outer_lr),
            seed,
            threads,
            split: consecutive_episode_len
                .map_or(TaskSplit::Random, |episode_len| TaskSplit::Consecutive { episode_len }),
        };
        let arch = mlp.architecture().clone();
        let inner = with_dtype!(mlp.net.dtype(), T => T::wrap(Maml::<T>::new(&arch, config).map_err(nn_error)?));
        Ok(Self { inner, arch })
    }

    /// One meta-iteration on task pools: samples the meta-batch and, per task, disjoint support and
    /// query sets of `support_size` and `query_size` rows; steps `mlp` in place.
    ///
    /// Arguments:
    ///     mlp: The network being meta-trained, of the architecture and dtype given at
    ///         construction.
    ///     tasks: `[(x, y), ...]`, per task inputs `(rows, input_dim)` and targets
    ///         `(rows, output_dim)` with at least `support_size + query_size` rows.
    ///
    /// Returns:
    ///     A `MetaStepReport`.
    ///
    /// Raises:
    ///     BadInputError: If the architecture, a shape or a dtype is wrong, a task has too few
    ///         rows, or a value or the meta-gradient is not finite (the weights then stay).
    fn meta_step(
        slf: &Bound<'_, Self>,
        py: Python<'_>,
        mlp: &Bound<'_, PyMlp>,
        tasks: &Bound<'_, PyAny>,
    ) -> PyResult<MetaStepReport> {
        crate::errors::with_mut(slf, |this| -> PyResult<MetaStepReport> {
            let mut mlp = crate::errors::exclusive(mlp)?;
            let Self { inner, arch } = this;
            dispatch!(&mut mlp.net, t => meta_step(inner, arch, py, &mut t.mlp, tasks))
        })
    }

    /// One meta-iteration on the given support and query sets (no sampling); steps `mlp` in place.
    ///
    /// Arguments:
    ///     mlp: The network being meta-trained, of the architecture and dtype given at
    ///         construction.
    ///     sets: `[(support_x, support_y, query_x, query_y), ...]`, one tuple per task, inputs
    ///         `(rows, input_dim)` and targets `(rows, output_dim)`.
    ///
    /// Returns:
    ///     A `MetaStepReport`.
    ///
    /// Raises:
    ///     BadInputError: If the architecture, a shape or a dtype is wrong, or a value or the
    ///         meta-gradient is not finite (the weights then stay).
    fn meta_step_with_sets(
        slf: &Bound<'_, Self>,
        py: Python<'_>,
        mlp: &Bound<'_, PyMlp>,
        sets: &Bound<'_, PyAny>,
    ) -> PyResult<MetaStepReport> {
        crate::errors::with_mut(slf, |this| -> PyResult<MetaStepReport> {
            let mut mlp = crate::errors::exclusive(mlp)?;
            let Self { inner, arch } = this;
            dispatch!(&mut mlp.net, t => meta_step_with_sets(inner, arch, py, &mut t.mlp, sets))
        })
    }

    /// The meta-objective and its gradient at `params`, without a step (for checking against
    /// torch or finite differences).
    ///
    /// Arguments:
    ///     params: Flat parameters in the Maml's dtype, shape `(num_params,)`.
    ///     sets: `[(support_x, support_y, query_x, query_y), ...]`, one tuple per task.
    ///
    /// Returns:
    ///     `(mean query loss after adaptation, its gradient (num_params,) in the Maml's dtype)`.
    ///
    /// Raises:
    ///     BadInputError: If a shape or dtype is wrong or a value is not finite.
    fn meta_gradient<'py>(
        slf: &Bound<'_, Self>,
        py: Python<'py>,
        params: &Bound<'py, PyAny>,
        sets: &Bound<'py, PyAny>,
    ) -> PyResult<(f64, Bound<'py, PyAny>)> {
        crate::errors::with_mut(slf, |this| -> PyResult<(f64, Bound<'py, PyAny>)> {
            let Self { inner, arch } = this;
            dispatch!(inner, maml => meta_gradient(maml, arch, py, params, sets))
        })
    }

    /// Meta-iterations done.
    #[getter]
    fn iteration(slf: &Bound<'_, Self>) -> PyResult<u64> {
        crate::errors::map_ref(slf, |this| -> u64 { dispatch!(&this.inner, maml => maml.iteration()) })
    }

    /// Forgets the outer optimizer state and restarts the sampling.
    fn reset(slf: &Bound<'_, Self>) -> PyResult<()> {
        crate::errors::map_mut(slf, |this| dispatch!(&mut this.inner, maml => maml.reset()))
    }
}
