"""Type stubs of the Rust extension module ``metampc._metampc``."""

import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any, ClassVar, final

import numpy as np
import numpy.typing as npt

__version__: str
__all__ = [
    "Activation",
    "Adam",
    "AdaptationEvent",
    "Adapter",
    "AdamConfig",
    "AdapterConfig",
    "AdapterStats",
    "AdaptiveController",
    "BadInputError",
    "ConfigurationError",
    "ControlReport",
    "Dataset",
    "Dynamics",
    "EpisodeStatus",
    "FitReport",
    "InitialStateDistribution",
    "Loss",
    "Maml",
    "MamlOrder",
    "MetaStepReport",
    "MetampcError",
    "MetampcIOError",
    "Mlp",
    "Ocp",
    "Plant",
    "PlantSettings",
    "QpFailure",
    "QpForm",
    "QpSettings",
    "QuadrotorTask",
    "ResidualDynamics",
    "RtiSettings",
    "RtiSolver",
    "Sgd",
    "SolverError",
    "SolverStatus",
    "SqpReport",
    "SqpStatus",
    "StepOutcome",
    "StepReport",
    "Timings",
    "Trial",
    "UpdateMode",
    "UpdateOutcome",
    "UpdateReport",
    "UpdateSchedule",
    "Variant",
    "WarmStart",
    "WeightsFileError",
    "__version__",
    "cartpole_tasks",
    "circle_reference",
    "collect_cartpole_dataset",
    "collect_quadrotor_dataset",
    "collect_van_der_pol_dataset",
    "meta_init",
    "meta_inits",
    "meta_train",
    "paper_config",
    "quadrotor_tasks",
    "read_recording",
    "run_cartpole",
    "run_paper",
    "run_quadrotor",
    "run_vanderpol",
    "van_der_pol_tasks",
]

_ArrayLike = npt.ArrayLike
_F64Array = npt.NDArray[np.float64]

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

@final
class Activation:
    """Hidden-layer activation (members in Python's upper-case enum style)."""
    RELU: ClassVar[Activation]
    TANH: ClassVar[Activation]
    SILU: ClassVar[Activation]
    SOFTPLUS: ClassVar[Activation]

@final
class MamlOrder:
    """Order of the MAML meta-gradient."""
    SECOND: ClassVar[MamlOrder]
    FIRST: ClassVar[MamlOrder]

@final
class Loss:
    """A mean-reduced regression loss: `Loss.mse()`, `Loss.l1()` or `Loss.huber(delta)`."""
    @staticmethod
    def mse() -> Loss:
        """Mean squared error."""
    @staticmethod
    def l1() -> Loss:
        """Mean absolute error."""
    @staticmethod
    def huber(delta: float = 1.0) -> Loss:
        """Huber loss with threshold `delta`."""
    @property
    def name(self) -> str:
        """The loss's name."""
    def __call__(self, predictions: _ArrayLike, targets: _ArrayLike) -> float: ...

_LossLike = Loss | str
_ActivationLike = Activation | str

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
class Mlp:
    """A multilayer perceptron whose parameters are one flat float64 vector in the layout of torch's
    `nn.Sequential(Linear, act, ..., Linear)` state_dict.
    """
    def __new__(cls, layer_sizes: Sequence[int], activation: _ActivationLike | None = None, seed: int = 0) -> Mlp: ...
    @staticmethod
    def from_params(layer_sizes: Sequence[int], params: _ArrayLike, activation: _ActivationLike | None = None) -> Mlp:
        """An MLP with the given flat parameter vector."""
    @property
    def layer_sizes(self) -> list[int]:
        """Layer sizes, input first."""
    @property
    def activation(self) -> Activation:
        """Hidden activation."""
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
    def params(self) -> _F64Array:
        """A copy of the flat parameter vector."""
    def set_params(self, params: _ArrayLike) -> None:
        """Copies `params` in (length and finiteness checked; on error the weights stay)."""
    def state_dict(self) -> dict[str, _F64Array]:
        """The parameters as a torch-style state_dict: `{"0.weight": (out, in), "0.bias": (out,), ...}`."""
    def forward(self, x: _ArrayLike) -> _F64Array:
        """Outputs `(batch, n_out)` for inputs `x` `(batch, n_in)`."""
    def __call__(self, x: _ArrayLike) -> _F64Array: ...
    def backward(self, grad_output: _ArrayLike) -> tuple[_F64Array, _F64Array]:
        """After `forward`: given `dL/dy` `(batch, n_out)`, returns `(dL/dparams, dL/dx)`."""
    def loss(self, x: _ArrayLike, y: _ArrayLike, loss: _LossLike | None = None) -> float:
        """Mean loss of the predictions on `x` against `y`."""
    def loss_and_gradient(self, x: _ArrayLike, y: _ArrayLike, loss: _LossLike | None = None) -> tuple[float, _F64Array]:
        """`(loss, dloss/dparams)` on `x`, `y`."""
    def hessian_vector_product(
        self, x: _ArrayLike, y: _ArrayLike, direction: _ArrayLike, loss: _LossLike | None = None
    ) -> tuple[float, _F64Array]:
        """`(loss, H v)`: the Hessian of the loss on `x`, `y` times `direction`, exactly."""
    def input_jacobian(self, x: _ArrayLike) -> tuple[_F64Array, _F64Array]:
        """`(y, J)` for one sample `x` `(n_in,)`: the output `(n_out,)` and `dy/dx` `(n_out, n_in)`."""
    def fit(self, optimizer: Adam | Sgd, x: _ArrayLike, y: _ArrayLike, steps: int, loss: _LossLike | None = None) -> FitReport:
        """Takes `steps` full-batch steps of `optimizer` on `x`, `y`; the optimizer keeps its state."""
    def save(self, path: str | os.PathLike[str]) -> None:
        """Saves the weights as safetensors (torch-compatible names, architecture in the metadata)."""
    @staticmethod
    def load(path: str | os.PathLike[str]) -> Mlp:
        """Loads an MLP saved by `save`."""
    def load_weights(self, path: str | os.PathLike[str]) -> None:
        """Loads weights into this MLP (the file's architecture must match; on error the weights stay)."""
    def copy(self) -> Mlp:
        """An independent copy."""
    def __copy__(self) -> Mlp: ...
    def __deepcopy__(self, memo: Any) -> Mlp: ...

