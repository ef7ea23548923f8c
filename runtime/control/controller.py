"""The runtime controller: the compiled law behind a guarded, fast Python interface.

Three entry points, one law:

* :meth:`Controller.kernel` -- preallocated numpy arrays bound once to the
  compiled function through ``casadi.external`` + ``Function.buffer()``;
  ``kernel.run()`` only triggers the evaluation (the guard runs in C).
* :meth:`Controller.evaluate` / :meth:`Controller.step` -- convenience calls
  with sequences in and named fields out, raising a specific error outside the
  domain.
* :meth:`Controller.batch` -- N points in one call of a C loop (ctypes), split
  over the available cores, with a status per point.

Without a C compiler the same interface runs on the serialized CasADi SX
functions, after a ``RuntimeWarning`` that says how much slower that is.

The pieces live in private modules, one idea each: :mod:`._kernel` (the bound
arrays and the guard of the fall-back), :mod:`._batch` (N points per call),
:mod:`._loading` (build, open and check the library) and :mod:`._layout` (the
manifest's sizes as constants); this module is the :class:`Controller` that
joins them.
"""

from __future__ import annotations

import os
import struct
import time
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from runtime.control import artifacts, build, errors
from runtime.control._batch import BatchOutput, _batch_casadi, _batch_compiled, _batch_inputs
from runtime.control._kernel import Backend, ControlOutput, Kernel, _CasadiKernel, _CompiledKernel
from runtime.control._layout import (
    _CALL_INPUTS,
    _CALL_SIZES,
    _LAYOUT,
    _N_OUT,
    _PACK_CALL,
    _PACK_TS,
    _TS_BYTE_OFFSET,
    _UNPACK_OUT,
)
from runtime.control._loading import _Compiled, default_threads, load_compiled
from runtime.control.params import ControllerParams, HFunction

# Also importable from here (the module of the public names before the split).
__all__ = ["REFERENCE_COMPILED_CALL_US", "Backend", "BatchOutput", "ControlOutput", "Controller",
           "Kernel", "default_threads", "load_compiled", "random_inputs"]

#: Median of the compiled ``kernel.run()`` from ``python -m bench.call_overhead`` on the
#: reference 2-core machine; quoted by the fall-back warning next to the measured cost.
REFERENCE_COMPILED_CALL_US = 0.44


