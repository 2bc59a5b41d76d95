"""Type stubs of the Rust extension module ``metampc._metampc``, written by
``python tools/stubgen.py`` from the module and the types in its Rust bindings: do not edit."""

import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any, ClassVar, final

import numpy as np
import numpy.typing as npt

__version__: str

__all__ = [
    "__version__",
    "BadInputError",
    "ConfigurationError",
    "SolverError",
    "WeightsFileError",
    "MetampcIOError",
    "ConcurrentUseError",
    "MetampcError",
    "Activation",
    "Dtype",
    "MamlOrder",
    "Loss",
    "Mlp",
    "Adam",
    "Sgd",
    "Maml",
    "FitReport",
    "MetaStepReport",
    "CartPoleParams",
    "QuadrotorParams",
    "Dynamics",
    "ResidualDynamics",
    "Recorder",
    "SolverStatus",
    "QpFailure",
    "SqpStatus",
    "QpForm",
    "WarmStart",
    "InitialPlan",
    "Timings",
    "StepReport",
    "SqpReport",
    "ClarabelSettings",
    "QpSettings",
    "RtiSettings",
    "Ocp",
    "RtiSolver",
    "PlantSettings",
    "EpisodeStatus",
    "StepOutcome",
    "Plant",
    "InitialStateDistribution",
    "Trial",
    "cartpole_tasks",
    "quadrotor_tasks",
    "van_der_pol_tasks",
    "UpdateMode",
    "LabelPairing",
    "UpdateOutcome",
    "Variant",
    "UpdateSchedule",
    "AdamConfig",
    "AdapterConfig",
    "UpdateReport",
    "AdaptationEvent",
    "AdapterStats",
    "Adapter",
    "ControlReport",
    "ModelInUse",
    "AdaptiveController",
    "QuadrotorTask",
    "Dataset",
    "paper_config",
    "run_paper",
    "meta_init",
    "meta_inits",
    "run_vanderpol",
    "run_cartpole",
    "run_quadrotor",
    "replay_trials",
    "circle_reference",
    "collect_cartpole_dataset",
    "collect_quadrotor_dataset",
    "collect_van_der_pol_dataset",
    "meta_train",
    "run_ablations",
    "study_experiments",
    "experiment_init",
    "training_key",
    "run_experiment",
    "read_recording",
]

_ArrayLike = npt.ArrayLike
_F64Array = npt.NDArray[np.float64]
_FloatArray = npt.NDArray[np.float32] | npt.NDArray[np.float64]
_LossLike = Loss | str
_ActivationLike = Activation | str
_DtypeLike = Dtype | str
_Config = Mapping[str, Any]
_Progress = bool | Callable[[str, int, int, dict[str, float]], object] | None

class MetampcError(Exception):
    """Base of every metampc error."""

class BadInputError(MetampcError, ValueError):
    """Input of the wrong shape, dtype or value."""

class ConfigurationError(MetampcError, ValueError):
    """A setting out of its valid range."""

class SolverError(MetampcError, RuntimeError):
    """A solve that could not produce a result."""

class WeightsFileError(MetampcError, ValueError):
    """Weights that cannot be read or used."""

class MetampcIOError(MetampcError, OSError):
    """A file-system failure."""

class ConcurrentUseError(MetampcError, RuntimeError):
    """One object used from two threads at once: use one object per thread."""

@final
class Activation:
    """Hidden-layer activation of an `Mlp`. Where an activation is expected, its lower-case name
    (`"relu"`, `"tanh"`, `"silu"`, `"softplus"`) is accepted too.

    Members:
        RELU: `max(z, 0)`, the default.
        TANH: `tanh(z)`.
        SILU: `z * sigmoid(z)`.
        SOFTPLUS: `ln(1 + e^z)`.
    """
    RELU: ClassVar[Activation]
    TANH: ClassVar[Activation]
    SILU: ClassVar[Activation]
    SOFTPLUS: ClassVar[Activation]

@final
class Dtype:
    """The float type a network computes in. Where a dtype is expected, its name (`"float32"`,
    `"float64"`) is accepted too.

    Members:
        FLOAT32: IEEE single precision, torch's default dtype: twice the numbers per vector
            register. Its arrays are float32.
        FLOAT64: IEEE double precision, the default and what the MPC computes in.
    """
    FLOAT32: ClassVar[Dtype]
    FLOAT64: ClassVar[Dtype]

@final
class MamlOrder:
    """Order of the MAML meta-gradient. Where an order is expected, `"second"` or `"first"` is
    accepted too.

    Members:
        SECOND: Exact: differentiates through the inner gradient steps (Hessian-vector products).
            The default.
        FIRST: First-order MAML: the query gradient at the adapted weights, about half the cost.
    """
    SECOND: ClassVar[MamlOrder]
    FIRST: ClassVar[MamlOrder]

@final
class Loss:
    """A mean-reduced regression loss: `Loss.mse()`, `Loss.l1()` or `Loss.huber(delta)`. Where a
    loss is expected, the names `"mse"`, `"l1"` (or `"mae"`) and `"huber"` (delta 1) are accepted
    too. Calling it, `loss(predictions, targets)`, returns the mean over every element of the two
    arrays of one shape `(batch, outputs)`.
    """
    @staticmethod
    def mse() -> Loss:
        """Mean squared error."""
    @staticmethod
    def l1() -> Loss:
        """Mean absolute error."""
    @staticmethod
    def huber(delta: float = 1.0) -> Loss:
        """Huber loss: quadratic below `delta`, linear above it (torch's `HuberLoss`).

        Arguments:
            delta: The threshold, > 0. Default 1.0.

        Raises:
            ConfigurationError: If `delta` is not positive and finite.
        """
    @property
    def name(self) -> str:
        """The loss's name."""
    def __call__(self, predictions: _ArrayLike, targets: _ArrayLike) -> float: ...

@final
class Mlp:
    """A multilayer perceptron `Linear, act, ..., Linear` whose parameters are one flat vector in
    the layout of torch's `nn.Sequential` state_dict (per layer the weight `(out, in)`
    row-major, then the bias), initialized like torch's `nn.Linear` (uniform in
    `+-1/sqrt(fan_in)`) from `seed`.

    Dtype: float64 by default. A float32 network (`dtype="float32"`, torch's default dtype)
    computes in float32: it takes float32 arrays (lists are converted to float32, arrays of the
    other dtype refused) and returns float32 arrays; losses are Python floats either way. The
    MPC, `ResidualDynamics` and the experiments take float64 networks only (`astype` converts).

    Threads: one Mlp serves one thread at a time. Its long calls release the GIL, so another
    thread calling it, or reading it, while such a call runs gets `ConcurrentUseError`; give each
    thread its own Mlp, or put a lock around a shared one.

    Arguments:
        layer_sizes: Widths, input first: `[8, 64, 64, 64, 3]` is three hidden layers of 64.
            At least two entries, none zero.
        activation: Hidden activation, an `Activation` or its name. Default `Activation.RELU`.
        seed: Seed of the initialization; equal seeds give equal weights on any machine.
            Default 0.
        dtype: `Dtype.FLOAT32` or `Dtype.FLOAT64`, or its name. Default float64. A float32
            network's weights are the float64 initialization rounded to float32.

    Raises:
        ConfigurationError: If `layer_sizes` has fewer than two entries or a zero, or the
            activation or dtype is unknown.
    """
    def __new__(
        cls,
        layer_sizes: Sequence[int],
        activation: _ActivationLike | None = None,
        seed: int = 0,
        dtype: _DtypeLike | None = None,
    ) -> Mlp: ...
    @staticmethod
    def from_params(
        layer_sizes: Sequence[int],
        params: _ArrayLike,
        activation: _ActivationLike | None = None,
        dtype: _DtypeLike | None = None,
    ) -> Mlp:
        """An MLP with the given weights.

        Arguments:
            layer_sizes: Widths, input first, as for the constructor.
            params: Flat parameters of `dtype`, shape `(num_params,)`, in torch's state_dict order.
            activation: Hidden activation, an `Activation` or its name. Default `Activation.RELU`.
            dtype: The network's `Dtype` or its name, also that of `params`. Default float64.

        Raises:
            ConfigurationError: If the architecture is invalid, or the dtype unknown.
            BadInputError: If `params` has the wrong length or dtype or is not finite.
        """
    @property
    def layer_sizes(self) -> list[int]:
        """Layer sizes, input first."""
    @property
    def activation(self) -> Activation:
        """Hidden activation."""
    @property
    def dtype(self) -> Dtype:
        """The float type of the weights, the arrays taken and the arrays returned."""
    @property
    def num_params(self) -> int:
        """Length of the parameter vector."""
    @property
    def input_dim(self) -> int:
        """Input width."""
    @property
    def output_dim(self) -> int:
        """Output width."""
    @property
    def params(self) -> _FloatArray:
        """A copy of the flat parameter vector, in the network's dtype."""
    def set_params(self, params: _ArrayLike) -> None:
        """Copies new weights in place; on error the weights stay as they were.

        Arguments:
            params: Flat parameters in the network's dtype, shape `(num_params,)`.

        Raises:
            BadInputError: If `params` has the wrong length or dtype or is not finite.
        """
    def state_dict(self) -> dict[str, _FloatArray]:
        """The parameters under torch's names, for `torch.nn.Sequential.load_state_dict` (after
        `torch.from_numpy`).

        Returns:
            `{"0.weight": (out, in), "0.bias": (out,), "2.weight": ..., ...}`, copies of the weights
            in the network's dtype.
        """
    def forward(self, x: _ArrayLike) -> _FloatArray:
        """The network's outputs for a batch; also what calling the MLP does. Keeps what `backward`
        needs.

        Arguments:
            x: Inputs of shape `(batch, input_dim)`, in the network's dtype.

        Returns:
            The outputs, shape `(batch, output_dim)`, in the network's dtype.

        Raises:
            BadInputError: If `x` is not a 2-D array of the network's dtype with `input_dim`
                columns, or is not finite.
        """
    def __call__(self, x: _ArrayLike) -> _FloatArray: ...
    def backward(self, grad_output: _ArrayLike) -> tuple[_FloatArray, _FloatArray]:
        """Back-propagates through the last `forward`.

        Arguments:
            grad_output: `dL/dy`, shape `(batch, output_dim)` with the batch of the last `forward`.

        Returns:
            `(dL/dparams (num_params,), dL/dx (batch, input_dim))`.

        Raises:
            BadInputError: If the shape differs from the last forward's output, or no forward ran.
        """
    def loss(self, x: _ArrayLike, y: _ArrayLike, loss: _LossLike | None = None) -> float:
        """The loss of the network's predictions.

        Arguments:
            x: Inputs, shape `(batch, input_dim)`.
            y: Targets, shape `(batch, output_dim)`.
            loss: A `Loss` or its name. Default MSE.

        Returns:
            The mean loss over the batch, as a Python float.

        Raises:
            BadInputError: If a shape or dtype is wrong, the batch is empty or a value is not finite.
            ConfigurationError: If the loss is unknown.
        """
    def loss_and_gradient(
        self,
        x: _ArrayLike,
        y: _ArrayLike,
        loss: _LossLike | None = None,
    ) -> tuple[float, _FloatArray]:
        """The loss and its gradient with respect to the parameters.

        Arguments:
            x: Inputs, shape `(batch, input_dim)`.
            y: Targets, shape `(batch, output_dim)`.
            loss: A `Loss` or its name. Default MSE.

        Returns:
            `(loss, gradient (num_params,))`.

        Raises:
            BadInputError: If a shape or dtype is wrong, the batch is empty or a value is not finite.
            ConfigurationError: If the loss is unknown.
        """
    def hessian_vector_product(
        self,
        x: _ArrayLike,
        y: _ArrayLike,
        direction: _ArrayLike,
        loss: _LossLike | None = None,
    ) -> tuple[float, _FloatArray]:
        """The exact Hessian-vector product of the loss with respect to the parameters (forward over
        reverse mode, no finite differences), what second-order MAML needs.

        Arguments:
            x: Inputs, shape `(batch, input_dim)`.
            y: Targets, shape `(batch, output_dim)`.
            direction: The vector `v`, shape `(num_params,)`.
            loss: A `Loss` or its name. Default MSE.

        Returns:
            `(loss, H v (num_params,))`.

        Raises:
            BadInputError: If a shape or dtype is wrong, the batch is empty or a value is not finite.
            ConfigurationError: If the loss is unknown.
        """
    def input_jacobian(self, x: _ArrayLike) -> tuple[_FloatArray, _FloatArray]:
        """The output and input Jacobian of one sample, what the MPC's linearization uses.

        Arguments:
            x: One input, shape `(input_dim,)`.

        Returns:
            `(y (output_dim,), dy/dx (output_dim, input_dim))`.

        Raises:
            BadInputError: If `x` has the wrong length or dtype or is not finite.
        """
    def fit(
        self,
        optimizer: Adam | Sgd,
        x: _ArrayLike,
        y: _ArrayLike,
        steps: int,
        loss: _LossLike | None = None,
    ) -> FitReport:
        """Fine-tunes in place: `steps` full-batch steps of `optimizer` on `(x, y)`. The optimizer
        keeps its state (moments, step count) across calls.

        Arguments:
            optimizer: An `Adam` or an `Sgd`, whose state is in this network's dtype or not yet
                made.
            x: Inputs, shape `(batch, input_dim)`.
            y: Targets, shape `(batch, output_dim)`.
            steps: Optimizer steps to take.
            loss: A `Loss` or its name. Default MSE.

        Returns:
            A `FitReport` with the loss before the first and after the last step.

        Raises:
            BadInputError: If a shape or dtype is wrong, a value is not finite, a gradient turns
                non-finite (the weights are then those before that step), `optimizer` is neither
                or its state is of the other dtype.
            ConfigurationError: If the loss is unknown.
        """
    def astype(self, dtype: _DtypeLike) -> Mlp:
        """A copy in another dtype: exact from float32 to float64, each weight rounded to the
        nearest float32 the other way.

        Arguments:
            dtype: `Dtype.FLOAT32` or `Dtype.FLOAT64`, or its name.

        Returns:
            The converted copy (a copy even when the dtype is this network's).

        Raises:
            ConfigurationError: If the dtype is unknown.
            BadInputError: If a float64 weight is beyond float32's range.
        """
    def save(self, path: str | os.PathLike[str]) -> None:
        """Saves the weights as a safetensors file: torch's state_dict names, the architecture in the
        metadata (`safetensors.torch.load_file` reads it), tensors in the network's dtype.

        Arguments:
            path: The file to write.

        Raises:
            MetampcIOError: If the file cannot be written.
        """
    @staticmethod
    def load(path: str | os.PathLike[str], dtype: _DtypeLike | None = None) -> Mlp:
        """Loads an MLP saved by `save`, architecture and weights.

        Arguments:
            path: A safetensors file written by `save`.
            dtype: The loaded network's `Dtype` or its name, whatever the file's: float32 weights
                load exactly into float64, float64 ones round to nearest into float32. Default
                float64.

        Raises:
            MetampcIOError: If the file cannot be read.
            WeightsFileError: If it is not a metampc weights file, is corrupted or holds non-finite
                weights.
            ConfigurationError: If the dtype is unknown.
        """
    def load_weights(self, path: str | os.PathLike[str]) -> None:
        """Loads the weights of a file written by `save` into this MLP, converted to its dtype; on
        error the weights stay.

        Arguments:
            path: A safetensors file written by `save`.

        Raises:
            MetampcIOError: If the file cannot be read.
            WeightsFileError: If the file's architecture differs from this MLP's, or it is corrupted
                or holds non-finite weights.
        """
    def copy(self) -> Mlp:
        """An independent copy, of the same dtype."""
    def __copy__(self) -> Mlp: ...
    def __deepcopy__(self, _memo: Any) -> Mlp: ...