@final
class Adam:
    """Adam with torch's exact semantics (AdamW with `decoupled_weight_decay=True`)."""
    def __new__(
        cls,
        lr: float = 1e-3,
        betas: tuple[float, float] = ...,
        eps: float = 1e-8,
        weight_decay: float = 0.0,
        decoupled_weight_decay: bool = False,
    ) -> Adam: ...
    def step(self, params: Mlp | _F64Array, grads: _ArrayLike) -> None:
        """One step on `params` (an `Mlp` or a 1-D float64 array, updated in place) with `grads`. A
        non-finite gradient is refused and nothing changes.
        """
    def reset(self) -> None:
        """Forgets the moments and the step count."""
    @property
    def steps(self) -> int:
        """Steps taken since construction or reset."""
    @property
    def lr(self) -> float:
        """Learning rate."""
    @lr.setter
    def lr(self, value: float) -> None:
        """Learning rate."""
    def moments(self) -> tuple[_F64Array, _F64Array]:
        """`(exp_avg, exp_avg_sq)` (empty before the first step)."""

@final
class Sgd:
    """Stochastic gradient descent with torch's exact semantics."""
    def __new__(
        cls, lr: float = 1e-3, momentum: float = 0.0, dampening: float = 0.0, weight_decay: float = 0.0, nesterov: bool = False
    ) -> Sgd: ...
    def step(self, params: Mlp | _F64Array, grads: _ArrayLike) -> None:
        """One step on `params` (an `Mlp` or a 1-D float64 array, in place) with `grads`."""
    def reset(self) -> None:
        """Forgets the momentum buffer."""
    @property
    def lr(self) -> float:
        """Learning rate."""
    @lr.setter
    def lr(self, value: float) -> None:
        """Learning rate."""

@final
class Maml:
    """Model-agnostic meta-learning with an Adam outer loop (exact second order by default)."""
    def __new__(
        cls,
        mlp: Mlp,
        inner_lr: float = 1e-2,
        inner_steps: int = 1,
        order: MamlOrder | str | None = None,
        loss: _LossLike | None = None,
        support_size: int = 20,
        query_size: int = 20,
        tasks_per_batch: int = 0,
        outer_lr: float = 1e-3,
        seed: int = 0,
        threads: int = 0,
    ) -> Maml: ...
    def meta_step(self, mlp: Mlp, tasks: Iterable[tuple[_ArrayLike, _ArrayLike]]) -> MetaStepReport:
        """One meta-iteration over task pools `[(x, y), ...]`: random meta-batch and K + K splits."""
    def meta_step_with_sets(
        self, mlp: Mlp, sets: Iterable[tuple[_ArrayLike, _ArrayLike, _ArrayLike, _ArrayLike]]
    ) -> MetaStepReport:
        """One meta-iteration with explicit sets `[(support_x, support_y, query_x, query_y), ...]`."""
    def meta_gradient(
        self, params: _ArrayLike, sets: Iterable[tuple[_ArrayLike, _ArrayLike, _ArrayLike, _ArrayLike]]
    ) -> tuple[float, _F64Array]:
        """`(meta_objective, meta_gradient)` at `params` for explicit sets, without a step."""
    @property
    def iteration(self) -> int:
        """Meta-iterations done."""
    def reset(self) -> None:
        """Forgets the outer optimizer state and restarts the sampling."""

