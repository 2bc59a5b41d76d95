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

class MetampcError(Exception): ...
class BadInputError(MetampcError, ValueError): ...
class ConfigurationError(MetampcError, ValueError): ...
class SolverError(MetampcError, RuntimeError): ...
class WeightsFileError(MetampcError, ValueError): ...
class MetampcIOError(MetampcError, OSError): ...

@final
class Activation:
    RELU: ClassVar[Activation]
    TANH: ClassVar[Activation]
    SILU: ClassVar[Activation]
    SOFTPLUS: ClassVar[Activation]

@final
class MamlOrder:
    SECOND: ClassVar[MamlOrder]
    FIRST: ClassVar[MamlOrder]

@final
class Loss:
    @staticmethod
    def mse() -> Loss: ...
    @staticmethod
    def l1() -> Loss: ...
    @staticmethod
    def huber(delta: float = 1.0) -> Loss: ...
    @property
    def name(self) -> str: ...
    def __call__(self, predictions: _ArrayLike, targets: _ArrayLike) -> float: ...

_LossLike = Loss | str
_ActivationLike = Activation | str

@final
class FitReport:
    @property
    def loss_before(self) -> float: ...
    @property
    def loss_after(self) -> float: ...
    @property
    def steps(self) -> int: ...

@final
class MetaStepReport:
    @property
    def iteration(self) -> int: ...
    @property
    def query_loss(self) -> float: ...
    @property
    def support_loss(self) -> float: ...
    @property
    def grad_norm(self) -> float: ...
    @property
    def tasks(self) -> int: ...

@final
class Mlp:
    def __new__(cls, layer_sizes: Sequence[int], activation: _ActivationLike | None = None, seed: int = 0) -> Mlp: ...
    @staticmethod
    def from_params(layer_sizes: Sequence[int], params: _ArrayLike, activation: _ActivationLike | None = None) -> Mlp: ...
    @property
    def layer_sizes(self) -> list[int]: ...
    @property
    def activation(self) -> Activation: ...
    @property
    def num_params(self) -> int: ...
    @property
    def input_dim(self) -> int: ...
    @property
    def output_dim(self) -> int: ...
    @property
    def params(self) -> _F64Array: ...
    def set_params(self, params: _ArrayLike) -> None: ...
    def state_dict(self) -> dict[str, _F64Array]: ...
    def forward(self, x: _ArrayLike) -> _F64Array: ...
    def __call__(self, x: _ArrayLike) -> _F64Array: ...
    def backward(self, grad_output: _ArrayLike) -> tuple[_F64Array, _F64Array]: ...
    def loss(self, x: _ArrayLike, y: _ArrayLike, loss: _LossLike | None = None) -> float: ...
    def loss_and_gradient(self, x: _ArrayLike, y: _ArrayLike, loss: _LossLike | None = None) -> tuple[float, _F64Array]: ...
    def hessian_vector_product(
        self, x: _ArrayLike, y: _ArrayLike, direction: _ArrayLike, loss: _LossLike | None = None
    ) -> tuple[float, _F64Array]: ...
    def input_jacobian(self, x: _ArrayLike) -> tuple[_F64Array, _F64Array]: ...
    def fit(self, optimizer: Adam | Sgd, x: _ArrayLike, y: _ArrayLike, steps: int, loss: _LossLike | None = None) -> FitReport: ...
    def save(self, path: str | os.PathLike[str]) -> None: ...
    @staticmethod
    def load(path: str | os.PathLike[str]) -> Mlp: ...
    def load_weights(self, path: str | os.PathLike[str]) -> None: ...
    def copy(self) -> Mlp: ...
    def __copy__(self) -> Mlp: ...
    def __deepcopy__(self, memo: Any) -> Mlp: ...