@final
class Adam:
    """Adam with the exact semantics of `torch.optim.Adam` (and of `AdamW` with
    `decoupled_weight_decay=True`): same update, same bias correction, same results to rounding.

     Threads: one Adam serves one thread at a time. Its long calls release the GIL, so
    another thread calling it, or reading it, while such a call runs gets
     `ConcurrentUseError`; give each thread its own Adam, or put a lock around a shared one.

    Dtype: the state is made by the first step, in the dtype of the network or array stepped
    (float32 state for a float32 network, as torch's); stepping the other dtype needs
    `reset()` first.

    Arguments:
        lr: Learning rate, >= 0. Default 1e-3.
        betas: Decays of the first and second moment, each in [0, 1). Default (0.9, 0.999).
        eps: Added to the denominator, > 0. Default 1e-8.
        weight_decay: L2 penalty, >= 0. Default 0.
        decoupled_weight_decay: Decay the weights directly (AdamW) instead of adding to the
            gradient. Default False.

    Raises:
        ConfigurationError: If a setting is out of its range.
    """
    def step(self, params: Mlp | _FloatArray, grads: _ArrayLike) -> None:
        """One Adam step, in place. A non-finite gradient is refused and nothing changes.

        Arguments:
            params: An `Mlp`, or a writable contiguous 1-D float32 or float64 array. The first
                step (after construction or `reset`) sets the dtype of the state; later steps
                take that dtype only.
            grads: The gradient, of the length and dtype of `params`.

        Raises:
            BadInputError: If `grads` has the wrong length or dtype or is not finite, `params` is
                 not writable, or the length or dtype differs from the previous step's.
        """
    def reset(self) -> None:
        """Forgets the moments, the step count and their dtype."""
    @property
    def lr(self) -> float:
        """Learning rate."""
    @lr.setter
    def lr(self, value: float) -> None:
        """Learning rate."""
    def __new__(
        cls,
        lr: float = 0.001,
        betas: tuple[float, float] = ...,
        eps: float = 1e-08,
        weight_decay: float = 0.0,
        decoupled_weight_decay: bool = False,
    ) -> Adam: ...
    @property
    def steps(self) -> int:
        """Steps taken since construction or reset."""
    def moments(self) -> tuple[_FloatArray, _FloatArray]:
        """The moment estimates, as torch's `state["exp_avg"]` and `state["exp_avg_sq"]`.

        Returns:
            `(exp_avg, exp_avg_sq)`, copies of the length of the parameters in the dtype of what
            was stepped (empty float64 arrays before the first step).
        """

@final
class Sgd:
    """Stochastic gradient descent with the exact semantics of `torch.optim.SGD`.

     Threads: one Sgd serves one thread at a time. Its long calls release the GIL, so
    another thread calling it, or reading it, while such a call runs gets
     `ConcurrentUseError`; give each thread its own Sgd, or put a lock around a shared one.

    Dtype: the state is made by the first step, in the dtype of the network or array stepped
    (float32 state for a float32 network, as torch's); stepping the other dtype needs
    `reset()` first.

    Arguments:
        lr: Learning rate, >= 0. Default 1e-3.
        momentum: Momentum factor, >= 0. Default 0.
        dampening: Dampening of the momentum, >= 0. Default 0.
        weight_decay: L2 penalty, >= 0. Default 0.
        nesterov: Nesterov momentum (needs momentum > 0 and dampening 0). Default False.

    Raises:
        ConfigurationError: If a setting is out of its range.
    """
    def step(self, params: Mlp | _FloatArray, grads: _ArrayLike) -> None:
        """One Sgd step, in place. A non-finite gradient is refused and nothing changes.

        Arguments:
            params: An `Mlp`, or a writable contiguous 1-D float32 or float64 array. The first
                step (after construction or `reset`) sets the dtype of the state; later steps
                take that dtype only.
            grads: The gradient, of the length and dtype of `params`.

        Raises:
            BadInputError: If `grads` has the wrong length or dtype or is not finite, `params` is
                 not writable, or its dtype differs from the previous step's.
        """
    def reset(self) -> None:
        """Forgets the momentum buffer and its dtype."""
    @property
    def lr(self) -> float:
        """Learning rate."""
    @lr.setter
    def lr(self, value: float) -> None:
        """Learning rate."""
    def __new__(
        cls,
        lr: float = 0.001,
        momentum: float = 0.0,
        dampening: float = 0.0,
        weight_decay: float = 0.0,
        nesterov: bool = False,
    ) -> Sgd: ...

@final
class Maml:
    """Model-agnostic meta-learning (Finn et al. 2017) with an Adam outer loop, exact second order by
    default. Each meta-iteration adapts a copy of the weights to each task's support set with
    `inner_steps` SGD steps of `inner_lr`, and steps the weights along the gradient of the mean
    query loss after adaptation. Tasks run in parallel; the result does not depend on the number
    of threads.

    Threads: one Maml serves one thread at a time. Its long calls release the GIL, so another
    thread calling it, or reading it, while such a call runs gets `ConcurrentUseError`; give each
    thread its own Maml, or put a lock around a shared one.

    Dtype: a Maml computes in the dtype of the `mlp` it is made with, and meta-trains networks
    of that dtype only, on arrays of that dtype.

    Arguments:
        mlp: A network of the architecture and dtype to meta-train (its weights are not read
            here).
        inner_lr: The adaptation learning rate (alpha), >= 0. Default 1e-2.
        inner_steps: Adaptation steps per task, >= 1. Default 1.
        order: `MamlOrder` or its name. Default `MamlOrder.SECOND`.
        loss: A `Loss` or its name. Default MSE.
        support_size: Samples per support set (K), >= 1. Default 20.
        query_size: Samples per query set, >= 1. Default 20.
        tasks_per_batch: Tasks sampled per meta-iteration; 0 takes every task. Default 0.
        outer_lr: The meta learning rate (beta) of the outer Adam, >= 0. Default 1e-3.
        seed: Seed of the task and sample sampling. Default 0.
        threads: Worker threads; 0 uses rayon's global pool. Default 0.
        consecutive_episode_len: None draws each task's support and query sets at random from
            its whole pool (the paper's). A number `n` takes the support as `support_size`
            consecutive rows of one episode and the query as the `query_size` rows after them,
            the way online adaptation fits the newest samples and is used on the next states;
            each pool must then be whole episodes of `n` rows in time order, and
            `n >= support_size + query_size`. Default None.

    Raises:
        ConfigurationError: If a setting is out of its range or the order or loss is unknown.
    """
    def __new__(
        cls,
        mlp: Mlp,
        inner_lr: float = 0.01,
        inner_steps: int = 1,
        order: MamlOrder | str | None = None,
        loss: _LossLike | None = None,
        support_size: int = 20,
        query_size: int = 20,
        tasks_per_batch: int = 0,
        outer_lr: float = 0.001,
        seed: int = 0,
        threads: int = 0,
        consecutive_episode_len: int | None = None,
    ) -> Maml: ...
    def meta_step(self, mlp: Mlp, tasks: Iterable[tuple[_ArrayLike, _ArrayLike]]) -> MetaStepReport:
        """One meta-iteration on task pools: samples the meta-batch and, per task, disjoint support and
        query sets of `support_size` and `query_size` rows; steps `mlp` in place.

        Arguments:
            mlp: The network being meta-trained, of the architecture and dtype given at
                construction.
            tasks: `[(x, y), ...]`, per task inputs `(rows, input_dim)` and targets
                `(rows, output_dim)` with at least `support_size + query_size` rows.

        Returns:
            A `MetaStepReport`.

        Raises:
            BadInputError: If the architecture, a shape or a dtype is wrong, a task has too few
                rows, or a value or the meta-gradient is not finite (the weights then stay).
        """
    def meta_step_with_sets(
        self,
        mlp: Mlp,
        sets: Iterable[tuple[_ArrayLike, _ArrayLike, _ArrayLike, _ArrayLike]],
    ) -> MetaStepReport:
        """One meta-iteration on the given support and query sets (no sampling); steps `mlp` in place.

        Arguments:
            mlp: The network being meta-trained, of the architecture and dtype given at
                construction.
            sets: `[(support_x, support_y, query_x, query_y), ...]`, one tuple per task, inputs
                `(rows, input_dim)` and targets `(rows, output_dim)`.

        Returns:
            A `MetaStepReport`.

        Raises:
            BadInputError: If the architecture, a shape or a dtype is wrong, or a value or the
                meta-gradient is not finite (the weights then stay).
        """
    def meta_gradient(
        self,
        params: _ArrayLike,
        sets: Iterable[tuple[_ArrayLike, _ArrayLike, _ArrayLike, _ArrayLike]],
    ) -> tuple[float, _FloatArray]:
        """The meta-objective and its gradient at `params`, without a step (for checking against
        torch or finite differences).

        Arguments:
            params: Flat parameters in the Maml's dtype, shape `(num_params,)`.
            sets: `[(support_x, support_y, query_x, query_y), ...]`, one tuple per task.

        Returns:
            `(mean query loss after adaptation, its gradient (num_params,) in the Maml's dtype)`.

        Raises:
            BadInputError: If a shape or dtype is wrong or a value is not finite.
        """
    @property
    def iteration(self) -> int:
        """Meta-iterations done."""
    def reset(self) -> None:
        """Forgets the outer optimizer state and restarts the sampling."""

@final
class FitReport:
    """What `Mlp.fit` did."""
    @property
    def loss_before(self) -> float:
        """Loss before the first step."""
    @property
    def loss_after(self) -> float:
        """Loss after the last step."""
    @property
    def steps(self) -> int:
        """Steps taken."""

@final
class MetaStepReport:
    """What one MAML meta-step did."""
    @property
    def iteration(self) -> int:
        """Meta-iterations done, this one included."""
    @property
    def query_loss(self) -> float:
        """Mean query loss after adaptation (the meta-objective before the step)."""
    @property
    def support_loss(self) -> float:
        """Mean support loss before adaptation."""
    @property
    def grad_norm(self) -> float:
        """Norm of the meta-gradient."""
    @property
    def tasks(self) -> int:
        """Tasks in the meta-batch."""

@final
class CartPoleParams:
    """Physical parameters of the cart-pole, for `Dynamics.cartpole` and the cart-pole plants.
    Unset arguments take the paper's true system; `CartPoleParams.nominal()` is the paper's
    nominal model (every parameter times 0.66). A value: read-only fields, `replace(**changes)`.

    Arguments:
        cart_mass: Cart mass (kg), > 0. Default 1.0.
        pole_mass: Pole mass (kg), > 0. Default 0.1.
        half_length: Distance from the pivot to the pole's centre of mass (m), > 0. Default 0.5.
        gravity: Gravitational acceleration (m/s^2), >= 0. Default 9.81.

    Raises:
        ConfigurationError: If a parameter is out of its range or not finite.
    """
    def __new__(
        cls,
        *,
        cart_mass: float | None = None,
        pole_mass: float | None = None,
        half_length: float | None = None,
        gravity: float | None = None,
    ) -> CartPoleParams: ...
    @property
    def cart_mass(self) -> float:
        """Cart mass (kg)."""
    @property
    def pole_mass(self) -> float:
        """Pole mass (kg)."""
    @property
    def half_length(self) -> float:
        """Distance from the pivot to the pole's centre of mass (m)."""
    @property
    def gravity(self) -> float:
        """Gravitational acceleration (m/s^2)."""
    def replace(self, **changes: Any) -> CartPoleParams:
        """A copy with the fields named in `changes` replaced, checked as the constructor checks.

        Arguments:
            changes: New values by field name, as the constructor's keyword arguments take them.

        Raises:
            TypeError: If a name is not a field.
            ConfigurationError: If a new value is out of its range.
        """
    @staticmethod
    def nominal() -> CartPoleParams:
        """The paper's nominal cart-pole: every parameter of the true system times 0.66."""

@final
class QuadrotorParams:
    """Physical parameters of the planar quadrotor, for `Dynamics.quadrotor` and the quadrotor
    plants. Unset arguments take the paper's true system (a Crazyflie);
    `QuadrotorParams.nominal()` is the paper's nominal model (mass times 0.66, inertia times
    0.8). A value: read-only fields, `replace(**changes)`.

    Arguments:
        mass: Mass (kg), > 0. Default 0.027.
        inertia: Pitch moment of inertia (kg m^2), > 0. Default 1.4e-5.
        arm_length: Rotor-to-rotor distance (m), > 0; each thrust acts at `arm_length / sqrt(2)`.
            Default 0.0397.
        gravity: Gravitational acceleration (m/s^2). Default 9.81.
        thrust_min: Lower thrust bound per rotor (N). Default 0.05632.
        thrust_max: Upper thrust bound per rotor (N), >= `thrust_min`. Default 0.29668.

    Raises:
        ConfigurationError: If a parameter is out of its range or not finite.
    """
    def __new__(
        cls,
        *,
        mass: float | None = None,
        inertia: float | None = None,
        arm_length: float | None = None,
        gravity: float | None = None,
        thrust_min: float | None = None,
        thrust_max: float | None = None,
    ) -> QuadrotorParams: ...
    @property
    def mass(self) -> float:
        """Mass (kg)."""
    @property
    def inertia(self) -> float:
        """Pitch moment of inertia (kg m^2)."""
    @property
    def arm_length(self) -> float:
        """Rotor-to-rotor distance (m)."""
    @property
    def gravity(self) -> float:
        """Gravitational acceleration (m/s^2)."""
    @property
    def thrust_min(self) -> float:
        """Lower thrust bound per rotor (N)."""
    @property
    def thrust_max(self) -> float:
        """Upper thrust bound per rotor (N)."""
    def replace(self, **changes: Any) -> QuadrotorParams:
        """A copy with the fields named in `changes` replaced, checked as the constructor checks.

        Arguments:
            changes: New values by field name, as the constructor's keyword arguments take them.

        Raises:
            TypeError: If a name is not a field.
            ConfigurationError: If a new value is out of its range.
        """
    @staticmethod
    def nominal() -> QuadrotorParams:
        """The paper's nominal quadrotor: mass times 0.66, inertia times 0.8."""