class Controller:
    """The paper's robust adaptive tracking controller with a domain guard.

    Parameters
    ----------
    params : ControllerParams
        Validated parameters (e.g. ``ControllerParams.paper()``).
    h : HFunction
        ``z2 = h(d)``: ``TAN`` (default, any path) or ``IDENTITY`` (straight paths).
    backend : Backend
        ``AUTO`` (default): the compiled law, or, if it cannot be built, the
        serialized CasADi functions after a RuntimeWarning.
    cache_dir : path, optional
        Build cache (default ``$NHTRACK_CACHE_DIR`` or ``~/.cache/nhtrack``).

    Notes
    -----
    :meth:`evaluate` and :meth:`step` reuse one internal kernel: a Controller is
    not thread-safe; make one per thread (they share the loaded library).
    """

    def __init__(self, params: ControllerParams, h: HFunction = HFunction.TAN, *,
                 backend: Backend = Backend.AUTO,
                 cache_dir: str | os.PathLike | None = None):
        if not isinstance(params, ControllerParams):
            raise ValueError(f"params={params!r}: must be a ControllerParams")
        if not isinstance(h, HFunction):
            raise ValueError(f"h={h!r}: must be one of {[str(m) for m in HFunction]}")
        if not isinstance(backend, Backend):
            raise ValueError(f"backend={backend!r}: must be one of {[str(m) for m in Backend]}")
        self.params, self.h = params, h
        self._p = params.to_vector()
        self._compiled: _Compiled | None = None
        if backend is not Backend.CASADI:
            try:
                self._compiled = load_compiled(cache_dir)
            except build.BuildError as exc:
                if backend is Backend.COMPILED:
                    raise
                self._warn_fallback(exc)
        self._kernel = self.kernel()
        self._in_mv = memoryview(self._kernel._in)
        self._out_mv = memoryview(self._kernel._out)

    @property
    def backend(self) -> Backend:
        """The backend in use: ``COMPILED`` or ``CASADI``."""
        return Backend.CASADI if self._compiled is None else Backend.COMPILED

    @property
    def library(self) -> Path | None:
        """Path of the loaded shared library (None on the CasADi backend)."""
        return None if self._compiled is None else self._compiled.library.path

    def _warn_fallback(self, exc: Exception) -> None:
        kernel = self._casadi_kernel()
        k = self.params
        kernel.v[:] = (1.0, 0.0)
        kernel.est[:] = k.initial_estimates()
        kernel.ref[:] = (max(1.0, k.eps_v), 0.0)
        kernel.run()
        n = 50
        t0 = time.perf_counter()
        for _ in range(n):
            kernel.run()
        us = (time.perf_counter() - t0) / n * 1e6
        warnings.warn(
            f"nhtrack: cannot use the compiled controller ({exc}). Falling back to the "
            f"serialized CasADi function: {us:.1f} us per call measured here, about "
            f"{us / REFERENCE_COMPILED_CALL_US:.0f}x slower than the compiled kernel "
            f"(~{REFERENCE_COMPILED_CALL_US} us, bench.call_overhead); Controller.batch "
            "slows down alike. Install a C compiler (gcc) or set CC to use the compiled law.",
            RuntimeWarning, stacklevel=3)

    def _casadi_kernel(self) -> Kernel:
        law = artifacts.casadi_function(_LAYOUT.controllers[self.h.value])
        return _CasadiKernel(self._p, law, artifacts.casadi_function(_LAYOUT.domain_function))

    def kernel(self) -> Kernel:
        """A new :class:`Kernel`: preallocated arrays bound to this controller's law."""
        if self._compiled is None:
            return self._casadi_kernel()
        return _CompiledKernel(self._p, self._compiled.guarded[self.h.value])

    def _call(self, q, v, est, ref, path, Ts: float) -> ControlOutput:
        # struct packs Python numbers into the kernel's input array about twice as
        # fast as numpy slice assignment, and unpacks the outputs as fast as tolist().
        try:
            sizes = (len(q), len(v), len(est), len(ref), len(path))
        except TypeError:
            sizes = None
        if sizes != _CALL_SIZES:
            raise _shape_error((q, v, est, ref, path))
        k = self._kernel
        try:
            _PACK_CALL.pack_into(self._in_mv, 0, *q, *v, *est, *ref, *path)
            _PACK_TS.pack_into(self._in_mv, _TS_BYTE_OFFSET, Ts)
        except struct.error:
            raise _number_error((q, v, est, ref, path), Ts) from None
        k.run()
        out = _UNPACK_OUT.unpack_from(self._out_mv)
        if out[-1] != errors.Status.OK:
            raise k.error()
        return tuple.__new__(ControlOutput, out[:_N_OUT])

    def evaluate(self, q: Sequence[float], v: Sequence[float], est: Sequence[float],
                 ref: Sequence[float], path: Sequence[float]) -> ControlOutput:
        """Torques, update laws and diagnostics at one state (continuous time, Ts = 0).

        Parameters
        ----------
        q : (s, d, theta, beta)
            Path coordinates of the robot and the steering angle.
        v : (v1, v2)
            Measured velocities.
        est : (bhat, chat, what1, what2)
            Current estimates of b = 1/l, c = 1/r and of the constant part of the
            unknown dynamics per velocity channel (zero and inert unless the law's
            ``gamma_w``, ``w_max`` are set); start from
            :meth:`ControllerParams.initial_estimates`.
        ref : (v1*, dv1*/dt)
            Speed reference and its time derivative.
        path : (curv, curv', curv'', curv''')
            Curvature of the path at s and its first three s-derivatives.

        Returns
        -------
        ControlOutput
            Named fields; ``.tau``, ``.bhat_dot``, ``.chat_dot``, ``.what1_dot``,
            ``.what2_dot``, each diagnostic.

        Raises
        ------
        runtime.control.errors.DomainError
            A non-finite input or a failed domain condition (the subclass names
            which, the message says by how much).
        runtime.control.errors.NonFiniteOutputError
            The law overflowed at valid inputs.
        """
        return self._call(q, v, est, ref, path, 0.0)

    def step(self, q: Sequence[float], v: Sequence[float], est: Sequence[float],
             ref: Sequence[float], path: Sequence[float], Ts: float) -> ControlOutput:
        """Like :meth:`evaluate`, with the estimates advanced over a sample period.

        ``result.est_next`` is ``clamp(est + Ts * est_dot)`` onto
        ``[1/l_max, 1/l_min] x [1/r_max, 1/r_min] x [-w_max1, w_max1] x [-w_max2, w_max2]``
        (:attr:`ControllerParams.estimate_box`; sampled-data use: apply
        ``result.tau`` for ``Ts`` seconds, then call again with ``est_next``).
        ``Ts`` must be finite and >= 0 (``SamplePeriodError``).
        """
        return self._call(q, v, est, ref, path, Ts)

    def batch(self, q, v, est, ref, path, Ts=0.0, *, threads: int | None = None) -> BatchOutput:
        """The law at N points in one call.

        Parameters
        ----------
        q, v, est, ref, path : array_like, shape (N, k) or (k,)
            As in :meth:`evaluate`, one row per point; a 1-D input is used for
            every point.
        Ts : float or array_like of shape (N,)
            Sample period per point (default 0).
        threads : int, optional
            Threads of the compiled loop (default: the cores available to this
            process; batches under a few thousand points run on one).

        Returns
        -------
        BatchOutput
            Arrays of shape (N, k) and an int32 status per point; it never raises
            for a point outside the domain (see ``BatchOutput.raise_for_status``).
        """
        arrays, n = _batch_inputs((q, v, est, ref, path, Ts))
        arrays["p"] = self._p
        if self._compiled is None:
            return _batch_casadi(self.h, arrays, n)
        threads = default_threads() if threads is None else int(threads)
        return _batch_compiled(self._compiled.batch[self.h.value], arrays, n, threads)


