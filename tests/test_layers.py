"""The package's layers run one way, modules keep their private names, and the framework
knows no particular problem.

Layers, from the ground up (a module may import its own package and lower layers only;
packages on one floor do not import each other)::

    graph, objectives, design, problem, dependencies
    model
    linearization, integrate
    mpc
    closedloop
    study
    results
    cli

``integrate`` is the plant and its integrators, beside the linearization: both build on the
model, neither on the other. ``problem`` is ccdmpc/problem.py, the problem contract;
``dependencies`` is ccdmpc/dependencies.py, the tested versions of scipy and cvxpy and the
checks of their private parts. Imports are read with :mod:`ast`, lazy ones (inside
functions) included.

Private names stay in their module: no module imports another's (``from m import _f``),
reads one through a module (``m._f``) or reads a private attribute of an object that it
does not define itself (``obj._name`` where ``obj`` is not ``self`` or ``cls`` and no class
or function of this module defines ``_name``; :func:`foreign_private_attributes`). A module
that needs another's internals gets a public view instead (``GraphModel.packed``, say);
:data:`PRIVATE_ATTRIBUTE_EXCEPTIONS` lists what is allowed all the same, and why.
"""

from __future__ import annotations

import ast
import io
import re
import tokenize
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "ccdmpc"

LAYERS = (
    ("graph", "objectives", "design", "problem", "dependencies"),
    ("model",),
    ("linearization", "integrate"),
    ("mpc",),
    ("closedloop",),
    ("study",),
    ("results",),
    ("cli",),
)
FLOOR = {unit: k for k, units in enumerate(LAYERS) for unit in units}


