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
"""

from __future__ import annotations

import collections
import ctypes
import dataclasses
import enum
import os
import struct
import threading
import time
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path

import casadi as ca
import numpy as np

from runtime import artifacts, build, errors
from runtime.params import ControllerParams, HFunction

_LAYOUT = artifacts.layout()
_N_OUT = _LAYOUT.n_out
_N_MARGIN = len(_LAYOUT.margins)
_P = _LAYOUT.input("p")
_TS = _LAYOUT.input("Ts")
#: Inputs given per call (all but p and Ts); artifacts checks they come first.
_CALL_INPUTS = tuple(g for g in _LAYOUT.inputs if g.name not in ("p", "Ts"))
_N_CALL = sum(g.size for g in _CALL_INPUTS)
_CALL_SIZES = tuple(g.size for g in _CALL_INPUTS)
_PACK_CALL = struct.Struct(f"={_N_CALL}d")
_PACK_TS = struct.Struct("=d")
_TS_BYTE_OFFSET = 8 * _TS.offset
_UNPACK_OUT = struct.Struct(f"={_N_OUT + _N_MARGIN + 1}d")

#: Median of the compiled ``kernel.run()`` from ``python -m bench.call_overhead`` on the
#: reference 2-core machine; quoted by the fall-back warning next to the measured cost.
REFERENCE_COMPILED_CALL_US = 0.44


class Backend(enum.Enum):
    """Which implementation evaluates the law."""

    AUTO = "auto"  #: compiled if possible, else CasADi with a RuntimeWarning
    COMPILED = "compiled"  #: the generated C in a shared library (BuildError if impossible)
    CASADI = "casadi"  #: the serialized CasADi SX functions (explicit choice: no warning)


class ControlOutput(collections.namedtuple("ControlOutput", _LAYOUT.output_entries)):
    """Result of one controller call: every output entry of the manifest as a field.

    Fields (manifest order): the torques, ``bhat_dot``, ``chat_dot`` (the update
    laws (10), (14)), the estimates advanced over ``Ts`` with the projection
    (equal to the clamped inputs for ``Ts = 0``) and every diagnostic by name.
    The properties group them as arrays.
    """

    __slots__ = ()

    @property
    def tau(self) -> np.ndarray:
        """Wheel torques (tau1, tau2) of (13)."""
        return np.array(self[_LAYOUT.output("tau").slice])

    @property
    def est_dot(self) -> np.ndarray:
        """(bhat_dot, chat_dot)."""
        return np.array(self[_LAYOUT.output("est_dot").slice])

    @property
    def est_next(self) -> np.ndarray:
        """(bhat, chat) advanced over Ts and projected onto the bounds."""
        return np.array(self[_LAYOUT.output("est_next").slice])

    @property
    def diag(self) -> dict[str, float]:
        """Diagnostics by name."""
        g = _LAYOUT.output("diag")
        return dict(zip(g.entries, self[g.slice], strict=True))


def _margin_failures(margins: np.ndarray) -> int:
    k = int(errors.first_failing_margin(margins[None, :])[0])
    return errors.Status.OK if k < 0 else errors.DOMAIN_STATUS_BASE + k


class Kernel:
    """Preallocated arrays bound once to the law: the low-level, sub-microsecond call.

    Write the inputs in place (``kernel.q[:] = ...``; bind ``q = kernel.q`` once
    to save the attribute look-up), call ``kernel.run()`` (trigger only) or
    ``kernel()`` (trigger and return the status), read the outputs in place.  The
    guard runs inside the call: outside the domain the outputs are NaN and
    :attr:`status` is non-zero; :meth:`check` raises the specific error.  ``p``
    holds the controller's parameters and is read-only.  Not thread-safe: use
    one kernel per thread.
    """

    __slots__ = ("run", "backend", "_in", "_out", "_views", "_keep")

    def __init__(self, p: np.ndarray, backend: Backend):
        self.backend = backend
        self._in = np.zeros(_LAYOUT.n_in)
        self._out = np.full(_N_OUT + _N_MARGIN + 1, np.nan)
        self._views = {g.name: self._in[g.slice] for g in _LAYOUT.inputs}
        self._views.update({g.name: self._out[g.slice] for g in _LAYOUT.outputs})
        self._views["margins"] = self._out[_N_OUT:_N_OUT + _N_MARGIN]
        self._views["status"] = self._out[-1:]
        self._views["p"][:] = p
        self._views["p"].flags.writeable = False
        self._keep: list = []

    def _bind(self, function: ca.Function, outputs: Sequence[str]) -> object:
        """Bind the arrays to ``function``'s buffer; returns the trigger."""
        buf, trigger = function.buffer()
        for i, g in enumerate(_LAYOUT.inputs):
            buf.set_arg(i, memoryview(self._views[g.name]))
        for i, name in enumerate(outputs):
            buf.set_res(i, memoryview(self._views[name]))
        self._keep.append(buf)
        return trigger

    q = property(lambda self: self._views["q"], doc="Input q = (s, d, theta, beta).")
    v = property(lambda self: self._views["v"], doc="Input v = (v1, v2).")
    est = property(lambda self: self._views["est"], doc="Input (bhat, chat).")
    ref = property(lambda self: self._views["ref"], doc="Input (v1*, dv1*/dt).")
    path = property(lambda self: self._views["path"], doc="Input curvature and 3 s-derivatives.")
    p = property(lambda self: self._views["p"], doc="Parameters (read-only).")
    Ts = property(lambda self: self._views["Ts"], doc="Input sample period (0: continuous).")
    tau = property(lambda self: self._views["tau"], doc="Output torques.")
    est_dot = property(lambda self: self._views["est_dot"], doc="Output (bhat_dot, chat_dot).")
    est_next = property(lambda self: self._views["est_next"], doc="Output advanced estimates.")
    diag = property(lambda self: self._views["diag"], doc="Output diagnostics (manifest order).")
    margins = property(lambda self: self._views["margins"], doc="Domain margins of the call.")

    def __call__(self) -> int:
        """Evaluate and return the status (0: OK)."""
        self.run()
        return int(self._out[-1])

    @property
    def status(self) -> int:
        """Status of the last call (:class:`runtime.errors.Status`, or a domain margin)."""
        status = self._out[-1]
        if status != status:  # NaN: the output arrays as allocated
            raise RuntimeError("the kernel has not been run: call kernel() or kernel.run() "
                               "before reading its status, error or output")
        return int(status)

    def error(self) -> errors.ControllerError | None:
        """The error the last call's status stands for, or None."""
        inputs = {g.name: self._in[g.slice].tolist() for g in _LAYOUT.inputs}
        return errors.error_for_status(self.status, inputs, self._out[_N_OUT:-1].tolist(),
                                       self._out[:_N_OUT].tolist())

    def check(self) -> None:
        """Raise the last call's error, if any."""
        err = self.error()
        if err is not None:
            raise err

    def output(self) -> ControlOutput:
        """The last call's outputs as a :class:`ControlOutput` (raises on a failed call)."""
        self.check()
        return ControlOutput._make(self._out[:_N_OUT].tolist())


