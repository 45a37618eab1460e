"""Modules and functions stay short enough to read, in the packages that carry the numerics
and the runs: ``closedloop``, ``study``, ``mpc``, ``model`` and ``integrate``.

* A module has at most :data:`MODULE_LINES` lines.
* A function or method has at most :data:`FUNCTION_LINES` lines, from its ``def`` to its
  last line (its decorators not counted, its docstring counted). A function compiled by
  numba (decorated ``@njit`` or ``@jit``, bare, called or as ``numba.njit``) is exempt: it
  is one loop nest that compiled code runs, and splitting it would change what numba
  compiles.
* :data:`LONG_FUNCTIONS` lists the functions allowed to be longer for now, each with its
  length today, which it may not exceed; an entry that fits the limit again must go.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("closedloop", "study", "mpc", "model", "integrate")

MODULE_LINES = 400
FUNCTION_LINES = 60

#: ``"path:qualified name"`` -> its length in lines today. Each assembles one whole QP of
#: the MPC in one pass (its variables, constraints and cost terms in the order the QP is
#: stacked); splitting them is work for the MPC's own bit-identity checks, not a change to
#: make in passing.
LONG_FUNCTIONS = {
    "ccdmpc/mpc/direct_qp.py:DirectClarabelMPC.solve": 89,  # the oracle QP, assembled
    "ccdmpc/mpc/problem.py:CentralizedMPC._build": 76,  # the DPP problem's declaration
    "ccdmpc/mpc/sparse_hold.py:solve_sparse_hold": 96,  # the sparse exact-hold QP
}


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


def test_no_module_is_too_long():
    long = {str(p.relative_to(ROOT)): n for p in package_modules()
            if (n := len(p.read_text().splitlines())) > MODULE_LINES}
    assert not long, f"modules over {MODULE_LINES} lines: {long}"


def test_no_function_is_too_long():
    lengths = function_lengths()
    long = {name: n for name, n in lengths.items()
            if n > LONG_FUNCTIONS.get(name, FUNCTION_LINES)}
    assert not long, f"functions over {FUNCTION_LINES} lines (or longer than listed): {long}"


def test_the_long_functions_listed_are_still_long():
    lengths = function_lengths()
    stale = {name: lengths.get(name) for name in LONG_FUNCTIONS
             if lengths.get(name, 0) <= FUNCTION_LINES}
    assert not stale, f"drop from LONG_FUNCTIONS (gone, or within the limit): {stale}"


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
