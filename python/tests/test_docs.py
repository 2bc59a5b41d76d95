"""Every public class, method, property and function of the package has a docstring."""

import inspect

import metampc
import metampc.envs
import metampc.interop
import metampc.plot


def undocumented():
    missing, checked = [], 0
    for name in metampc.__all__:
        obj = getattr(metampc, name)
        if name.startswith("_") or not (inspect.isclass(obj) or callable(obj)):
            continue
        if not (obj.__doc__ or "").strip():
            missing.append(name)
        if inspect.isclass(obj) and not issubclass(obj, BaseException):
            for attr, member in vars(obj).items():
                if attr.startswith("_") or isinstance(member, obj):  # enum members are instances
                    continue
                checked += 1
                if not (getattr(member, "__doc__", None) or "").strip():
                    missing.append(f"{name}.{attr}")
    for module in (metampc.envs, metampc.interop, metampc.plot):
        for name, obj in vars(module).items():
            if name.startswith("_") or getattr(obj, "__module__", None) != module.__name__:
                continue
            if (inspect.isfunction(obj) or inspect.isclass(obj)) and not (obj.__doc__ or "").strip():
                missing.append(f"{module.__name__}.{name}")
    return missing, checked


def test_everything_public_is_documented():
    missing, checked = undocumented()
    assert checked > 200, checked
    assert missing == []
