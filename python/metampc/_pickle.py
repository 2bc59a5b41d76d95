"""Pickling (and ``copy.copy`` / ``copy.deepcopy``) of the extension's objects, so that they
travel through ``multiprocessing``, ``concurrent.futures.ProcessPoolExecutor`` and Ray.

Registered with ``copyreg`` when ``metampc`` is imported (unpickling imports
``metampc._metampc``, hence ``metampc``, first). Every object is rebuilt through its public
constructor from what its getters return, so a round trip is exact: floats are pickled bit for
bit, an ``Mlp``'s parameters as its array of its dtype (float64 or float32).

- enums (a class whose members are its own class attributes): the member of that name;
- settings (every class with ``replace``, and ``InitialStateDistribution`` and ``Trial``): the
  constructor, called with every parameter of its signature set to the getter of that name;
- ``Loss``, ``UpdateSchedule``: their own ``__reduce__`` (the static constructor and its argument);
- ``Mlp``: ``Mlp.from_params(layer_sizes, params, activation, dtype)`` (pickles made before the
  dtype existed have no ``dtype``, and load as float64);
- results (every class with a private ``_restore(*fields)``, which the report macro gives):
  ``_restore``, the fields in its signature's order.

The three tables are read off the extension, so a new class of one of these kinds pickles
without being listed here.

Objects holding a solver, a worker thread or a file (``RtiSolver``, ``Adapter``,
``AdaptiveController``, ``Plant``, ``Recorder``, ...) are not picklable: build them in the
process that uses them.
"""

from __future__ import annotations

import copyreg
import inspect
from typing import Any, Callable

from metampc import _metampc as m

_CLASSES = [c for c in vars(m).values() if isinstance(c, type) and c.__module__ == "metampc._metampc"]
ENUMS: tuple[type, ...] = tuple(
    c for c in _CLASSES if any(isinstance(v, c) for k, v in vars(c).items() if not k.startswith("_"))
)
SETTINGS: tuple[type, ...] = tuple(c for c in _CLASSES if hasattr(c, "replace")) + (m.InitialStateDistribution, m.Trial)
RESULTS: tuple[type, ...] = tuple(c for c in _CLASSES if hasattr(c, "_restore"))


def _construct(cls: type, kwargs: dict[str, Any]) -> Any:
    return cls(**kwargs)


def _mlp(layer_sizes: list[int], params: Any, activation: Any, dtype: Any = None) -> m.Mlp:
    return m.Mlp.from_params(layer_sizes, params, activation, dtype)


def _reduce_enum(value: Any) -> tuple[Callable[..., Any], tuple[Any, ...]]:
    cls = type(value)
    for name in dir(cls):
        if not name.startswith("_") and isinstance(member := getattr(cls, name), cls) and member == value:
            return getattr, (cls, name)
    raise TypeError(f"cannot pickle {value!r}: not a member of {cls.__name__}")


def _reduce_settings(value: Any) -> tuple[Callable[..., Any], tuple[Any, ...]]:
    cls = type(value)
    names = inspect.signature(cls).parameters
    return _construct, (cls, {name: getattr(value, name) for name in names})


def _reduce_result(value: Any) -> tuple[Callable[..., Any], tuple[Any, ...]]:
    restore = type(value)._restore
    return restore, tuple(getattr(value, name) for name in inspect.signature(restore).parameters)


def _reduce_mlp(value: m.Mlp) -> tuple[Callable[..., Any], tuple[Any, ...]]:
    return _mlp, (value.layer_sizes, value.params, value.activation, value.dtype)


def register() -> None:
    """Registers the reducers above with ``copyreg`` (idempotent)."""
    for cls in ENUMS:
        copyreg.pickle(cls, _reduce_enum)
    for cls in SETTINGS:
        copyreg.pickle(cls, _reduce_settings)
    for cls in RESULTS:
        copyreg.pickle(cls, _reduce_result)
    copyreg.pickle(m.Mlp, _reduce_mlp)
