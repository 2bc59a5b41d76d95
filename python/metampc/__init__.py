"""metampc: fast online adaptive neural MPC via meta-learning.

A nominal physics model plus a small neural network that learns the residual dynamics online,
with the network's starting weights meta-learned (MAML) so that a few gradient steps on a few
samples adapt it to a new system. The numerics run in Rust (``metampc._metampc``); this package
re-exports them with type hints.
"""

from metampc._metampc import (
    Activation,
    Adam,
    BadInputError,
    ConfigurationError,
    FitReport,
    Loss,
    Maml,
    MamlOrder,
    MetampcError,
    MetampcIOError,
    MetaStepReport,
    Mlp,
    Sgd,
    SolverError,
    WeightsFileError,
    __version__,
)

SGD = Sgd

__all__ = [
    "Activation",
    "Adam",
    "BadInputError",
    "ConfigurationError",
    "FitReport",
    "Loss",
    "Maml",
    "MamlOrder",
    "MetampcError",
    "MetampcIOError",
    "MetaStepReport",
    "Mlp",
    "SGD",
    "Sgd",
    "SolverError",
    "WeightsFileError",
    "__version__",
]