# --- dynamics -------------------------------------------------------------------------------

@final
class Dynamics:
    """Continuous-time dynamics `xdot = f(x, u)`: a built-in nominal model of the paper, or your
    own as Python callables. Build one with the static constructors.
    """
    @staticmethod
    def van_der_pol(mu: float = 0.2, with_input: bool = False) -> Dynamics:
        """The Van der Pol oscillator `x1' = x2`, `x2' = mu (1 - x1^2) x2 - x1 (+ u)`."""
    @staticmethod
    def cartpole(cart_mass: float = 1.0, pole_mass: float = 0.1, half_length: float = 0.5, gravity: float = 9.81) -> Dynamics:
        """The cart-pole (`[p, p', th, th']`, force input); defaults are the paper's true system."""
    @staticmethod
    def cartpole_nominal() -> Dynamics:
        """The paper's nominal cart-pole (every parameter times 0.66)."""
    @staticmethod
    def quadrotor(
        mass: float = 0.027,
        inertia: float = 1.4e-5,
        arm_length: float = 0.0397,
        gravity: float = 9.81,
        thrust_min: float = 0.05632,
        thrust_max: float = 0.29668,
    ) -> Dynamics:
        """The 2D quadrotor (`[x, x', z, z', th, th']`, thrusts `[T1, T2]`); defaults are the paper's
        true system.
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
        """Your own model: `f(x, u) -> xdot` (1-D float64 arrays in and out) and optionally
        `jacobian(x, u) -> (df/dx (n, n), df/du (n, m))`. Without a Jacobian, each linearization
        costs `2 (n + m) + 1` calls of `f` (central differences). `velocity_rows` are the rows a
        residual network corrects (default: the second half of the state). Python callables run
        with the GIL held and cost a few microseconds per call on top of what they compute, so
        they are several times slower than a built-in model (measurements: docs/decisions.md,
        "Python").
        """
    @property
    def state_dim(self) -> int:
        """State dimension."""
    @property
    def input_dim(self) -> int:
        """Input dimension."""
    @property
    def velocity_rows(self) -> list[int]:
        """Rows of `f` a residual network corrects (the accelerations)."""
    def __call__(self, x: _ArrayLike, u: _ArrayLike | None = None) -> _F64Array: ...
    def jacobians(self, x: _ArrayLike, u: _ArrayLike | None = None) -> tuple[_F64Array, _F64Array, _F64Array]:
        """`(f, df/dx, df/du)`."""
    def rk4_step(self, x: _ArrayLike, u: _ArrayLike, dt: float, substeps: int = 1) -> tuple[_F64Array, _F64Array, _F64Array]:
        """One RK4 step of `dt` (`substeps` RK4 steps), with its sensitivities `(x+, A, B)`."""

@final
class ResidualDynamics:
    """`nominal + [0; mlp(x, u)]` on the nominal model's velocity rows (or the rows given): the
    residual model of the paper. New weights are copied in place with `set_weights`.
    """
    def __new__(cls, nominal: Dynamics, mlp: Mlp, rows: Sequence[int] | None = None) -> ResidualDynamics: ...
    def set_weights(self, params: _ArrayLike) -> None:
        """Copies new weights into the network (no reallocation)."""
    @property
    def mlp(self) -> Mlp:
        """A copy of the residual network."""
    @property
    def rows(self) -> list[int]:
        """Rows that receive the network's outputs."""
    @property
    def residual_enabled(self) -> bool:
        """Whether the residual is on."""
    @residual_enabled.setter
    def residual_enabled(self, value: bool) -> None:
        """Whether the residual is on."""
    @property
    def state_dim(self) -> int:
        """State dimension."""
    @property
    def input_dim(self) -> int:
        """Input dimension."""
    def __call__(self, x: _ArrayLike, u: _ArrayLike | None = None) -> _F64Array: ...
    def jacobians(self, x: _ArrayLike, u: _ArrayLike | None = None) -> tuple[_F64Array, _F64Array, _F64Array]:
        """`(f, df/dx, df/du)` through the network's input Jacobian."""
    def rk4_step(self, x: _ArrayLike, u: _ArrayLike, dt: float, substeps: int = 1) -> tuple[_F64Array, _F64Array, _F64Array]:
        """One RK4 step with its sensitivities `(x+, A, B)`."""

# --- MPC ------------------------------------------------------------------------------------

@final
class SolverStatus:
    """Outcome class of a control step."""
    SOLVED: ClassVar[SolverStatus]
    SOLVED_INACCURATE: ClassVar[SolverStatus]
    FALLBACK: ClassVar[SolverStatus]