@final
class Adam:
    def __new__(
        cls,
        lr: float = 1e-3,
        betas: tuple[float, float] = ...,
        eps: float = 1e-8,
        weight_decay: float = 0.0,
        decoupled_weight_decay: bool = False,
    ) -> Adam: ...
    def step(self, params: Mlp | _F64Array, grads: _ArrayLike) -> None: ...
    def reset(self) -> None: ...
    @property
    def steps(self) -> int: ...
    @property
    def lr(self) -> float: ...
    @lr.setter
    def lr(self, value: float) -> None: ...
    def moments(self) -> tuple[_F64Array, _F64Array]: ...

@final
class Sgd:
    def __new__(
        cls, lr: float = 1e-3, momentum: float = 0.0, dampening: float = 0.0, weight_decay: float = 0.0, nesterov: bool = False
    ) -> Sgd: ...
    def step(self, params: Mlp | _F64Array, grads: _ArrayLike) -> None: ...
    def reset(self) -> None: ...
    @property
    def lr(self) -> float: ...
    @lr.setter
    def lr(self, value: float) -> None: ...

@final
class Maml:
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
    def meta_step(self, mlp: Mlp, tasks: Iterable[tuple[_ArrayLike, _ArrayLike]]) -> MetaStepReport: ...
    def meta_step_with_sets(
        self, mlp: Mlp, sets: Iterable[tuple[_ArrayLike, _ArrayLike, _ArrayLike, _ArrayLike]]
    ) -> MetaStepReport: ...
    def meta_gradient(
        self, params: _ArrayLike, sets: Iterable[tuple[_ArrayLike, _ArrayLike, _ArrayLike, _ArrayLike]]
    ) -> tuple[float, _F64Array]: ...
    @property
    def iteration(self) -> int: ...
    def reset(self) -> None: ...

# --- dynamics -------------------------------------------------------------------------------

@final
class Dynamics:
    @staticmethod
    def van_der_pol(mu: float = 0.2, with_input: bool = False) -> Dynamics: ...
    @staticmethod
    def cartpole(cart_mass: float = 1.0, pole_mass: float = 0.1, half_length: float = 0.5, gravity: float = 9.81) -> Dynamics: ...
    @staticmethod
    def cartpole_nominal() -> Dynamics: ...
    @staticmethod
    def quadrotor(
        mass: float = 0.027,
        inertia: float = 1.4e-5,
        arm_length: float = 0.0397,
        gravity: float = 9.81,
        thrust_min: float = 0.05632,
        thrust_max: float = 0.29668,
    ) -> Dynamics: ...
    @staticmethod
    def quadrotor_nominal() -> Dynamics: ...
    @staticmethod
    def from_callable(
        f: Callable[[_F64Array, _F64Array], _ArrayLike],
        state_dim: int,
        input_dim: int,
        jacobian: Callable[[_F64Array, _F64Array], tuple[_ArrayLike, _ArrayLike]] | None = None,
        velocity_rows: Sequence[int] | None = None,
    ) -> Dynamics: ...
    @property
    def state_dim(self) -> int: ...
    @property
    def input_dim(self) -> int: ...
    @property
    def velocity_rows(self) -> list[int]: ...
    def __call__(self, x: _ArrayLike, u: _ArrayLike | None = None) -> _F64Array: ...
    def jacobians(self, x: _ArrayLike, u: _ArrayLike | None = None) -> tuple[_F64Array, _F64Array, _F64Array]: ...
    def rk4_step(self, x: _ArrayLike, u: _ArrayLike, dt: float, substeps: int = 1) -> tuple[_F64Array, _F64Array, _F64Array]: ...

@final
class ResidualDynamics:
    def __new__(cls, nominal: Dynamics, mlp: Mlp, rows: Sequence[int] | None = None) -> ResidualDynamics: ...
    def set_weights(self, params: _ArrayLike) -> None: ...
    @property
    def mlp(self) -> Mlp: ...
    @property
    def rows(self) -> list[int]: ...
    @property
    def residual_enabled(self) -> bool: ...
    @residual_enabled.setter
    def residual_enabled(self, value: bool) -> None: ...
    @property
    def state_dim(self) -> int: ...
    @property
    def input_dim(self) -> int: ...
    def __call__(self, x: _ArrayLike, u: _ArrayLike | None = None) -> _F64Array: ...
    def jacobians(self, x: _ArrayLike, u: _ArrayLike | None = None) -> tuple[_F64Array, _F64Array, _F64Array]: ...
    def rk4_step(self, x: _ArrayLike, u: _ArrayLike, dt: float, substeps: int = 1) -> tuple[_F64Array, _F64Array, _F64Array]: ...