def unit_of(module: str) -> str:
    """``ccdmpc.study.store`` -> ``study``; ``ccdmpc.cli`` -> ``cli``; ``ccdmpc`` -> ``""``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def is_module(dotted: str) -> bool:
    """Whether ``dotted`` names a module or package of ccdmpc (not a name inside one)."""
    path = ROOT.joinpath(*dotted.split("."))
    return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()


def imports(source: str, name: str, is_package: bool = False):
    """Every ccdmpc import of module ``name``: ``(line, target module, imported names)``.

    ``from ccdmpc.x import y`` where ``y`` is a module counts as an import of ``ccdmpc.x.y``.
    """
    tree = ast.parse(source)
    package = name if is_package else name.rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name, ()) for a in node.names
                    if a.name.split(".")[0] == "ccdmpc"]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, *([base] if base else [])])
            if base.split(".")[0] != "ccdmpc":
                continue
            names = tuple(a.name for a in node.names)
            modules = [n for n in names if is_module(f"{base}.{n}")]
            if modules:
                out += [(node.lineno, f"{base}.{n}", ()) for n in modules]
            rest = tuple(n for n in names if n not in modules)
            if rest or not modules:
                out.append((node.lineno, base, rest))
    return out, tree


def private_attributes(tree: ast.AST, found) -> list[tuple[int, str]]:
    """``alias._name`` where ``alias`` is a ccdmpc module imported into this file."""
    aliases = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("ccdmpc"):
            for a in node.names:
                if is_module(f"{node.module}.{a.name}"):
                    aliases[a.asname or a.name] = f"{node.module}.{a.name}"
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("ccdmpc") and a.asname:
                    aliases[a.asname] = a.name
    return [(node.lineno, f"{aliases[node.value.id]}.{node.attr}")
            for node in ast.walk(tree)
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
            and node.value.id in aliases and _private(node.attr)]


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


#: ``(module, attribute)`` -> why a module may read that private attribute of an object
#: another module defines. Empty: every such read has a public name.
PRIVATE_ATTRIBUTE_EXCEPTIONS: dict[tuple[str, str], str] = {}


def defined_names(tree: ast.AST) -> set[str]:
    """The names a module defines for its own objects: its functions and classes (methods
    and nested ones too), what it assigns at module level or in a class body, and the
    attributes it sets on ``self`` or ``cls``."""
    names = set()
    scopes = [tree]
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
            if isinstance(node, ast.ClassDef):
                scopes.append(node)
        elif (isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store)
              and isinstance(node.value, ast.Name) and node.value.id in ("self", "cls")):
            names.add(node.attr)
    for scope in scopes:
        for statement in scope.body:
            if isinstance(statement, (ast.Assign, ast.AnnAssign, ast.AugAssign)):
                targets = getattr(statement, "targets", None) or [statement.target]
                names |= {n.id for t in targets for n in ast.walk(t) if isinstance(n, ast.Name)}
    return names


def foreign_private_attributes(tree: ast.AST, name: str) -> list[tuple[int, str]]:
    """``obj._name`` (read or written) where ``obj`` is not ``self`` or ``cls`` and this
    module defines no ``_name`` (:func:`defined_names`), less the listed exceptions."""
    own = defined_names(tree)
    return [(node.lineno, ast.unparse(node)) for node in ast.walk(tree)
            if isinstance(node, ast.Attribute) and _private(node.attr)
            and not (isinstance(node.value, ast.Name) and node.value.id in ("self", "cls"))
            and node.attr not in own and (name, node.attr) not in PRIVATE_ATTRIBUTE_EXCEPTIONS]


def violations(source: str, name: str, is_package: bool = False) -> list[str]:
    """Why module ``name`` (its ``source``) breaks the layering (empty: it does not)."""
    found, tree = imports(source, name, is_package)
    me = unit_of(name)
    out = []
    for line, target, names in found:
        there = unit_of(target)
        if there not in FLOOR or me not in FLOOR:
            if there and me and there != me:
                out.append(f"{name}:{line} imports {target}: a package outside the layers")
            continue
        if there != me and FLOOR[there] >= FLOOR[me]:
            out.append(f"{name}:{line} imports {target}: {me} (floor {FLOOR[me] + 1}) may not "
                       f"import {there} (floor {FLOOR[there] + 1})")
        for n in names:
            if _private(n) and target != name:
                out.append(f"{name}:{line} imports the private {target}.{n}")
    for line, dotted in private_attributes(tree, found):
        out.append(f"{name}:{line} uses the private {dotted}")
    for line, expression in foreign_private_attributes(tree, name):
        out.append(f"{name}:{line} uses the private attribute {expression}, which another "
                   "module defines")
    return out


def package_files() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob("*.py") if "__pycache__" not in p.parts)


def import_graph(level) -> dict[str, set[str]]:
    """Who imports whom, by ``level(module name)`` (a unit or the module itself)."""
    graph: dict[str, set[str]] = {}
    for path in package_files():
        name = module_name(path)
        found, _ = imports(path.read_text(), name, path.name == "__init__.py")
        edges = graph.setdefault(level(name), set())
        edges.update(level(t) for _, t, _ in found if level(t) != level(name))
    return graph


def cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` as a path, or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node):
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        state[node] = 2
        stack.pop()
        return None

    for node in sorted(graph):
        if node not in state:
            found = visit(node)
            if found:
                return found
    return None


def test_every_package_has_a_floor():
    units = {unit_of(module_name(p)) for p in package_files()} - {""}
    assert units <= set(FLOOR), f"packages without a floor: {sorted(units - set(FLOOR))}"


def test_imports_run_down_the_layers_and_take_no_private_names():
    problems = []
    for path in package_files():
        problems += violations(path.read_text(), module_name(path), path.name == "__init__.py")
    assert not problems, "\n".join(problems)


def test_no_import_cycle_between_packages_or_modules():
    assert cycle(import_graph(unit_of)) is None, cycle(import_graph(unit_of))
    assert cycle(import_graph(lambda m: m)) is None, cycle(import_graph(lambda m: m))


@pytest.mark.parametrize("name, source, expected", [
    ("ccdmpc.closedloop.loop", "from ccdmpc.results.tables import write_tables\n",
     "closedloop (floor 5) may not import results (floor 7)"),
    ("ccdmpc.study.worker", "def f():\n    from ccdmpc.results import tables\n",
     "study (floor 6) may not import results (floor 7)"),
    ("ccdmpc.design.space", "import ccdmpc.objectives.settings\n",
     "design (floor 1) may not import objectives (floor 1)"),
    ("ccdmpc.model.hold_functions", "from ccdmpc.integrate.plant import Plant\n",
     "model (floor 2) may not import integrate (floor 3)"),
    ("ccdmpc.linearization.linearize", "from ccdmpc.integrate import plant\n",
     "linearization (floor 3) may not import integrate (floor 3)"),
    ("ccdmpc.study.worker", "from ccdmpc.closedloop.record import _jsonable\n",
     "imports the private ccdmpc.closedloop.record._jsonable"),
    ("ccdmpc.study.tables", "from ccdmpc.study import evaluate\nevaluate._composed('x')\n",
     "uses the private ccdmpc.study.evaluate._composed"),
    ("ccdmpc.model.hold_structure", "def f(model):\n    return model._c_rows\n",
     "uses the private attribute model._c_rows, which another module defines"),
    ("ccdmpc.model.hold_functions", "def f(self):\n    self.model._guess = 0\n",
     "uses the private attribute self.model._guess, which another module defines"),
])
def test_the_checker_finds_what_it_must(name, source, expected):
    assert any(expected in v for v in violations(source, name)), violations(source, name)


def test_a_modules_own_private_attributes_are_its_own():
    source = ("class A:\n    _slots = 2\n    def __init__(self):\n        self._n = 1\n"
              "    def _f(self):\n        return self._n\n"
              "def g(a, b):\n    return a._n + a._f() + b._slots + A._slots\n")
    assert not violations(source, "ccdmpc.model.example")
    assert foreign_private_attributes(ast.parse("x._y\n"), "m") == [(1, "x._y")]


def test_the_private_attribute_exceptions_are_still_needed():
    """An exception for a read that is gone would hide the next one; drop it."""
    used = set()
    for path in package_files():
        tree = ast.parse(path.read_text())
        own = defined_names(tree)
        used |= {(module_name(path), node.attr) for node in ast.walk(tree)
                 if isinstance(node, ast.Attribute) and node.attr not in own}
    assert set(PRIVATE_ATTRIBUTE_EXCEPTIONS) <= used, set(PRIVATE_ATTRIBUTE_EXCEPTIONS) - used


def test_the_checker_finds_a_cycle():
    assert cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert cycle({"a": {"b"}, "b": set()}) is None


def _without_help_texts(source: str) -> str:
    """``ccdmpc/cli/parser.py`` with the string values of ``help=`` keywords blanked out."""
    tree = ast.parse(source)
    spans = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.keyword) and node.arg == "help":
            for sub in ast.walk(node.value):
                if isinstance(sub, ast.Constant) and isinstance(sub.value, str):
                    spans.add((sub.lineno, sub.col_offset))
    out = []
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type == tokenize.STRING and tok.start in spans:
            continue
        out.append(tok.string)
    return " ".join(out)


def test_the_framework_names_no_particular_problem():
    """Nothing under ccdmpc/ says "hev" (any case), except the CLI's help texts
    (``ccdmpc/cli/parser.py``)."""
    found = []
    for path in sorted(p for p in PACKAGE.rglob("*") if p.is_file()
                       and "__pycache__" not in p.parts):
        text = path.read_text(errors="replace")
        if path == PACKAGE / "cli" / "parser.py":
            text = _without_help_texts(text)
        found += [f"{path.relative_to(ROOT)}: {m.group(0)!r}"
                  for m in re.finditer(r".{0,30}hev.{0,30}", text, re.IGNORECASE)]
    assert not found, "\n".join(found)


def test_installing_adds_no_top_level_problems_package():
    """pyproject.toml installs problems/ as ccdmpc_problems, and lists every package."""
    import tomllib

    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert config["package-dir"] == {"ccdmpc_problems": "problems"}
    packages = set(config["packages"])
    assert not any(p == "problems" or p.startswith("problems.") for p in packages)
    on_disk = {module_name(p.parent) for p in PACKAGE.rglob("__init__.py")}
    on_disk |= {"ccdmpc_problems." + ".".join(p.parent.relative_to(ROOT / "problems").parts)
                for p in (ROOT / "problems").rglob("__init__.py")
                if p.parent != ROOT / "problems"} | {"ccdmpc_problems"}
    on_disk = {p for p in on_disk if "__pycache__" not in p and "data" not in p.split(".")}
    assert packages == on_disk


def test_one_read_path_into_a_store():
    """Reading a store goes through :class:`ccdmpc.study.reader.StoreReader`: no other
    module of the package opens one read-only itself."""
    found = [f"{path.relative_to(ROOT)}:{k}" for path in sorted(PACKAGE.rglob("*.py"))
             if path != PACKAGE / "study" / "reader.py"
             for k, line in enumerate(path.read_text().splitlines(), 1)
             if ".open_readonly(" in line and "def open_readonly" not in line]
    assert not found, f"read-only opens outside StoreReader: {found}"
