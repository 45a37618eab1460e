"""A model's state-dependent nonlinear parameters as one compiled function (numba).

Every right-hand side needs the problem's nonlinear edge parameters and capacitances at
that point. As Python (:func:`ccdmpc.model.hold_functions._generated_parameters`) they cost
about 3 us a call plus the way out of the compiled step loop and back; here they are one
C-callable function, generated per model with the argument indices as literals, which the
step loop (:mod:`ccdmpc.model.bdf_steps`) and the energy audit's batch call through its
address (:func:`call_parameters`).

The problem's functions stay plain Python (they run as Python everywhere else); numba
compiles them as part of the generated function when every one of them, and everything
they call, is in numba's subset (:mod:`ccdmpc.graph.jitable`). When not, or when the
compiled values differ from Python's, the model keeps the Python path.

The generated source is a file in the kernel cache (``CCDMPC_KERNEL_CACHE``, default
``~/.cache/ccdmpc/kernels``) named by a hash of its text *and* of every function, number,
tuple and array the problem's functions reach, so that numba's on-disk cache of it can
never serve an edited function or table: an edit is another file.
"""

from __future__ import annotations

import dis
import hashlib
import importlib.util
import os
import sys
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
#: Functions already registered with numba (a second registration would be ambiguous).
_REGISTERED: set[int] = set()
#: Bump when the generated text or the calling convention changes.
_LAYOUT = 1
#: Values numba freezes as constants, which the hash reads by value.
_SCALARS = (bool, int, float, complex, str, bytes, type(None))


class NotCompilable(Exception):
    """A problem function (or something it reaches) numba cannot compile."""


def kernel_cache_dir() -> Path:
    """Where generated parameter modules (and numba's cache of them) are kept."""
    root = os.environ.get("CCDMPC_KERNEL_CACHE")
    return Path(root) if root else Path.home() / ".cache" / "ccdmpc" / "kernels"


# -- the function tree: hashed by value, registered with numba --------------------------
def _code_names(code: pytypes.CodeType) -> set[str]:
    """Global names a code object (and the code objects nested in it) may load."""
    names = {ins.argval for ins in dis.get_instructions(code)
             if ins.opname in ("LOAD_GLOBAL", "LOAD_NAME")}
    for const in code.co_consts:
        if isinstance(const, pytypes.CodeType):
            names |= _code_names(const)
    return names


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
    plain Python functions are registered so that compiled code may call them."""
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
        for cell in value.__closure__ or ():
            _visit(cell.cell_contents, h, seen)
        for name in sorted(_code_names(value.__code__)):
            if name in value.__globals__:
                _visit(value.__globals__[name], h, seen)
        if id(value) not in _REGISTERED:
            register_jitable(value)
            _REGISTERED.add(id(value))
    elif isinstance(value, pytypes.BuiltinFunctionType):
        h.update(f"builtin:{value.__module__}.{value.__qualname__}".encode())
    elif isinstance(value, type):
        h.update(f"type:{value.__module__}.{value.__qualname__}".encode())
    else:
        raise NotCompilable(f"{type(value).__name__} object {value!r:.60}")


# -- the generated module -----------------------------------------------------------------
def _source(key: str, state_params, caps) -> str:
    """The generated module: ``evaluate(x, u, s, a, c, psi, psi_c)`` as a C callable."""
    sources = ("u", "x", "s")
    body = []
    for j, _function, _gradient, getters, _slots in state_params:
        args = ", ".join(f"{sources[src]}[{i}]" for src, i in getters)
        body.append(f"    a[{j}] = f{j}({args}) * psi[{j}]")
    for i, k, _function, _gradient in caps:
        body.append(f"    c[{i}] = c{i}(x[{k}]) * psi_c[{i}]")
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
        As :class:`ccdmpc.model.hold_functions._Structure` holds them: per edge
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
    return _load(key, source, functions)


def _load(key: str, source: str, functions: dict) -> tuple[int, str]:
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
    if name in sys.modules:  # another model of the same structure, in this process
        return int(sys.modules[name].evaluate.address), ""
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


__all__ = ["call_parameters", "compile_parameters", "evaluate_point", "evaluate_rows",
           "kernel_cache_dir"]
