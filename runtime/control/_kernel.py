"""The kernel: preallocated arrays bound once to the law (compiled, or the CasADi fall-back).

:class:`Kernel` is the sub-microsecond call of :meth:`Controller.kernel
<runtime.control.controller.Controller.kernel>`; :class:`ControlOutput` the named
result of one call; :class:`Backend` which implementation evaluates the law.
"""

from __future__ import annotations

import collections
import enum
from collections.abc import Sequence

import casadi as ca
import numpy as np

from runtime.control import errors
from runtime.control._layout import _INF_OK, _LAYOUT, _N_MARGIN, _N_OUT, _TS


class Backend(enum.Enum):
    """Which implementation evaluates the law."""

    AUTO = "auto"  #: compiled if possible, else CasADi with a RuntimeWarning
    COMPILED = "compiled"  #: the generated C in a shared library (BuildError if impossible)
    CASADI = "casadi"  #: the serialized CasADi SX functions (explicit choice: no warning)


class ControlOutput(collections.namedtuple("ControlOutput", _LAYOUT.output_entries)):
    """Result of one controller call: every output entry of the manifest as a field.

    Fields (manifest order): the torques, ``bhat_dot``, ``chat_dot``, ``what1_dot``,
    ``what2_dot`` (the update laws (10), (14) and of the offset estimates), the
    estimates advanced over ``Ts`` with the projection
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
        """(bhat_dot, chat_dot, what1_dot, what2_dot)."""
        return np.array(self[_LAYOUT.output("est_dot").slice])

    @property
    def est_next(self) -> np.ndarray:
        """(bhat, chat, what1, what2) advanced over Ts and projected onto their box."""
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
    est = property(lambda self: self._views["est"], doc="Input (bhat, chat, what1, what2).")
    ref = property(lambda self: self._views["ref"], doc="Input (v1*, dv1*/dt).")
    path = property(lambda self: self._views["path"], doc="Input curvature and 3 s-derivatives.")
    p = property(lambda self: self._views["p"], doc="Parameters (read-only).")
    Ts = property(lambda self: self._views["Ts"], doc="Input sample period (0: continuous).")
    tau = property(lambda self: self._views["tau"], doc="Output torques.")
    est_dot = property(lambda self: self._views["est_dot"], doc="Output est_dot (manifest order).")
    est_next = property(lambda self: self._views["est_next"], doc="Output advanced estimates.")
    diag = property(lambda self: self._views["diag"], doc="Output diagnostics (manifest order).")
    margins = property(lambda self: self._views["margins"], doc="Domain margins of the call.")

    def __call__(self) -> int:
        """Evaluate and return the status (0: OK)."""
        self.run()
        return int(self._out[-1])

    @property
    def status(self) -> int:
        """Status of the last call (:class:`runtime.control.errors.Status`, or a domain margin)."""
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
        x = self._in
        if not (np.isfinite(x) | (_INF_OK & (x == np.inf))).all():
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

