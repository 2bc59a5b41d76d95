"""Writes ``metampc/_metampc.pyi``, the stub of the extension module, from the module itself.

The runtime gives every name, each class's members (methods, static methods, properties and
whether they can be set, enumeration members), each callable's parameters with their kinds and
defaults (pyo3 writes them from ``#[pyo3(signature)]``), the exception classes with their bases,
and every docstring (the Rust doc comments). The types, which the runtime does not know, come
from the Rust bindings, next to each binding: each class's ``_stub_*`` class attributes and the
module's ``_stub_types`` (``python/src/stub.rs`` says their format). So a Rust member, default or
doc comment reaches the stub without being restated, and one without a type fails the check.

``python tools/stubgen.py`` writes the stub; ``--check`` (the test suite's) reports where the
committed stub differs from what would be written, a member without a type, a type whose
parameters are not the runtime's, a docstring that falls short of the style, and what stubtest
lets pass between the stub's classes and the runtime's (an enumeration member only in the stub,
a runtime member without docs, a `Members:` section that disagrees with the runtime members).

The style is pydantic-core's: a summary, then indented sections. Every callable that takes
arguments has ``Arguments:`` naming each of them (a class documents its constructor's) and
``Raises:`` naming the exceptions; every callable that returns something other than ``None``
or an instance of its own class has ``Returns:``; an enumeration lists its ``Members:``.
"""

from __future__ import annotations

import ast
import builtins
import difflib
import inspect
import re
import sys
import types
from pathlib import Path
from typing import Any

STUB = Path(__file__).resolve().parents[1] / "metampc" / "_metampc.pyi"

HEADER = '''"""Type stubs of the Rust extension module ``metampc._metampc``, written by
``python tools/stubgen.py`` from the module and the types in its Rust bindings: do not edit."""

import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any, ClassVar, final

import numpy as np
import numpy.typing as npt
'''

# The stub's own names for the types the bindings' `_stub_*` entries use more than once.
ALIASES = '''_ArrayLike = npt.ArrayLike
_F64Array = npt.NDArray[np.float64]
_FloatArray = npt.NDArray[np.float32] | npt.NDArray[np.float64]
_LossLike = Loss | str
_ActivationLike = Activation | str
_DtypeLike = Dtype | str
_Config = Mapping[str, Any]
_Progress = bool | Callable[[str, int, int, dict[str, float]], object] | None
'''

WIDTH = 120
# `Py_TPFLAGS_BASETYPE`: the class can be subclassed, so the stub does not mark it `@final`.
BASETYPE = 1 << 10


def _documented(name: str) -> bool:
    return not name.startswith("_")


def runtime_doc(module: Any, owner: str | None, name: str) -> str | None:
    """The cleaned ``__doc__`` of ``module.name`` or ``module.owner.name``."""
    obj = getattr(module, owner) if owner else module
    attr = inspect.getattr_static(obj, name, None) if owner else getattr(obj, name, None)
    if isinstance(attr, (staticmethod, classmethod)):
        attr = attr.__func__
    doc = getattr(attr, "__doc__", None)
    return inspect.cleandoc(doc) if doc else None


def _targets(tree: ast.Module) -> list[tuple[str | None, ast.ClassDef | ast.FunctionDef]]:
    out: list[tuple[str | None, ast.ClassDef | ast.FunctionDef]] = []
    for node in tree.body:
        if isinstance(node, (ast.ClassDef, ast.FunctionDef)) and _documented(node.name):
            out.append((None, node))
            if isinstance(node, ast.ClassDef):
                out += [(node.name, sub) for sub in node.body if isinstance(sub, ast.FunctionDef) and _documented(sub.name)]
    return out


def _existing(node: ast.ClassDef | ast.FunctionDef) -> str | None:
    first = node.body[0]
    if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) and isinstance(first.value.value, str):
        return inspect.cleandoc(first.value.value)
    return None


def _literal(doc: str, indent: str) -> str:
    body = doc.replace("\\", "\\\\").replace('"""', '\\"\\"\\"')
    lines = body.split("\n")
    if len(lines) == 1:
        return f'{indent}"""{body}"""'
    return f'{indent}"""' + lines[0] + "\n" + "\n".join((indent + l) if l else "" for l in lines[1:]) + f'\n{indent}"""'