@final
class QpFailure:
    """Why a QP gave no usable step."""
    PRIMAL_INFEASIBLE: ClassVar[QpFailure]
    DUAL_INFEASIBLE: ClassVar[QpFailure]
    MAX_ITERATIONS: ClassVar[QpFailure]
    MAX_TIME: ClassVar[QpFailure]
    NUMERICAL: ClassVar[QpFailure]
    NON_FINITE_STEP: ClassVar[QpFailure]
    LINEARIZATION_FAILED: ClassVar[QpFailure]
    NOT_PREPARED: ClassVar[QpFailure]

@final
class SqpStatus:
    """Why `RtiSolver.solve` stopped."""
    CONVERGED: ClassVar[SqpStatus]
    MAX_ITERATIONS: ClassVar[SqpStatus]
    QP_FAILED: ClassVar[SqpStatus]

@final
class QpForm:
    """How the QP is posed."""
    AUTO: ClassVar[QpForm]
    CONDENSED: ClassVar[QpForm]
    SPARSE: ClassVar[QpForm]

@final
class WarmStart:
    """How the next linearization point comes from the last solution."""
    SHIFT: ClassVar[WarmStart]
    KEEP: ClassVar[WarmStart]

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
        """Why the QP failed, for a fallback."""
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
class QpSettings:
    """Settings of one QP solver (Clarabel). Unset arguments take the real-time defaults
    (`QpSettings.real_time()`); `QpSettings.accurate()` are those of the offline SQP.
    """
    tolerance: float
    max_iterations: int
    iterative_refinement: bool
    time_limit: float
    equilibrate: bool
    def __new__(
        cls,
        *,
        tolerance: float | None = None,
        max_iterations: int | None = None,
        iterative_refinement: bool | None = None,
        time_limit: float | None = None,
        equilibrate: bool | None = None,
    ) -> QpSettings: ...
    @staticmethod
    def real_time() -> QpSettings:
        """For real-time iteration: tolerance 1e-5, no iterative refinement."""
    @staticmethod
    def accurate() -> QpSettings:
        """For offline SQP to convergence: tolerance 1e-10 with iterative refinement."""
    def validate(self) -> None:
        """Raises `ConfigurationError` if a setting is out of range."""

@final
class RtiSettings:
    """Settings of the RTI solver: the real-time QP (`qp`), the offline QP of `solve`
    (`offline_qp`), the warm start, the QP form and the SQP stopping rule. Unset arguments take
    the Rust defaults. Checked here and when a solver is built.
    """
    qp: QpSettings
    offline_qp: QpSettings
    warm_start: WarmStart
    qp_form: QpForm
    sqp_tolerance: float
    sqp_max_iterations: int
    def __new__(
        cls,
        *,
        qp: QpSettings | None = None,
        offline_qp: QpSettings | None = None,
        warm_start: WarmStart | None = None,
        qp_form: QpForm | None = None,
        sqp_tolerance: float | None = None,
        sqp_max_iterations: int | None = None,
    ) -> RtiSettings: ...
    def validate(self) -> None:
        """Raises `ConfigurationError` if a setting is out of range."""

@final
class Ocp:
    """The optimal control problem: horizon `N` of intervals `dt`, quadratic tracking cost with
    stage weights `state_weight` (`Q`), `input_weight` (`R`) and `terminal_weight` (`Q_N`,
    default `Q`), each given as a diagonal (1-D) or a full matrix; an input box; optional hard
    and soft state boxes on stages `1..N` (the soft one with penalty
    `slack_linear * sum(s) + slack_quadratic * sum(s^2)`).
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
        slack_linear: float = 1e3,
        slack_quadratic: float = 1e3,
    ) -> Ocp: ...
    @staticmethod
    def paper_cartpole() -> Ocp:
        """The paper's cart-pole problem (docs/protocol.md (experiments))."""
    @staticmethod
    def paper_quadrotor() -> Ocp:
        """The paper's quadrotor problem (docs/protocol.md (experiments); stabilization and tracking share it)."""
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
    """The real-time-iteration MPC solver (Gauss-Newton SQP, one QP per control step, Clarabel).

    Per control step either `step(x)`, or `prepare()` before the measurement arrives and
    `feedback(x)` after it. Construction allocates everything; the steps allocate nothing but
    the returned arrays (pass `out=` to `feedback`/`step` to avoid even that). A QP failure is
    never an exception: the shifted previous plan is returned, clamped to the bounds, and
    `last_report.status` is `FALLBACK`. The GIL is released while the solver works.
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
        """Preparation phase: shift the last plan, linearize along it, build the QP."""
    def feedback(self, x0: _ArrayLike, out: _F64Array | None = None) -> _F64Array:
        """Feedback phase: embed the measured state `x0`, solve the QP, return `u0` (into `out`
        if given).
        """
    def step(self, x0: _ArrayLike, out: _F64Array | None = None) -> _F64Array:
        """`prepare()` then `feedback(x0)`."""
    def solve(self, x0: _ArrayLike) -> SqpReport:
        """SQP to convergence from `x0` (offline use): the plan is left in `predicted_states` /
        `predicted_inputs`.
        """
    def initialize(self, x0: _ArrayLike, u: _ArrayLike) -> None:
        """Initializes the plan by simulating the model from `x0` under the constant input `u`."""
    def set_initial_guess(self, states: _ArrayLike, inputs: _ArrayLike) -> None:
        """Sets the linearization point: states (N+1, n) and inputs (N, m)."""
    def set_reference(self, x_ref: _ArrayLike, u_ref: _ArrayLike | None = None) -> None:
        """Sets the reference: `x_ref` of shape (n,) (every stage) or (N+1, n), `u_ref` of shape
        (m,) or (N, m) (default: unchanged).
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
        """Multipliers of the input box of the last QP: `(upper, lower)`, each (N, m)."""
    def set_weights(self, params: _ArrayLike) -> None:
        """Copies new residual weights into the solver's network (residual models only); the next
        `prepare()` linearizes with them.
        """
    def set_residual_enabled(self, on: bool) -> None:
        """Turns the residual network on or off (residual models only)."""
    def model_derivative(self, x: _ArrayLike, u: _ArrayLike) -> _F64Array:
        """`f(x, u)` of the solver's model."""

