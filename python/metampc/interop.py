"""PyTorch interop: an ``Mlp`` from a torch ``nn.Sequential``, its state_dict or a checkpoint file, and back.

The parameter layouts are identical (metampc stores exactly the state_dict order), so the
conversion is a copy: into a float64 ``Mlp`` by default, or a float32 one with
``dtype="float32"`` (a float32 model's weights then arrive unrounded: they are widened to
float64, which is exact, and narrowed back by ``Mlp.astype``, also exact). torch is imported
lazily: metampc itself does not need it.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any, Mapping

import numpy as np

from metampc._metampc import Activation, BadInputError, Dtype, MetampcIOError, Mlp, WeightsFileError

if TYPE_CHECKING:
    import torch

_ACTIVATION_OF_MODULE = {"ReLU": Activation.RELU, "Tanh": Activation.TANH, "SiLU": Activation.SILU, "Softplus": Activation.SOFTPLUS}
_MODULE_OF_ACTIVATION = {v: k for k, v in _ACTIVATION_OF_MODULE.items()}


_COMMON_PREFIXES = ("module.", "model.", "net.", "network.", "mlp.")
_CHECKPOINT_KEYS = ("model_state_dict", "state_dict", "model")


def mlp_from_state_dict(
    state_dict: Mapping[str, Any],
    activation: Activation | str = Activation.RELU,
    prefix: str | None = None,
    dtype: Dtype | str | None = None,
) -> Mlp:
    """An ``Mlp`` from a state_dict of ``nn.Sequential(Linear, act, ..., Linear)``.

    Keys are ``"0.weight"``, ``"0.bias"``, ``"2.weight"``, ... (linear layers at even indices),
    each under a module prefix: ``"net."`` for a module that holds the Sequential as
    ``self.net``.

    Arguments:
        state_dict: Names to tensors (torch tensors on any device, numpy arrays or nested
            lists), weights ``(out, in)`` and biases ``(out,)``.
        activation: The hidden activation the network used (a state_dict does not say).
            Default ``Activation.RELU``.
        prefix: The module prefix of every key. Default: the common prefix of all keys when it
            is a run of ``module.`` (DataParallel), ``model.``, ``net.``, ``network.`` or
            ``mlp.`` (e.g. ``module.net.``), else none.
        dtype: The ``Mlp``'s ``Dtype`` or its name. Default float64. float32 weights arrive
            exactly in either; float64 ones round to nearest into float32.

    Returns:
        The ``Mlp``, its weights converted to ``dtype``.

    Raises:
        BadInputError: If a key does not fit (naming it), a layer is missing, or a tensor has
            the wrong shape (naming its key).
        ConfigurationError: If ``activation`` or ``dtype`` is unknown.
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
    mlp = Mlp.from_params(sizes, np.concatenate(params), activation)
    return mlp if dtype is None else mlp.astype(dtype)


def load_torch(
    path: str | os.PathLike[str],
    activation: Activation | str = Activation.RELU,
    prefix: str | None = None,
    dtype: Dtype | str | None = None,
) -> Mlp:
    """An ``Mlp`` from a ``.pt``/``.pth`` file saved by ``torch.save``. The file is read with
    ``weights_only=True``, so no code in it runs; torch is imported only here.

    Arguments:
        path: The file: a state_dict, or a dict holding one under ``model_state_dict``,
            ``state_dict`` or ``model`` (a training checkpoint).
        activation: The hidden activation the network used. Default ``Activation.RELU``.
        prefix: The module prefix of the keys, as for ``mlp_from_state_dict``. Default
            detected.
        dtype: The ``Mlp``'s ``Dtype`` or its name, as for ``mlp_from_state_dict``. Default
            float64.

    Returns:
        The ``Mlp``.

    Raises:
        MetampcIOError: If there is no such file.
        WeightsFileError: If torch cannot read it, or it holds no state_dict.
        BadInputError: If the state_dict is not that of an ``nn.Sequential`` of Linear layers.
        ConfigurationError: If ``activation`` or ``dtype`` is unknown.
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
    return mlp_from_state_dict(loaded, activation, prefix, dtype)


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


def mlp_from_torch(model: "torch.nn.Module", dtype: Dtype | str | None = None) -> Mlp:
    """An ``Mlp`` with the architecture and weights of a torch module.

    Arguments:
        model: An ``nn.Sequential(Linear, act, Linear, act, ..., Linear)`` with one activation
            type among ReLU, Tanh, SiLU and Softplus (torch's default beta and threshold).
        dtype: The ``Mlp``'s ``Dtype`` or its name. Default float64 (whatever the model's
            dtype). ``"float32"`` makes a float32 model's twin without rounding a weight.

    Returns:
        The ``Mlp``, its weights converted to ``dtype``.

    Raises:
        BadInputError: If ``model`` is not such a Sequential.
        ConfigurationError: If ``dtype`` is unknown.
    """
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
    return mlp_from_state_dict(model.state_dict(), activation, dtype=dtype)


def mlp_to_torch(mlp: Mlp, dtype: "torch.dtype | None" = None) -> "torch.nn.Sequential":
    """A torch ``nn.Sequential(Linear, act, ..., Linear)`` with ``mlp``'s architecture and weights.

    Arguments:
        mlp: The network.
        dtype: The module's dtype. Default the network's, ``torch.float32`` for a float32
            ``Mlp`` and ``torch.float64`` otherwise (bitwise the same weights either way).

    Returns:
        The module, on the CPU.

    Raises:
        TypeError: If ``dtype`` is not a torch floating dtype.
    """
    import torch

    dtype = dtype or (torch.float32 if mlp.dtype == Dtype.FLOAT32 else torch.float64)
    if not (isinstance(dtype, torch.dtype) and dtype.is_floating_point):
        raise TypeError(f"dtype: expected a torch floating dtype, got {dtype!r}")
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
