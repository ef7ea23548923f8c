"""The module paths of ``runtime`` before its subpackages, importable with a DeprecationWarning.

``runtime/__init__.py`` puts :class:`MovedFinder` on ``sys.meta_path``.  Importing an
old path (``import runtime.simulate``, ``from runtime import paths``) warns once,
naming the new module, and binds the new module itself (``runtime.simulate is
runtime.sim.loop``), so there is one copy of its state.  ``python -m OLD`` runs the
new entry point after a ``FutureWarning`` (shown by default: it is meant for the
person at the shell, where a DeprecationWarning would be hidden).

Nothing in the repository imports the old paths (``tests/test_layout.py``); they
are for code outside it and go away in a later release.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import os
import sys
import warnings

#: Old module -> new module.  ``runtime.sim`` (the CLI) and ``runtime.export`` kept
#: their names: they are packages now, with the same entry points.
MOVED: dict[str, str] = {
    "runtime.artifacts": "runtime.control.artifacts",
    "runtime.build": "runtime.control.build",
    "runtime.controller": "runtime.control.controller",
    "runtime.errors": "runtime.control.errors",
    "runtime.params": "runtime.control.params",
    "runtime.figures": "runtime.sim.figures",
    "runtime.geometry": "runtime.sim.geometry",
    "runtime.hooks": "runtime.sim.hooks",
    "runtime.paths": "runtime.sim.paths",
    "runtime.plant": "runtime.sim.plant",
    "runtime.result": "runtime.sim.result",
    "runtime.rollout": "runtime.sim.rollout",
    "runtime.scenario": "runtime.sim.scenario",
    "runtime.simulate": "runtime.sim.loop",
    "runtime.montecarlo": "runtime.studies.montecarlo",
    "runtime.robustness": "runtime.studies.robustness",
    "runtime.robustness_report": "runtime.studies.robustness.report",
}

_IMPORTLIB_DIR = os.path.dirname(importlib.__file__)
_OWN_FILES = (os.path.abspath(__file__),
              os.path.join(os.path.dirname(os.path.abspath(__file__)), "__init__.py"))


def message(old: str, new: str) -> str:
    return (f"{old} is deprecated: it moved to {new}; import {new} instead "
            "(README.md, 'The rooms')")


def _warn(text: str, category: type[Warning]) -> None:
    """Warn at the first frame outside the import machinery and this package's own code
    (so the warning points at the user's import line, whichever import form it used)."""
    f = sys._getframe(1)
    while f is not None:
        name = f.f_code.co_filename
        if not (name.startswith("<frozen importlib") or name.startswith(_IMPORTLIB_DIR)
                or os.path.abspath(name) in _OWN_FILES):
            break
        f = f.f_back
    if f is None:
        warnings.warn(text, category, stacklevel=2)
        return
    g = f.f_globals
    warnings.warn_explicit(text, category, f.f_code.co_filename, f.f_lineno,
                           module=g.get("__name__", "<unknown>"),
                           registry=g.setdefault("__warningregistry__", {}), module_globals=g)


class MovedFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Finder and loader of the old paths: the module is the new module itself."""

    def find_spec(self, fullname, path=None, target=None):
        if fullname not in MOVED:
            return None
        return importlib.machinery.ModuleSpec(fullname, self)

    def create_module(self, spec):
        new = MOVED[spec.name]
        _warn(message(spec.name, new), DeprecationWarning)
        module = importlib.import_module(new)
        spec.loader_state = module.__spec__
        return module

    def exec_module(self, module):
        # The import system has just set __spec__ to the alias's spec: restore the
        # module's own (importlib.resources, reload and pickling read it).
        module.__spec__ = module.__spec__.loader_state

    def get_code(self, fullname):
        """Code of the new entry point, for ``python -m OLD`` (runpy asks for it)."""
        new = MOVED[fullname]
        spec = importlib.util.find_spec(new)
        if spec.submodule_search_locations is not None:
            spec = importlib.util.find_spec(new + ".__main__")
            if spec is None:
                raise ImportError(f"{new} is a package without __main__: it cannot be run")
        _warn(f"`python -m {fullname}` is deprecated: run `python -m {new}` instead",
              FutureWarning)
        return spec.loader.get_code(spec.name)


_FINDER = MovedFinder()


def install() -> None:
    """Append the finder to ``sys.meta_path`` (once): a real module of that name wins."""
    if not any(isinstance(f, MovedFinder) for f in sys.meta_path):
        sys.meta_path.append(_FINDER)


def attribute(name: str):
    """``runtime.<name>`` for an old submodule name (module ``__getattr__`` of ``runtime``)."""
    full = f"runtime.{name}"
    if full not in MOVED:
        raise AttributeError(f"module 'runtime' has no attribute {name!r}")
    return importlib.import_module(full)
