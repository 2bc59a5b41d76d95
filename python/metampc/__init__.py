"""metampc: fast online adaptive neural MPC via meta-learning.

A nominal physics model plus a small neural network that learns the residual dynamics online,
with the network's starting weights meta-learned (MAML) so that a few gradient steps on a few
samples adapt it to a new system. The numerics run in Rust (``metampc._metampc``, every call
that does real work releases the GIL); this package re-exports them with type hints.

- neural core: ``Mlp``, ``Adam``, ``Sgd``, ``Maml``, ``Loss``; torch interop in
  ``metampc.interop``
- dynamics: ``Dynamics`` (built-in models, Python callables, CasADi functions compiled to native
  code with ``Dynamics.from_casadi``, in ``metampc.casadi``), ``ResidualDynamics``
- MPC: ``Ocp``, ``RtiSolver`` (``prepare`` / ``feedback`` / ``step`` / ``solve``), ``RtiSettings`` (with ``QpSettings``)
- plants and tasks: ``Plant``, ``PlantSettings``, ``InitialStateDistribution``, ``Trial``,
  ``cartpole_tasks``, ...; gymnasium environments in ``metampc.envs``
- adaptation: ``Adapter``, ``AdapterConfig`` (with ``AdamConfig``), ``AdaptiveController``, ``Variant``
- recordings: ``Recorder`` (MCAP, as the experiments write them), ``read_recording``
- objects that travel: an ``Mlp``, the settings, the enums and the results pickle and copy
  exactly (``metampc._pickle``), so they go through ``multiprocessing`` and process pools;
  objects holding a solver or a thread do not (build them where they are used)
- the paper: ``paper_config``, ``run_paper``, ``meta_inits``, ``run_cartpole``, ...; figures in
  ``metampc.plot``
- sweeps over the settings, on a process pool or a Ray cluster, resumable: ``run_sweep`` (the
  function ``metampc.sweep.sweep``; the module ``metampc.sweep`` has the command line)
"""

from metampc import _metampc
from metampc._metampc import *  # noqa: F403 (every name of the extension's __all__)
from metampc._metampc import __version__
from metampc.interop import load_torch, mlp_from_state_dict, mlp_from_torch, mlp_to_torch
from metampc import _pickle
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from metampc.sweep import sweep as run_sweep
else:

    def __getattr__(name: str) -> Any:
        # `run_sweep`, not `sweep`, so that `metampc.sweep` stays the module (its `main`, `grid`,
        # ...); imported on first use, so that `python -m metampc.sweep` runs the module once, as
        # __main__, rather than after the package has imported it.
        if name == "run_sweep":
            from metampc.sweep import sweep

            return sweep
        raise AttributeError(f"module 'metampc' has no attribute {name!r}")


_pickle.register()

# torch's spelling (`torch.optim.SGD`), so that code written against torch reads the same.
SGD = Sgd  # noqa: F405

# The extension's names (its __all__, kept by the extension itself), then this package's own.
__all__ = list(_metampc.__all__)
__all__ += [
    "SGD",
    "load_torch",
    "mlp_from_state_dict",
    "mlp_from_torch",
    "mlp_to_torch",
    "run_sweep",
]