# --- MPC ------------------------------------------------------------------------------------

@final
class SolverStatus:
    SOLVED: ClassVar[SolverStatus]
    SOLVED_INACCURATE: ClassVar[SolverStatus]
    FALLBACK: ClassVar[SolverStatus]

@final
class QpFailure:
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
    CONVERGED: ClassVar[SqpStatus]
    MAX_ITERATIONS: ClassVar[SqpStatus]
    QP_FAILED: ClassVar[SqpStatus]

@final
class QpForm:
    AUTO: ClassVar[QpForm]
    CONDENSED: ClassVar[QpForm]
    SPARSE: ClassVar[QpForm]

@final
class WarmStart:
    SHIFT: ClassVar[WarmStart]
    KEEP: ClassVar[WarmStart]

@final
class Timings:
    @property
    def linearization_us(self) -> float: ...
    @property
    def qp_build_us(self) -> float: ...
    @property
    def qp_us(self) -> float: ...
    @property
    def total_us(self) -> float: ...

@final
class StepReport:
    @property
    def status(self) -> SolverStatus: ...
    @property
    def failure(self) -> QpFailure | None: ...
    @property
    def qp_iterations(self) -> int: ...
    @property
    def timings(self) -> Timings: ...
    @property
    def cost(self) -> float: ...
    @property
    def solved(self) -> bool: ...

@final
class SqpReport:
    @property
    def status(self) -> SqpStatus: ...
    @property
    def failure(self) -> QpFailure | None: ...
    @property
    def iterations(self) -> int: ...
    @property
    def qp_iterations(self) -> int: ...
    @property
    def step_norm(self) -> float: ...
    @property
    def cost(self) -> float: ...

@final
class QpSettings:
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
    def real_time() -> QpSettings: ...
    @staticmethod
    def accurate() -> QpSettings: ...
    def validate(self) -> None: ...

@final
class RtiSettings:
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
    def validate(self) -> None: ...

@final
class Ocp:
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
    def paper_cartpole() -> Ocp: ...
    @staticmethod
    def paper_quadrotor() -> Ocp: ...
    @property
    def state_dim(self) -> int: ...
    @property
    def input_dim(self) -> int: ...
    @property
    def horizon(self) -> int: ...
    @property
    def dt(self) -> float: ...
    @property
    def rk4_substeps(self) -> int: ...
    @property
    def state_weight(self) -> _F64Array: ...
    @property
    def input_weight(self) -> _F64Array: ...
    @property
    def terminal_weight(self) -> _F64Array: ...
    @property
    def input_lower(self) -> _F64Array: ...
    @property
    def input_upper(self) -> _F64Array: ...

@final
class RtiSolver:
    def __new__(
        cls,
        ocp: Ocp,
        dynamics: Dynamics | ResidualDynamics,
        settings: RtiSettings | None = None,
        constraint: Callable[[_F64Array, _F64Array], tuple[_ArrayLike, _ArrayLike, _ArrayLike]] | None = None,
        constraint_dim: int | None = None,
    ) -> RtiSolver: ...
    @property
    def ocp(self) -> Ocp: ...
    @property
    def qp_form(self) -> QpForm: ...
    @property
    def has_residual(self) -> bool: ...
    def prepare(self) -> None: ...
    def feedback(self, x0: _ArrayLike, out: _F64Array | None = None) -> _F64Array: ...
    def step(self, x0: _ArrayLike, out: _F64Array | None = None) -> _F64Array: ...
    def solve(self, x0: _ArrayLike) -> SqpReport: ...
    def initialize(self, x0: _ArrayLike, u: _ArrayLike) -> None: ...
    def set_initial_guess(self, states: _ArrayLike, inputs: _ArrayLike) -> None: ...
    def set_reference(self, x_ref: _ArrayLike, u_ref: _ArrayLike | None = None) -> None: ...
    @property
    def state_reference(self) -> _F64Array: ...
    @property
    def input_reference(self) -> _F64Array: ...
    @property
    def predicted_states(self) -> _F64Array: ...
    @property
    def predicted_inputs(self) -> _F64Array: ...
    @property
    def slacks(self) -> _F64Array: ...
    @property
    def last_report(self) -> StepReport | None: ...
    def input_bound_multipliers(self) -> tuple[_F64Array, _F64Array]: ...
    def set_weights(self, params: _ArrayLike) -> None: ...
    def set_residual_enabled(self, on: bool) -> None: ...
    def model_derivative(self, x: _ArrayLike, u: _ArrayLike) -> _F64Array: ...

