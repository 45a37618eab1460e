"""Modules and functions stay short enough to read.

* A module of ``ccdmpc/`` or ``problems/`` has at most :data:`MODULE_LINES` lines.
* A function or method of the packages that carry the numerics and the runs
  (``closedloop``, ``study``, ``mpc``, ``model`` and ``integrate``) has at most
  :data:`FUNCTION_LINES` lines, from its ``def`` to its last line (its decorators not
  counted, its docstring counted). A function compiled by numba (decorated ``@njit`` or
  ``@jit``, bare, called or as ``numba.njit``) is exempt: it is one loop nest that compiled
  code runs, and splitting it would change what numba compiles.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("closedloop", "study", "mpc", "model", "integrate")

MODULE_LINES = 400
FUNCTION_LINES = 60

def package_modules() -> list[Path]:
    return sorted(p for package in PACKAGES for p in (ROOT / "ccdmpc" / package).rglob("*.py")
                  if "__pycache__" not in p.parts)


def compiled_by_numba(node: ast.FunctionDef) -> bool:
    """Whether a decorator of ``node`` is numba's ``njit`` or ``jit``."""
    for decorator in node.decorator_list:
        target = decorator.func if isinstance(decorator, ast.Call) else decorator
        name = target.attr if isinstance(target, ast.Attribute) else getattr(target, "id", "")
        if name in ("njit", "jit"):
            return True
    return False


def functions(tree: ast.AST):
    """``(qualified name, node)`` of every function and method, nested ones included."""
    def visit(node, prefix):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                yield f"{prefix}{child.name}", child
                yield from visit(child, f"{prefix}{child.name}.")
            elif isinstance(child, ast.ClassDef):
                yield from visit(child, f"{prefix}{child.name}.")
            else:
                yield from visit(child, prefix)

    yield from visit(tree, "")


def function_lengths() -> dict[str, int]:
    """``"path:qualified name"`` -> lines, for every function that numba does not compile."""
    out = {}
    for path in package_modules():
        for name, node in functions(ast.parse(path.read_text())):
            if not compiled_by_numba(node):
                out[f"{path.relative_to(ROOT)}:{name}"] = node.end_lineno - node.lineno + 1
    return out


def all_modules() -> list[Path]:
    return sorted(p for folder in ("ccdmpc", "problems") for p in (ROOT / folder).rglob("*.py")
                  if "__pycache__" not in p.parts)


def test_no_module_is_too_long():
    long = {str(p.relative_to(ROOT)): n for p in all_modules()
            if (n := len(p.read_text().splitlines())) > MODULE_LINES}
    assert not long, f"modules over {MODULE_LINES} lines: {long}"


def test_no_function_is_too_long():
    lengths = function_lengths()
    long = {name: n for name, n in lengths.items() if n > FUNCTION_LINES}
    assert not long, f"functions over {FUNCTION_LINES} lines: {long}"


@pytest.mark.parametrize("source, exempt", [
    ("@numba.njit(cache=True)\ndef f():\n    pass\n", True),
    ("@njit\ndef f():\n    pass\n", True),
    ("@numba.jit(nopython=True)\ndef f():\n    pass\n", True),
    ("@numba.cfunc('void()')\ndef f():\n    pass\n", False),
    ("@property\ndef f(self):\n    pass\n", False),
])
def test_numba_functions_are_told_by_their_decorator(source, exempt):
    (node,) = ast.parse(source).body
    assert compiled_by_numba(node) is exempt


def test_qualified_names_name_methods_and_nested_functions():
    tree = ast.parse("class A:\n    def f(self):\n        def g():\n            pass\n"
                     "def h():\n    pass\n")
    assert [name for name, _ in functions(tree)] == ["A.f", "A.f.g", "h"]


def test_a_long_function_is_measured_from_def_to_its_last_line():
    source = "@property\ndef f(self):\n" + "    x = 1\n" * 70
    (name, node), = functions(ast.parse(source))
    assert node.end_lineno - node.lineno + 1 == 71 > FUNCTION_LINES
