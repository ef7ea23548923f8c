"""The reference integrator in CasADi's SX virtual machine: the fall-back without a compiler.

CasADi's ``integrator(..., 'cvodes' | 'idas', ...)`` on the closed loop with the
scenario's numbers folded into the SX graph (``ClosedLoop.rhs``).  Each integrator
integrates ``dx/dsigma = H f(t0 + H sigma, x)`` from ``sigma = 0`` to the outputs
``sigma = 1, ..., m`` with ``p = (t0, H)``: one CasADi integrator per number of
outputs ``m`` serves every start time and spacing (the main run, the refinement of
torque peaks, the localisation of a failure), so none is rebuilt.  The Jacobian of
the right-hand side is CasADi's AD of the composed SX expression (CasADi builds it
for the solver's Newton iteration).

Statistics: SUNDIALS' counters (steps, RHS evaluations, ...) restart with every
call; CasADi's count of Jacobian calls (``n_call_jacF``) is cumulative over the
calls on one integrator memory.  Each integrator therefore keeps one buffer (one
memory) for all its calls, and a call adds the difference of that count.
"""

from __future__ import annotations

import contextlib
import io
import math
import re
import threading

import casadi as ca
import numpy as np

from runtime.sim.engine._model import ClosedLoop
from runtime.sim.engine._solver import Integrators, SolverFailure, Tolerances
from runtime.sim.scenario import Solver

#: Per-call SUNDIALS statistics (CasADi's names -> ours).
STATS = {"nsteps": "steps", "nfevals": "rhs_evaluations", "nlinsetups": "linear_setups",
         "netfails": "error_test_failures", "nncfails": "newton_failures",
         "nniters": "newton_iterations"}
#: CasADi's cumulative per-memory counters (-> ours), differenced per call.
CUMULATIVE = {"n_call_jacF": "jacobian_evaluations"}
_FLAG = re.compile(r"\b((?:CV|IDA)_[A-Z_]+)\b")
_AT = re.compile(r"t = ([-+0-9.eE]+)")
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


class _Bound:
    """One integrator with its persistent buffer (one CasADi memory) and in/out arrays."""

    def __init__(self, F: ca.Function, n: int, m: int):
        self.F = F
        self.buf, self.trigger = F.buffer()
        self.x_in = np.empty(n)
        self.p_in = np.empty(2)
        self.X = np.empty((m, n))
        self.Q = np.empty((m, 2))
        self.buf.set_arg(0, memoryview(self.x_in))
        self.buf.set_arg(2, memoryview(self.p_in))
        self.buf.set_res(0, memoryview(self.X.reshape(-1)))
        self.buf.set_res(2, memoryview(self.Q.reshape(-1)))
        self.seen = dict.fromkeys(CUMULATIVE, 0)


class CasadiIntegrators(Integrators):
    """CasADi's ``cvodes`` / ``idas`` integrators of one closed loop, by number of outputs."""

    name = "casadi_sx"
    jacobian = "CasADi AD of the composed SX right-hand side"

    def __init__(self, loop: ClosedLoop, solver: Solver, tol: Tolerances):
        if solver not in (Solver.CVODES, Solver.IDAS):
            raise ValueError(f"solver={solver!r}: the engine runs cvodes or idas")
        self.solver = solver
        super().__init__(loop, tol)
        sigma = ca.SX.sym("sigma")
        x = ca.SX.sym("x", self.n_state)
        p = ca.SX.sym("p", 2)  # t0, H
        xdot, tau = loop.rhs(p[0] + p[1] * sigma, x)
        self._dae = {"t": sigma, "x": x, "p": p, "ode": p[1] * xdot, "quad": p[1] * tau}
        self._cache: dict[int, _Bound] = {}
        self._maps: dict[tuple[str, int], ca.Function] = {}

    def get(self, m: int) -> _Bound:
        b = self._cache.get(m)
        if b is None:
            opts = {"reltol": self.tol.rtol, "abstol": self.tol.atol,
                    "max_num_steps": self.tol.max_steps}
            F = ca.integrator(f"{self.solver.value}_{m}", self.solver.value, self._dae, 0.0,
                              [float(k) for k in range(1, m + 1)], opts)
            b = self._cache[m] = _Bound(F, self.n_state, m)
        return b

    def call(self, x0: np.ndarray, t0: float, H: float, m: int) -> tuple[np.ndarray, np.ndarray]:
        b = self.get(m)
        self.stats["calls"] += 1
        b.x_in[:] = x0
        b.p_in[:] = (t0, H)
        with _captured_stderr() as err:
            try:
                b.trigger()
                failure = None
            except RuntimeError as exc:
                failure = exc
        st = b.buf.stats()
        for key, name in STATS.items():
            value = st.get(key)
            if isinstance(value, (int, float)) and value == value:
                self.stats[name] += int(value)
        for key, name in CUMULATIVE.items():
            value = st.get(key)
            if isinstance(value, (int, float)) and value == value:
                self.stats[name] += int(value) - b.seen[key]
                b.seen[key] = int(value)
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
        X, Q = b.X.T.copy(), np.diff(b.Q.T, axis=1, prepend=0.0)
        if not np.isfinite(X).all():
            raise SolverFailure("nonfinite", "the solution is not finite", t0, t0 + m * H)
        return X, Q

    def _map(self, which: str, n: int) -> ca.Function:
        f = self._maps.get((which, n))
        if f is None:
            base = getattr(self.loop, which)
            f = self._maps[(which, n)] = base.map(n) if n > 1 else base
        return f

    def measure(self, t: np.ndarray, X: np.ndarray):
        n = len(t)
        outs = call_buffered(self._map("measure", n), np.asarray(t, float), X.T)
        return tuple(a.reshape(n, -1) for a in outs)

    def torques(self, t: np.ndarray, X: np.ndarray) -> np.ndarray:
        n = len(t)
        return call_buffered(self._map("rhs", n), np.asarray(t, float), X.T)[1].reshape(n, -1)