# --- plants and tasks -----------------------------------------------------------------------

@final
class PlantSettings:
    """Timing, noise and episode limits of a plant: control rate (Hz), physics substeps per control
    period, per-component measurement noise standard deviations (empty for none) and its seed,
    and an episode box (empty for none) whose exit ends the episode.
    """
    control_rate: float
    substeps: int
    noise_std: list[float]
    noise_seed: int
    state_lower: list[float]
    state_upper: list[float]
    def __new__(
        cls,
        *,
        control_rate: float = 50.0,
        substeps: int = 5,
        noise_std: Sequence[float] | None = None,
        noise_seed: int = 0,
        state_lower: Sequence[float] | None = None,
        state_upper: Sequence[float] | None = None,
    ) -> PlantSettings: ...
    @property
    def control_period(self) -> float:
        """Control period in seconds."""

@final
class EpisodeStatus:
    """Why an episode ended (or `RUNNING`)."""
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
    Pol oscillator, or any `Dynamics` integrated by RK4. Build one with the static constructors.
    """
    @staticmethod
    def rapier_cartpole(
        *,
        cart_mass: float = 1.0,
        pole_mass: float = 0.1,
        half_length: float = 0.5,
        gravity: float = 9.81,
        force_limit: float = 10.0,
        cart_friction: float = 0.0,
        pole_damping: float = 0.0,
        settings: PlantSettings | None = None,
    ) -> Plant:
        """The rapier2d cart-pole (a prismatic-revolute multibody). Defaults are the paper's true
        system with a 10 N force limit and no friction.
        """
    @staticmethod
    def rapier_quadrotor(
        *,
        mass: float = 0.027,
        inertia: float = 1.4e-5,
        arm_length: float = 0.0397,
        gravity: float = 9.81,
        thrust_min: float = 0.05632,
        thrust_max: float = 0.29668,
        settings: PlantSettings | None = None,
    ) -> Plant:
        """The rapier2d quadrotor (a rigid body with two rotor forces). Defaults are the paper's
        true system.
        """
    @staticmethod
    def analytic_cartpole(
        *,
        cart_mass: float = 1.0,
        pole_mass: float = 0.1,
        half_length: float = 0.5,
        gravity: float = 9.81,
        force_limit: float = 10.0,
        settings: PlantSettings | None = None,
    ) -> Plant:
        """The analytic twin of `rapier_cartpole` (the paper's equations by RK4 at the physics rate)."""
    @staticmethod
    def analytic_quadrotor(
        *,
        mass: float = 0.027,
        inertia: float = 1.4e-5,
        arm_length: float = 0.0397,
        gravity: float = 9.81,
        thrust_min: float = 0.05632,
        thrust_max: float = 0.29668,
        settings: PlantSettings | None = None,
    ) -> Plant:
        """The analytic twin of `rapier_quadrotor`."""
    @staticmethod
    def van_der_pol(mu: float = 0.3, settings: PlantSettings | None = None) -> Plant:
        """The Van der Pol oscillator with damping `mu` (no input)."""
    @staticmethod
    def from_dynamics(
        dynamics: Dynamics,
        input_lower: Sequence[float] | None = None,
        input_upper: Sequence[float] | None = None,
        settings: PlantSettings | None = None,
    ) -> Plant:
        """Any `Dynamics` (built-in or a Python callable) integrated by RK4 at the physics rate,
        with actuator limits `input_lower` / `input_upper` (default: none).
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
        """Puts the plant in state `x0` at time zero."""
    def step(self, u: _ArrayLike) -> StepOutcome:
        """Holds `u` (saturated to the limits) for one control period."""
    def rollout(self, inputs: _ArrayLike) -> _F64Array:
        """Holds each row of `inputs` (steps, m) for one control period in turn and returns the
        true states after each step (steps, n); stops early (fewer rows) if the episode ends.
        """
    @property
    def state(self) -> _F64Array:
        """The true state."""
    def measure(self) -> _F64Array:
        """The state plus the seeded measurement noise."""
    @property
    def time(self) -> float:
        """Time since the last reset (s)."""
    @property
    def status(self) -> StepOutcome:
        """The episode's status."""
    def reseed_noise(self, seed: int) -> None:
        """Restarts the measurement noise from `seed`."""

@final
class InitialStateDistribution:
    """A uniform distribution over a box of initial states (`lower == upper` in a component for a
    fixed value), with the presets of the paper's experiments.
    """
    def __new__(cls, lower: Sequence[float], upper: Sequence[float]) -> InitialStateDistribution: ...
    @staticmethod
    def cartpole_stabilization() -> InitialStateDistribution:
        """Cart-pole stabilization (docs/protocol.md (experiments))."""
    @staticmethod
    def quadrotor_stabilization() -> InitialStateDistribution:
        """Quadrotor stabilization (docs/protocol.md (experiments))."""
    @staticmethod
    def quadrotor_tracking() -> InitialStateDistribution:
        """Quadrotor circle tracking: near the circle's first point (the paper gives none)."""
    @staticmethod
    def van_der_pol_training() -> InitialStateDistribution:
        """Van der Pol meta-training episodes."""
    @staticmethod
    def van_der_pol_test() -> InitialStateDistribution:
        """Van der Pol prediction test (fixed `[0.5, 0.5]`)."""
    @property
    def lower(self) -> _F64Array:
        """Lower corner."""
    @property
    def upper(self) -> _F64Array:
        """Upper corner."""
    def sample(self, seed: int) -> _F64Array:
        """The initial state of trial `seed` (what the experiments use)."""

@final
class Trial:
    """Everything random about one trial, derived from its seed."""
    def __new__(cls, seed: int) -> Trial: ...
    @property
    def seed(self) -> int:
        """The trial's seed."""
    def initial_state(self, distribution: InitialStateDistribution) -> _F64Array:
        """The trial's initial state."""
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
    """The cart-pole task family: the paper's grid of 10 ratios (default), or `count` tasks drawn
    uniformly with `seed`. Each task is a dict of keyword arguments for `Dynamics.cartpole` and
    `Plant.rapier_cartpole`.
    """
def quadrotor_tasks(count: int | None = None, seed: int = 0) -> list[dict[str, float]]:
    """The quadrotor task family: the paper's 10 x 10 grid of mass and inertia ratios (default), or
    `count` uniform draws. Each task is a dict for `Dynamics.quadrotor` / `Plant.rapier_quadrotor`.
    """
def van_der_pol_tasks(count: int | None = None, seed: int = 0) -> list[float]:
    """The Van der Pol family: `mu in {0.0, 0.1, ..., 1.0}` (default) or `count` uniform draws."""

# --- online adaptation ----------------------------------------------------------------------

@final
class UpdateMode:
    """Where updates run."""
    INLINE: ClassVar[UpdateMode]
    BACKGROUND: ClassVar[UpdateMode]

@final
class UpdateOutcome:
    """How an update ended."""
    ACCEPTED: ClassVar[UpdateOutcome]
    REJECTED_NON_FINITE: ClassVar[UpdateOutcome]
    REJECTED_WORSE: ClassVar[UpdateOutcome]

@final
class Variant:
    """The three controllers the paper compares."""
    NOMINAL: ClassVar[Variant]
    MLP: ClassVar[Variant]
    META_MLP: ClassVar[Variant]

@final
class UpdateSchedule:
    """When updates run: `UpdateSchedule.period(seconds)` (the paper's `T_update`),
    `UpdateSchedule.every_step()` or `UpdateSchedule.manual()` (only `Adapter.update_now`).
    """
    @staticmethod
    def period(seconds: float) -> UpdateSchedule:
        """Every `seconds` of controller time."""
    @staticmethod
    def every_step() -> UpdateSchedule:
        """At every control step."""
    @staticmethod
    def manual() -> UpdateSchedule:
        """Only when asked."""

@final
class AdamConfig:
    """Settings of Adam (torch's semantics). Unset arguments take torch's defaults (`lr = 1e-3`,
    betas `(0.9, 0.999)`, `eps = 1e-8`, no weight decay).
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

@final
class AdapterConfig:
    """Settings of the online adapter. Unset arguments take the Rust defaults, the paper's
    cart-pole values: an update every 0.2 s of 20 full-batch Adam steps (lr 1e-3) on the newest
    20 samples of a 200-sample buffer, MSE, inline, updates that make their batch loss more than
    2x worse discarded.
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
    """The online adapter on its own: labels `(x_k, u_k)` with the backward-difference
    acceleration minus the nominal one, keeps a ring buffer, and fine-tunes a copy of `mlp` on
    the newest samples when due. Use it with your own controller: call `observe(x, u)` after
    each applied input and `poll()` to collect new weights.
    """
    def __new__(
        cls, nominal: Dynamics, mlp: Mlp, dt: float, config: AdapterConfig | None = None, rows: Sequence[int] | None = None
    ) -> Adapter: ...
    def observe(self, x: _ArrayLike, u: _ArrayLike) -> AdaptationEvent:
        """Records that `u` was applied at measured state `x`; runs (inline) or starts
        (background) an update if one is due.
        """
    def update_now(self) -> AdaptationEvent:
        """Runs or starts an update on the newest samples now (nothing until enough exist)."""
    def poll(self) -> tuple[UpdateReport | None, _F64Array | None]:
        """Collects finished work without waiting: `(report or None, new weights or None)`.
        Raises `SolverError` once the background worker has died.
        """
    def start_episode(self) -> None:
        """Forgets the previous sample (no label spans two episodes); keeps weights and buffer."""
    def wait_idle(self) -> None:
        """Blocks until a background update has finished (returns at once inline); raises
        `SolverError` if the worker died instead.
        """
    @property
    def stats(self) -> AdapterStats:
        """Update counts."""
    @property
    def buffered_samples(self) -> int:
        """Samples in the buffer."""
    def newest_samples(self, k: int) -> tuple[_F64Array, _F64Array]:
        """The newest `k` samples as `(inputs (k, n + m), targets (k, rows))`."""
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
        """The MPC step."""
    @property
    def adaptation(self) -> AdaptationEvent:
        """The adaptation."""

@final
class AdaptiveController:
    """The adaptive MPC of the paper: an RTI solver over `nominal + MLP residual` and an adapter
    that keeps the residual up to date, as `Variant.NOMINAL`, `MLP` (give a fresh `Mlp`) or
    `META_MLP` (give the meta-learned one). Each `step(x)` picks up new weights, solves, and
    feeds the adapter; the GIL is released throughout.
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
    ) -> AdaptiveController: ...
    def start_episode(self, x0: _ArrayLike, u_guess: _ArrayLike) -> None:
        """Starts an episode from `x0`, the plan initialized by simulating the model under the
        constant input `u_guess` (weights, optimizer and buffer persist).
        """
    def step(self, x: _ArrayLike, out: _F64Array | None = None) -> _F64Array:
        """One control step from the measured state `x`; returns the input (into `out` if given).
        The step's report is `last_report`.
        """
    @property
    def last_report(self) -> ControlReport | None:
        """Report of the last step."""
    @property
    def variant(self) -> Variant:
        """The variant."""
    def set_reference(self, x_ref: _ArrayLike, u_ref: _ArrayLike | None = None) -> None:
        """Sets the reference: `x_ref` (n,) or (N+1, n), `u_ref` (m,) or (N, m)."""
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
        """Blocks until a background update has finished; raises `SolverError` if the worker died."""
    def stop_adaptation(self) -> None:
        """Ends online adaptation: the controller goes on with the weights it has (what to do after
        a `SolverError` from a dead background worker).
        """

# --- experiments ----------------------------------------------------------------------------

@final
class QuadrotorTask:
    """The quadrotor's two tasks."""
    STABILIZE: ClassVar[QuadrotorTask]
    TRACK: ClassVar[QuadrotorTask]

@final
class Dataset:
    """A meta-training dataset: per task, network inputs `[x; u]` and residual targets. Stored as
    one safetensors file (format `metampc-dataset/1`, readable with
    `safetensors.numpy.load_file`).
    """
    def __new__(
        cls, system: str, tasks: Iterable[tuple[_ArrayLike, _ArrayLike]], descriptions: Sequence[str] | None = None
    ) -> Dataset: ...
    @staticmethod
    def load(path: str | os.PathLike[str]) -> Dataset:
        """Reads a dataset file."""
    def save(self, path: str | os.PathLike[str]) -> None:
        """Writes the dataset file."""
    @property
    def system(self) -> str:
        """Which system."""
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
        """Task `i` as `(inputs, targets)`."""
    def description(self, i: int) -> str:
        """Description of task `i` (e.g. its physical parameters as JSON)."""
    @property
    def config(self) -> str:
        """The collection settings (JSON text)."""
    @property
    def fingerprint(self) -> int:
        """What the meta-training cache keys on."""

_Config = Mapping[str, Any]
# False, True (tqdm bars) or progress(stage, done, total, metrics); None: the function's default.
_Progress = bool | Callable[[str, int, int, dict[str, float]], object] | None

def paper_config() -> dict[str, Any]:
    """Every setting of the study (docs/protocol.md (experiments)) as a dict; edit it and pass it (or part of it)
    to `run_paper`.
    """
def run_paper(
    config: _Config | None = None,
    cache_dir: str | os.PathLike[str] | None = None,
    progress: _Progress = None,
    output: str | os.PathLike[str] | None = None,
    every_step: bool = False,
    record_dir: str | os.PathLike[str] | None = None,
) -> dict[str, Any]:
    """Runs the whole study: data collection and meta-training (cached in `cache_dir`), the four
    experiments, the claims. Returns the results as a dict (the JSON the `paper` example
    writes) with the printed table under `"table"`; writes the JSON to `output` if given.
    `every_step` adds the adaptive controllers updating at every control step; `record_dir`
    records the first trial of every robot controller as MCAP. `progress` (default `True`: tqdm
    bars) as in `metampc.progress`.
    """
def meta_init(
    system: str,
    config: _Config | None = None,
    cache_dir: str | os.PathLike[str] | None = None,
    progress: _Progress = None,
) -> tuple[Mlp, dict[str, Any]]:
    """The meta-learned initialization of one system (`"vanderpol"`, `"cartpole"` or
    `"quadrotor"`), its data and weights cached in `cache_dir` (trained only when the cache has
    no entry for these settings): `(mlp, summary)`.
    """
def meta_inits(
    config: _Config | None = None, cache_dir: str | os.PathLike[str] | None = None, progress: _Progress = None
) -> dict[str, Any]:
    """The three meta-learned initializations of the study (data and weights cached in
    `cache_dir`): `{"vanderpol": Mlp, "cartpole": Mlp, "quadrotor": Mlp, "summaries": {...}}`.
    """
def run_vanderpol(meta_init: Mlp, config: _Config | None = None) -> dict[str, Any]:
    """Experiment 1, Van der Pol prediction, with `meta_init` for the MetaMLP; `config` overrides
    `paper_config()["vdp"]`.
    """
def run_cartpole(meta_init: Mlp, config: _Config | None = None, progress: _Progress = None) -> dict[str, Any]:
    """Experiment 2, cart-pole stabilization, with `meta_init` for the MetaMLP; `config`
    overrides `paper_config()["cartpole"]` (e.g. `{"trials": 10}`).
    """
def run_quadrotor(
    task: QuadrotorTask, meta_init: Mlp, config: _Config | None = None, progress: _Progress = None
) -> dict[str, Any]:
    """Experiments 3 and 4, quadrotor stabilization or circle tracking, with `meta_init` for the
    MetaMLP; `config` overrides `paper_config()["quadrotor_stabilization"]` (or `_tracking`).
    """
def circle_reference(t: float) -> _F64Array:
    """The circle reference of experiment 4 at time `t`: `[x, x', z, z', th, th']`."""
def collect_cartpole_dataset(config: _Config | None = None, tasks: Sequence[Mapping[str, float]] | None = None) -> Dataset:
    """Collects cart-pole meta-training data: for each task (default: the paper's grid; else a list
    of dicts as `cartpole_tasks()` returns), episodes of the rapier plant under the nominal MPC.
    `config` overrides `paper_config()["cartpole_data"]`.
    """
def collect_quadrotor_dataset(config: _Config | None = None, tasks: Sequence[Mapping[str, float]] | None = None) -> Dataset:
    """Collects quadrotor meta-training data (stabilization episodes) for each task (default: the
    paper's 10 x 10 grid). `config` overrides `paper_config()["quadrotor_data"]`.
    """
def collect_van_der_pol_dataset(config: _Config | None = None) -> Dataset:
    """Collects the Van der Pol data; `config` overrides `paper_config()["vdp_data"]`."""
def meta_train(
    name: str,
    dataset: Dataset,
    config: _Config | None = None,
    cache_dir: str | os.PathLike[str] | None = None,
    progress: _Progress = None,
) -> tuple[Mlp, dict[str, Any]]:
    """MAML over `dataset` with a progress bar (stderr) and a cache: the weights are stored in
    `cache_dir` under `name` and a key of the dataset and settings, and re-running with
    unchanged inputs loads them instead of training. `config` overrides the study's settings
    for the dataset's system (`paper_config()["cartpole_meta"]`, ...). An interrupted training
    resumes from its last checkpoint (every tenth of the run) to the same weights. Returns
    `(mlp, {"cached", "path", "final_meta_loss", "seconds", "resumed_from"})`.
    """
def read_recording(path: str | os.PathLike[str]) -> dict[str, list[dict[str, Any]]]:
    """Reads an MCAP recording: `{topic: [message, ...]}`, each message the decoded JSON dict
    (its time under `"t"`), in log order.
    """