def problems(module: Any, text: str) -> list[str]:
    """What differs between the stub's docstrings and the runtime docs."""
    out = []
    for owner, node in _targets(ast.parse(text)):
        where = f"{owner}.{node.name}" if owner else node.name
        want = runtime_doc(module, owner, node.name)
        if want is None:
            out.append(f"{where}: no runtime docstring (document it in the Rust source)")
        elif _existing(node) != want:
            out.append(f"{where}: the stub's docstring differs from the runtime one")
    return out


SECTIONS = ("Arguments", "Returns", "Raises", "Members", "Attributes")
METAMPC_EXCEPTIONS = {
    "MetampcError",
    "BadInputError",
    "ConfigurationError",
    "SolverError",
    "CasadiShapeError",
    "CasadiFreeSymbolsError",
    "WeightsFileError",
    "MetampcIOError",
}


def _is_exception(name: str) -> bool:
    """One of metampc's exceptions, or a builtin one."""
    builtin = getattr(builtins, name, None)
    return name in METAMPC_EXCEPTIONS or (isinstance(builtin, type) and issubclass(builtin, BaseException))


def sections(doc: str) -> dict[str, list[str]]:
    """The docstring's sections: header name to the names its entries document (``name:``)."""
    out: dict[str, list[str]] = {}
    current: list[str] | None = None
    for line in doc.split("\n"):
        header = line.strip()[:-1] if line.strip().endswith(":") else None
        if header in SECTIONS and not line.startswith(" "):
            current = out.setdefault(header, [])
        elif current is not None and line.startswith("    ") and not line.startswith("     "):
            entry = re.match(r"\s{4}([A-Za-z_][A-Za-z0-9_.]*)(\s*\(.*?\))?:", line)
            if entry:
                current.append(entry.group(1))
        elif line and not line.startswith(" "):
            current = None
    return out


def _parameters(node: ast.FunctionDef) -> list[str]:
    args = node.args
    names = [a.arg for a in args.posonlyargs + args.args + args.kwonlyargs]
    names += [a.arg for a in (args.vararg, args.kwarg) if a is not None]
    return [n for n in names if n not in ("self", "cls")]


def _is_property(node: ast.FunctionDef) -> bool:
    return any(
        (isinstance(d, ast.Name) and d.id == "property") or (isinstance(d, ast.Attribute) and d.attr == "setter")
        for d in node.decorator_list
    )


def _returns(node: ast.FunctionDef, owner: str | None) -> bool:
    ret = node.returns
    if ret is None or (isinstance(ret, ast.Constant) and ret.value is None):
        return False
    return not (isinstance(ret, ast.Name) and ret.id == owner)


def _check_callable(where: str, doc: str, params: list[str], returns: bool) -> list[str]:
    found = sections(doc)
    out = []
    if params:
        documented = found.get("Arguments", [])
        missing = [p for p in params if p not in documented]
        extra = [p for p in documented if p not in params]
        if missing:
            out.append(f"{where}: `Arguments:` does not document {', '.join(missing)}")
        if extra:
            out.append(f"{where}: `Arguments:` documents {', '.join(extra)}, which the signature lacks")
        raises = found.get("Raises", [])
        if not raises:
            out.append(f"{where}: no `Raises:` section")
        unknown = [r for r in raises if not _is_exception(r)]
        if unknown:
            out.append(f"{where}: `Raises:` names {', '.join(unknown)}, which is not an exception of the module")
    if returns and "Returns" not in found:
        out.append(f"{where}: no `Returns:` section")
    return out


