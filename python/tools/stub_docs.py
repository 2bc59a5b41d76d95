"""Keeps the docstrings of ``metampc/_metampc.pyi`` equal to the extension's runtime docs.

The Rust doc comments are the one source: pyo3 turns them into ``__doc__``, and this script
copies each into the stub, so IDE hovers and static tools show what ``help()`` shows.
``python tools/stub_docs.py`` rewrites the stub; ``--check`` only reports what differs (the
test suite runs that).
"""

from __future__ import annotations

import ast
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


def main() -> int:
    import metampc._metampc as module

    text = STUB.read_text()
    if "--check" in sys.argv[1:]:
        found = problems(module, text)
        print("\n".join(found) or "stub docstrings are up to date")
        return 1 if found else 0
    STUB.write_text(rewrite(module, text))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