@final
class Dynamics:
    """Continuous-time dynamics `xdot = f(x, u)`: a built-in model of the paper (analytic
    Jacobians), or your own as Python callables. Build one with the static constructors; calling
    it, `dynamics(x, u)`, returns `f(x, u)` of shape `(state_dim,)` (`u` may be omitted when
    `input_dim` is 0). SI units throughout: m, kg, s, N, rad.

    Threads: one Dynamics serves one thread at a time. Its long calls release the GIL, so another
    thread calling it, or reading it, while such a call runs gets `ConcurrentUseError`; give each
    thread its own Dynamics, or put a lock around a shared one.
    """
    @staticmethod
    def van_der_pol(mu: float = 0.2, with_input: bool = False) -> Dynamics:
        """The Van der Pol oscillator, state `[x1, x2]`: `x1' = x2`, `x2' = mu (1 - x1^2) x2 - x1`
        (`+ u` with an input).

        Arguments:
            mu: Damping parameter. Default 0.2, the paper's true system.
            with_input: Whether a scalar input enters the second row. Default False (`input_dim` 0).

        Raises:
            ConfigurationError: If `mu` is not finite.
        """
    @staticmethod
    def cartpole(params: CartPoleParams | None = None) -> Dynamics:
        """The cart-pole: state `[p, p', th, th']` (cart position m, its velocity, pole angle rad from
        upright, its rate), input the horizontal force on the cart (N).

        Arguments:
            params: The physical parameters. Default `CartPoleParams()`, the paper's true system.

        Raises:
            ConfigurationError: If a parameter is out of its range (already checked when the
                `CartPoleParams` was built).
        """
    @staticmethod
    def cartpole_nominal() -> Dynamics:
        """The paper's nominal cart-pole (every parameter times 0.66)."""
    @staticmethod
    def quadrotor(params: QuadrotorParams | None = None) -> Dynamics:
        """The planar quadrotor: state `[x, x', z, z', th, th']` (horizontal and vertical position m,
        their velocities, pitch rad, its rate), inputs the two rotor thrusts `[T1, T2]` (N).

        Arguments:
            params: The physical parameters. Default `QuadrotorParams()`, the paper's true system.

        Raises:
            ConfigurationError: If a parameter is out of its range (already checked when the
                `QuadrotorParams` was built).
        """
    @staticmethod
    def quadrotor_nominal() -> Dynamics:
        """The paper's nominal quadrotor (mass times 0.66, inertia times 0.8)."""
    @staticmethod
    def from_callable(
        f: Callable[[_F64Array, _F64Array], _ArrayLike],
        state_dim: int,
        input_dim: int,
        jacobian: Callable[[_F64Array, _F64Array], tuple[_ArrayLike, _ArrayLike]] | None = None,
        velocity_rows: Sequence[int] | None = None,
    ) -> Dynamics:
        """Your own model from Python callables. Without a Jacobian, each linearization costs
        `2 (n + m) + 1` calls of `f` (central differences). Python callables run with the GIL held
        and cost a few microseconds per call on top of what they compute, so they are several times
        slower than a built-in model (measurements: docs/decisions.md, "Python"). An exception in a
        callable, or a result of the wrong shape, surfaces as a `SolverError` where the model is
        evaluated (a solver's step then reports a fallback instead).

        Arguments:
            f: `f(x, u) -> xdot`, 1-D float64 arrays `(n,)` and `(m,)` in, `(n,)` out.
            state_dim: `n`, >= 1.
            input_dim: `m`, >= 0.
            jacobian: Optional `jacobian(x, u) -> (df/dx (n, n), df/du (n, m))`. Default None
                (central differences).
            velocity_rows: Rows a residual network corrects. Default the second half of the state.

        Raises:
            ConfigurationError: If `state_dim` is 0 or a velocity row is not below it.
        """
    @staticmethod
    def from_casadi(
        f: Any,
        jacobians: bool = True,
        cache_dir: str | os.PathLike[str] | None = None,
        velocity_rows: Sequence[int] | None = None,
        compiler: str | None = None,
    ) -> Dynamics:
        """Your own model as a `casadi.Function` `f(x, u) -> xdot` (SX or MX), evaluated natively:
        C code for `f` and its exact Jacobians is generated by CasADi, compiled with the system C
        compiler (cached by a hash of the code, the compiler and the flags) and run without Python
        and without the GIL, as fast as a built-in model. Without a C compiler it falls back to
        CasADi's own evaluation through Python (`from_callable`), with a warning saying so and
        what it costs. Implemented in `metampc.casadi.from_casadi`.

        Arguments:
            f: A `casadi.Function` with inputs `x` (dense, `n`) and `u` (dense, `m`, may be 0) and
                one output `xdot` (`n`), without free symbols.
            jacobians: Whether to generate the exact Jacobians too. Default True; False uses
                central differences of the compiled `f` (less accurate, for a quick try).
            cache_dir: Where the compiled libraries go. Default `$XDG_CACHE_HOME/metampc/compiled`
                (`~/.cache/metampc/compiled`).
            velocity_rows: Rows a residual network corrects. Default the second half of the state.
            compiler: The C compiler command. Default `$CC`, else `cc`.

        Returns:
            The model.

        Raises:
            CasadiShapeError: If `f` does not have two dense vector inputs and one output of the
                state's size.
            CasadiFreeSymbolsError: If `f` has free symbols.
            ConfigurationError: If `f` is not a `casadi.Function`, or the generated code fails to
                compile.
        """
    @staticmethod
    def from_library(
        path: str | os.PathLike[str],
        state_dim: int,
        input_dim: int,
        function: str,
        jacobian: str | None = None,
        velocity_rows: Sequence[int] | None = None,
        int_width: str = "i64",
    ) -> Dynamics:
        """A model from a shared library of CasADi's generated-code convention (CasADi's or acados'
        generated C, compiled): `function(x, u) -> xdot` and optionally
        `jacobian(x, u) -> (xdot, df/dx, df/du)` or `-> (df/dx, df/du)`, evaluated natively without
        the GIL. Every shape is checked against `state_dim` and `input_dim` at load. Loading runs
        the library's initializers: load only code you trust.

        Arguments:
            path: The `.so` file.
            state_dim: `n`, >= 1.
            input_dim: `m`, >= 0.
            function: Name of `(x, u) -> xdot` in the library.
            jacobian: Name of the Jacobian function. Default None (central differences of `function`).
            velocity_rows: Rows a residual network corrects. Default the second half of the state.
            int_width: The code's `casadi_int`: `"i64"` (CasADi's default, `long long`) or `"i32"`
                (acados, `int`). Default `"i64"`.

        Returns:
            The model.

        Raises:
            ConfigurationError: If the library cannot be loaded, a symbol is missing, or a count,
                shape or integer width does not match.
        """
    @staticmethod
    def from_c(
        source: str | bytes,
        state_dim: int,
        input_dim: int,
        function: str,
        jacobian: str | None = None,
        velocity_rows: Sequence[int] | None = None,
        int_width: str = "i64",
        *,
        cache_dir: str | os.PathLike[str],
        compiler: str | None = None,
        name: str = "model",
    ) -> Dynamics:
        """A model from C source of CasADi's generated-code convention, compiled with the system C
        compiler (`-O3 -fPIC -shared -lm`) into `cache_dir`, keyed by a hash of the source, the
        compiler's identity and the flags; an intact cached library is reused, a corrupted or stale
        one rebuilt. Then as `from_library`. Ctrl-C stops the compiler.

        Arguments:
            source: The C text (`str` or `bytes`).
            state_dim: `n`, >= 1.
            input_dim: `m`, >= 0.
            function: Name of `(x, u) -> xdot`.
            jacobian: Name of the Jacobian function. Default None (central differences).
            velocity_rows: Rows a residual network corrects. Default the second half of the state.
            int_width: `"i64"` or `"i32"`, as in `from_library`. Default `"i64"`.
            cache_dir: The cache directory (created if missing).
            compiler: The C compiler command. Default `$CC`, else `cc`.
            name: Start of the cached file's name. Default `"model"`.

        Returns:
            The model.

        Raises:
            MetampcIOError: If there is no usable C compiler or the cache cannot be written.
            ConfigurationError: If the source does not compile, or as in `from_library`.
        """
    @property
    def velocity_rows(self) -> list[int]:
        """Rows of `f` a residual network corrects by default (the accelerations)."""
    @property
    def state_dim(self) -> int:
        """State dimension."""
    @property
    def input_dim(self) -> int:
        """Input dimension."""
    def __call__(self, x: _ArrayLike, u: _ArrayLike | None=None) -> _F64Array: ...
    def jacobians(self, x: _ArrayLike, u: _ArrayLike | None = None) -> tuple[_F64Array, _F64Array, _F64Array]:
        """`f(x, u)` with its Jacobians.

        Arguments:
            x: State, shape `(state_dim,)`.
            u: Input, shape `(input_dim,)`; may be omitted when `input_dim` is 0.

        Returns:
            `(f (n,), df/dx (n, n), df/du (n, m))`.

        Raises:
            BadInputError: If a shape or dtype is wrong or a value is not finite.
            SolverError: If a Python callable model raised or returned the wrong shape.
        """
    def rk4_step(
        self,
        x: _ArrayLike,
        u: _ArrayLike,
        dt: float,
        substeps: int = 1,
    ) -> tuple[_F64Array, _F64Array, _F64Array]:
        """One interval of the integrator the MPC uses: `substeps` classical RK4 steps of `dt /
        substeps`, with the sensitivities of the discrete map.

        Arguments:
            x: State, shape `(state_dim,)`.
            u: Input, shape `(input_dim,)`, held over the interval.
            dt: Interval length (s), > 0.
            substeps: RK4 steps in the interval, >= 1. Default 1.

        Returns:
            `(x+ (n,), A = dx+/dx (n, n), B = dx+/du (n, m))`.

        Raises:
            BadInputError: If a shape or dtype is wrong or a value is not finite.
            ConfigurationError: If `dt` is not positive or `substeps` is 0.
            SolverError: If a Python callable model raised or returned the wrong shape.
        """

@final
class ResidualDynamics:
    """The residual model of the paper: `f(x, u) = f_nominal(x, u) + P mlp([x; u])`, the network's
    outputs added on `rows` of the nominal derivative. The network's input is `[x; u]`, so it
    has `state_dim + input_dim` inputs and `len(rows)` outputs. New weights are copied in place
    with `set_weights`. Calling it, `residual(x, u)`, returns `f(x, u)` of shape `(state_dim,)`.

    Threads: one ResidualDynamics serves one thread at a time. Its long calls release the GIL, so another
    thread calling it, or reading it, while such a call runs gets `ConcurrentUseError`; give each
    thread its own ResidualDynamics, or put a lock around a shared one.

    Arguments:
        nominal: The nominal model (copied in).
        mlp: The residual network, a float64 `Mlp` (copied in).
        rows: Rows that receive the network's outputs, distinct and below `state_dim`. Default
            the nominal model's `velocity_rows`.

    Raises:
        ConfigurationError: If the network's input width is not `state_dim + input_dim`, its
            output width is not `len(rows)`, or a row repeats or is out of range.
        BadInputError: If `mlp` is a float32 network (the MPC computes in float64; pass
            `mlp.astype("float64")`).
    """
    def __new__(cls, nominal: Dynamics, mlp: Mlp, rows: Sequence[int] | None = None) -> ResidualDynamics: ...
    def set_weights(self, params: _ArrayLike) -> None:
        """Copies new weights into the network in place (no reallocation).

        Arguments:
            params: Flat float64 parameters, shape `(num_params,)`.

        Raises:
            BadInputError: If `params` has the wrong length or dtype or is not finite.
        """
    @property
    def mlp(self) -> Mlp:
        """A copy of the residual network."""
    @property
    def rows(self) -> list[int]:
        """Rows that receive the network's outputs."""
    @property
    def residual_enabled(self) -> bool:
        """Whether the residual is added (off: the model is the nominal one)."""
    @residual_enabled.setter
    def residual_enabled(self, value: bool) -> None:
        """Whether the residual is added (off: the model is the nominal one)."""
    @property
    def state_dim(self) -> int:
        """State dimension."""
    @property
    def input_dim(self) -> int:
        """Input dimension."""
    def __call__(self, x: _ArrayLike, u: _ArrayLike | None=None) -> _F64Array: ...
    def jacobians(self, x: _ArrayLike, u: _ArrayLike | None = None) -> tuple[_F64Array, _F64Array, _F64Array]:
        """`f(x, u)` with its Jacobians, the network's through its input Jacobian.

        Arguments:
            x: State, shape `(state_dim,)`.
            u: Input, shape `(input_dim,)`; may be omitted when `input_dim` is 0.

        Returns:
            `(f (n,), df/dx (n, n), df/du (n, m))`.

        Raises:
            BadInputError: If a shape or dtype is wrong or a value is not finite.
            SolverError: If a Python callable nominal model raised or returned the wrong shape.
        """
    def rk4_step(
        self,
        x: _ArrayLike,
        u: _ArrayLike,
        dt: float,
        substeps: int = 1,
    ) -> tuple[_F64Array, _F64Array, _F64Array]:
        """One interval of the integrator the MPC uses: `substeps` classical RK4 steps of `dt /
        substeps`, with the sensitivities of the discrete map.

        Arguments:
            x: State, shape `(state_dim,)`.
            u: Input, shape `(input_dim,)`, held over the interval.
            dt: Interval length (s), > 0.
            substeps: RK4 steps in the interval, >= 1. Default 1.

        Returns:
            `(x+ (n,), A = dx+/dx (n, n), B = dx+/du (n, m))`.

        Raises:
            BadInputError: If a shape or dtype is wrong or a value is not finite.
            ConfigurationError: If `dt` is not positive or `substeps` is 0.
            SolverError: If a Python callable nominal model raised or returned the wrong shape.
        """

@final
class Recorder:
    """An MCAP recording of a closed loop, as `run_paper(record_dir=...)` writes them (Foxglove reads
    it; `read_recording` reads it back): channels `/plant/state`, `/control`, `/reference`,
    `/mpc/prediction`, ... with JSON messages, stamped with the controller's time. Use it as a
    context manager, or call `close()`; a recorder that is dropped is closed too.

    Threads: one Recorder serves one thread at a time. Its long calls release the GIL, so another
    thread calling it, or reading it, while such a call runs gets `ConcurrentUseError`; give each
    thread its own Recorder, or put a lock around a shared one.

    Arguments:
        path: The `.mcap` file (created or truncated; missing directories are made).
        metadata: Text pairs for the file's metadata record (e.g. system, variant, seed). Default
            none.

    Raises:
        MetampcIOError: If the file cannot be created.
    """
    def __new__(cls, path: str | os.PathLike[str], metadata: Mapping[str, str] | None = None) -> Recorder: ...
    def state(self, t: float, x: _ArrayLike) -> None:
        """Records the true state at time `t` (s).

        Arguments:
            t: Time (s), >= 0.
            x: The state, 1-D.

        Raises:
            BadInputError: If `t` or `x` is malformed, or the recording is closed.
            MetampcIOError: If the file cannot be written.
        """
    def control(self, t: float, u: _ArrayLike, saturated: bool = False) -> None:
        """Records the applied input at time `t` (s).

        Arguments:
            t: Time (s), >= 0.
            u: The input, 1-D.
            saturated: Whether it hit a bound. Default False.

        Raises:
            BadInputError: If `t` or `u` is malformed, or the recording is closed.
            MetampcIOError: If the file cannot be written.
        """
    def reference(self, t: float, reference: _ArrayLike) -> None:
        """Records the state reference (one state, or one per stage).

        Arguments:
            t: Time (s), >= 0.
            reference: Shape `(n,)` or `(stages, n)`.

        Raises:
            BadInputError: If `t` or `reference` is malformed, or the recording is closed.
            MetampcIOError: If the file cannot be written.
        """
    def prediction(self, t: float, states: _ArrayLike, inputs: _ArrayLike) -> None:
        """Records the MPC's plan.

        Arguments:
            t: Time (s), >= 0.
            states: Predicted states, shape `(N+1, n)`.
            inputs: Planned inputs, shape `(N, m)`.

        Raises:
            BadInputError: If an argument is malformed, or the recording is closed.
            MetampcIOError: If the file cannot be written.
        """
    def close(self) -> None:
        """Finishes the file (summary and footer); later records raise. Closing twice is allowed.

        Raises:
            MetampcIOError: If the file cannot be written.
        """
    @property
    def path(self) -> str:
        """The file."""
    def __enter__(self) -> Recorder: ...
    def __exit__(self, _kind: object, _value: object, _traceback: object) -> bool: ...

@final
class SolverStatus:
    """Outcome class of a control step (`StepReport.status`).

    Members:
        SOLVED: The QP was solved to tolerance.
        SOLVED_INACCURATE: The QP was solved to reduced accuracy; its step was taken.
        ACCEPTABLE: A limit stopped the QP at an iterate within the acceptable tolerance; its step
            was taken, and `StepReport.failure` names the limit (`MAX_ITERATIONS`, `MAX_TIME`).
        FALLBACK: No usable QP step: the shifted previous plan, inputs clamped to their box, was
            returned; `StepReport.failure` says why.
    """
    SOLVED: ClassVar[SolverStatus]
    SOLVED_INACCURATE: ClassVar[SolverStatus]
    ACCEPTABLE: ClassVar[SolverStatus]
    FALLBACK: ClassVar[SolverStatus]

@final
class QpFailure:
    """Why a control step fell back (`StepReport.failure`) or `solve` stopped
    (`SqpReport.failure`).

    Members:
        PRIMAL_INFEASIBLE: The linearized constraints have no solution.
        DUAL_INFEASIBLE: The QP is unbounded below.
        MAX_ITERATIONS: The interior-point iteration limit was reached.
        MAX_TIME: The time limit was reached.
        NUMERICAL: Clarabel stopped on a numerical error.
        NOT_POSITIVE_DEFINITE: The structured path's Riccati factorization met a matrix that is not
            numerically positive definite.
        NON_FINITE_STEP: The step contained a NaN or infinity.
        LINEARIZATION_FAILED: The dynamics or constraints could not be linearized (an error or a
            non-finite value along the plan).
        NOT_PREPARED: `feedback` was called without a successful `prepare`.
    """
    PRIMAL_INFEASIBLE: ClassVar[QpFailure]
    DUAL_INFEASIBLE: ClassVar[QpFailure]
    MAX_ITERATIONS: ClassVar[QpFailure]
    MAX_TIME: ClassVar[QpFailure]
    NUMERICAL: ClassVar[QpFailure]
    NOT_POSITIVE_DEFINITE: ClassVar[QpFailure]
    NON_FINITE_STEP: ClassVar[QpFailure]
    LINEARIZATION_FAILED: ClassVar[QpFailure]
    NOT_PREPARED: ClassVar[QpFailure]