def style_problems(text: str) -> list[str]:
    """What falls short of the docstring style (see the module docs) in the stub ``text``."""
    out = []
    for owner, node in _targets(ast.parse(text)):
        where = f"{owner}.{node.name}" if owner else node.name
        doc = _existing(node) or ""
        if isinstance(node, ast.ClassDef):
            members = _stub_members(node)
            listed = sections(doc).get("Members", [])
            missing = [m for m in members if m not in listed]
            if missing:
                out.append(f"{where}: `Members:` does not list {', '.join(missing)}")
            constructors = [s for s in node.body if isinstance(s, ast.FunctionDef) and s.name in ("__new__", "__init__")]
            new = constructors[0] if constructors else None
            if new is not None:
                out += _check_callable(where, doc, _parameters(new), False)
        elif not _is_property(node):
            out += _check_callable(where, doc, _parameters(node), _returns(node, owner))
    return out


PACKAGE_MODULES = [STUB.parent / f"{name}.py" for name in ("__init__", "casadi", "envs", "interop", "plot", "progress", "sweep")]


def package_style_problems() -> list[str]:
    """``style_problems`` of the package's pure-Python modules, their own docstrings."""
    return [f"{path.stem}.{p}" for path in PACKAGE_MODULES for p in style_problems(path.read_text())]


def _stub_members(node: ast.ClassDef) -> list[str]:
    """The enumeration members a stub class declares (``NAME: ClassVar[...]``)."""
    return [
        s.target.id
        for s in node.body
        if isinstance(s, ast.AnnAssign)
        and isinstance(s.target, ast.Name)
        and isinstance(s.annotation, ast.Subscript)
        and isinstance(s.annotation.value, ast.Name)
        and s.annotation.value.id == "ClassVar"
    ]


def runtime_members(cls: type) -> list[str]:
    """The members of a runtime enumeration: its public class attributes that are instances of it."""
    return [name for name, value in vars(cls).items() if not name.startswith("_") and isinstance(value, cls)]


def member_problems(module: Any, text: str) -> list[str]:
    """What stubtest lets pass between the stub's classes and the runtime ones: an enumeration
    member the stub declares that the runtime lacks, a runtime member (enumeration member,
    method or attribute) without documentation, and a ``Members:`` section that lists a name the
    runtime enumeration does not have or leaves one out. (A runtime name missing from the stub,
    or a stub function missing at runtime, is stubtest's.)"""
    out = []
    tree = ast.parse(text)
    for node in tree.body:
        if not isinstance(node, ast.ClassDef) or not _documented(node.name):
            continue
        cls = getattr(module, node.name, None)
        if not isinstance(cls, type):
            continue
        members = runtime_members(cls)
        out += [f"{node.name}.{m}: a member in the stub, not at runtime" for m in _stub_members(node) if m not in members]
        if members:
            listed = sections(inspect.cleandoc(cls.__doc__ or "")).get("Members", [])
            missing = [m for m in members if m not in listed]
            extra = [m for m in listed if m not in members]
            if missing:
                out.append(f"{node.name}: the runtime `Members:` does not document {', '.join(missing)}")
            if extra:
                out.append(f"{node.name}: the runtime `Members:` lists {', '.join(extra)}, which are not members")
        in_stub = {sub.name for sub in node.body if isinstance(sub, ast.FunctionDef)}
        for name, value in vars(cls).items():
            if name.startswith("_") or name in in_stub or name in members:
                continue
            if not (getattr(value, "__doc__", None) or "").strip() or getattr(value, "__doc__", None) == type(value).__doc__:
                out.append(f"{node.name}.{name}: no runtime docstring (document it in the Rust source)")
    return out




def _types(owner: Any) -> dict[str, str]:
    """The stub types an extension class (its ``_stub_*`` attributes) or the module gives."""
    if isinstance(owner, type):
        tables = [value for name, value in vars(owner).items() if name.startswith("_stub_")]
    else:
        tables = [getattr(owner, "_stub_types", {})]
    out: dict[str, str] = {}
    for table in tables:
        out.update(table.items() if isinstance(table, dict) else table)
    return out


def _default(value: Any) -> str:
    if value is Ellipsis:
        return "..."
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return repr(value)