# --- plants and tasks -----------------------------------------------------------------------

@final
class PlantSettings:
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
    def control_period(self) -> float: ...

@final
class EpisodeStatus:
    RUNNING: ClassVar[EpisodeStatus]
    NON_FINITE: ClassVar[EpisodeStatus]
    OUT_OF_BOUNDS: ClassVar[EpisodeStatus]

@final
class StepOutcome:
    @property
    def saturated(self) -> bool: ...
    @property
    def status(self) -> EpisodeStatus: ...
    @property
    def component(self) -> int | None: ...
    @property
    def value(self) -> float | None: ...
    @property
    def running(self) -> bool: ...

@final
class Plant:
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
    ) -> Plant: ...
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
    ) -> Plant: ...
    @staticmethod
    def analytic_cartpole(
        *,
        cart_mass: float = 1.0,
        pole_mass: float = 0.1,
        half_length: float = 0.5,
        gravity: float = 9.81,
        force_limit: float = 10.0,
        settings: PlantSettings | None = None,
    ) -> Plant: ...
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
    ) -> Plant: ...
    @staticmethod
    def van_der_pol(mu: float = 0.3, settings: PlantSettings | None = None) -> Plant: ...
    @staticmethod
    def from_dynamics(
        dynamics: Dynamics,
        input_lower: Sequence[float] | None = None,
        input_upper: Sequence[float] | None = None,
        settings: PlantSettings | None = None,
    ) -> Plant: ...
    @property
    def state_dim(self) -> int: ...
    @property
    def input_dim(self) -> int: ...
    @property
    def input_bounds(self) -> tuple[_F64Array, _F64Array]: ...
    @property
    def settings(self) -> PlantSettings: ...
    def reset(self, x0: _ArrayLike) -> None: ...
    def step(self, u: _ArrayLike) -> StepOutcome: ...
    def rollout(self, inputs: _ArrayLike) -> _F64Array: ...
    @property
    def state(self) -> _F64Array: ...
    def measure(self) -> _F64Array: ...
    @property
    def time(self) -> float: ...
    @property
    def status(self) -> StepOutcome: ...
    def reseed_noise(self, seed: int) -> None: ...

@final
class InitialStateDistribution:
    def __new__(cls, lower: Sequence[float], upper: Sequence[float]) -> InitialStateDistribution: ...
    @staticmethod
    def cartpole_stabilization() -> InitialStateDistribution: ...
    @staticmethod
    def quadrotor_stabilization() -> InitialStateDistribution: ...
    @staticmethod
    def quadrotor_tracking() -> InitialStateDistribution: ...
    @staticmethod
    def van_der_pol_training() -> InitialStateDistribution: ...
    @staticmethod
    def van_der_pol_test() -> InitialStateDistribution: ...
    @property
    def lower(self) -> _F64Array: ...
    @property
    def upper(self) -> _F64Array: ...
    def sample(self, seed: int) -> _F64Array: ...

@final
class Trial:
    def __new__(cls, seed: int) -> Trial: ...
    @property
    def seed(self) -> int: ...
    def initial_state(self, distribution: InitialStateDistribution) -> _F64Array: ...
    @property
    def noise_seed(self) -> int: ...
    @property
    def network_seed(self) -> int: ...
    @property
    def task_seed(self) -> int: ...