class _CompiledKernel(Kernel):
    __slots__ = ()

    def __init__(self, p: np.ndarray, guarded: ca.Function):
        super().__init__(p, Backend.COMPILED)
        self.run = self._bind(guarded, [g.name for g in _LAYOUT.outputs] + ["margins", "status"])


class _CasadiKernel(Kernel):
    """The same guard in Python around the deserialized SX functions (fall-back)."""

    __slots__ = ("_law", "_domain")

    def __init__(self, p: np.ndarray, law: ca.Function, domain: ca.Function):
        super().__init__(p, Backend.CASADI)
        self._law = self._bind(law, [g.name for g in _LAYOUT.outputs])
        buf, self._domain = domain.buffer()
        for i, g in enumerate(_LAYOUT.domain_inputs):
            buf.set_arg(i, memoryview(self._views[g.name]))
        buf.set_res(0, memoryview(self._views["margins"]))
        self._keep.append(buf)
        self.run = self._guarded

    def _guarded(self) -> None:
        out, status = self._out, errors.Status.OK
        if not np.isfinite(self._in).all():
            status = errors.Status.NONFINITE_INPUT
        elif not self._in[_TS.offset] >= 0:
            status = errors.Status.NEGATIVE_TS
        if status != errors.Status.OK:
            out[:-1] = np.nan
        else:
            self._domain()
            status = _margin_failures(out[_N_OUT:-1])
            if status != errors.Status.OK:
                out[:_N_OUT] = np.nan
            else:
                self._law()
                if not np.isfinite(out[:_N_OUT]).all():
                    status = errors.Status.NONFINITE_OUTPUT
        out[-1] = status