def _runtime_parameters(obj: Any, bound: bool) -> list[inspect.Parameter] | None:
    """The parameters of the runtime signature, without ``self`` (``bound``), or None when the
    runtime keeps none (a slot such as ``__call__`` shows only ``*args, **kwargs``)."""
    try:
        params = list(inspect.signature(obj).parameters.values())
    except (ValueError, TypeError):
        return None
    if bound and params:
        params = params[1:]
    kinds = [p.kind for p in params]
    if kinds == [inspect.Parameter.VAR_POSITIONAL, inspect.Parameter.VAR_KEYWORD]:
        return None
    return params


def _signature(where: str, entry: str, runtime: list[inspect.Parameter] | None, first: str | None) -> tuple[str, str] | str:
    """``(parameters, return type)`` of a callable from its stub entry and runtime parameters,
    or what is wrong with the entry."""
    try:
        node = ast.parse(f"def f{entry}: ...").body[0]
    except SyntaxError:
        return f"{where}: the stub type `{entry}` is not `(name: T, ...) -> R`"
    assert isinstance(node, ast.FunctionDef)
    if node.returns is None:
        return f"{where}: the stub type `{entry}` has no return type"
    returns = ast.unparse(node.returns)
    head = [first] if first else []
    if runtime is None:  # a slot: the entry is the whole signature
        args = ast.unparse(node.args)
        return ", ".join(head + ([args] if args else [])), returns
    annotations = {a.arg: ast.unparse(a.annotation) for a in node.args.args if a.annotation is not None}
    named = [a.arg for a in node.args.args]
    if named != [p.name for p in runtime] or len(annotations) != len(named):
        return f"{where}: the stub type names ({', '.join(named)}), the runtime ({', '.join(p.name for p in runtime)})"
    out = list(head)
    star = False
    positional_only = [p for p in runtime if p.kind is p.POSITIONAL_ONLY]
    for p in runtime:
        if p.kind is p.KEYWORD_ONLY and not star:
            out.append("*")
        star = star or p.kind in (p.KEYWORD_ONLY, p.VAR_POSITIONAL)
        prefix = "*" if p.kind is p.VAR_POSITIONAL else "**" if p.kind is p.VAR_KEYWORD else ""
        text = f"{prefix}{p.name}: {annotations[p.name]}"
        if p.default is not p.empty:
            text += f" = {_default(p.default)}"
        out.append(text)
        if positional_only and p is positional_only[-1]:
            out.append("/")
    return ", ".join(out), returns


def _def(indent: str, name: str, params: str, returns: str, doc: str | None) -> list[str]:
    line = f"{indent}def {name}({params}) -> {returns}:"
    if len(line) + (0 if doc else 4) > WIDTH:
        lines = [f"{indent}def {name}("]
        lines += [f"{indent}    {p}," for p in _split(params)]
        lines.append(f"{indent}) -> {returns}:")
    else:
        lines = [line]
    if doc:
        return lines + _literal(doc, indent + "    ").split("\n")
    lines[-1] += " ..."
    return lines


def _split(params: str) -> list[str]:
    """The comma-separated parameters of ``params``, brackets respected."""
    out, depth, current = [], 0, ""
    for char in params:
        if char in "[(":
            depth += 1
        elif char in "])":
            depth -= 1
        if char == "," and depth == 0:
            out.append(current.strip())
            current = ""
        else:
            current += char
    return out + ([current.strip()] if current.strip() else [])


def _doc(obj: Any, name: str) -> str | None:
    """The cleaned runtime doc of a public member; none for a private or special one."""
    doc = getattr(obj, "__doc__", None)
    return inspect.cleandoc(doc) if doc and _documented(name) else None