def cartpole_tasks(count: int | None = None, seed: int = 0) -> list[dict[str, float]]: ...
def quadrotor_tasks(count: int | None = None, seed: int = 0) -> list[dict[str, float]]: ...
def van_der_pol_tasks(count: int | None = None, seed: int = 0) -> list[float]: ...

# --- online adaptation ----------------------------------------------------------------------

@final
class UpdateMode:
    INLINE: ClassVar[UpdateMode]
    BACKGROUND: ClassVar[UpdateMode]

@final
class UpdateOutcome:
    ACCEPTED: ClassVar[UpdateOutcome]
    REJECTED_NON_FINITE: ClassVar[UpdateOutcome]
    REJECTED_WORSE: ClassVar[UpdateOutcome]

@final
class Variant:
    NOMINAL: ClassVar[Variant]
    MLP: ClassVar[Variant]
    META_MLP: ClassVar[Variant]

@final
class UpdateSchedule:
    @staticmethod
    def period(seconds: float) -> UpdateSchedule: ...
    @staticmethod
    def every_step() -> UpdateSchedule: ...
    @staticmethod
    def manual() -> UpdateSchedule: ...

@final
class AdamConfig:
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
    def lr(self) -> float: ...
    @property
    def betas(self) -> tuple[float, float]: ...
    @property
    def eps(self) -> float: ...
    @property
    def weight_decay(self) -> float: ...
    @property
    def decoupled_weight_decay(self) -> bool: ...

@final
class AdapterConfig:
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
    def schedule(self) -> UpdateSchedule: ...
    @property
    def epochs(self) -> int: ...
    @property
    def batch_size(self) -> int: ...
    @property
    def buffer_capacity(self) -> int: ...
    @property
    def optimizer(self) -> AdamConfig: ...
    @property
    def loss(self) -> Loss: ...
    @property
    def mode(self) -> UpdateMode: ...
    @property
    def max_loss_ratio(self) -> float: ...

@final
class UpdateReport:
    @property
    def loss_before(self) -> float: ...
    @property
    def loss_after(self) -> float: ...
    @property
    def samples(self) -> int: ...
    @property
    def epochs(self) -> int: ...
    @property
    def outcome(self) -> UpdateOutcome: ...
    @property
    def time(self) -> float: ...

@final
class AdaptationEvent:
    @property
    def weights_arrived(self) -> bool: ...
    @property
    def update(self) -> UpdateReport | None: ...
    @property
    def update_started(self) -> bool: ...

@final
class AdapterStats:
    @property
    def updates(self) -> int: ...
    @property
    def accepted(self) -> int: ...
    @property
    def rejected_non_finite(self) -> int: ...
    @property
    def rejected_worse(self) -> int: ...
    @property
    def skipped_busy(self) -> int: ...
    @property
    def weights_delivered(self) -> int: ...

@final
class Adapter:
    def __new__(
        cls, nominal: Dynamics, mlp: Mlp, dt: float, config: AdapterConfig | None = None, rows: Sequence[int] | None = None
    ) -> Adapter: ...
    def observe(self, x: _ArrayLike, u: _ArrayLike) -> AdaptationEvent: ...
    def update_now(self) -> AdaptationEvent: ...
    def poll(self) -> tuple[UpdateReport | None, _F64Array | None]: ...
    def start_episode(self) -> None: ...
    def wait_idle(self) -> None: ...
    @property
    def stats(self) -> AdapterStats: ...
    @property
    def buffered_samples(self) -> int: ...
    def newest_samples(self, k: int) -> tuple[_F64Array, _F64Array]: ...
    @property
    def time(self) -> float: ...
    @property
    def config(self) -> AdapterConfig: ...

@final
class ControlReport:
    @property
    def mpc(self) -> StepReport: ...
    @property
    def adaptation(self) -> AdaptationEvent: ...

