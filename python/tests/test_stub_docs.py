"""Every public class, method and function of the stub has a docstring, and it is the runtime
one (the Rust doc comment), so IDEs and help() say the same; `python tools/stub_docs.py`
regenerates them."""

import importlib.util
from pathlib import Path

import metampc._metampc as module

TOOL = Path(__file__).resolve().parents[1] / "tools" / "stub_docs.py"


def load_tool():
    spec = importlib.util.spec_from_file_location("stub_docs", TOOL)
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    return tool


def test_no_stub_docstring_is_missing_or_stale():
    tool = load_tool()
    found = tool.problems(module, tool.STUB.read_text())
    assert not found, "run `python tools/stub_docs.py` from python/:\n" + "\n".join(found)


def test_the_check_fails_on_a_missing_or_changed_docstring():
    tool = load_tool()
    text = tool.STUB.read_text()
    stale = text.replace('"""Mean squared error."""', '"""Something else."""', 1)
    assert "Loss.mse: the stub's docstring differs from the runtime one" in tool.problems(module, stale)
    assert tool.rewrite(module, stale) == text
