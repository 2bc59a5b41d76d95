"""Keeps the docstrings of ``metampc/_metampc.pyi`` equal to the extension's runtime docs.

The Rust doc comments are the one source: pyo3 turns them into ``__doc__``, and this script
copies each into the stub, so IDE hovers and static tools show what ``help()`` shows.
``python tools/stub_docs.py`` rewrites the stub; ``--check`` only reports what differs or what
falls short of the style, and what stubtest lets pass between the stub's classes and the
runtime's (an enumeration member only in the stub, a runtime member without docs, a `Members:`
section that disagrees with the runtime members); the test suite runs that.

The style is pydantic-core's: a summary, then indented sections. Every callable that takes
arguments has ``Arguments:`` naming each of them (a class documents its constructor's) and
``Raises:`` naming the exceptions; every callable that returns something other than ``None``
or an instance of its own class has ``Returns:``; an enumeration lists its ``Members:``.
"""

from __future__ import annotations

import ast
import builtins
import re
import inspect
import sys
from pathlib import Path
from typing import Any

STUB = Path(__file__).resolve().parents[1] / "metampc" / "_metampc.pyi"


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


def rewrite(module: Any, text: str) -> str:
    """``text`` with every docstring set to the runtime one."""
    lines = text.split("\n")
    edits: list[tuple[int, int, list[str]]] = []  # (first line, last line, replacement), 0-based inclusive
    for owner, node in _targets(ast.parse(text)):
        doc = runtime_doc(module, owner, node.name)
        if doc is None:
            continue
        first = node.body[0]
        indent = " " * (node.col_offset + 4)
        literal = _literal(doc, indent).split("\n")
        if _existing(node) is not None:
            end = first.end_lineno or first.lineno
            edits.append((first.lineno - 1, end - 1, literal))
        elif isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) and first.value.value is Ellipsis:
            # `def f(...) -> T: ...` (or `class C: ...`): the body becomes the docstring.
            row = first.lineno - 1
            head = lines[row][: first.col_offset].rstrip()
            edits.append((row, row, [head] + literal))
        else:
            # A class with members: the docstring goes before the first one.
            row = node.body[0].lineno - 1
            while row > node.lineno and lines[row - 1].lstrip().startswith("@"):
                row -= 1
            edits.append((row, row - 1, literal))
    for first_row, last_row, new in sorted(edits, key=lambda e: e[0], reverse=True):
        lines[first_row : last_row + 1] = new
    return "\n".join(lines)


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
            members = [
                s.target.id
                for s in node.body
                if isinstance(s, ast.AnnAssign)
                and isinstance(s.target, ast.Name)
                and isinstance(s.annotation, ast.Subscript)
                and isinstance(s.annotation.value, ast.Name)
                and s.annotation.value.id == "ClassVar"
            ]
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


def main() -> int:
    import metampc._metampc as module

    text = STUB.read_text()
    if "--check" in sys.argv[1:]:
        found = problems(module, text) + member_problems(module, text) + style_problems(text)
        found += package_style_problems()
        print("\n".join(found) or "stub docstrings are up to date and in style")
        return 1 if found else 0
    STUB.write_text(rewrite(module, text))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
