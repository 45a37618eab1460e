"""A model's state-dependent nonlinear parameters as one compiled function (numba).

Every right-hand side needs the problem's nonlinear edge parameters and capacitances at
that point. As Python (:func:`ccdmpc.model.hold_structure._generated_parameters`) they cost
about 3 us a call plus the way out of the compiled step loop and back; here they are one
C-callable function, generated per model with the argument indices as literals, which the
step loop (:mod:`ccdmpc.integrate.bdf_callbacks`) and the energy audit's batch call through its
address (:func:`call_parameters`).

The problem's functions stay plain Python (they run as Python everywhere else); numba
compiles them as part of the generated function when every one of them, and everything
they call, is in numba's subset (:mod:`ccdmpc.graph.jitable`). When not, or when the
compiled values differ from Python's, the model keeps the Python path.

The generated source is a file in the kernel cache (:func:`kernel_cache_dir`) named by a
hash of its text *and* of every function, number, tuple and array the problem's functions
reach, so that numba's on-disk cache of it can never serve an edited function or table:
an edit is another file. A system whose parameters read no state gets an empty function
(the step loop then needs no call back at all).
"""

from __future__ import annotations

import dis
import hashlib
import importlib.util
import os
import sys
import tempfile
import types as pytypes
import warnings
from pathlib import Path

import numba
import numpy as np
from llvmlite import ir
from numba.core import types
from numba.core.registry import CPUDispatcher
from numba.extending import intrinsic, register_jitable

import ccdmpc.graph.jitable  # noqa: F401  (registers bisect_right for compiled code)

#: What a generated module reads its functions from while it is imported.
_PENDING: dict[str, dict] = {}
#: Bump when the generated text or the calling convention changes.
_LAYOUT = 1
#: Values numba freezes as constants, which the hash reads by value.
_SCALARS = (bool, int, float, complex, str, bytes, type(None))


class NotCompilable(Exception):
    """A problem function (or something it reaches) numba cannot compile."""


def kernel_cache_dir() -> Path:
    """Where generated parameter modules (and numba's cache of them) are kept:
    ``CCDMPC_KERNEL_CACHE`` if set, else ``$XDG_CACHE_HOME/ccdmpc/kernels`` (default
    ``~/.cache``), else - when that cannot be made - a folder in the temporary directory."""
    root = os.environ.get("CCDMPC_KERNEL_CACHE")
    if root:
        return Path(root)
    home = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    folder = Path(home) / "ccdmpc" / "kernels"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        if os.access(folder, os.W_OK):
            return folder
    except OSError:
        pass
    return Path(tempfile.gettempdir()) / f"ccdmpc-kernels-{os.getuid()}"


# -- the function tree: hashed by value, registered with numba --------------------------
#: Modules whose attributes numba supports itself: read by name only.
_LIBRARIES = ("math", "cmath", "numpy", "numba", "bisect", "builtins", "operator")


def _code_names(code: pytypes.CodeType, attributes: bool = False) -> set[str]:
    """Global names a code object (and the code objects nested in it) may load; with
    ``attributes``, every name it uses (``co_names``: attributes too)."""
    names = set(code.co_names) if attributes else {
        ins.argval for ins in dis.get_instructions(code)
        if ins.opname in ("LOAD_GLOBAL", "LOAD_NAME")}
    for const in code.co_consts:
        if isinstance(const, pytypes.CodeType):
            names |= _code_names(const, attributes)
    return names


def _visit_module(module: pytypes.ModuleType, code: pytypes.CodeType, h, seen) -> None:
    """A module a function reads: a library by its name; any other by the attributes
    the function may read from it (``module.function(x)`` compiles ``module.function``)."""
    h.update(module.__name__.encode())
    if module.__name__.split(".")[0] in _LIBRARIES:
        return
    for name in sorted(_code_names(code, attributes=True)):
        if hasattr(module, name):
            h.update(name.encode())
            _visit(getattr(module, name), h, seen)


def _hash_code(code: pytypes.CodeType, h) -> None:
    h.update(code.co_code)
    h.update(repr(code.co_names).encode())
    for const in code.co_consts:
        if isinstance(const, pytypes.CodeType):
            _hash_code(const, h)
        else:
            h.update(repr(const).encode())