@final
class AdaptiveController:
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
    def start_episode(self, x0: _ArrayLike, u_guess: _ArrayLike) -> None: ...
    def step(self, x: _ArrayLike, out: _F64Array | None = None) -> _F64Array: ...
    @property
    def last_report(self) -> ControlReport | None: ...
    @property
    def variant(self) -> Variant: ...
    def set_reference(self, x_ref: _ArrayLike, u_ref: _ArrayLike | None = None) -> None: ...
    @property
    def predicted_states(self) -> _F64Array: ...
    @property
    def predicted_inputs(self) -> _F64Array: ...
    @property
    def weights(self) -> _F64Array: ...
    @property
    def mlp(self) -> Mlp: ...
    @property
    def adapter_stats(self) -> AdapterStats | None: ...
    def wait_idle(self) -> None: ...
    def stop_adaptation(self) -> None: ...

# --- experiments ----------------------------------------------------------------------------

@final
class QuadrotorTask:
    STABILIZE: ClassVar[QuadrotorTask]
    TRACK: ClassVar[QuadrotorTask]

@final
class Dataset:
    def __new__(
        cls, system: str, tasks: Iterable[tuple[_ArrayLike, _ArrayLike]], descriptions: Sequence[str] | None = None
    ) -> Dataset: ...
    @staticmethod
    def load(path: str | os.PathLike[str]) -> Dataset: ...
    def save(self, path: str | os.PathLike[str]) -> None: ...
    @property
    def system(self) -> str: ...
    @property
    def input_dim(self) -> int: ...
    @property
    def target_dim(self) -> int: ...
    def __len__(self) -> int: ...
    @property
    def total_samples(self) -> int: ...
    def task(self, i: int) -> tuple[_F64Array, _F64Array]: ...
    def description(self, i: int) -> str: ...
    @property
    def config(self) -> str: ...
    @property
    def fingerprint(self) -> int: ...

_Config = Mapping[str, Any]
# False, True (tqdm bars) or progress(stage, done, total, metrics); None: the function's default.
_Progress = bool | Callable[[str, int, int, dict[str, float]], object] | None

def paper_config() -> dict[str, Any]: ...
def run_paper(
    config: _Config | None = None,
    cache_dir: str | os.PathLike[str] | None = None,
    progress: _Progress = None,
    output: str | os.PathLike[str] | None = None,
    every_step: bool = False,
    record_dir: str | os.PathLike[str] | None = None,
) -> dict[str, Any]: ...
def meta_init(
    system: str,
    config: _Config | None = None,
    cache_dir: str | os.PathLike[str] | None = None,
    progress: _Progress = None,
) -> tuple[Mlp, dict[str, Any]]: ...
def meta_inits(
    config: _Config | None = None, cache_dir: str | os.PathLike[str] | None = None, progress: _Progress = None
) -> dict[str, Any]: ...
def run_vanderpol(meta_init: Mlp, config: _Config | None = None) -> dict[str, Any]: ...
def run_cartpole(meta_init: Mlp, config: _Config | None = None, progress: _Progress = None) -> dict[str, Any]: ...
def run_quadrotor(
    task: QuadrotorTask, meta_init: Mlp, config: _Config | None = None, progress: _Progress = None
) -> dict[str, Any]: ...
def circle_reference(t: float) -> _F64Array: ...
def collect_cartpole_dataset(config: _Config | None = None, tasks: Sequence[Mapping[str, float]] | None = None) -> Dataset: ...
def collect_quadrotor_dataset(config: _Config | None = None, tasks: Sequence[Mapping[str, float]] | None = None) -> Dataset: ...
def collect_van_der_pol_dataset(config: _Config | None = None) -> Dataset: ...
def meta_train(
    name: str,
    dataset: Dataset,
    config: _Config | None = None,
    cache_dir: str | os.PathLike[str] | None = None,
    progress: _Progress = None,
) -> tuple[Mlp, dict[str, Any]]: ...
def read_recording(path: str | os.PathLike[str]) -> dict[str, list[dict[str, Any]]]: ...
