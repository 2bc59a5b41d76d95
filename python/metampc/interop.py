"""PyTorch interop: an ``Mlp`` from a torch ``nn.Sequential``, its state_dict or a checkpoint file, and back.

The parameter layouts are identical (metampc stores exactly the state_dict order), so the
conversion is a copy, in float64. torch is imported lazily: metampc itself does not need it.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any, Mapping

import numpy as np

from metampc._metampc import Activation, BadInputError, MetampcIOError, Mlp, WeightsFileError

if TYPE_CHECKING:
    import torch

_ACTIVATION_OF_MODULE = {"ReLU": Activation.RELU, "Tanh": Activation.TANH, "SiLU": Activation.SILU, "Softplus": Activation.SOFTPLUS}
_MODULE_OF_ACTIVATION = {v: k for k, v in _ACTIVATION_OF_MODULE.items()}


_COMMON_PREFIXES = ("module.", "model.", "net.", "network.", "mlp.")
_CHECKPOINT_KEYS = ("model_state_dict", "state_dict", "model")


def mlp_from_state_dict(
    state_dict: Mapping[str, Any], activation: Activation | str = Activation.RELU, prefix: str | None = None
) -> Mlp:
    """An ``Mlp`` from a state_dict of ``nn.Sequential(Linear, act, ..., Linear)``.

    Keys are ``"0.weight"``, ``"0.bias"``, ``"2.weight"``, ... (linear layers at even indices),
    each under ``prefix`` if one is given (``"net."`` for a module that holds the Sequential as
    ``self.net``). Without ``prefix``, the common prefix of all keys is found and removed when it
    is one of ``module.`` (DataParallel), ``model.``, ``net.``, ``network.`` or ``mlp.``, nested
    or not (``module.net.``). A key that does not fit, or a tensor of the wrong shape, is a
    ``BadInputError`` naming it.
    """
    keys = [k for k in state_dict if isinstance(k, str)]
    if len(keys) != len(state_dict):
        raise BadInputError("state_dict: every key must be a string")
    if prefix is None:
        prefix = _detect_prefix(keys)
    elif not all(k.startswith(prefix) for k in keys):
        outside = next(k for k in keys if not k.startswith(prefix))
        raise BadInputError(f"state_dict: key {outside!r} does not start with the prefix {prefix!r}")
    layers: dict[int, dict[str, str]] = {}
    for key in keys:
        rest = key[len(prefix):]
        digits, _, name = rest.partition(".")
        if not digits.isdigit() or name not in ("weight", "bias"):
            raise BadInputError(
                f"state_dict: key {key!r} is not '{prefix}<index>.weight' or '{prefix}<index>.bias' "
                "of an nn.Sequential of Linear layers"
            )
        layers.setdefault(int(digits), {})[name] = key
    if not layers:
        raise BadInputError("state_dict: no '<index>.weight' entries")
    sizes: list[int] = []
    params: list[np.ndarray] = []
    for position, index in enumerate(sorted(layers)):
        entry = layers[index]
        if index != 2 * position:
            raise BadInputError(
                f"state_dict: expected linear layers at indices 0, 2, 4, ...; found {prefix}{index}.*"
            )
        for name in ("weight", "bias"):
            if name not in entry:
                raise BadInputError(f"state_dict: {prefix}{index}.{name} is missing")
        w, b = _to_numpy(state_dict[entry["weight"]]), _to_numpy(state_dict[entry["bias"]])
        if w.ndim != 2:
            raise BadInputError(f"{entry['weight']}: expected shape (out, in), got {w.shape}")
        if b.shape != (w.shape[0],):
            raise BadInputError(f"{entry['bias']}: expected shape ({w.shape[0]},), got {b.shape}")
        if position == 0:
            sizes.append(w.shape[1])
        elif w.shape[1] != sizes[-1]:
            raise BadInputError(f"{entry['weight']}: expected shape ({w.shape[0]}, {sizes[-1]}), got {w.shape}")
        sizes.append(w.shape[0])
        params += [w.reshape(-1), b]
    return Mlp.from_params(sizes, np.concatenate(params), activation)


def load_torch(
    path: str | os.PathLike[str], activation: Activation | str = Activation.RELU, prefix: str | None = None
) -> Mlp:
    """An ``Mlp`` from a ``.pt``/``.pth`` file saved by ``torch.save``: a state_dict, or a dict
    holding one under ``model_state_dict``, ``state_dict`` or ``model`` (a training checkpoint).
    Read with ``weights_only=True`` (no code in the file runs). torch is imported here.
    """
    import torch

    try:
        loaded = torch.load(os.fspath(path), map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise MetampcIOError(f"{os.fspath(path)}: no such file") from None
    except Exception as e:  # torch raises several types for a file it cannot read
        raise WeightsFileError(f"{os.fspath(path)}: not a torch checkpoint ({e})") from None
    if isinstance(loaded, Mapping):
        for key in _CHECKPOINT_KEYS:
            inner = loaded.get(key)
            if isinstance(inner, Mapping):
                loaded = inner
                break
    if not isinstance(loaded, Mapping):
        raise WeightsFileError(f"{os.fspath(path)}: holds a {type(loaded).__name__}, not a state_dict")
    return mlp_from_state_dict(loaded, activation, prefix)


def _detect_prefix(keys: list[str]) -> str:
    """The longest run of known module prefixes that every key starts with."""
    prefix = ""
    while True:
        for candidate in _COMMON_PREFIXES:
            if keys and all(k.startswith(prefix + candidate) for k in keys):
                prefix += candidate
                break
        else:
            return prefix


def mlp_from_torch(model: "torch.nn.Module") -> Mlp:
    """An ``Mlp`` from ``nn.Sequential(Linear, act, Linear, act, ..., Linear)`` (one activation type)."""
    import torch

    layers = list(model.children()) if isinstance(model, torch.nn.Sequential) else None
    if not layers:
        raise BadInputError(f"model: expected a non-empty nn.Sequential, got {type(model).__name__}")
    activations = {type(m).__name__ for m in layers[1::2]}
    linear_ok = all(isinstance(m, torch.nn.Linear) for m in layers[0::2]) and len(layers) % 2 == 1
    if not linear_ok or len(activations) > 1 or not activations <= set(_ACTIVATION_OF_MODULE):
        raise BadInputError("model: expected Linear, act, Linear, ..., Linear with one of ReLU, Tanh, SiLU, Softplus")
    for m in layers[1::2]:
        if isinstance(m, torch.nn.Softplus) and (m.beta != 1 or m.threshold != 20):
            raise BadInputError("model: Softplus must have torch's defaults beta=1, threshold=20")
    activation = _ACTIVATION_OF_MODULE[activations.pop()] if activations else Activation.RELU
    return mlp_from_state_dict(model.state_dict(), activation)


def mlp_to_torch(mlp: Mlp, dtype: "torch.dtype | None" = None) -> "torch.nn.Sequential":
    """A torch ``nn.Sequential`` with ``mlp``'s weights (float64 unless ``dtype`` says otherwise)."""
    import torch

    dtype = dtype or torch.float64
    sizes = mlp.layer_sizes
    modules: list[torch.nn.Module] = []
    for i in range(len(sizes) - 1):
        modules.append(torch.nn.Linear(sizes[i], sizes[i + 1], dtype=dtype))
        if i + 2 < len(sizes):
            modules.append(getattr(torch.nn, _MODULE_OF_ACTIVATION[mlp.activation])())
    model = torch.nn.Sequential(*modules)
    state = {k: torch.from_numpy(np.ascontiguousarray(v)).to(dtype) for k, v in mlp.state_dict().items()}
    model.load_state_dict(state)
    return model


def _to_numpy(value: Any) -> np.ndarray:
    if hasattr(value, "detach"):
        value = value.detach().cpu().to(dtype=__import__("torch").float64).numpy()
    return np.asarray(value, dtype=np.float64)