@final
class SqpStatus:
    """Why `RtiSolver.solve` stopped (`SqpReport.status`).

    Members:
        CONVERGED: The step's infinity norm fell below `sqp_tolerance`.
        MAX_ITERATIONS: `sqp_max_iterations` was reached first.
        QP_FAILED: A QP failed; the iterate before it is kept.
    """
    CONVERGED: ClassVar[SqpStatus]
    MAX_ITERATIONS: ClassVar[SqpStatus]
    QP_FAILED: ClassVar[SqpStatus]

@final
class QpForm:
    """How the QP of a control step is posed (`RtiSettings.qp_form`).

    Members:
        AUTO: RICCATI for problems with input and hard state boxes only, else the Clarabel form with
            the smaller estimated factorization cost, chosen at construction. The default.
        CONDENSED: States eliminated: `N m` variables and a dense Hessian; best for short horizons
            and few inputs.
        SPARSE: States and inputs as variables with a banded KKT system; best for long horizons.
        RICCATI: The sparse QP solved by a Riccati-recursion interior-point method, with Clarabel as
            its fallback; boxes only (a soft box or path constraints raise ConfigurationError).
    """
    AUTO: ClassVar[QpForm]
    CONDENSED: ClassVar[QpForm]
    SPARSE: ClassVar[QpForm]
    RICCATI: ClassVar[QpForm]

@final
class WarmStart:
    """How the next linearization point comes from the last solution (`RtiSettings.warm_start`).

    Members:
        SHIFT: Shift the plan by one stage, repeating the last stage (receding horizon). The
            default.
        KEEP: Keep the plan as it is (RTI iterated on a fixed problem).
    """
    SHIFT: ClassVar[WarmStart]
    KEEP: ClassVar[WarmStart]

@final
class InitialPlan:
    """How the first plan of an episode is built (`RtiSettings.initial_plan`, used by
    `RtiSolver.initialize` and `AdaptiveController.start_episode`).

    Members:
        HOLD: The measured state at every stage, the input guess at every input (what acados does at
            creation). A wrong model cannot spoil it. The default.
        ROLLOUT: The model simulated from the measured state under the input guess; right when the
            model is trusted over the horizon. From an unadapted learned model it can start the
            controller in a bad local solution (docs/decisions.md, "The initial plan").
        GUESS: The plan last set by `RtiSolver.set_initial_guess` (zeros at construction), whatever
            the measured state: acados' iterate at creation (the authors' preset).
    """
    HOLD: ClassVar[InitialPlan]
    ROLLOUT: ClassVar[InitialPlan]
    GUESS: ClassVar[InitialPlan]

@final
class Timings:
    """Wall-clock times of one control step, in microseconds."""
    @property
    def linearization_us(self) -> float:
        """RK4 with sensitivities along the horizon."""
    @property
    def qp_build_us(self) -> float:
        """Condensing or filling the QP blocks."""
    @property
    def qp_us(self) -> float:
        """Initial-state terms and the QP solve."""
    @property
    def total_us(self) -> float:
        """`prepare()` plus `feedback()`."""

@final
class StepReport:
    """What a control step did."""
    @property
    def status(self) -> SolverStatus:
        """Outcome class."""
    @property
    def failure(self) -> QpFailure | None:
        """Why the QP failed, for a fallback; the limit that stopped it, for an acceptable step."""
    @property
    def structured_failure(self) -> QpFailure | None:
        """Why the structured (Riccati) path handed the QP to Clarabel, if it did."""
    @property
    def qp_form(self) -> QpForm:
        """The QP form that gave the step."""
    @property
    def primal_residual(self) -> float | None:
        """Primal infeasibility of the QP iterate the step took, relative, as the backend that
        solved it (`qp_form`) measures it; None for a fallback.
        """
    @property
    def dual_residual(self) -> float | None:
        """Dual infeasibility (stationarity) of that iterate, relative; None for a fallback."""
    @property
    def duality_gap(self) -> float | None:
        """Its complementarity: the Riccati path's mean `s lambda` over the cost's scale, or
        Clarabel's duality gap (the smaller of its absolute and relative measures); None for a
        fallback.
        """
    @property
    def qp_iterations(self) -> int:
        """Interior-point iterations."""
    @property
    def timings(self) -> Timings:
        """Timings."""
    @property
    def cost(self) -> float:
        """Cost of the returned plan."""
    @property
    def out_of_budget(self) -> bool:
        """Whether the step ran into `RtiSettings.step_budget`: its linearization or QP was stopped
        at the deadline, or it ended after it.
        """
    @property
    def solved(self) -> bool:
        """Whether the plan is a fresh QP solution."""

@final
class SqpReport:
    """What `RtiSolver.solve` did."""
    @property
    def status(self) -> SqpStatus:
        """Why it stopped."""
    @property
    def failure(self) -> QpFailure | None:
        """The QP failure, if that is why."""
    @property
    def iterations(self) -> int:
        """SQP iterations."""
    @property
    def qp_iterations(self) -> int:
        """Interior-point iterations over all QPs."""
    @property
    def step_norm(self) -> float:
        """Infinity norm of the last step."""
    @property
    def cost(self) -> float:
        """Cost of the final plan."""

@final
class ClarabelSettings:
    """The QP settings only Clarabel reads: its sparse and condensed forms, and the Riccati
    path's hand-off to it (the Riccati method itself neither refines nor scales). A value:
    its fields are read-only, and `replace(**changes)` returns a checked copy.

    Arguments:
        iterative_refinement: Refine the KKT solves (more accurate, slower). Default False
            (`QpSettings.accurate()` turns it on).
        equilibrate: Ruiz equilibration of the QP data. Default False: Clarabel keeps the
            first QP's scaling across the in-place updates, where it goes stale. Fixed once a
            solver is built.

    Raises:
        TypeError: If a value is not a bool.
    """
    def __new__(
        cls,
        *,
        iterative_refinement: bool | None = None,
        equilibrate: bool | None = None,
    ) -> ClarabelSettings: ...
    @property
    def iterative_refinement(self) -> bool:
        """Iterative refinement of the KKT solves."""
    @property
    def equilibrate(self) -> bool:
        """Ruiz equilibration of the QP data, fixed once a solver is built."""
    def replace(self, **changes: Any) -> ClarabelSettings:
        """A copy with the fields named in `changes` replaced, checked as the constructor checks.

        Arguments:
            changes: New values by field name, as the constructor's keyword arguments take them.

        Raises:
            TypeError: If a name is not a field, or a value has the wrong type.
        """

@final
class QpSettings:
    """Settings of the QP of a control step, on every QP form (the Riccati path and Clarabel's).
    Unset arguments take the real-time defaults
    (`QpSettings.real_time()`); `QpSettings.accurate()` are those of the offline SQP. A value,
    as every settings class: its fields are read-only, and `replace(**changes)` returns a
    checked copy with some of them changed.

    Arguments:
        tolerance: Feasibility and duality-gap tolerance (absolute and relative), > 0. Default
            1e-5.
        max_iterations: Interior-point iteration limit, >= 1. Default 50.
        time_limit: Time limit of one solve (s), > 0, `inf` for none, on every form and across
            the Riccati path's hand-off to Clarabel. Default `inf`.
        clarabel: What only Clarabel reads. Default `ClarabelSettings()`.

    Raises:
        ConfigurationError: If a setting is out of its range.
    """
    def __new__(
        cls,
        *,
        tolerance: float | None = None,
        max_iterations: int | None = None,
        time_limit: float | None = None,
        clarabel: ClarabelSettings | None = None,
    ) -> QpSettings: ...
    @property
    def tolerance(self) -> float:
        """Feasibility and duality-gap tolerance (absolute and relative)."""
    @property
    def max_iterations(self) -> int:
        """Interior-point iteration limit."""
    @property
    def time_limit(self) -> float:
        """Time limit of one solve in seconds (`inf` for none)."""
    @property
    def clarabel(self) -> ClarabelSettings:
        """What only Clarabel reads."""
    def replace(self, **changes: Any) -> QpSettings:
        """A copy with the fields named in `changes` replaced, checked as the constructor checks.

        Arguments:
            changes: New values by field name, as the constructor's keyword arguments take them.

        Raises:
            TypeError: If a name is not a field.
            ConfigurationError: If a new value is out of its range.
        """
    @staticmethod
    def real_time() -> QpSettings:
        """The real-time defaults: tolerance 1e-5, no iterative refinement, no equilibration."""
    @staticmethod
    def accurate() -> QpSettings:
        """The offline defaults, for SQP to convergence: tolerance 1e-10 with iterative refinement."""
    def validate(self) -> None:
        """Checks every setting.

        Raises:
            ConfigurationError: If a setting is out of its range.
        """

@final
class RtiSettings:
    """Settings of the RTI solver. Unset arguments take the Rust defaults. A value: its fields are
    read-only, and `replace(**changes)` returns a checked copy with some of them changed.

    Arguments:
        qp: Settings of the real-time QP of each control step. Default `QpSettings.real_time()`.
        offline_qp: Settings of the QPs of `RtiSolver.solve`. Default `QpSettings.accurate()`
            with the `clarabel.equilibrate` of `qp` (one Clarabel solver serves both).
        warm_start: How the next linearization point comes from the last plan. Default
            `WarmStart.SHIFT`.
        initial_plan: How the first plan of an episode is built. Default `InitialPlan.HOLD`.
        qp_form: How the QP is posed. Default `QpForm.AUTO`.
        sqp_tolerance: `solve` stops when the step's infinity norm falls below this, > 0.
            Default 1e-9.
        sqp_max_iterations: Iteration limit of `solve`, >= 1. Default 50.
        step_budget: Compute budget of one control step (s), linearization plus QP, > 0, `inf`
            for none: the step then stops at its deadline (the fallback plan, or a usable QP
            iterate) and its report says `out_of_budget`. Not used by `solve`. Default `inf`.

    Raises:
        ConfigurationError: If a setting is out of its range, or `qp` and `offline_qp` differ in
            `clarabel.equilibrate`.
    """
    def __new__(
        cls,
        *,
        qp: QpSettings | None = None,
        offline_qp: QpSettings | None = None,
        warm_start: WarmStart | None = None,
        initial_plan: InitialPlan | None = None,
        qp_form: QpForm | None = None,
        sqp_tolerance: float | None = None,
        sqp_max_iterations: int | None = None,
        step_budget: float | None = None,
    ) -> RtiSettings: ...
    @property
    def qp(self) -> QpSettings:
        """Settings of the real-time QPs."""
    @property
    def offline_qp(self) -> QpSettings:
        """Settings of the QPs of `solve`."""
    @property
    def warm_start(self) -> WarmStart:
        """Warm-start policy between control steps."""
    @property
    def initial_plan(self) -> InitialPlan:
        """How the first plan of an episode is built."""
    @property
    def qp_form(self) -> QpForm:
        """How the QP is posed."""
    @property
    def sqp_tolerance(self) -> float:
        """Step tolerance of `solve`."""
    @property
    def sqp_max_iterations(self) -> int:
        """Iteration limit of `solve`."""
    @property
    def step_budget(self) -> float:
        """Compute budget of one control step (s); `inf` for none."""
    def replace(self, **changes: Any) -> RtiSettings:
        """A copy with the fields named in `changes` replaced, checked as the constructor checks.

        Arguments:
            changes: New values by field name, as the constructor's keyword arguments take them.

        Raises:
            TypeError: If a name is not a field.
            ConfigurationError: If a new value is out of its range.
        """
    def validate(self) -> None:
        """Checks every setting.

        Raises:
            ConfigurationError: If a setting is out of its range.
        """

@final
class Ocp:
    """The optimal control problem of the MPC:
        min  sum_{k<N} (|x_k - r_k|_Q^2 + |u_k - v_k|_R^2) + |x_N - r_N|_{Q_N}^2 + slack penalty
        s.t. x_{k+1} = RK4(x_k, u_k, dt),  x_0 = measured state,
             u_lo <= u_k <= u_hi,  x_lo <= x_k <= x_hi and the soft box on k = 1..N,

    with references `r`, `v` set on the solver. Weights are given as their diagonal (1-D) or in
    full (2-D), symmetric positive semi-definite. A bound of `None` or `+-inf` is absent.

    Arguments:
        state_dim: `n`, >= 1.
        input_dim: `m`.
        state_weight: `Q`, shape `(n,)` or `(n, n)`.
        input_weight: `R`, shape `(m,)` or `(m, m)`.
        horizon: Shooting intervals `N`, >= 1. Default 20.
        dt: Interval length (s), > 0. Default 0.05.
        rk4_substeps: RK4 steps per interval, >= 1. Default 1.
        terminal_weight: `Q_N`, shape `(n,)` or `(n, n)`. Default `Q`.
        input_lower: Lower input bounds `(m,)`. Default unbounded.
        input_upper: Upper input bounds `(m,)`. Default unbounded.
        state_lower: Hard lower state bounds `(n,)`. Default none.
        state_upper: Hard upper state bounds `(n,)`. Default none.
        soft_state_lower: Soft lower state bounds `(n,)`, violated at a price. Default none.
        soft_state_upper: Soft upper state bounds `(n,)`. Default none.
        slack_linear: Price per unit of violation (L1, exact for large enough values), >= 0.
            Default 1e3.
        slack_quadratic: Price per squared unit of violation, >= 0 (not both zero). Default 1e3.

    Raises:
        BadInputError: If a weight or bound has the wrong shape or dtype.
        ConfigurationError: If the problem is not well posed: `n`, `horizon` or `rk4_substeps`
            of 0, `dt <= 0`, a weight that is not finite, symmetric and positive semi-definite,
            a lower bound above its upper bound, or both slack prices zero.
    """
    def __new__(
        cls,
        state_dim: int,
        input_dim: int,
        state_weight: _ArrayLike,
        input_weight: _ArrayLike,
        *,
        horizon: int = 20,
        dt: float = 0.05,
        rk4_substeps: int = 1,
        terminal_weight: _ArrayLike | None = None,
        input_lower: _ArrayLike | None = None,
        input_upper: _ArrayLike | None = None,
        state_lower: _ArrayLike | None = None,
        state_upper: _ArrayLike | None = None,
        soft_state_lower: _ArrayLike | None = None,
        soft_state_upper: _ArrayLike | None = None,
        slack_linear: float = 1000.0,
        slack_quadratic: float = 1000.0,
    ) -> Ocp: ...
    @staticmethod
    def paper_cartpole() -> Ocp:
        """The paper's cart-pole problem: N = 20 intervals of 0.05 s, `Q = diag(5, 0.1, 5, 0.1)` on
        every stage and at the end, `R = 0.1`, force within +-10 N (docs/protocol.md, "Experiments").
        """
    @staticmethod
    def paper_quadrotor() -> Ocp:
        """The paper's quadrotor problem, shared by stabilization and tracking: N = 20 intervals of
        0.05 s, `Q = diag(5, 0.1, 5, 0.1, 0.1, 0.1)` on every stage and at the end,
        `R = diag(0.1, 0.1)`, each thrust within [0.05632, 0.29668] N (docs/protocol.md,
        "Experiments").
        """
    @property
    def state_dim(self) -> int:
        """State dimension `n`."""
    @property
    def input_dim(self) -> int:
        """Input dimension `m`."""
    @property
    def horizon(self) -> int:
        """Shooting intervals `N`."""
    @property
    def dt(self) -> float:
        """Interval length in seconds."""
    @property
    def rk4_substeps(self) -> int:
        """RK4 substeps per interval."""
    @property
    def state_weight(self) -> _F64Array:
        """`Q` (n, n)."""
    @property
    def input_weight(self) -> _F64Array:
        """`R` (m, m)."""
    @property
    def terminal_weight(self) -> _F64Array:
        """`Q_N` (n, n)."""
    @property
    def input_lower(self) -> _F64Array:
        """Lower input bounds."""
    @property
    def input_upper(self) -> _F64Array:
        """Upper input bounds."""