def _visit(value, h, seen: set[int]) -> None:
    """Hash ``value`` into ``h`` (a function: its code, and recursively what it reads);
    :class:`NotCompilable` for what numba could not freeze as a constant."""
    if isinstance(value, _SCALARS):
        h.update(repr(value).encode())
    elif isinstance(value, tuple):
        h.update(b"(")
        for item in value:
            _visit(item, h, seen)
        h.update(b")")
    elif isinstance(value, np.ndarray):
        h.update(f"{value.dtype}{value.shape}".encode())
        h.update(np.ascontiguousarray(value).tobytes())
    elif isinstance(value, pytypes.ModuleType):
        h.update(value.__name__.encode())
    elif isinstance(value, CPUDispatcher):
        _visit(value.py_func, h, seen)
    elif isinstance(value, pytypes.FunctionType):
        h.update(f"fn:{value.__module__}.{value.__qualname__}".encode())
        if id(value) in seen:
            return
        seen.add(id(value))
        _hash_code(value.__code__, h)
        _visit(tuple(value.__defaults__ or ()), h, seen)  # numba freezes defaults too
        _visit(tuple(sorted((value.__kwdefaults__ or {}).items())), h, seen)
        for cell in value.__closure__ or ():
            _visit(cell.cell_contents, h, seen)
        for name in sorted(_code_names(value.__code__)):
            if name in value.__globals__:
                found = value.__globals__[name]
                if isinstance(found, pytypes.ModuleType):
                    _visit_module(found, value.__code__, h, seen)
                else:
                    _visit(found, h, seen)
    elif isinstance(value, pytypes.BuiltinFunctionType):
        h.update(f"builtin:{value.__module__}.{value.__qualname__}".encode())
    elif isinstance(value, type):
        h.update(f"type:{value.__module__}.{value.__qualname__}".encode())
    else:
        raise NotCompilable(f"{type(value).__name__} object {value!r:.60}")


def _fresh(value, memo: dict):
    """What the generated module calls instead of ``value``: for a plain function a new
    function object of the same code, registered with numba, whose globals, closure
    cells and modules hold fresh copies in turn. numba keeps what it compiled for a
    registered function object for the whole process, so reusing the problem's own
    objects would serve code compiled against their old globals after an edit of a
    module-level number or function; fresh objects are compiled from what is there now
    (the hash, :func:`_visit`, names the file)."""
    if isinstance(value, pytypes.FunctionType):
        if id(value) in memo:
            return memo[id(value)]
        names = _code_names(value.__code__)
        globals_ = dict(value.__globals__)
        closure = value.__closure__
        copy = pytypes.FunctionType(value.__code__, globals_, value.__name__,
                                    value.__defaults__, None if closure is None else
                                    tuple(pytypes.CellType() for _ in closure))
        copy.__kwdefaults__ = value.__kwdefaults__
        memo[id(value)] = copy
        for cell, new in zip(closure or (), copy.__closure__ or (), strict=True):
            new.cell_contents = _fresh(cell.cell_contents, memo)
        for name in names:
            if name in globals_:
                found = globals_[name]
                globals_[name] = (_fresh_module(found, value.__code__, memo)
                                  if isinstance(found, pytypes.ModuleType)
                                  else _fresh(found, memo))
        register_jitable(copy)
        return copy
    return value


def _fresh_module(module: pytypes.ModuleType, code: pytypes.CodeType, memo: dict):
    """A library module itself; any other as a new module holding fresh copies of the
    attributes ``code`` may read from it."""
    if module.__name__.split(".")[0] in _LIBRARIES:
        return module
    proxy = pytypes.ModuleType(module.__name__)
    for name in _code_names(code, attributes=True):
        if hasattr(module, name):
            setattr(proxy, name, _fresh(getattr(module, name), memo))
    return proxy


# -- the generated module -----------------------------------------------------------------
#: Where a parameter's argument comes from, by its getter's source code.
_SOURCES = ("u", "x", "s")


def argument_list(getters) -> str:
    """A parameter's arguments in generated code (``u[i]``, ``x[k]``, ``s[j]``)."""
    return ", ".join(f"{_SOURCES[src]}[{i}]" for src, i in getters)


def value_lines(state_params, caps) -> list[str]:
    """The body of ``evaluate(x, u, s, a, c, psi, psi_c)``, which the Python path
    (:func:`ccdmpc.model.hold_structure._generated_parameters`) and the compiled one run
    alike: ``a[j] = f{j}(...) * psi[j]`` per edge, ``c[i] = c{i}(x[k]) * psi_c[i]`` per
    curved capacitance."""
    return ([f"    a[{j}] = f{j}({argument_list(getters)}) * psi[{j}]"
             for j, _f, _g, getters, _slots in state_params]
            + [f"    c[{i}] = c{i}(x[{k}]) * psi_c[{i}]" for i, k, _f, _g in caps])


def _source(key: str, state_params, caps) -> str:
    """The generated module: ``evaluate(x, u, s, a, c, psi, psi_c)`` as a C callable."""
    body = value_lines(state_params, caps)
    names = [f"f{j}" for j, *_ in state_params] + [f"c{i}" for i, *_ in caps]
    return "\n".join([
        f'"""Generated by ccdmpc.model.compiled_parameters (layout {_LAYOUT}); key {key}."""',
        "import numba",
        "from numba import types",
        "from ccdmpc.model.compiled_parameters import _PENDING",
        f"_F = _PENDING[{key!r}]",
        *(f"{name} = _F[{name!r}]" for name in names),
        "_P = types.CPointer(types.float64)",
        "",
        "",
        "@numba.cfunc(types.void(_P, _P, _P, _P, _P, _P, _P), cache=True)",
        "def evaluate(x, u, s, a, c, psi, psi_c):",
        *(body or ["    pass"]),
        "",
    ])


