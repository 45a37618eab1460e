"""Finding a problem (a package in ``problems/``) by name or path.

A problem package provides ``build_system(**options) -> SystemBuilder`` and
``control_spec() -> ControlSpec``; it may also provide ``DESCRIPTION``.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from pathlib import Path
from types import ModuleType


class ProblemError(ValueError):
    """A problem cannot be found or does not provide what a study needs."""


def load_problem(name_or_path: str) -> ModuleType:
    """Import ``problems.<name>``, a dotted module, or a package folder by path."""
    candidate = Path(name_or_path)
    if candidate.is_dir() and (candidate / "__init__.py").is_file():
        resolved = candidate.resolve()
        if resolved.parent.name == "problems":
            module_name = f"problems.{resolved.name}"
            root = str(resolved.parent.parent)
            if root not in sys.path:
                sys.path.insert(0, root)
            module = importlib.import_module(module_name)
        else:
            module_name = f"ccdmpc_problem_{resolved.name}"
            spec = importlib.util.spec_from_file_location(
                module_name, resolved / "__init__.py", submodule_search_locations=[str(resolved)])
            module = importlib.util.module_from_spec(spec)
            sys.modules[module_name] = module
            spec.loader.exec_module(module)
    else:
        candidates = [f"problems.{name_or_path}", name_or_path]
        module = None
        for dotted in candidates:
            try:
                module = importlib.import_module(dotted)
                break
            except ModuleNotFoundError as exc:
                if exc.name is None or not dotted.startswith(exc.name):
                    raise
        if module is None:
            raise ProblemError(f"unknown problem {name_or_path!r} (looked for "
                               f"{' and '.join(candidates)})")
    for attr in ("build_system", "control_spec"):
        if not callable(getattr(module, attr, None)):
            raise ProblemError(f"problem {name_or_path!r} does not define {attr}()")
    return module