@final
class RtiSolver:
    """The real-time-iteration MPC solver: Gauss-Newton SQP with one QP per control step (Diehl's
    RTI). The QP is solved by a Riccati interior-point method when the problem has only input
    and hard state boxes (the paper's problems), else by Clarabel (`settings.qp_form`,
    `last_report.qp_form` says which solved a step).

    Per control step either `step(x)`, or `prepare()` before the measurement arrives and
    `feedback(x)` after it. Construction allocates everything; the steps allocate nothing but
    the returned arrays (pass `out=` to `feedback`/`step` to avoid even that). A QP failure is
    never an exception: the shifted previous plan is returned, clamped to the bounds, and
    `last_report.status` is `FALLBACK`. The GIL is released while the solver works. Before the
    first step the plan is all zeros; `initialize` or `set_initial_guess` gives a better start.

    Threads: one RtiSolver serves one thread at a time. Its long calls release the GIL, so another
    thread calling it, or reading it, while such a call runs gets `ConcurrentUseError`; give each
    thread its own RtiSolver, or put a lock around a shared one.

    Arguments:
        ocp: The problem (copied in).
        dynamics: A `Dynamics` or a `ResidualDynamics` (copied in; change the residual's weights
            with `set_weights`).
        settings: Solver settings. Default `RtiSettings()`.
        constraint: Optional path constraint `g(x, u) -> (g (c,), dg/dx (c, n), dg/du (c, m))`
            with `g <= 0` imposed on stages `0..N-1`.
        constraint_dim: `c`, needed with `constraint`.

    Raises:
        BadInputError: If `dynamics` is neither model type.
        ConfigurationError: If a setting is out of its range, the model's dimensions differ
            from the problem's, or `constraint` comes without a positive `constraint_dim`.
        SolverError: If the QP solver refuses the problem data.
    """
    def __new__(
        cls,
        ocp: Ocp,
        dynamics: Dynamics | ResidualDynamics,
        settings: RtiSettings | None = None,
        constraint: Callable[[_F64Array, _F64Array], tuple[_ArrayLike, _ArrayLike, _ArrayLike]] | None = None,
        constraint_dim: int | None = None,
    ) -> RtiSolver: ...
    @property
    def ocp(self) -> Ocp:
        """The problem."""
    @property
    def qp_form(self) -> QpForm:
        """The QP form in use (`AUTO` resolved)."""
    @property
    def has_residual(self) -> bool:
        """Whether the model has a residual network."""
    def prepare(self) -> None:
        """Preparation phase: move the plan by the warm-start policy, linearize the model along it and
        build the QP. Needs no measurement, so it can run while waiting for one.

        Raises:
            BadInputError: If the linearization is not finite (the next `feedback` then falls back).
            SolverError: If the model or path constraint raised (the next `feedback` then falls back).
        """
    def feedback(self, x0: _ArrayLike, out: _F64Array | None = None) -> _F64Array:
        """Feedback phase: embed the measured state, solve the QP and return the plan's first input.
        A QP failure is not an error: the step falls back and `last_report` says so.

        Arguments:
            x0: Measured state, shape `(n,)`.
            out: Optional float64 array `(m,)` to write the input into (no allocation).

        Returns:
            The input `u0`, shape `(m,)` (`out` itself if given).

        Raises:
            BadInputError: If `x0` or `out` has the wrong shape or dtype, or `x0` is not finite
                (nothing is solved).
        """
    def step(self, x0: _ArrayLike, out: _F64Array | None = None) -> _F64Array:
        """One control step, `prepare()` then `feedback(x0)`. A failed preparation is reported as a
        fallback in `last_report`, not raised.

        Arguments:
            x0: Measured state, shape `(n,)`.
            out: Optional float64 array `(m,)` to write the input into (no allocation).

        Returns:
            The input `u0`, shape `(m,)` (`out` itself if given).

        Raises:
            BadInputError: If `x0` or `out` has the wrong shape or dtype, or `x0` is not finite.
        """
    def solve(self, x0: _ArrayLike) -> SqpReport:
        """Gauss-Newton SQP to convergence from `x0`, with the offline QP settings (for offline use,
        e.g. a reference solution). The plan is left in `predicted_states` / `predicted_inputs`.

        Arguments:
            x0: Initial state, shape `(n,)`.

        Returns:
            An `SqpReport`; a QP failure is its status, not an exception.

        Raises:
            BadInputError: If `x0` has the wrong shape or dtype or is not finite.
            SolverError: If the model raised.
            KeyboardInterrupt: On Ctrl-C, between SQP iterations; the plan is that of the last
                finished iteration.
        """
    def initialize(self, x0: _ArrayLike, u: _ArrayLike) -> None:
        """Initializes the plan of a new episode as `settings.initial_plan` says: `x0` at every
        stage (`HOLD`, the default), or the solver's model simulated from `x0` under the input
        guess (`ROLLOUT`; where the simulation fails or overflows, the plan holds its last
        finite state), or the plan of `set_initial_guess` (`GUESS`). Inputs are the guess
        clamped to the box.

        Arguments:
            x0: Initial state, shape `(n,)`.
            u: The input guess, shape `(m,)`.

        Raises:
            BadInputError: If a shape or dtype is wrong or a value is not finite.
        """
    def set_initial_guess(self, states: _ArrayLike, inputs: _ArrayLike) -> None:
        """Sets the plan the next `prepare()` linearizes along.

        Arguments:
            states: States, shape `(N+1, n)`.
            inputs: Inputs, shape `(N, m)`.

        Raises:
            BadInputError: If a shape or dtype is wrong or a value is not finite.
        """
    def set_reference(self, x_ref: _ArrayLike, u_ref: _ArrayLike | None = None) -> None:
        """Sets the references the cost tracks, used from the next `prepare()`.

        Arguments:
            x_ref: State reference: shape `(n,)` for every stage or `(N+1, n)` per stage.
            u_ref: Input reference: shape `(m,)` or `(N, m)`. Default unchanged (zeros at first).

        Raises:
            BadInputError: If a shape or dtype is wrong or a value is not finite.
        """
    @property
    def state_reference(self) -> _F64Array:
        """State reference (N+1, n)."""
    @property
    def input_reference(self) -> _F64Array:
        """Input reference (N, m)."""
    @property
    def predicted_states(self) -> _F64Array:
        """Predicted states of the last plan (N+1, n)."""
    @property
    def predicted_inputs(self) -> _F64Array:
        """Inputs of the last plan (N, m)."""
    @property
    def slacks(self) -> _F64Array:
        """Slacks of the soft state box (N, number of soft components)."""
    @property
    def last_report(self) -> StepReport | None:
        """Report of the last control step (`None` before the first)."""
    def input_bound_multipliers(self) -> tuple[_F64Array, _F64Array]:
        """The multipliers of the input box in the last QP (>= 0, zero where a bound is inactive).

        Returns:
            `(upper, lower)`, each of shape `(N, m)`.
        """
    def set_weights(self, params: _ArrayLike) -> None:
        """Copies new weights into the solver's residual network in place; the next `prepare()`
        linearizes with them.

        Arguments:
            params: Flat float64 parameters, shape `(num_params,)`.

        Raises:
            ConfigurationError: If the solver's model has no residual network.
            BadInputError: If `params` has the wrong length or dtype or is not finite.
        """
    def set_residual_enabled(self, on: bool) -> None:
        """Turns the residual network on or off (off: the nominal model alone).

        Arguments:
            on: Whether the residual is added.

        Raises:
            ConfigurationError: If the solver's model has no residual network.
        """
    def model_derivative(self, x: _ArrayLike, u: _ArrayLike) -> _F64Array:
        """Evaluates the solver's own copy of the model.

        Arguments:
            x: State, shape `(n,)`.
            u: Input, shape `(m,)`.

        Returns:
            `f(x, u)`, shape `(n,)`.

        Raises:
            BadInputError: If a shape or dtype is wrong or a value is not finite.
            SolverError: If a Python callable model raised.
        """

@final
class PlantSettings:
    """Timing, noise and episode limits of a plant. Checked when a plant is built with them. A
    value, as every settings class: its fields are read-only, and `replace(**changes)` returns a
    copy with some of them changed.

    Arguments:
        control_rate: Control steps per second (Hz), > 0. Default 50.
        substeps: Physics steps per control period, >= 1 (physics at `control_rate * substeps`
            Hz). Default 5 (250 Hz).
        noise_std: Standard deviation of the Gaussian measurement noise per state component, in
            the state's units, >= 0. Default none.
        noise_seed: Seed of the measurement noise. Default 0.
        state_lower: Lower corner of the episode box; leaving it ends the episode
            (`OUT_OF_BOUNDS`). Default none.
        state_upper: Upper corner of the episode box, given with `state_lower`. Default none.

    Raises:
        TypeError: If an argument has the wrong type.
    """
    def __new__(
        cls,
        *,
        control_rate: float | None = None,
        substeps: int | None = None,
        noise_std: Sequence[float] | None = None,
        noise_seed: int | None = None,
        state_lower: Sequence[float] | None = None,
        state_upper: Sequence[float] | None = None,
    ) -> PlantSettings: ...
    @property
    def control_rate(self) -> float:
        """Control rate in Hz."""
    @property
    def substeps(self) -> int:
        """Physics steps per control period."""
    @property
    def noise_std(self) -> list[float]:
        """Measurement noise standard deviation per state component (empty: none)."""
    @property
    def noise_seed(self) -> int:
        """Seed of the measurement noise."""
    @property
    def state_lower(self) -> list[float]:
        """Lower corner of the episode box (empty: none)."""
    @property
    def state_upper(self) -> list[float]:
        """Upper corner of the episode box."""
    def replace(self, **changes: Any) -> PlantSettings:
        """A copy with the fields named in `changes` replaced, checked as the constructor checks.

        Arguments:
            changes: New values by field name, as the constructor's keyword arguments take them.

        Raises:
            TypeError: If a name is not a field, or a value has the wrong type.
        """
    @property
    def control_period(self) -> float:
        """Control period in seconds."""

@final
class EpisodeStatus:
    """Why an episode ended (`StepOutcome.status`, `Plant.status`).

    Members:
        RUNNING: The episode goes on.
        NON_FINITE: A state component became NaN or infinite.
        OUT_OF_BOUNDS: A state component left the episode box of `PlantSettings`.
    """
    RUNNING: ClassVar[EpisodeStatus]
    NON_FINITE: ClassVar[EpisodeStatus]
    OUT_OF_BOUNDS: ClassVar[EpisodeStatus]

@final
class StepOutcome:
    """What one plant step did."""
    @property
    def saturated(self) -> bool:
        """Whether the input was saturated to the actuator limits."""
    @property
    def status(self) -> EpisodeStatus:
        """The episode's status after the step."""
    @property
    def component(self) -> int | None:
        """The offending state component, if the episode ended."""
    @property
    def value(self) -> float | None:
        """Its value, if it left the box."""
    @property
    def running(self) -> bool:
        """Whether the episode goes on."""

@final
class Plant:
    """A simulated system stepped at the control rate (zero-order hold over `substeps` physics
    steps): the rapier cart-pole and quadrotor of the paper, their analytic twins, the Van der
    Pol oscillator, or any `Dynamics` integrated by RK4. Build one with the static constructors,
    `reset` it, then `step` it; once the episode has ended (`status` not `RUNNING`), `step`
    raises until the next `reset`.

    Threads: one Plant serves one thread at a time. Its long calls release the GIL, so another
    thread calling it, or reading it, while such a call runs gets `ConcurrentUseError`; give each
    thread its own Plant, or put a lock around a shared one.
    """
    @staticmethod
    def rapier_cartpole(
        *,
        params: CartPoleParams | None = None,
        force_limit: float | None = None,
        cart_friction: float | None = None,
        pole_damping: float | None = None,
        settings: PlantSettings | None = None,
    ) -> Plant:
        """The cart-pole simulated by rapier2d, a prismatic-revolute multibody; state
        `[p, p', th, th']`, input the force on the cart (N). The defaults are the paper's true system
        with a 10 N force limit and no friction.

        Arguments:
            params: The physical parameters. Default `CartPoleParams()`, the paper's true system.
            force_limit: Largest force magnitude (N), > 0; larger inputs are saturated. Default 10.
            cart_friction: Viscous friction of the cart (N s/m), >= 0. Default 0.
            pole_damping: Viscous damping of the pole's joint (N m s/rad), >= 0. Default 0.
            settings: Timing, noise and episode box. Default `PlantSettings()`.

        Raises:
            ConfigurationError: If a parameter or setting is out of its range.
            BadInputError: If `settings` has a noise or box of the wrong length.
        """
    @staticmethod
    def rapier_quadrotor(*, params: QuadrotorParams | None = None, settings: PlantSettings | None = None) -> Plant:
        """The planar quadrotor simulated by rapier2d, a rigid body with two rotor forces; state
        `[x, x', z, z', th, th']`, inputs the thrusts `[T1, T2]` (N), saturated to their bounds. The
        defaults are the paper's true system.

        Arguments:
            params: The physical parameters. Default `QuadrotorParams()`, the paper's true system.
            settings: Timing, noise and episode box. Default `PlantSettings()`.

        Raises:
            ConfigurationError: If a parameter or setting is out of its range.
            BadInputError: If `settings` has a noise or box of the wrong length.
        """
    @staticmethod
    def analytic_cartpole(
        *,
        params: CartPoleParams | None = None,
        force_limit: float | None = None,
        settings: PlantSettings | None = None,
    ) -> Plant:
        """The analytic twin of `rapier_cartpole`: the paper's cart-pole equations (no friction)
        integrated by RK4 at the physics rate. The tests check that the two agree.

        Arguments:
            params: The physical parameters. Default `CartPoleParams()`, the paper's true system.
            force_limit: Largest force magnitude (N), > 0. Default 10.
            settings: Timing, noise and episode box. Default `PlantSettings()`.

        Raises:
            ConfigurationError: If a parameter or setting is out of its range.
            BadInputError: If `settings` has a noise or box of the wrong length.
        """
    @staticmethod
    def analytic_quadrotor(*, params: QuadrotorParams | None = None, settings: PlantSettings | None = None) -> Plant:
        """The analytic twin of `rapier_quadrotor`: the quadrotor equations integrated by RK4 at the
        physics rate.

        Arguments:
            params: The physical parameters. Default `QuadrotorParams()`, the paper's true system.
            settings: Timing, noise and episode box. Default `PlantSettings()`.

        Raises:
            ConfigurationError: If a parameter or setting is out of its range.
            BadInputError: If `settings` has a noise or box of the wrong length.
        """
    @staticmethod
    def van_der_pol(mu: float = 0.3, settings: PlantSettings | None = None) -> Plant:
        """The Van der Pol oscillator without input, integrated by RK4 at the physics rate (step it
        with an empty input).

        Arguments:
            mu: Damping parameter. Default 0.3.
            settings: Timing, noise and episode box. Default `PlantSettings()`.

        Raises:
            ConfigurationError: If `mu` is not finite or a setting is out of its range.
            BadInputError: If `settings` has a noise or box of the wrong length.
        """
    @staticmethod
    def from_simulator(
        simulator: Any,
        state_dim: int,
        input_lower: Sequence[float],
        input_upper: Sequence[float],
        settings: PlantSettings | None = None,
    ) -> Plant:
        """A plant driving a Python simulator (a user's MuJoCo or PyBullet scene): any object with
        a float `control_period`, `reset(x0)`, `step(u)` and `measure()` (the true state), the
        protocol `metampc.plants.SimulatorPlant`. This plant saturates the input, adds the seeded
        noise of `settings` to `measure()` and ends the episode on a non-finite state or one
        outside the box; the simulator's own physics steps are its business.

        Arguments:
            simulator: The object (kept, called with the GIL held).
            state_dim: Length of the state `measure()` returns.
            input_lower: Actuator lower limits, `input_dim` values.
            input_upper: Actuator upper limits, `input_dim` values.
            settings: Timing, noise and episode box; its control period must be the
                simulator's. Default `PlantSettings()`.

        Raises:
            ConfigurationError: If the control periods differ or a limit exceeds its upper.
            SolverError: If `simulator` has no float `control_period`. Later, on `reset` or
                `step`: if the simulator raised (the message holds its traceback).
            BadInputError: Later: if `measure()` returns a state of the wrong length.
        """
    @staticmethod
    def from_dynamics(
        dynamics: Dynamics,
        input_lower: Sequence[float] | None = None,
        input_upper: Sequence[float] | None = None,
        settings: PlantSettings | None = None,
    ) -> Plant:
        """Any `Dynamics` (built-in or a Python callable) integrated by RK4 at the physics rate.

        Arguments:
            dynamics: The model (copied in).
            input_lower: Actuator lower limits, `input_dim` values. Default none.
            input_upper: Actuator upper limits, `input_dim` values. Default none.
            settings: Timing, noise and episode box. Default `PlantSettings()`.

        Raises:
            ConfigurationError: If a setting is out of its range or a lower limit exceeds its upper.
            BadInputError: If a limit, noise or box has the wrong length.
        """
    @property
    def state_dim(self) -> int:
        """State dimension."""
    @property
    def input_dim(self) -> int:
        """Input dimension."""
    @property
    def input_bounds(self) -> tuple[_F64Array, _F64Array]:
        """Actuator limits `(lower, upper)`."""
    @property
    def settings(self) -> PlantSettings:
        """The plant's settings (a copy)."""
    def reset(self, x0: _ArrayLike) -> None:
        """Starts an episode: the plant in state `x0` at time zero, status `RUNNING` (unless `x0` is
        already outside the episode box).

        Arguments:
            x0: Initial state, shape `(state_dim,)`.

        Raises:
            BadInputError: If `x0` has the wrong shape or dtype or is not finite.
        """
    def step(self, u: _ArrayLike) -> StepOutcome:
        """Holds `u`, saturated to the actuator limits, for one control period.

        Arguments:
            u: Input, shape `(input_dim,)`.

        Returns:
            A `StepOutcome`: whether `u` was saturated and the episode's status after the step.

        Raises:
            BadInputError: If `u` has the wrong shape or dtype or is not finite.
            SolverError: If the episode has already ended (reset first).
        """
    def rollout(self, inputs: _ArrayLike) -> _F64Array:
        """Holds each row of `inputs` for one control period in turn, with the GIL released.

        Arguments:
            inputs: Inputs, shape `(steps, input_dim)`.

        Returns:
            The true states after each step, shape `(steps, state_dim)`; fewer rows if the episode
            ended on the way (its last row is the state that ended it).

        Raises:
            BadInputError: If `inputs` has the wrong shape or dtype or a row is not finite.
            SolverError: If the episode had already ended.
        """
    @property
    def state(self) -> _F64Array:
        """The true state."""
    def measure(self) -> _F64Array:
        """What a sensor reads: the true state plus the seeded Gaussian measurement noise of the
        settings (none by default). Each call draws new noise.

        Returns:
            The measurement, shape `(state_dim,)`.
        """
    @property
    def time(self) -> float:
        """Time since the last reset (s)."""
    @property
    def status(self) -> StepOutcome:
        """The episode's status."""
    def reseed_noise(self, seed: int) -> None:
        """Restarts the measurement noise from `seed` (the experiments reseed it per trial).

        Arguments:
            seed: The new seed.

        Raises:
            TypeError: If `seed` is not an integer (OverflowError if negative).
        """