def _shape_error(values) -> ValueError:
    for g, x in zip(_CALL_INPUTS, values, strict=True):
        try:
            n = len(x)
        except TypeError:
            n = -1
        if n != g.size:
            return ValueError(f"{g.name}={x!r}: must be a sequence of {g.size} numbers "
                              f"({', '.join(g.entries)})")
    return ValueError("inputs have the wrong sizes")


def _number_error(values, Ts) -> ValueError:
    """The entry that is not a real number (struct cannot pack it as a double)."""
    for g, x in zip(_CALL_INPUTS, values, strict=True):
        for entry, xi in zip(g.entries, x, strict=True):
            try:
                _PACK_TS.pack(xi)
            except struct.error as exc:
                return ValueError(f"{g.name}.{entry}={xi!r}: not a real number (inputs must be "
                                  f"real numbers; {exc})")
    return ValueError(f"Ts={Ts!r}: not a real number (inputs must be real numbers)")



def random_inputs(params: ControllerParams, n: int, rng: np.random.Generator,
                  margin: float = 0.1) -> dict[str, np.ndarray]:
    """N random points inside the domain, away from its boundary by about ``margin``.

    For tests and benchmarks.  Returns ``{"q", "v", "est", "ref", "path"}``, each
    of shape (N, k).  The curvature is drawn with ``|curv| <= (1 - margin)/R``.
    """
    R, u = params.R, rng.uniform
    lim = (1.0 - margin)
    lo, hi = params.estimate_box
    half_pi = lim * np.pi / 2
    q = np.column_stack([u(0, 30, n), u(-lim * R, lim * R, n),
                         u(-half_pi, half_pi, n), u(-half_pi, half_pi, n)])
    v = np.column_stack([u(-1, 5, n), u(-2, 2, n)])
    est = np.column_stack([u(a, b, n) for a, b in zip(lo, hi, strict=True)])
    ref = np.column_stack([u(params.eps_v, params.eps_v + 5, n), u(-2, 2, n)])
    path = np.column_stack([u(-lim / R, lim / R, n)] +
                           [u(-0.1, 0.1, n) / R ** (k + 1) for k in range(1, 4)])
    return {"q": q, "v": v, "est": est, "ref": ref, "path": path}