@dataclasses.dataclass(frozen=True, eq=False)
class BatchOutput:
    """Outputs of :meth:`Controller.batch` for N points, with a status per point.

    ``status[i] == 0`` where point ``i`` was evaluated; elsewhere its outputs are
    NaN (or, for ``Status.NONFINITE_OUTPUT``, what the law produced) and
    :meth:`error` / :meth:`message` say why.
    """

    tau: np.ndarray  #: (N, 2)
    est_dot: np.ndarray  #: (N, 2)
    est_next: np.ndarray  #: (N, 2)
    diag: np.ndarray  #: (N, n_diag), columns in manifest order (see :meth:`column`)
    margins: np.ndarray  #: (N, n_margins)
    status: np.ndarray  #: (N,) int32
    inputs: Mapping[str, np.ndarray]  #: the inputs, broadcast to (N, k)

    @property
    def ok(self) -> np.ndarray:
        """Boolean mask of the points evaluated without error."""
        return self.status == errors.Status.OK

    def column(self, name: str) -> np.ndarray:
        """One output entry by name (``"tau1"``, ``"bhat_dot"``, ``"z2"``, ...) for all points."""
        for g in _LAYOUT.outputs:
            if name in g.entries:
                return getattr(self, g.name)[:, g.entries.index(name)]
        raise KeyError(f"{name!r} is not an output entry; known: {_LAYOUT.output_entries}")

    def error(self, i: int) -> errors.ControllerError | None:
        """The error of point ``i``, or None."""
        inputs = {name: arr[i].tolist() for name, arr in self.inputs.items()}
        outputs = np.concatenate([getattr(self, g.name)[i] for g in _LAYOUT.outputs])
        return errors.error_for_status(int(self.status[i]), inputs, self.margins[i].tolist(),
                                       outputs.tolist())

    def message(self, i: int) -> str:
        """Why point ``i`` failed ('' if it did not)."""
        err = self.error(i)
        return "" if err is None else f"{type(err).__name__}: {err}"

    def raise_for_status(self) -> None:
        """Raise the error of the first failed point (its index in the message)."""
        bad = np.flatnonzero(self.status != errors.Status.OK)
        if bad.size:
            i = int(bad[0])
            err = self.error(i)
            raise type(err)(f"point {i} (of {bad.size} failed): {err}") from err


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
    runtime.build.BuildError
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


