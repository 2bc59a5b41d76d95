"""The stub is the one `python tools/stubgen.py` writes from the runtime and the Rust bindings'
types, so every public class, method and function has its runtime docstring (the Rust doc
comment) and IDEs and help() say the same. Every docstring, the stub's and the pure-Python
modules', documents its arguments, returns, raised errors and members (the tool's module docs
say the rules)."""

import importlib.util
import types
from pathlib import Path

import metampc._metampc as module

TOOL = Path(__file__).resolve().parents[1] / "tools" / "stubgen.py"


def load_tool():
    spec = importlib.util.spec_from_file_location("stubgen", TOOL)
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    return tool


def test_the_committed_stub_is_the_generated_one():
    tool = load_tool()
    text, found = tool.generate(module)
    assert not found, "\n".join(found)
    assert text == tool.STUB.read_text(), "run `python tools/stubgen.py` from python/"


def test_no_stub_docstring_is_missing_or_stale():
    tool = load_tool()
    found = tool.problems(module, tool.STUB.read_text())
    assert not found, "run `python tools/stubgen.py` from python/:\n" + "\n".join(found)


def test_the_check_fails_on_a_missing_or_changed_docstring():
    tool = load_tool()
    text = tool.STUB.read_text()
    stale = text.replace('"""Mean squared error."""', '"""Something else."""', 1)
    assert "Loss.mse: the stub's docstring differs from the runtime one" in tool.problems(module, stale)
    assert tool.generate(module)[0] == text


def test_every_docstring_is_in_style():
    tool = load_tool()
    found = tool.style_problems(tool.STUB.read_text())
    assert not found, "document these in the Rust source, then run `python tools/stubgen.py`:\n" + "\n".join(found)


def test_the_python_modules_are_in_the_same_style():
    tool = load_tool()
    found = tool.package_style_problems()
    assert not found, "\n".join(found)


def test_the_style_check_fails_on_an_undocumented_argument_or_section():
    tool = load_tool()
    text = tool.STUB.read_text()
    # Drop the documentation of Mlp.forward's only argument, and of Mlp.loss's errors.
    no_arg = text.replace("            x: Inputs of shape `(batch, input_dim)`, in the network's dtype.\n", "", 1)
    assert "Mlp.forward: `Arguments:` does not document x" in tool.style_problems(no_arg)
    head, sep, tail = text.partition("def loss(self")
    no_raises = head + sep + tail.replace("        Raises:\n", "        Notes:\n", 1)
    assert "Mlp.loss: no `Raises:` section" in tool.style_problems(no_raises)
    # An enumeration must list its members; a class its constructor's arguments.
    no_member = text.replace("        TANH: `tanh(z)`.\n", "", 1)
    assert "Activation: `Members:` does not list TANH" in tool.style_problems(no_member)
    renamed = text.replace("        layer_sizes: Widths, input first: `[8, 64", "        sizes: Widths, input first: `[8, 64", 1)
    problems = tool.style_problems(renamed)
    assert "Mlp: `Arguments:` does not document layer_sizes" in problems
    assert "Mlp: `Arguments:` documents sizes, which the signature lacks" in problems


def test_the_stub_and_runtime_classes_have_the_same_documented_members():
    tool = load_tool()
    found = tool.member_problems(module, tool.STUB.read_text())
    assert not found, "\n".join(found)


def test_the_member_check_fails_where_stubtest_does_not():
    """An enumeration member only in the stub, a runtime member without docs, and a runtime
    `Members:` section that disagrees with the members, which stubtest lets pass."""
    import types

    tool = load_tool()
    text = tool.STUB.read_text()
    extra = text.replace("    AUTO: ClassVar[QpForm]\n", "    AUTO: ClassVar[QpForm]\n    BOGUS: ClassVar[QpForm]\n", 1)
    assert extra != text
    assert "QpForm.BOGUS: a member in the stub, not at runtime" in tool.member_problems(module, extra)

    class Color:
        """A color.

        Members:
            RED: Red.
            BLUE: Blue, gone at runtime.
        """

        def shade(self) -> None:
            pass

    Color.RED = Color()
    Color.GREEN = Color()
    fake = types.SimpleNamespace(Color=Color)
    stub = "class Color:\n    RED: ClassVar[Color]\n    GREEN: ClassVar[Color]\n"
    found = tool.member_problems(fake, stub)
    assert "Color: the runtime `Members:` does not document GREEN" in found
    assert "Color: the runtime `Members:` lists BLUE, which are not members" in found
    assert "Color.shade: no runtime docstring (document it in the Rust source)" in found


def test_a_member_without_a_stub_type_fails_the_check():
    """A member added at runtime (in Rust) without a type in the class's `_stub_types`, or with
    a type whose parameters are not the runtime's, is reported and left out of the stub."""
    tool = load_tool()

    class Color:
        """A color."""

        _stub_types = [("shade", "(amount: float) -> Color"), ("mix", "(color: Color) -> Color")]

        def shade(self, amount: float = 0.5) -> "Color":
            """Darker."""
            return self

        def mix(self, other: "Color") -> "Color":
            """Mixed."""
            return other

        def tint(self) -> None:
            """Lighter."""

    text, found = tool.generate(types.SimpleNamespace(__all__=["Color"], Color=Color))
    assert "Color.tint: no stub type (add one to the class's `_stub_types` in the Rust source)" in found
    assert "Color.mix: the stub type names (color), the runtime (other)" in found
    assert "    def shade(self, amount: float = 0.5) -> Color:" in text
    assert "def tint" not in text and "def mix" not in text
