"""CVODES / IDAS on the closed loop: integrators on a normalized output grid, failures caught.

Each integrator integrates ``dx/dsigma = H f(t0 + H sigma, x)`` from ``sigma = 0``
to the outputs ``sigma = 1, ..., m`` with ``p = (t0, H)``: one CasADi integrator
per number of outputs ``m`` serves every start time and spacing (the main run,
the refinement of torque peaks, the localisation of a failure), so none is
rebuilt.  The quadrature ``q = int tau dt`` gives the mean torque over each
output interval.  The Jacobian of the right-hand side is CasADi's AD of the
composed SX expression (CasADi builds it for the solver's Newton iteration).

A SUNDIALS failure (``CV_TOO_MUCH_WORK``: more than ``max_num_steps`` steps
within one output interval, i.e. the step size collapsed; ``CV_CONV_FAILURE``:
the Newton iteration failed repeatedly; ``CV_ERR_FAILURE``: the error test failed
repeatedly) raises :class:`SolverFailure` with the flag and SUNDIALS' own message
(read from the C stderr, where SUNDIALS prints it, during the call).
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import math
import re
import threading

import casadi as ca
import numpy as np

from runtime.sim.engine._model import ClosedLoop
from runtime.sim.scenario import Solver

#: Sundials statistics summed over all calls of a run (CasADi's names -> ours).
STATS = {"nsteps": "steps", "nfevals": "rhs_evaluations", "n_call_jacF": "jacobian_evaluations",
         "nlinsetups": "linear_setups", "netfails": "error_test_failures",
         "nncfails": "newton_failures", "nniters": "newton_iterations"}
_FLAG = re.compile(r"\b((?:CV|IDA)_[A-Z_]+)\b")
_AT = re.compile(r"t = ([-+0-9.eE]+)")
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
_STDERR_LOCK = threading.Lock()


def call_buffered(f: ca.Function, *inputs: np.ndarray) -> list[np.ndarray]:
    """``f`` on numpy arrays without DM conversions (``Function.buffer()``).

    Each input is C-contiguous with its CasADi shape transposed (a ``(k, n)``
    column-major matrix is a ``(n, k)`` array); the outputs come back the same way.
    """
    buf, trigger = f.buffer()
    args = [np.ascontiguousarray(a, dtype=float) for a in inputs]
    for i, a in enumerate(args):
        buf.set_arg(i, memoryview(a.reshape(-1)))
    outs = []
    for i in range(f.n_out()):
        rows, cols = f.size_out(i)
        out = np.empty((cols, rows) if cols > 1 else (rows,))
        buf.set_res(i, memoryview(out.reshape(-1)))
        outs.append(out)
    trigger()
    return outs


class SolverFailure(Exception):
    """The solver could not continue: ``flag`` (SUNDIALS' return flag) and its message.

    ``outputs_done``: how many outputs of the failed call lay before the time at
    which SUNDIALS stopped (from its message), or None if it did not say.
    """

    def __init__(self, flag: str, message: str, t0: float, t1: float,
                 outputs_done: int | None = None):
        self.flag, self.message, self.t0, self.t1 = flag, message, t0, t1
        self.outputs_done = outputs_done
        why = _EXPLAIN.get(flag, "")
        text = f"{flag}" + (f" ({why})" if why else "")
        if message:
            text += f": {message}"
        super().__init__(text)


@contextlib.contextmanager
def _captured_stderr():
    """Collect SUNDIALS' messages (CasADi writes them to Python's ``sys.stderr``)."""
    out: list[str] = []
    text = io.StringIO()
    with _STDERR_LOCK, contextlib.redirect_stderr(text):
        try:
            yield out
        finally:
            out.append(text.getvalue())


def _real_times(line: str, t0: float, H: float) -> str:
    """SUNDIALS' message with its normalized times and steps in seconds."""
    def time_(match):
        return f"t = {t0 + H * float(match.group(1)):.9g} s"

    def step(match):
        return f"h = {H * float(match.group(1)):.3g} s"

    try:
        line = _AT.sub(time_, line)
        return re.sub(r"h = ([-+0-9.eE]+)", step, line)
    except ValueError:
        return line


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
    """The integrators of one closed loop, by number of outputs, and their statistics."""

    def __init__(self, loop: ClosedLoop, solver: Solver, tol: Tolerances):
        if solver not in (Solver.CVODES, Solver.IDAS):
            raise ValueError(f"solver={solver!r}: the engine runs cvodes or idas")
        self.loop, self.solver, self.tol = loop, solver, tol
        sigma = ca.SX.sym("sigma")
        x = ca.SX.sym("x", 8)
        p = ca.SX.sym("p", 2)  # t0, H
        xdot, tau = loop.rhs(p[0] + p[1] * sigma, x)
        self._dae = {"t": sigma, "x": x, "p": p, "ode": p[1] * xdot, "quad": p[1] * tau}
        self._cache: dict[int, ca.Function] = {}
        self.reset()

    def reset(self) -> None:
        """Zero the statistics and warnings (a new run on the same integrators)."""
        self.stats = dict.fromkeys(STATS.values(), 0)
        self.stats["calls"] = 0
        self.stats["failed_calls"] = 0
        self.warnings: list[str] = []

    def get(self, m: int) -> ca.Function:
        F = self._cache.get(m)
        if F is None:
            opts = {"reltol": self.tol.rtol, "abstol": self.tol.atol,
                    "max_num_steps": self.tol.max_steps}
            F = ca.integrator(f"{self.solver.value}_{m}", self.solver.value, self._dae, 0.0,
                              [float(k) for k in range(1, m + 1)], opts)
            self._cache[m] = F
        return F

    def call(self, x0: np.ndarray, t0: float, H: float, m: int) -> tuple[np.ndarray, np.ndarray]:
        """States ``(8, m)`` at ``t0 + H k`` (k = 1..m) and ``int tau dt`` per interval ``(2, m)``.

        Raises
        ------
        SolverFailure
        """
        F = self.get(m)
        self.stats["calls"] += 1
        buf, trigger = F.buffer()
        x_in = np.array(x0, dtype=float)
        p_in = np.array([t0, H], dtype=float)
        X = np.empty((m, 8))
        Q = np.empty((m, 2))
        buf.set_arg(0, memoryview(x_in))
        buf.set_arg(2, memoryview(p_in))
        buf.set_res(0, memoryview(X.reshape(-1)))
        buf.set_res(2, memoryview(Q.reshape(-1)))
        with _captured_stderr() as err:
            try:
                trigger()
                failure = None
            except RuntimeError as exc:
                failure = exc
        st = buf.stats()
        for key, name in STATS.items():
            value = st.get(key)
            if isinstance(value, (int, float)) and value == value:
                self.stats[name] += int(value)
        if failure is None and "".join(err).strip():
            # A warning on a call that succeeded ("t + h = t": the step underflowed):
            # kept for the result, in seconds.
            for line in "".join(err).splitlines():
                if line.strip() and len(self.warnings) < 10:
                    self.warnings.append(_real_times(line.strip(), t0, H))
        if failure is not None:
            self.stats["failed_calls"] += 1
            found = _FLAG.findall(str(failure))
            flag = found[-1] if found else "failure"
            lines = [line.strip() for line in "".join(err).splitlines() if line.strip()]
            done = None
            for line in lines:  # SUNDIALS reports its time in the normalized units
                found_t = _AT.search(line)
                if found_t:
                    try:
                        sigma = float(found_t.group(1))
                    except ValueError:
                        continue
                    done = min(max(math.floor(sigma), 0), m - 1)
            message = "; ".join(_real_times(line, t0, H) for line in lines)
            if not message:
                message = str(failure).splitlines()[-1].strip()
            raise SolverFailure(flag, message, t0, t0 + m * H, done) from None
        X, Q = X.T, np.diff(Q.T, axis=1, prepend=0.0)
        if not np.isfinite(X).all():
            raise SolverFailure("nonfinite", "the solution is not finite", t0, t0 + m * H)
        return X, Q

    def advance(self, x0: np.ndarray, t0: float, H: float, m: int
                ) -> tuple[np.ndarray, np.ndarray, SolverFailure | None]:
        """As :meth:`call`, but on a failure the longest prefix of the outputs that can be
        computed (by bisection of the output range) and the failure."""
        try:
            X, Q = self.call(x0, t0, H, m)
            return X, Q, None
        except SolverFailure as exc:
            if m == 1:
                return np.empty((8, 0)), np.empty((2, 0)), exc
            done = exc.outputs_done
            if done is not None:  # SUNDIALS said where: integrate up to there, once
                if done == 0:
                    return np.empty((8, 0)), np.empty((2, 0)), exc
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