@final
class InitialStateDistribution:
    """A uniform distribution over a box of initial states, with the presets of the paper's
    experiments. Where `lower == upper` in a component, that component is fixed.

    Arguments:
        lower: Lower corner, one value per state component.
        upper: Upper corner, as many values.

    Raises:
        BadInputError: If the two corners differ in length.
        ConfigurationError: If a value is not finite or a lower value exceeds its upper.
    """
    def __new__(cls, lower: Sequence[float], upper: Sequence[float]) -> InitialStateDistribution: ...
    @staticmethod
    def cartpole_stabilization() -> InitialStateDistribution:
        """Cart-pole stabilization: `p ~ U(-2, 2)`, `th ~ U(-0.2, 0.2)`, both rates `~ U(-0.1, 0.1)`
        (docs/protocol.md, "Experiments").
        """
    @staticmethod
    def quadrotor_stabilization() -> InitialStateDistribution:
        """Quadrotor stabilization: `x ~ U(-1, 1)`, `z ~ U(0.5, 1.5)`, `th ~ U(-0.2, 0.2)`,
        velocities `~ U(-0.1, 0.1)` (docs/protocol.md, "Experiments").
        """
    @staticmethod
    def quadrotor_tracking() -> InitialStateDistribution:
        """Quadrotor circle tracking: near the circle's first point `(0.5, 1)`, positions and angle
        within 0.1 of it, velocities `~ U(-0.1, 0.1)` (the paper gives none).
        """
    @staticmethod
    def van_der_pol_training() -> InitialStateDistribution:
        """Van der Pol meta-training episodes: `x0 ~ U(-2, 2)^2`."""
    @staticmethod
    def van_der_pol_test() -> InitialStateDistribution:
        """Van der Pol prediction test: fixed `x0 = [0.5, 0.5]`."""
    @property
    def lower(self) -> _F64Array:
        """Lower corner."""
    @property
    def upper(self) -> _F64Array:
        """Upper corner."""
    def sample(self, seed: int) -> _F64Array:
        """The initial state of trial `seed`, as the experiments draw it.

        Arguments:
            seed: The trial's seed.

        Returns:
            A state, shape `(len(lower),)`.

        Raises:
            TypeError: If `seed` is not an integer (OverflowError if negative).
        """

@final
class Trial:
    """Everything random about one trial, derived from its seed: its initial state, measurement
    noise, fresh network and sampled task, each from an independent stream (so changing one
    setting does not shift another's draws).

    Arguments:
        seed: The trial's seed (the experiments use 1, 2, ...).

    Raises:
        TypeError: If `seed` is not an integer (OverflowError if negative).
    """
    def __new__(cls, seed: int) -> Trial: ...
    @property
    def seed(self) -> int:
        """The trial's seed."""
    def initial_state(self, distribution: InitialStateDistribution) -> _F64Array:
        """The trial's initial state.

        Arguments:
            distribution: The distribution to draw from.

        Returns:
            A state, shape `(len(distribution.lower),)`.

        Raises:
            TypeError: If `distribution` is not an `InitialStateDistribution`.
        """
    @property
    def noise_seed(self) -> int:
        """Seed of the trial's measurement noise."""
    @property
    def network_seed(self) -> int:
        """Seed of the trial's freshly initialized network."""
    @property
    def task_seed(self) -> int:
        """Seed of the trial's sampled task."""

def cartpole_tasks(count: int | None = None, seed: int = 0) -> list[dict[str, float]]:
    """The cart-pole task family: the nominal parameters (the true ones times 0.66) scaled by a
    ratio in [0.75, 2.0].

    Arguments:
        count: Number of tasks drawn uniformly; None (the default) gives the paper's grid of 10
            evenly spaced ratios.
        seed: Seed of the uniform draws. Default 0.

    Returns:
        A list of dicts `{"cart_mass", "pole_mass", "half_length", "gravity"}`, keyword
        arguments for `Dynamics.cartpole` and `Plant.rapier_cartpole`.

    Raises:
        TypeError: If an argument is not an integer (OverflowError if negative).
    """

def quadrotor_tasks(count: int | None = None, seed: int = 0) -> list[dict[str, float]]:
    """The quadrotor task family: the nominal mass and inertia scaled by ratios in [0.75, 2.0].

    Arguments:
        count: Number of tasks drawn uniformly; None (the default) gives the paper's 10 x 10 grid
            of `linspace(0.75, 2.0, 10)` (mass ratio outer, inertia ratio inner).
        seed: Seed of the uniform draws. Default 0.

    Returns:
        A list of dicts `{"mass", "inertia", "arm_length", "gravity", "thrust_min",
        "thrust_max"}`, keyword arguments for `Dynamics.quadrotor` and `Plant.rapier_quadrotor`.

    Raises:
        TypeError: If an argument is not an integer (OverflowError if negative).
    """

def van_der_pol_tasks(count: int | None = None, seed: int = 0) -> list[float]:
    """The Van der Pol task family.

    Arguments:
        count: Number of values drawn uniformly in [0, 1]; None (the default) gives the grid
            `mu in {0.0, 0.1, ..., 1.0}`.
        seed: Seed of the uniform draws. Default 0.

    Returns:
        The values of `mu`, for `Dynamics.van_der_pol` and `Plant.van_der_pol`.

    Raises:
        TypeError: If an argument is not an integer (OverflowError if negative).
    """

@final
class UpdateMode:
    """Where the adapter's updates run (`AdapterConfig.mode`).

    Members:
        INLINE: Inside the control step that triggers it: deterministic, and the step takes the
            update's time. The default.
        BACKGROUND: On a worker thread while control continues; the new weights reach the controller
            at the start of a later step.
    """
    INLINE: ClassVar[UpdateMode]
    BACKGROUND: ClassVar[UpdateMode]

@final
class LabelPairing:
    """Which state an online sample pairs its residual label with (`AdapterConfig.label_pairing`).

    Members:
        PRE_STEP: The state the input was applied at, `([x_k; u_k], label_k)`, as the model is used.
            The default.
        POST_STEP: The measured successor, `([x_{k+1}; u_k], label)`, with the label's nominal
            acceleration also taken at `x_{k+1}`, as the authors' online code does.
    """
    PRE_STEP: ClassVar[LabelPairing]
    POST_STEP: ClassVar[LabelPairing]

@final
class UpdateOutcome:
    """How an update ended (`UpdateReport.outcome`).

    Members:
        ACCEPTED: The new weights were kept.
        REJECTED_NON_FINITE: A loss or gradient was not finite; the last good weights were kept.
        REJECTED_WORSE: The batch loss grew by more than `max_loss_ratio`; the last good weights
            were kept.
    """
    ACCEPTED: ClassVar[UpdateOutcome]
    REJECTED_NON_FINITE: ClassVar[UpdateOutcome]
    REJECTED_WORSE: ClassVar[UpdateOutcome]

@final
class Variant:
    """The three controllers the paper compares.

    Members:
        NOMINAL: Nominal MPC: no residual, no adaptation.
        MLP: Nominal plus a freshly initialized MLP, fine-tuned online.
        META_MLP: Nominal plus the meta-learned MLP, fine-tuned online (the method).
    """
    NOMINAL: ClassVar[Variant]
    MLP: ClassVar[Variant]
    META_MLP: ClassVar[Variant]

@final
class UpdateSchedule:
    """When the adapter's updates run: `UpdateSchedule.period(seconds)` (the paper's `T_update`),
    `UpdateSchedule.every_step()` or `UpdateSchedule.manual()` (only `Adapter.update_now`).
    """
    @staticmethod
    def period(seconds: float) -> UpdateSchedule:
        """An update every `seconds` of controller time (observed steps times the control period),
        the first once that much time has passed.

        Arguments:
            seconds: The update period `T_update` (s), > 0.

        Raises:
            ConfigurationError: If `seconds` is not positive and finite.
        """
    @staticmethod
    def every_step() -> UpdateSchedule:
        """At every control step."""
    @staticmethod
    def manual() -> UpdateSchedule:
        """Only when asked."""

@final
class AdamConfig:
    """Settings of Adam with torch's semantics, for the adapter's fine-tuning. Unset arguments take
    torch's defaults.

    Arguments:
        lr: Learning rate, >= 0. Default 1e-3.
        betas: Decays of the first and second moment, each in [0, 1). Default (0.9, 0.999).
        eps: Added to the denominator, > 0. Default 1e-8.
        weight_decay: L2 penalty, >= 0. Default 0.
        decoupled_weight_decay: Decay the weights directly (AdamW). Default False.

    Raises:
        ConfigurationError: If a setting is out of its range.
    """
    def __new__(
        cls,
        *,
        lr: float | None = None,
        betas: tuple[float, float] | None = None,
        eps: float | None = None,
        weight_decay: float | None = None,
        decoupled_weight_decay: bool | None = None,
    ) -> AdamConfig: ...
    @property
    def lr(self) -> float:
        """Learning rate."""
    @property
    def betas(self) -> tuple[float, float]:
        """Decays of the two moments."""
    @property
    def eps(self) -> float:
        """Added to the denominator for stability."""
    @property
    def weight_decay(self) -> float:
        """Weight decay (L2 in the gradient, or decoupled as in AdamW)."""
    @property
    def decoupled_weight_decay(self) -> bool:
        """Decoupled weight decay (`torch.optim.AdamW`)."""
    def replace(self, **changes: Any) -> AdamConfig:
        """A copy with the fields named in `changes` replaced, checked as the constructor checks.

        Arguments:
            changes: New values by field name, as the constructor's keyword arguments take them.

        Raises:
            TypeError: If a name is not a field.
            ConfigurationError: If a new value is out of its range.
        """

@final
class AdapterConfig:
    """Settings of the online adapter. Unset arguments take the Rust defaults, the paper's
    cart-pole values.

    Arguments:
        schedule: When updates run. Default `UpdateSchedule.period(0.2)`.
        epochs: Full-batch Adam steps per update. Default 20.
        batch_size: Samples per update, the newest in the buffer, >= 1. Default 20.
        buffer_capacity: Samples kept (a ring buffer), >= `batch_size`. Default 200.
        optimizer: The fine-tuning Adam; its moments persist across updates. Default
            `AdamConfig(lr=1e-3)`.
        loss: The fine-tuning loss, a `Loss` or its name. Default MSE.
        mode: Inline or background. Default `UpdateMode.INLINE`.
        max_loss_ratio: Updates whose final batch loss exceeds this times the initial one are
            discarded, >= 1. Default 2.
        aligned_to_period: Periodic updates only at whole multiples of the period from the
            episode's start (the authors' rule: with K = 32 and 0.5 s the first is at 1.0 s).
            Default False: the first once K samples exist and a period has passed.
        keep_best_iterate: An update ends at the iterate of its lowest batch loss (start, steps,
            end), so it never makes its batch worse. Default False.
        label_pairing: Which state a sample pairs its label with. Default
            `LabelPairing.PRE_STEP`.

    Raises:
        ConfigurationError: If a setting is out of its range or the loss is unknown.
    """
    def __new__(
        cls,
        *,
        schedule: UpdateSchedule | None = None,
        epochs: int | None = None,
        batch_size: int | None = None,
        buffer_capacity: int | None = None,
        optimizer: AdamConfig | None = None,
        loss: _LossLike | None = None,
        mode: UpdateMode | None = None,
        max_loss_ratio: float | None = None,
        aligned_to_period: bool | None = None,
        keep_best_iterate: bool | None = None,
        label_pairing: LabelPairing | None = None,
    ) -> AdapterConfig: ...
    @property
    def schedule(self) -> UpdateSchedule:
        """When updates run."""
    @property
    def epochs(self) -> int:
        """Adam steps per update."""
    @property
    def batch_size(self) -> int:
        """Samples per update (the newest)."""
    @property
    def buffer_capacity(self) -> int:
        """Samples kept."""
    @property
    def optimizer(self) -> AdamConfig:
        """The fine-tuning optimizer."""
    @property
    def loss(self) -> Loss:
        """The fine-tuning loss."""
    @property
    def mode(self) -> UpdateMode:
        """Inline or background."""
    @property
    def max_loss_ratio(self) -> float:
        """Largest accepted ratio of final to initial batch loss."""
    @property
    def aligned_to_period(self) -> bool:
        """Whether periodic updates keep to the period's grid from the episode's start."""
    @property
    def keep_best_iterate(self) -> bool:
        """Whether an update keeps the iterate of its lowest batch loss."""
    @property
    def label_pairing(self) -> LabelPairing:
        """Which state a sample pairs its label with."""
    def replace(self, **changes: Any) -> AdapterConfig:
        """A copy with the fields named in `changes` replaced, checked as the constructor checks.

        Arguments:
            changes: New values by field name, as the constructor's keyword arguments take them.

        Raises:
            TypeError: If a name is not a field.
            ConfigurationError: If a new value is out of its range.
        """