def _default_threads() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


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
        kernel.est[:] = (k.b0, k.c0)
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
        est : (bhat, chat)
            Current estimates of b = 1/l and c = 1/r.
        ref : (v1*, dv1*/dt)
            Speed reference and its time derivative.
        path : (curv, curv', curv'', curv''')
            Curvature of the path at s and its first three s-derivatives.

        Returns
        -------
        ControlOutput
            Named fields; ``.tau``, ``.bhat_dot``, ``.chat_dot``, each diagnostic.

        Raises
        ------
        runtime.errors.DomainError
            A non-finite input or a failed domain condition (the subclass names
            which, the message says by how much).
        runtime.errors.NonFiniteOutputError
            The law overflowed at valid inputs.
        """
        return self._call(q, v, est, ref, path, 0.0)

    def step(self, q: Sequence[float], v: Sequence[float], est: Sequence[float],
             ref: Sequence[float], path: Sequence[float], Ts: float) -> ControlOutput:
        """Like :meth:`evaluate`, with the estimates advanced over a sample period.

        ``result.est_next`` is ``clamp(est + Ts * est_dot)`` onto
        ``[1/l_max, 1/l_min] x [1/r_max, 1/r_min]`` (sampled-data use: apply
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
        threads = _default_threads() if threads is None else int(threads)
        outs = {g.name: np.empty((n, g.size)) for g in _LAYOUT.outputs}
        outs["margins"] = np.empty((n, _N_MARGIN))
        status = np.empty(n, dtype=np.int32)
        in_ptrs = (ctypes.c_void_p * len(_LAYOUT.inputs))(
            *[arrays[g.name].ctypes.data for g in _LAYOUT.inputs])
        strides = (ctypes.c_long * len(_LAYOUT.inputs))(
            *[arrays[g.name].shape[1] if arrays[g.name].ndim == 2 else 0
              for g in _LAYOUT.inputs])
        out_names = [g.name for g in _LAYOUT.outputs] + ["margins"]
        out_ptrs = (ctypes.c_void_p * len(out_names))(*[outs[k].ctypes.data for k in out_names])
        if n:
            self._compiled.batch[self.h.value](n, in_ptrs, strides, out_ptrs,
                                               status.ctypes.data, max(1, threads))
        inputs = {g.name: np.broadcast_to(arrays[g.name].reshape(-1, g.size), (n, g.size))
                  for g in _LAYOUT.inputs}
        return BatchOutput(**outs, status=status, inputs=inputs)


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


def _batch_inputs(values) -> tuple[dict[str, np.ndarray], int]:
    """C-contiguous float arrays, (N, k) or (k,) (broadcast), and N."""
    arrays, n = {}, None
    for g, x in zip([*_CALL_INPUTS, _TS], values, strict=True):
        try:
            if np.iscomplexobj(x):  # the cast would drop the imaginary part
                raise TypeError("complex values")
            a = np.ascontiguousarray(x, dtype=float)
        except (TypeError, ValueError, OverflowError) as exc:  # OverflowError: int > 1e308
            raise ValueError(f"{g.name}: must be real numbers ({exc})") from None
        if g.size == 1 and a.ndim == 0:
            a = a.reshape(1)
        elif g.size == 1 and a.ndim == 1 and a.shape[0] != 1:
            a = a.reshape(-1, 1)  # Ts given per point as shape (N,)
        if not (a.shape == (g.size,) or (a.ndim == 2 and a.shape[1] == g.size)):
            raise ValueError(f"{g.name}: shape {a.shape}, expected (N, {g.size}) or "
                             f"({g.size},) ({', '.join(g.entries)})")
        if a.ndim == 2:
            if n is not None and a.shape[0] != n:
                raise ValueError(f"{g.name}: {a.shape[0]} rows, other inputs have {n}")
            n = a.shape[0]
        arrays[g.name] = a
    return arrays, (1 if n is None else n)


def _batch_casadi(h: HFunction, arrays: dict[str, np.ndarray], n: int) -> BatchOutput:
    """The batch guard in numpy around mapped CasADi functions (fall-back backend)."""
    full = {g.name: np.broadcast_to(arrays[g.name].reshape(-1, g.size), (n, g.size))
            for g in _LAYOUT.inputs}
    status = np.zeros(n, dtype=np.int32)
    finite = np.ones(n, dtype=bool)
    for a in full.values():
        finite &= np.isfinite(a).all(axis=1)
    status[~finite] = errors.Status.NONFINITE_INPUT
    with np.errstate(invalid="ignore"):
        status[(status == 0) & ~(full["Ts"][:, 0] >= 0)] = errors.Status.NEGATIVE_TS
    margins = np.full((n, _N_MARGIN), np.nan)
    todo = np.flatnonzero(status == 0)
    if todo.size:
        dom = artifacts.casadi_function(_LAYOUT.domain_function).map(int(todo.size))
        margins[todo] = np.asarray(dom(*[full[g.name][todo].T for g in _LAYOUT.domain_inputs])).T
        first = errors.first_failing_margin(margins[todo])
        status[todo[first >= 0]] = errors.DOMAIN_STATUS_BASE + first[first >= 0]
    outs = {g.name: np.full((n, g.size), np.nan) for g in _LAYOUT.outputs}
    todo = np.flatnonzero(status == 0)
    if todo.size:
        law = artifacts.casadi_function(_LAYOUT.controllers[h.value]).map(int(todo.size))
        res = law(*[full[g.name][todo].T for g in _LAYOUT.inputs])
        for g, r in zip(_LAYOUT.outputs, res, strict=True):
            outs[g.name][todo] = np.asarray(r).T
        bad = np.zeros(todo.size, dtype=bool)
        for g in _LAYOUT.outputs:
            bad |= ~np.isfinite(outs[g.name][todo]).all(axis=1)
        status[todo[bad]] = errors.Status.NONFINITE_OUTPUT
    return BatchOutput(**outs, margins=margins, status=status, inputs=full)


def random_inputs(params: ControllerParams, n: int, rng: np.random.Generator,
                  margin: float = 0.1) -> dict[str, np.ndarray]:
    """N random points inside the domain, away from its boundary by about ``margin``.

    For tests and benchmarks.  Returns ``{"q", "v", "est", "ref", "path"}``, each
    of shape (N, k).  The curvature is drawn with ``|curv| <= (1 - margin)/R``.
    """
    R, u = params.R, rng.uniform
    lim = (1.0 - margin)
    (b_l, b_u), (c_l, c_u) = params.estimate_bounds
    half_pi = lim * np.pi / 2
    q = np.column_stack([u(0, 30, n), u(-lim * R, lim * R, n),
                         u(-half_pi, half_pi, n), u(-half_pi, half_pi, n)])
    v = np.column_stack([u(-1, 5, n), u(-2, 2, n)])
    est = np.column_stack([u(b_l, b_u, n), u(c_l, c_u, n)])
    ref = np.column_stack([u(params.eps_v, params.eps_v + 5, n), u(-2, 2, n)])
    path = np.column_stack([u(-lim / R, lim / R, n)] +
                           [u(-0.1, 0.1, n) / R ** (k + 1) for k in range(1, 4)])
    return {"q": q, "v": v, "est": est, "ref": ref, "path": path}
