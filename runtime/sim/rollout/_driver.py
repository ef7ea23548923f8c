"""The compiled rollout library (generated step + hand-written ``csrc`` loop) and its
Python fall-back over the serialized step."""

from __future__ import annotations

import ctypes
import os
import threading
from collections.abc import Sequence
from importlib import resources

import numpy as np

from runtime.control import artifacts, build, errors
from runtime.sim.rollout._case import RolloutCase, Scheme

ROLLOUT_SOURCE = "nhtrack_rollout.c"
DRIVER_SOURCE = "nhtrack_rollout_driver.c"


class _Driver:
    """The loaded rollout library (ctypes; the call releases the GIL)."""

    def __init__(self, lib: build.Library):
        self.library = lib
        cdll = ctypes.CDLL(str(lib.path))
        vp, c_long = ctypes.c_void_p, ctypes.c_long
        self.run = cdll.nht_rollout_run
        self.run.argtypes = [ctypes.c_int, c_long, vp, vp, vp, vp, vp, ctypes.c_double,
                             vp, vp, vp, vp, vp, vp]
        self.run.restype = ctypes.c_int
        sizes = (c_long * 10)()
        funcs = artifacts.manifest()["functions"]
        for scheme in Scheme:
            cdll.nht_rollout_sizes(scheme.code, sizes)
            spec = funcs[scheme.value]
            want = [e["size"] for e in spec["inputs"]] + [e["size"] for e in spec["outputs"]]
            if list(sizes) != want:
                raise build.BuildError(f"{lib.path}: {scheme.value} has sizes {list(sizes)}, "
                                       f"the manifest says {want}: run `make derive`")


def rollout_sources() -> build.Sources:
    """The generated rollout step and the hand-written driver loop, as a build unit."""
    header = ROLLOUT_SOURCE.replace(".c", ".h")
    files = {name: artifacts.read_bytes(name) for name in (ROLLOUT_SOURCE, header)}
    csrc = resources.files("runtime.sim.rollout").joinpath("csrc")
    files[DRIVER_SOURCE] = csrc.joinpath(DRIVER_SOURCE).read_bytes()
    return build.Sources(files, (ROLLOUT_SOURCE, DRIVER_SOURCE))


_DRIVERS: dict[tuple[str, str], _Driver] = {}
_LOCK = threading.Lock()


def load_driver(cache_dir: str | os.PathLike | None = None) -> _Driver:
    """Build (or find) and load the compiled rollout; raises ``build.BuildError``."""
    root = str(build.cache_root(cache_dir).resolve())
    memo = (root, os.environ.get("CC", ""))
    with _LOCK:
        if memo not in _DRIVERS:
            lib = build.ensure_library(root, sources=rollout_sources())
            try:
                _DRIVERS[memo] = _Driver(lib)
            except OSError:
                _DRIVERS[memo] = _Driver(build.ensure_library(root, force=True,
                                                              sources=rollout_sources()))
        return _DRIVERS[memo]


_STRICT = np.array([m.strict for m in artifacts.layout().margins], dtype=np.intc)


def _run_casadi(case: RolloutCase, inputs: Sequence[np.ndarray], xs: np.ndarray,
                tau: np.ndarray, margins: np.ndarray, dg: np.ndarray | None
                ) -> tuple[int, int]:
    """The driver's loop in Python around the serialized step (fall-back and reference)."""
    fn = artifacts.casadi_function(case.scheme.value)
    buf, trigger = fn.buffer()
    x = np.array(inputs[0])
    dt = np.array([case.dt])
    for i, a in enumerate([x, *inputs[1:], dt]):
        buf.set_arg(i, memoryview(a))
    outs = [np.empty(fn.numel_out(i)) for i in range(fn.n_out())]
    for i, a in enumerate(outs):
        buf.set_res(i, memoryview(a))
    xs[0] = x
    for k in range(case.n_steps + 1):
        x[:] = xs[k]
        trigger()
        margins[k] = outs[2]
        first = int(errors.first_failing_margin(outs[2][None, :])[0])
        if first >= 0:
            return errors.DOMAIN_STATUS_BASE + first, k
        if k == case.n_steps:
            break
        if not (np.isfinite(outs[0]).all() and np.isfinite(outs[1]).all()):
            return errors.Status.NONFINITE_OUTPUT, k
        xs[k + 1], tau[k] = outs[0], outs[1]
        if dg is not None:
            dg[k] = outs[3]
    return errors.Status.OK, case.n_steps