def _class(cls: type, problems: list[str]) -> list[str]:
    name = cls.__name__
    lines = [] if cls.__flags__ & BASETYPE else ["@final"]
    lines.append(f"class {name}:")
    body: list[str] = []
    if cls.__doc__:
        body += _literal(inspect.cleandoc(cls.__doc__), "    ").split("\n")
    members = runtime_members(cls)
    body += [f"    {m}: ClassVar[{name}]" for m in members]
    table = _types(cls)
    for member in vars(cls):
        if _documented(member) and member not in members and member not in table:
            problems.append(f"{name}.{member}: no stub type (add one to the class's `_stub_types` in the Rust source)")
    for member, entry in table.items():
        where = f"{name}.{member}"
        raw = vars(cls).get(member)
        if raw is None:
            problems.append(f"{where}: a stub type for a member the runtime lacks")
            continue
        if isinstance(raw, (types.GetSetDescriptorType, types.MemberDescriptorType, property)):
            settable = entry.startswith("mut ")
            kind = entry.removeprefix("mut ")
            doc = _doc(raw, member)
            body += ["    @property"] + _def("    ", member, "self", kind, doc)
            if settable:
                body += [f"    @{member}.setter"] + _def("    ", member, f"self, value: {kind}", "None", doc)
            continue
        # A static or class method's function (with its doc) is what the class attribute gives.
        function = getattr(cls, member)
        if member == "__new__":
            found = _signature(where, entry, _runtime_parameters(cls, False), "cls")
        elif isinstance(raw, staticmethod):
            body.append("    @staticmethod")
            found = _signature(where, entry, _runtime_parameters(function, False), None)
        elif isinstance(raw, classmethod) or type(raw).__name__ == "classmethod_descriptor":
            body.append("    @classmethod")
            found = _signature(where, entry, _runtime_parameters(function, False), "cls")
        else:
            found = _signature(where, entry, _runtime_parameters(raw, True), "self")
        if isinstance(found, str):
            problems.append(found)
            continue
        body += _def("    ", member, *found, _doc(function, member))
    return lines + (body or ["    ..."])


def _exception(cls: type) -> list[str]:
    bases = ", ".join(b.__name__ for b in cls.__bases__)
    doc = inspect.cleandoc(cls.__doc__ or "")
    return [f"class {cls.__name__}({bases}):"] + (_literal(doc, "    ").split("\n") if doc else ["    ..."])


def generate(module: Any) -> tuple[str, list[str]]:
    """The stub of ``module``, and what kept part of it from being written."""
    problems: list[str] = []
    names = list(module.__all__)
    table = _types(module)
    private = [n for n in table if n not in names]
    exceptions = [n for n in names if isinstance(getattr(module, n), type) and issubclass(getattr(module, n), BaseException)]
    # Each exception after its bases, so the tree reads top down.
    exceptions.sort(key=lambda n: len(getattr(module, n).__mro__))
    blocks = [HEADER.rstrip("\n")]
    blocks.append("\n".join(f"{n}: {type(getattr(module, n)).__name__}" for n in names if n.startswith("__")))
    blocks.append("__all__ = [\n" + "".join(f'    "{n}",\n' for n in names) + "]")
    blocks.append(ALIASES.rstrip("\n"))
    blocks += ["\n".join(_exception(getattr(module, n))) for n in exceptions]
    for name in [n for n in names if n not in exceptions and not n.startswith("__")] + private:
        value = getattr(module, name, None)
        if isinstance(value, type):
            blocks.append("\n".join(_class(value, problems)))
        elif callable(value):
            if name not in table:
                problems.append(f"{name}: no stub type (add it to `add_functions!` in the Rust source)")
                continue
            found = _signature(name, table[name], _runtime_parameters(value, False), None)
            if isinstance(found, str):
                problems.append(found)
                continue
            blocks.append("\n".join(_def("", name, *found, _doc(value, name))))
        else:
            problems.append(f"{name}: a module attribute the generator does not know how to write")
    return "\n\n".join(blocks) + "\n", problems


def main() -> int:
    import metampc._metampc as module

    text, found = generate(module)
    if "--check" not in sys.argv[1:]:
        STUB.write_text(text)
        print("\n".join(found))
        return 1 if found else 0
    committed = STUB.read_text()
    if committed != text:
        diff = difflib.unified_diff(committed.splitlines(), text.splitlines(), "committed", "generated", lineterm="")
        found.append("the stub differs from the generated one (run `python tools/stubgen.py`):\n" + "\n".join(list(diff)[:60]))
    found += member_problems(module, text) + style_problems(text) + package_style_problems()
    print("\n".join(found) or "the stub is up to date and in style")
    return 1 if found else 0


if __name__ == "__main__":
    raise SystemExit(main())