@final
class UpdateReport:
    """One fine-tuning update."""
    @property
    def loss_before(self) -> float:
        """Batch loss before the update."""
    @property
    def loss_after(self) -> float:
        """Batch loss after it."""
    @property
    def samples(self) -> int:
        """Samples in the batch."""
    @property
    def epochs(self) -> int:
        """Adam steps taken."""
    @property
    def outcome(self) -> UpdateOutcome:
        """How it ended."""
    @property
    def time(self) -> float:
        """Controller time (s) of the step whose samples it used."""

@final
class AdaptationEvent:
    """What the adapter did in one control step."""
    @property
    def weights_arrived(self) -> bool:
        """New weights reached the controller at the start of this step."""
    @property
    def update(self) -> UpdateReport | None:
        """An update that finished this step."""
    @property
    def update_started(self) -> bool:
        """A background update started this step."""

@final
class AdapterStats:
    """Counts of an adapter's updates."""
    @property
    def updates(self) -> int:
        """Updates that finished."""
    @property
    def accepted(self) -> int:
        """Updates kept."""
    @property
    def rejected_non_finite(self) -> int:
        """Updates discarded for a non-finite loss or gradient."""
    @property
    def rejected_worse(self) -> int:
        """Updates discarded for making the loss worse."""
    @property
    def skipped_busy(self) -> int:
        """Due updates not started because the worker was busy."""
    @property
    def weights_delivered(self) -> int:
        """New weights handed over."""

@final
class Adapter:
    """The online adapter on its own. It labels each `(x_k, u_k)` with the backward-difference
    acceleration `(v_{k+1} - v_k) / dt` minus the nominal model's, keeps the samples in a ring
    buffer, and fine-tunes a copy of `mlp` on the newest `batch_size` of them when an update is
    due. Use it with your own controller: call `observe(x, u)` after each applied input, and
    `poll()` to collect new weights (inline updates deliver them from `observe` too).

    Threads: one Adapter serves one thread at a time. Its long calls release the GIL, so another
    thread calling it, or reading it, while such a call runs gets `ConcurrentUseError`; give each
    thread its own Adapter, or put a lock around a shared one.

    Arguments:
        nominal: The nominal model (copied in).
        mlp: The starting residual network, a float64 `Mlp` mapping `[x; u]` to `len(rows)`
            residuals (copied in).
        dt: The control period (s), the spacing of the observations, > 0.
        config: Settings. Default `AdapterConfig()`.
        rows: State rows the residual corrects. Default the nominal model's velocity rows.

    Raises:
        ConfigurationError: If `dt` or a setting is out of its range, or `mlp` does not map
            `state_dim + input_dim` inputs to `len(rows)` outputs.
        BadInputError: If `mlp` is a float32 network (the MPC computes in float64; pass
            `mlp.astype("float64")`).
    """
    def __new__(
        cls,
        nominal: Dynamics,
        mlp: Mlp,
        dt: float,
        config: AdapterConfig | None = None,
        rows: Sequence[int] | None = None,
    ) -> Adapter: ...
    def observe(self, x: _ArrayLike, u: _ArrayLike) -> AdaptationEvent:
        """Records that `u` was applied at the measured state `x`; runs (inline) or starts
        (background) an update if one is due. A sample whose label is not finite is dropped.

        Arguments:
            x: Measured state, shape `(state_dim,)`.
            u: Applied input, shape `(input_dim,)`.

        Returns:
            An `AdaptationEvent`: what the adapter did in this step.

        Raises:
            BadInputError: If `x` or `u` has the wrong shape or dtype or is not finite.
            SolverError: If the background worker has died.
        """
    def update_now(self) -> AdaptationEvent:
        """Runs (inline) or starts (background) an update on the newest samples now, whatever the
        schedule; does nothing until `batch_size` samples exist or while the worker is busy.

        Returns:
            An `AdaptationEvent`.
        """
    def poll(self) -> tuple[UpdateReport | None, _F64Array | None]:
        """Collects finished background work without waiting (inline updates have nothing pending).

        Returns:
            `(report or None, new weights (num_params,) or None)`: the last finished update and, if
            it was accepted, its weights.

        Raises:
            SolverError: If the background worker has died.
        """
    def start_episode(self) -> None:
        """Forgets the previous sample, so no label spans two episodes; keeps the weights, optimizer
        and buffer.
        """
    def wait_idle(self) -> None:
        """Blocks until a background update has finished (returns at once inline).

        Raises:
            SolverError: If the background worker has died.
        """
    @property
    def stats(self) -> AdapterStats:
        """Update counts."""
    @property
    def buffered_samples(self) -> int:
        """Samples in the buffer."""
    def newest_samples(self, k: int) -> tuple[_F64Array, _F64Array]:
        """The newest samples in the buffer, newest last.

        Arguments:
            k: How many; fewer are returned if the buffer holds fewer.

        Returns:
            `(inputs (k, state_dim + input_dim), targets (k, len(rows)))`.

        Raises:
            TypeError: If `k` is not an integer (OverflowError if negative).
        """
    @property
    def time(self) -> float:
        """Controller time (s): observed steps times the period."""
    @property
    def config(self) -> AdapterConfig:
        """The settings."""

@final
class ControlReport:
    """What one step of an `AdaptiveController` did."""
    @property
    def mpc(self) -> StepReport:
        """The MPC step that produced the input."""
    @property
    def adaptation(self) -> AdaptationEvent:
        """The adaptation."""
    @property
    def model(self) -> ModelInUse:
        """The model of that MPC step."""
    @property
    def learned_failure(self) -> QpFailure | None:
        """Why the learned model's step failed, when this step degraded to the nominal model."""

@final
class ModelInUse:
    """Which model produced a control step's input (`ControlReport.model`).

    Members:
        LEARNED: The nominal model plus the residual network.
        NOMINAL: The nominal model alone: the nominal variant, or a learned one that degraded after
            its own model failed (until new weights arrive).
    """
    LEARNED: ClassVar[ModelInUse]
    NOMINAL: ClassVar[ModelInUse]

@final
class AdaptiveController:
    """The adaptive MPC of the paper: an RTI solver over `nominal + MLP residual` and an adapter
    that keeps the residual up to date. Each `step(x)` picks up new weights, solves, and feeds
    the adapter; the GIL is released throughout.

    Threads: one AdaptiveController serves one thread at a time. Its long calls release the GIL, so another
    thread calling it, or reading it, while such a call runs gets `ConcurrentUseError`; give each
    thread its own AdaptiveController, or put a lock around a shared one.

    Arguments:
        variant: `Variant.NOMINAL` (the network is ignored and nothing adapts), `MLP` (give a
            fresh `Mlp`) or `META_MLP` (give the meta-learned one).
        ocp: The problem (copied in).
        nominal: The nominal model (copied in).
        mlp: The starting residual network, a float64 `Mlp` mapping `[x; u]` to the nominal
            model's velocity rows (copied in).
        adapter: Adapter settings. Default `AdapterConfig()`.
        settings: Solver settings. Default `RtiSettings()`.
        control_period: Time between steps (s), > 0; the adapter's labels and schedule use it.
            Default 0.02.
        nominal_fallback: When a learned variant's step gives no QP solution, solve the same
            step on the nominal model from a plan held at `x`, and stay on it until new weights
            arrive (`last_report.model` and `.learned_failure` say so). Default True.

    Raises:
        ConfigurationError: If `control_period` or a setting is out of its range, or `mlp` or
            `nominal` does not fit the problem.
        SolverError: If the QP solver refuses the problem data.
        BadInputError: If `mlp` is a float32 network (the MPC computes in float64; pass
            `mlp.astype("float64")`).
    """
    def __new__(
        cls,
        variant: Variant,
        ocp: Ocp,
        nominal: Dynamics,
        mlp: Mlp,
        adapter: AdapterConfig | None = None,
        settings: RtiSettings | None = None,
        control_period: float = 0.02,
        nominal_fallback: bool = True,
    ) -> AdaptiveController: ...
    def start_episode(self, x0: _ArrayLike, u_guess: _ArrayLike) -> None:
        """Starts an episode from `x0`: the plan is initialized as the settings' `initial_plan`
        says (by default `x0` at every stage), and the adapter forgets its previous sample
        (weights, optimizer and buffer persist).

        Arguments:
            x0: Initial state, shape `(state_dim,)`.
            u_guess: The input guess of the initial plan, shape `(input_dim,)` (e.g. the hover
                thrust).

        Raises:
            BadInputError: If a shape or dtype is wrong or a value is not finite.
        """
    def step(self, x: _ArrayLike, out: _F64Array | None = None) -> _F64Array:
        """One control step: picks up new weights, solves the MPC from `x`, feeds the adapter. A QP
        failure is not an error: the step falls back and `last_report` says so.

        Arguments:
            x: Measured state, shape `(state_dim,)`.
            out: Optional float64 array `(input_dim,)` to write the input into (no allocation).

        Returns:
            The input to apply, shape `(input_dim,)` (`out` itself if given).

        Raises:
            BadInputError: If `x` or `out` has the wrong shape or dtype, or `x` is not finite.
            SolverError: If the background worker has died (see `stop_adaptation`).
        """
    @property
    def last_report(self) -> ControlReport | None:
        """Report of the last step."""
    @property
    def variant(self) -> Variant:
        """The variant."""
    def set_reference(self, x_ref: _ArrayLike, u_ref: _ArrayLike | None = None) -> None:
        """Sets the references the cost tracks, used from the next step.

        Arguments:
            x_ref: State reference: shape `(n,)` for every stage or `(N+1, n)` per stage.
            u_ref: Input reference: shape `(m,)` or `(N, m)`. Default unchanged (zeros at first).

        Raises:
            BadInputError: If a shape or dtype is wrong or a value is not finite.
        """
    @property
    def predicted_states(self) -> _F64Array:
        """Predicted states of the last plan (N+1, n)."""
    @property
    def predicted_inputs(self) -> _F64Array:
        """Inputs of the last plan (N, m)."""
    @property
    def weights(self) -> _F64Array:
        """The residual network's current weights (what the MPC uses)."""
    @property
    def mlp(self) -> Mlp:
        """The residual network as the MPC uses it (a copy)."""
    @property
    def adapter_stats(self) -> AdapterStats | None:
        """Update counts (`None` for the nominal variant)."""
    def wait_idle(self) -> None:
        """Blocks until a background update has finished (returns at once inline).

        Raises:
            SolverError: If the background worker has died.
        """
    def stop_adaptation(self) -> None:
        """Ends online adaptation: the controller goes on with the weights it has (what to do after
        a `SolverError` from a dead background worker).
        """

@final
class QuadrotorTask:
    """The quadrotor's two experiments, for `run_quadrotor`.

    Members:
        STABILIZE: Hold `[0, 0, 1, 0, 0, 0]` (experiment 3).
        TRACK: Follow the circle of centre (0, 1) and radius 0.5 m with a period of 15 s (experiment
            4, `circle_reference`).
    """
    STABILIZE: ClassVar[QuadrotorTask]
    TRACK: ClassVar[QuadrotorTask]

@final
class Dataset:
    """A meta-training dataset: per task, network inputs `[x; u]` and residual targets. Stored as
    one safetensors file (format `metampc-dataset/1`, readable with
    `safetensors.numpy.load_file`). `len(dataset)` is the number of tasks.

    Threads: one Dataset serves one thread at a time. Its long calls release the GIL, so another
    thread calling it, or reading it, while such a call runs gets `ConcurrentUseError`; give each
    thread its own Dataset, or put a lock around a shared one.

    Arguments:
        system: Which system the data are of (`"cartpole"`, `"quadrotor"`, `"vanderpol"` pick
            the study's MAML settings in `meta_train`; any other name is allowed).
        tasks: `[(inputs (k, input_dim), targets (k, target_dim)), ...]`, at least one task,
            each with at least one sample and the same widths.
        descriptions: One text per task (e.g. its parameters as JSON). Default empty.

    Raises:
        BadInputError: If there is no task, a task has no sample, or a shape or dtype is wrong.
    """
    def __new__(
        cls,
        system: str,
        tasks: Iterable[tuple[_ArrayLike, _ArrayLike]],
        descriptions: Sequence[str] | None = None,
    ) -> Dataset: ...
    @staticmethod
    def load(path: str | os.PathLike[str]) -> Dataset:
        """Reads a dataset file written by `save`.

        Arguments:
            path: The file.

        Raises:
            MetampcIOError: If the file cannot be read.
            WeightsFileError: If it is not a metampc dataset or is corrupted.
        """
    def save(self, path: str | os.PathLike[str]) -> None:
        """Writes the dataset as one safetensors file.

        Arguments:
            path: The file to write.

        Raises:
            MetampcIOError: If the file cannot be written.
        """
    @property
    def system(self) -> str:
        """Which system the data are of."""
    @property
    def input_dim(self) -> int:
        """Width of an input row."""
    @property
    def target_dim(self) -> int:
        """Width of a target row."""
    def __len__(self) -> int: ...
    @property
    def total_samples(self) -> int:
        """Samples over all tasks."""
    def task(self, i: int) -> tuple[_F64Array, _F64Array]:
        """One task's samples.

        Arguments:
            i: The task's index, below `len(dataset)`.

        Returns:
            `(inputs (k, input_dim), targets (k, target_dim))`, copies.

        Raises:
            BadInputError: If there is no task `i`.
        """
    def description(self, i: int) -> str:
        """The description of one task (e.g. its physical parameters as JSON).

        Arguments:
            i: The task's index, below `len(dataset)`.

        Returns:
            The text (empty if none was given).

        Raises:
            BadInputError: If there is no task `i`.
        """
    @property
    def config(self) -> str:
        """The collection settings (JSON text)."""
    @property
    def fingerprint(self) -> int:
        """A hash of the dataset's contents, what the meta-training cache keys on."""

def paper_config(preset: str = "default") -> dict[str, Any]:
    """Every setting of the study (docs/protocol.md), the defaults of `run_paper`.

    Arguments:
        preset: `"default"` (metampc's protocol), `"authors"` (every choice of the authors'
            code together: docs/protocol.md, "The authors' preset") or `"authors_as_run"`
            (theirs with the weights carried from trial to trial as their code most likely
            did). Default `"default"`.

    Returns:
        A dict of plain values (JSON types) with one key per stage (`"vdp_data"`, `"vdp_meta"`,
        `"vdp"`, `"cartpole_data"`, ...); edit it and pass it, or any part of it, to `run_paper`
        or to the stage's function.

    Raises:
        ConfigurationError: If `preset` is unknown.
    """

def run_paper(
    config: _Config | None = None,
    cache_dir: str | os.PathLike[str] | None = None,
    progress: _Progress = None,
    output: str | os.PathLike[str] | None = None,
    every_step: bool = False,
    record_dir: str | os.PathLike[str] | None = None,
    preset: str = "default",
) -> dict[str, Any]:
    """Runs the whole study: data collection and meta-training (cached in `cache_dir`), the four
    experiments, the claims. The GIL is released while it runs; trials run in parallel and the
    results do not depend on the number of threads.

    Arguments:
        config: Overrides of `paper_config()`, nested like it (e.g.
            `{"cartpole": {"trials": 10}}`); unknown keys are refused. Default none.
        cache_dir: Where datasets and meta-learned weights are cached, keyed by everything that
            determines them. Default `results/cache`.
        progress: `True` (tqdm bars, the default here), `False`, or a callable
            `progress(stage, done, total, metrics)` (see `metampc.progress`).
        output: Also write the results as JSON to this file. Default none.
        every_step: Add the adaptive controllers that update at every control step. Default
            False.
        record_dir: Record the first trial of every robot controller as MCAP files here. Default
            none.
        preset: The settings `config` overrides: `"default"`, `"authors"` or
            `"authors_as_run"` (see `paper_config`). Default `"default"`.

    Returns:
        The results as a dict (the JSON the `paper` example writes: config, per-experiment
        trials and summaries, claims), with the printed table under `"table"`.

    Raises:
        ConfigurationError: If `config` has an unknown key or a value out of its range, or
            `preset` is unknown.
        MetampcIOError: If the cache, `output` or `record_dir` cannot be written.
        WeightsFileError: If a cached file is corrupted (delete it to retrain).
    """