def compile_parameters(state_params, caps) -> tuple[int, str]:
    """Compile a model's state-dependent parameters.

    Parameters
    ----------
    state_params, caps
        As :class:`ccdmpc.model.hold_structure.HoldStructure` holds them: per edge
        ``(j, function, gradient, getters, slots)`` with getters ``(source, index)``
        (0 input, 1 dynamic state, 2 sink); per curved capacitance
        ``(i, k, function, gradient)`` with ``k`` the dynamic position of state ``i``.

    Returns
    -------
    address, reason
        The C address of ``evaluate(x, u, s, a, c, psi, psi_c)`` (0 when not compiled)
        and why not ("" when compiled).
    """
    functions = {f"f{j}": function for j, function, *_ in state_params}
    functions.update({f"c{i}": function for i, _, function, _ in caps})
    h = hashlib.sha256(f"{_LAYOUT} {numba.__version__} {sys.version}".encode())
    try:
        seen: set[int] = set()
        for name in sorted(functions):
            h.update(name.encode())
            _visit(functions[name], h, seen)
    except NotCompilable as exc:
        return 0, f"a parameter reads a {exc}"
    h.update(_source("", state_params, caps).encode())
    key = "p" + h.hexdigest()[:24]
    source = _source(key, state_params, caps)
    name = f"ccdmpc_parameters_{key}"
    if name in sys.modules:  # the same functions and values, already loaded
        return int(sys.modules[name].evaluate.address), ""
    memo: dict = {}
    return _load(key, source, {k: _fresh(f, memo) for k, f in functions.items()})


def _load(key: str, source: str, functions: dict) -> tuple[int, str]:
    """Write the generated module (once: the name is its content's hash) and import it,
    which compiles ``evaluate`` or loads numba's cache of it; ``(address, reason)``. A
    compile failure is remembered beside the file (``.failed``), so it is not retried."""
    folder = kernel_cache_dir()
    path = folder / f"ccdmpc_parameters_{key}.py"
    failed = path.with_suffix(".failed")
    if failed.exists():
        return 0, failed.read_text().strip()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        if not path.exists():
            tmp = path.with_suffix(f".{os.getpid()}.tmp")
            tmp.write_text(source)
            os.replace(tmp, path)
    except OSError as exc:
        return 0, f"the kernel cache {folder} is not writable ({exc})"
    name = f"ccdmpc_parameters_{key}"
    _PENDING[key] = functions
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # numba's cache finds the function's module by its name
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", numba.NumbaWarning)
            spec.loader.exec_module(module)
    except numba.core.errors.NumbaError as exc:
        del sys.modules[name]
        reason = "numba cannot compile them: " + str(exc).strip().splitlines()[0][:200]
        try:
            failed.write_text(reason + "\n")
        except OSError:
            pass
        return 0, reason
    except Exception as exc:  # a damaged cache entry, say: keep the Python path
        del sys.modules[name]
        return 0, f"loading {path.name} failed ({type(exc).__name__}: {exc})"
    finally:
        _PENDING.pop(key, None)
    return int(module.evaluate.address), ""


# -- calling it from compiled code ------------------------------------------------------
@intrinsic
def call_parameters(typingctx, address, x, u, s, a, c, psi, psi_c):
    """Call ``evaluate`` at ``address`` with the arrays' data pointers (compiled code)."""
    arrays = (x, u, s, a, c, psi, psi_c)
    signature = types.void(address, *arrays)

    def codegen(context, builder, sig, args):
        double_ptr = ir.DoubleType().as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [double_ptr] * len(arrays))
        fn = builder.inttoptr(args[0], fnty.as_pointer())
        pointers = [context.make_array(ty)(context, builder, value).data
                    for ty, value in zip(sig.args[1:], args[1:], strict=True)]
        builder.call(fn, pointers)
        return context.get_dummy_value()

    return signature, codegen


@numba.njit(cache=True, nogil=True)
def evaluate_rows(address, XD, u, s, A, c, psi, psi_c):
    """``evaluate`` at every row of ``XD`` into the same row of ``A`` (``c`` scratch)."""
    for p in range(XD.shape[0]):
        call_parameters(address, XD[p], u, s, A[p], c, psi, psi_c)


@numba.njit(cache=True, nogil=True)
def evaluate_point(address, x, u, s, a, c, psi, psi_c):
    """``evaluate`` once (the check against the Python path)."""
    call_parameters(address, x, u, s, a, c, psi, psi_c)


__all__ = ["argument_list", "call_parameters", "compile_parameters", "evaluate_point",
           "evaluate_rows", "kernel_cache_dir", "value_lines"]
