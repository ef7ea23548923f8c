"""Loading the compiled controller library: build (or find) it, open it, check its interface."""

from __future__ import annotations

import ctypes
import dataclasses
import os
import threading

import casadi as ca

from runtime.control import build
from runtime.control._layout import _LAYOUT, _N_MARGIN


@dataclasses.dataclass(frozen=True)
class _Compiled:
    library: build.Library
    guarded: dict[str, ca.Function]
    batch: dict[str, object]  # ctypes functions


_COMPILED: dict[tuple[str, str], _Compiled] = {}
_COMPILED_LOCK = threading.Lock()


def _open(lib: build.Library) -> _Compiled:
    """Load the library with casadi.external and ctypes and check its interface."""
    cdll = ctypes.CDLL(str(lib.path))
    guarded, batch = {}, {}
    for key in _LAYOUT.controllers:
        f = ca.external(f"nht_guarded_{key}", str(lib.path))
        sizes_in = [f.numel_in(i) for i in range(f.n_in())]
        sizes_out = [f.numel_out(i) for i in range(f.n_out())]
        want_out = [g.size for g in _LAYOUT.outputs] + [_N_MARGIN, 1]
        if sizes_in != [g.size for g in _LAYOUT.inputs] or sizes_out != want_out:
            raise build.BuildError(
                f"{lib.path}: nht_guarded_{key} has inputs {sizes_in}, outputs {sizes_out}; the "
                "manifest says otherwise: generated/ is inconsistent, run `make derive`")
        fn = getattr(cdll, f"nht_batch_{key}")
        fn.argtypes = [ctypes.c_long, ctypes.POINTER(ctypes.c_void_p),
                       ctypes.POINTER(ctypes.c_long), ctypes.POINTER(ctypes.c_void_p),
                       ctypes.c_void_p, ctypes.c_int]
        fn.restype = ctypes.c_int
        guarded[key], batch[key] = f, fn
    return _Compiled(lib, guarded, batch)


def load_compiled(cache_dir: str | os.PathLike | None = None) -> _Compiled:
    """Build (or find) and load the compiled library; rebuild once if loading fails.

    Raises
    ------
    runtime.control.build.BuildError
        No compiler, failed compilation, or a library that does not load.
    """
    root = str(build.cache_root(cache_dir).resolve())
    memo = (root, os.environ.get("CC", ""))
    with _COMPILED_LOCK:
        if memo in _COMPILED:
            return _COMPILED[memo]
        lib = build.ensure_library(root)
        try:
            compiled = _open(lib)
        except (OSError, RuntimeError) as exc:  # casadi raises RuntimeError
            lib = build.ensure_library(root, force=True)
            try:
                compiled = _open(lib)
            except (OSError, RuntimeError) as exc2:
                raise build.BuildError(f"{lib.path} does not load even after a rebuild: "
                                       f"{exc2} (first failure: {exc})") from exc2
        _COMPILED[memo] = compiled
        return compiled


def default_threads() -> int:
    """The cores available to this process (the default thread count of batch loops)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1

