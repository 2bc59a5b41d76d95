"""PyTorch interop: an ``Mlp`` from a torch ``nn.Sequential`` (or its state_dict) and back.

The parameter layouts are identical (metampc stores exactly the state_dict order), so the
conversion is a copy, in float64. torch is imported lazily: metampc itself does not need it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Mapping

import numpy as np

from metampc._metampc import Activation, BadInputError, Mlp

if TYPE_CHECKING:
    import torch

_ACTIVATION_OF_MODULE = {"ReLU": Activation.RELU, "Tanh": Activation.TANH, "SiLU": Activation.SILU, "Softplus": Activation.SOFTPLUS}
_MODULE_OF_ACTIVATION = {v: k for k, v in _ACTIVATION_OF_MODULE.items()}


def mlp_from_state_dict(state_dict: Mapping[str, Any], activation: Activation | str = Activation.RELU) -> Mlp:
    """An ``Mlp`` from a state_dict of ``nn.Sequential(Linear, act, ..., Linear)``.

    Keys must be ``"0.weight"``, ``"0.bias"``, ``"2.weight"``, ... (linear layers at even indices).
    """
    weights = sorted((int(k.split(".")[0]), k) for k in state_dict if k.endswith(".weight"))
    if not weights:
        raise BadInputError("state_dict: no '<index>.weight' entries")
    sizes: list[int] = []
    params: list[np.ndarray] = []
    for position, (index, key) in enumerate(weights):
        if index != 2 * position:
            raise BadInputError(f"state_dict: expected linear layers at indices 0, 2, 4, ...; found {key!r}")
        w = _to_numpy(state_dict[key])
        b = _to_numpy(state_dict[f"{index}.bias"])
        if w.ndim != 2 or b.shape != (w.shape[0],):
            raise BadInputError(f"{key}: expected shapes (out, in) and (out,), got {w.shape} and {b.shape}")
        if position == 0:
            sizes.append(w.shape[1])
        elif w.shape[1] != sizes[-1]:
            raise BadInputError(f"{key}: expected shape ({w.shape[0]}, {sizes[-1]}), got {w.shape}")
        sizes.append(w.shape[0])
        params += [w.reshape(-1), b]
    return Mlp.from_params(sizes, np.concatenate(params), activation)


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