def meta_init(
    system: str,
    config: _Config | None = None,
    cache_dir: str | os.PathLike[str] | None = None,
    progress: _Progress = None,
) -> tuple[Mlp, dict[str, Any]]:
    """The meta-learned initialization of one system: its data are collected and MAML trained only
    when the cache has no entry for these settings, else both are loaded.

    Arguments:
        system: `"vanderpol"`, `"cartpole"`, `"quadrotor"` (the stabilization data) or
            `"quadrotor_tracking"` (the tracking experiment's own, on data flown to four
            targets).
        config: Overrides of `paper_config()` (its `*_data` and `*_meta` parts matter here).
            Default none.
        cache_dir: The cache. Default `results/cache`.
        progress: `False` (the default here), `True` (tqdm bars) or a callable.

    Returns:
        `(mlp, summary)`: the initialization and a dict of how it was obtained (cached or not,
        path, final meta-loss, seconds).

    Raises:
        ConfigurationError: If `system` is unknown, or `config` has an unknown key or a value
            out of its range.
        MetampcIOError: If the cache cannot be read or written.
        WeightsFileError: If a cached file is corrupted.
    """

def meta_inits(
    config: _Config | None = None,
    cache_dir: str | os.PathLike[str] | None = None,
    progress: _Progress = None,
) -> dict[str, Any]:
    """The three meta-learned initializations of the study, each as `meta_init` gives it.

    Arguments:
        config: Overrides of `paper_config()`. Default none.
        cache_dir: The cache. Default `results/cache`.
        progress: `False` (the default here), `True` (tqdm bars) or a callable.

    Returns:
        `{"vanderpol": Mlp, "cartpole": Mlp, "quadrotor": Mlp, "summaries": {name: dict}}`,
        and `"quadrotor_tracking": Mlp` when `config["tracking_init"]` is `"own"`.

    Raises:
        ConfigurationError: If `config` has an unknown key or a value out of its range.
        MetampcIOError: If the cache cannot be read or written.
        WeightsFileError: If a cached file is corrupted.
    """

def run_vanderpol(meta_init: Mlp, config: _Config | None = None) -> dict[str, Any]:
    """Experiment 1, Van der Pol prediction: every second, the nominal model and the nominal model
    plus a residual MLP (fresh, or the MetaMLP) fine-tuned on the previous second's samples
    predict the next second of the true oscillator; the error is each segment's RMSE.

    Arguments:
        meta_init: The meta-learned float64 network for the MetaMLP (e.g.
            `meta_init("vanderpol")[0]`).
        config: Overrides of `paper_config()["vdp"]`. Default none.

    Returns:
        The experiment's results as a dict (per-model segment errors and trajectories).

    Raises:
        BadInputError: If `meta_init` is a float32 network (pass `astype("float64")`).
        ConfigurationError: If `config` has an unknown key or a value out of its range, or
            `meta_init` has the wrong architecture.
    """

def run_cartpole(
    meta_init: Mlp,
    config: _Config | None = None,
    progress: _Progress = None,
    *,
    plant: Callable[..., Any] | None = None,
    nominal: Mapping[str, float] | None = None,
    ocp: Ocp | None = None,
) -> dict[str, Any]:
    """Experiment 2, cart-pole stabilization: the nominal MPC, the MLP and the MetaMLP adaptive
    MPCs on the rapier cart-pole (or the plant `config["plant"]` names, or the plants of
    `plant`), one trial per seed.

    Arguments:
        meta_init: The meta-learned float64 network for the MetaMLP.
        config: Overrides of `paper_config()["cartpole"]` (e.g. `{"trials": 10}`,
            `{"plant": "pybullet"}`). Default none.
        progress: `False` (the default here), `True` (tqdm bars) or a callable.
        plant: A factory of the trials' plants, called as `plant(seed=, system=, experiment=,
            control_period=, substeps=, gravity=)` once per trial and returning a simulator of
            the `metampc.plants.SimulatorPlant` protocol (`metampc.plants`). Default none: the
            plant `config["plant"]` names.
        nominal: Overrides of the nominal parameters (`{"cart_mass", "pole_mass",
            "half_length"}`) for a plant whose parameters are not ours. Default none.
        ocp: The MPC problem instead of the paper's (its input bounds are the plant's actuator
            limits). Default none.

    Returns:
        The experiment's results as a dict (per-controller trials and summaries).

    Raises:
        BadInputError: If `meta_init` is a float32 network (pass `astype("float64")`).
        ConfigurationError: If `config` has an unknown key or a value out of its range, or
            `meta_init` has the wrong architecture, or `plant` is given with a
            `config["plant"]` other than `"rapier"`.
        BadInputError: If `plant` is not callable or a simulator's state has the wrong length.
        SolverError: If a simulator raised (the message holds its traceback).
        MetampcIOError: If a recording cannot be written.
    """

def run_quadrotor(
    task: QuadrotorTask,
    meta_init: Mlp,
    config: _Config | None = None,
    progress: _Progress = None,
    *,
    plant: Callable[..., Any] | None = None,
    nominal: Mapping[str, float] | None = None,
    ocp: Ocp | None = None,
) -> dict[str, Any]:
    """Experiments 3 and 4, quadrotor stabilization or circle tracking: the three controllers on
    the rapier quadrotor (or the plant `config["plant"]` names, or the plants of `plant`), one
    trial per seed.

    Arguments:
        task: `QuadrotorTask.STABILIZE` or `QuadrotorTask.TRACK`.
        meta_init: The meta-learned float64 network for the MetaMLP.
        config: Overrides of `paper_config()["quadrotor_stabilization"]` (or
            `["quadrotor_tracking"]`). Default none.
        progress: `False` (the default here), `True` (tqdm bars) or a callable.
        plant: A factory of the trials' plants, as for `run_cartpole`. Default none.
        nominal: Overrides of the nominal parameters (`{"mass", "inertia", "arm_length",
            "thrust_min", "thrust_max"}`). Default none.
        ocp: The MPC problem instead of the paper's. Default none.

    Returns:
        The experiment's results as a dict (per-controller trials and summaries).

    Raises:
        BadInputError: If `meta_init` is a float32 network (pass `astype("float64")`).
        ConfigurationError: If `config` has an unknown key or a value out of its range, or
            `meta_init` has the wrong architecture, or `plant` is given with a
            `config["plant"]` other than `"rapier"`.
        BadInputError: If `plant` is not callable or a simulator's state has the wrong length.
        SolverError: If a simulator raised (the message holds its traceback).
        MetampcIOError: If a recording cannot be written.
    """

def replay_trials(
    experiment: str,
    meta_init: Mlp,
    records: Sequence[Mapping[str, Any]],
    config: _Config | None = None,
    controller: str = "mlp",
    preset: str = "default",
) -> list[dict[str, Any]]:
    """Replays recorded trials (another implementation's states and inputs) through one of our
    controllers: at each recorded state our MPC computes its input, while the recorded input
    is what our adapter learns from and what leads to the next recorded state. Trials run in
    order and carry weights as `config["carry_weights"]` says.

    Arguments:
        experiment: `"cartpole"`, `"quadrotor_stabilization"` or `"quadrotor_tracking"`.
        meta_init: The meta-learned float64 network for the MetaMLP (its shape matters for the
            others).
        records: One dict per trial, `{"states": (K + 1, n), "inputs": (K, m)}` (lists or
            arrays); trial `i` has seed `config["first_seed"] + i`.
        config: The experiment's settings, overrides of `paper_config(preset)[experiment]`.
            Default none.
        controller: `"nominal"`, `"mlp"` or `"meta_mlp"`. Default `"mlp"`.
        preset: The settings `config` overrides (see `paper_config`). Default `"default"`.

    Returns:
        One dict per trial: `inputs` (ours at each recorded state), `model_acceleration` (our
        model's velocity derivatives at the recorded state and input), `measured_acceleration`
        (the record's backward differences), `plant_next` (our plant one period after each
        recorded state under the recorded input), `updates` (`[step, outcome]`),
        `fallback_steps`, `control_period`.

    Raises:
        BadInputError: If `meta_init` is a float32 network (pass `astype("float64")`).
        ConfigurationError: If a name is unknown, `config` has an unknown key or a value out of
            its range, or a record has the wrong shape or a non-finite value.
    """

def circle_reference(t: float) -> _F64Array:
    """The circle reference of experiment 4: centre (0, 1), radius 0.5 m, period 15 s.

    Arguments:
        t: Time (s).

    Returns:
        The reference state `[x, x', z, z', th, th']` at `t` (m, m/s, rad, rad/s).

    Raises:
        TypeError: If `t` is not a number.
    """

def collect_cartpole_dataset(
    config: _Config | None = None,
    tasks: Sequence[Mapping[str, float]] | None = None,
) -> Dataset:
    """Collects cart-pole meta-training data: for each task, episodes of the rapier plant under
    the nominal MPC from random initial states, labelled as the online adapter labels.

    Arguments:
        config: Overrides of `paper_config()["cartpole_data"]`. Default none.
        tasks: A list of dicts as `cartpole_tasks()` returns. Default the paper's grid.

    Returns:
        The `Dataset`.

    Raises:
        ConfigurationError: If `config` or `tasks` has an unknown key or a value out of range.
    """

def collect_quadrotor_dataset(
    config: _Config | None = None,
    tasks: Sequence[Mapping[str, float]] | None = None,
) -> Dataset:
    """Collects quadrotor meta-training data: for each task, stabilization episodes of the rapier
    plant under the nominal MPC from random initial states, labelled as online.

    Arguments:
        config: Overrides of `paper_config()["quadrotor_data"]`. Default none.
        tasks: A list of dicts as `quadrotor_tasks()` returns. Default the paper's 10 x 10 grid.

    Returns:
        The `Dataset`.

    Raises:
        ConfigurationError: If `config` or `tasks` has an unknown key or a value out of range.
    """

def collect_van_der_pol_dataset(config: _Config | None = None) -> Dataset:
    """Collects the Van der Pol meta-training data: trajectories of each `mu` of the task family.

    Arguments:
        config: Overrides of `paper_config()["vdp_data"]`. Default none.

    Returns:
        The `Dataset`.

    Raises:
        ConfigurationError: If `config` has an unknown key or a value out of its range.
    """

def meta_train(
    name: str,
    dataset: Dataset,
    config: _Config | None = None,
    cache_dir: str | os.PathLike[str] | None = None,
    progress: _Progress = None,
) -> tuple[Mlp, dict[str, Any]]:
    """MAML over `dataset`, cached: the weights are stored in `cache_dir` under `name` and a key
    of the dataset and settings, and re-running with unchanged inputs loads them instead of
    training. An interrupted training resumes from its last checkpoint (every tenth of the run)
    to the same weights; a corrupt or foreign checkpoint is reported and ignored.

    Arguments:
        name: The cache entry's name (a file-name stem).
        dataset: The tasks to meta-train on.
        config: Overrides of the study's MAML settings for the dataset's system
            (`paper_config()["cartpole_meta"]`, `["quadrotor_meta"]` or `["vdp_meta"]`; the
            cart-pole's for other systems). Default none.
        cache_dir: The cache. Default `results/cache`.
        progress: `False` (the default here), `True` (tqdm bars) or a callable.

    Returns:
        `(mlp, info)` with `info = {"cached", "path", "final_meta_loss", "seconds",
        "resumed_from"}`.

    Raises:
        ConfigurationError: If `config` has an unknown key or a value out of its range, or does
            not fit the dataset's widths.
        MetampcIOError: If the cache cannot be read or written.
        WeightsFileError: If a cached weights file is corrupted.
    """

def run_ablations(
    config: _Config | None = None,
    cache_dir: str | os.PathLike[str] | None = None,
    factors: Sequence[str] | None = None,
    progress: _Progress = None,
) -> dict[str, Any]:
    """The ablation study: each protocol choice changed alone from the default (warm start,
    initial plan, nominal fallback, stage-cost scaling, update grid, physics rate, cart-pole
    data, tracking protocol and initialization, trial seeds), on the robot experiments it can
    affect. Initializations come from the cache (a factor that changes data or MAML settings
    trains its own once). About 10 minutes on 2 cores with a warm cache.

    Arguments:
        config: Overrides of `paper_config()`, the base every factor changes. Default none.
        cache_dir: The cache. Default `results/cache`.
        factors: Names of the factors to run (`"default"`, `"warm start: keep"`, ...). Default
            all but `"plant: PyBullet"` (the trials on PyBullet, `pip install metampc[sim]`),
            which runs when named.
        progress: `False` (the default here), `True` (tqdm bars) or a callable.

    Returns:
        `{"rows": [{"factor", "experiment", "cells": [{"controller", "mean", "median",
        "crashes", "early", "late", "success_rate", "time_to_stabilize", "fallback_steps",
        "acceptance"}, ...]}, ...], "factors": [[name, description], ...], "seconds",
        "table"}`, cells in the order nominal, MLP, MetaMLP.

    Raises:
        ConfigurationError: If `config` has an unknown key or a value out of its range, or a
            factor is unknown.
        MetampcIOError: If the cache cannot be read or written.
    """

def study_experiments() -> list[str]:
    """The names of the study's four experiments, in the paper's order.

    Returns:
        `["vanderpol", "cartpole", "quadrotor_stabilization", "quadrotor_tracking"]`.
    """

def experiment_init(experiment: str, config: _Config | None = None) -> str:
    """The meta-learned initialization an experiment's MetaMLP starts from.

    Arguments:
        experiment: One of `study_experiments()`.
        config: Overrides of `paper_config()` (its `"tracking_init"` decides the tracking
            experiment's). Default none.

    Returns:
        The system name `meta_init` takes: `"vanderpol"`, `"cartpole"`, `"quadrotor"` or
        `"quadrotor_tracking"`.

    Raises:
        ConfigurationError: If `experiment` is unknown, or `config` has an unknown key or a
            value out of its range.
    """

def training_key(system: str, config: _Config | None = None) -> str:
    """A name of the training of one meta-learned initialization: equal for two configurations
    exactly when their data collection and MAML settings for it are equal.

    Arguments:
        system: `"vanderpol"`, `"cartpole"`, `"quadrotor"` or `"quadrotor_tracking"`.
        config: Overrides of `paper_config()`. Default none.

    Returns:
        16 hex digits.

    Raises:
        ConfigurationError: If `system` is unknown, or `config` has an unknown key or a value
            out of its range.
    """

def run_experiment(
    experiment: str,
    meta_init: Mlp,
    config: _Config | None = None,
    progress: _Progress = None,
) -> dict[str, Any]:
    """Runs one experiment of the study by name, with its settings taken from `config`: the same
    as `run_vanderpol`, `run_cartpole` or `run_quadrotor` with `config`'s entry for it.

    Arguments:
        experiment: One of `study_experiments()`.
        meta_init: The meta-learned float64 network for the MetaMLP
            (`meta_init(experiment_init(...))`).
        config: Overrides of `paper_config()` (the whole study's). Default none.
        progress: `False` (the default here), `True` (tqdm bars) or a callable.

    Returns:
        The experiment's results as a dict, as its own `run_*` function returns them.

    Raises:
        BadInputError: If `meta_init` is a float32 network (pass `astype("float64")`).
        ConfigurationError: If `experiment` is unknown, `config` has an unknown key or a value
            out of its range, or `meta_init` has the wrong architecture.
        MetampcIOError: If a recording cannot be written.
    """

def read_recording(path: str | os.PathLike[str]) -> dict[str, list[dict[str, Any]]]:
    """Reads an MCAP recording written with `run_paper(record_dir=...)`.

    Arguments:
        path: The `.mcap` file.

    Returns:
        `{topic: [message, ...]}`, each message the decoded JSON dict (its time under `"t"`),
        in log order.

    Raises:
        MetampcIOError: If the file cannot be read or is not a metampc recording.
    """

def _c_compiler(compiler: str | None = None) -> tuple[str, str]: ...
