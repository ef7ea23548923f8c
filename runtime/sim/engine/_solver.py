"""What every backend of the reference integrator shares: the run's interface, failures.

A backend (:class:`Integrators`: the compiled driver of :mod:`._compiled`, CasADi's
integrators in the SX virtual machine of :mod:`._casadi`) integrates the closed loop
from ``(t0, x0)`` to the outputs ``t0 + k H``, ``k = 1..m`` (:meth:`Integrators.call`),
with the quadrature ``q = int tau dt`` over each output interval (the mean torques),
and evaluates the closed loop's measured quantities and torques at given states
(:meth:`Integrators.measure`, :meth:`Integrators.torques`).  Its statistics are per run:
:meth:`Integrators.reset` zeroes them, every call adds its own work.

A SUNDIALS failure (``CV_TOO_MUCH_WORK``: more than ``max_num_steps`` steps
within one output interval, i.e. the step size collapsed; ``CV_CONV_FAILURE``:
the Newton iteration failed repeatedly; ``CV_ERR_FAILURE``: the error test failed
repeatedly) raises :class:`SolverFailure` with the flag and SUNDIALS' own message
(the compiled driver's error handler keeps it; in CasADi's integrator it is read from
the C stderr, where SUNDIALS prints it, during the call).
"""

from __future__ import annotations

import dataclasses
import enum

import numpy as np

from runtime.sim.engine._model import ClosedLoop

#: The statistics every backend reports, summed over the calls of a run.
STAT_KEYS = ("steps", "rhs_evaluations", "jacobian_evaluations", "linear_setups",
             "error_test_failures", "newton_failures", "newton_iterations")
_EXPLAIN = {
    "CV_TOO_MUCH_WORK": "step-size collapse: more than max_num_steps steps within one output "
                        "interval",
    "IDA_TOO_MUCH_WORK": "step-size collapse: more than max_num_steps steps within one output "
                         "interval",
    "CV_CONV_FAILURE": "the Newton iteration failed to converge repeatedly (or with |h| = hmin)",
    "IDA_CONV_FAIL": "the Newton iteration failed to converge repeatedly (or with |h| = hmin)",
    "CV_ERR_FAILURE": "the local error test failed repeatedly (or with |h| = hmin)",
    "IDA_ERR_FAIL": "the local error test failed repeatedly (or with |h| = hmin)",
}


class SolverFailure(Exception):
    """The solver could not continue: ``flag`` (SUNDIALS' return flag) and its message.

    ``outputs_done``: how many outputs of the failed call lay before the time at
    which SUNDIALS stopped (from its message), or None if it did not say;
    ``partial``: the states and quadratures of those outputs when the backend kept
    them (the compiled driver does), else None.
    """

    def __init__(self, flag: str, message: str, t0: float, t1: float,
                 outputs_done: int | None = None,
                 partial: tuple[np.ndarray, np.ndarray] | None = None):
        self.flag, self.message, self.t0, self.t1 = flag, message, t0, t1
        self.outputs_done, self.partial = outputs_done, partial
        why = _EXPLAIN.get(flag, "")
        text = f"{flag}" + (f" ({why})" if why else "")
        if message:
            text += f": {message}"
        super().__init__(text)


@dataclasses.dataclass(frozen=True)
class Tolerances:
    """Settings of the variable-step solver.

    Parameters
    ----------
    rtol, atol : float
        Relative and absolute local error tolerances (every state).
    max_steps : int
        Steps allowed within one output interval before SUNDIALS gives up
        (``CV_TOO_MUCH_WORK``, reported as a step-size collapse).
    """

    rtol: float
    atol: float
    max_steps: int = 5_000


class Integrators:
    """The integrators of one closed loop, and their statistics (see the module docstring).

    Subclasses provide :meth:`call`, :meth:`measure`, :meth:`torques`, ``name`` and
    ``jacobian`` (how the Newton iteration's Jacobian is computed, for the metadata).
    """

    name = "abstract"
    jacobian = ""

    def __init__(self, loop: ClosedLoop, tol: Tolerances):
        self.loop, self.tol = loop, tol
        self.n_state = len(loop.state)
        m = loop.core.measure
        self._measure_sizes = [m.numel_out(i) for i in range(m.n_out())]
        self.reset()

    def reset(self) -> None:
        """Zero the statistics and warnings (a new run on the same integrators)."""
        self.stats = dict.fromkeys(STAT_KEYS, 0)
        self.stats["calls"] = 0
        self.stats["failed_calls"] = 0
        self.warnings: list[str] = []

    @property
    def description(self) -> dict:
        return {"backend": self.name}

    def call(self, x0: np.ndarray, t0: float, H: float, m: int) -> tuple[np.ndarray, np.ndarray]:
        """States ``(n, m)`` at ``t0 + H k`` (k = 1..m) and ``int tau dt`` per interval ``(2, m)``.

        Raises
        ------
        SolverFailure
        """
        raise NotImplementedError

    def measure(self, t: np.ndarray, X: np.ndarray) -> tuple[np.ndarray, ...]:
        """``(q, v, est, ref, path, forces)`` at the states ``X`` ``(n, k)`` and times ``t``
        ``(k,)``: each ``(k, size)``."""
        raise NotImplementedError

    def torques(self, t: np.ndarray, X: np.ndarray) -> np.ndarray:
        """The closed loop's torques ``(k, 2)`` at the states ``X`` ``(n, k)``."""
        raise NotImplementedError

    def advance(self, x0: np.ndarray, t0: float, H: float, m: int
                ) -> tuple[np.ndarray, np.ndarray, SolverFailure | None]:
        """As :meth:`call`, but on a failure the longest prefix of the outputs that can be
        computed (kept by the backend, or by bisection of the output range) and the failure."""
        n = self.n_state
        try:
            X, Q = self.call(x0, t0, H, m)
            return X, Q, None
        except SolverFailure as exc:
            if exc.partial is not None:
                return (*exc.partial, exc)
            if m == 1:
                return np.empty((n, 0)), np.empty((2, 0)), exc
            done = exc.outputs_done
            if done is not None:  # SUNDIALS said where: integrate up to there, once
                if done == 0:
                    return np.empty((n, 0)), np.empty((2, 0)), exc
                try:
                    X, Q = self.call(x0, t0, H, done)
                    return X, Q, exc
                except SolverFailure:
                    pass  # not reproduced: bisect
        half = m // 2
        X1, Q1, fail = self.advance(x0, t0, H, half)
        if fail is not None:
            return X1, Q1, fail
        X2, Q2, fail = self.advance(X1[:, -1], t0 + half * H, H, m - half)
        return np.hstack([X1, X2]), np.hstack([Q1, Q2]), fail


class EngineBackend(enum.Enum):
    """Which backend integrates: see :func:`runtime.sim.engine.run`."""

    AUTO = "auto"
    COMPILED = "compiled"
    CASADI = "casadi_sx"
