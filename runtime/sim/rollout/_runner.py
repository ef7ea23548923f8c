"""Running cases: :class:`CompiledRollout` (one library per process) and :func:`rollout`."""

from __future__ import annotations

import ctypes
import os
import threading
import warnings

import numpy as np

from runtime.control import build
from runtime.control.controller import Backend
from runtime.sim.rollout._case import CurvatureTable, RolloutCase
from runtime.sim.rollout._driver import _STRICT, _Driver, _run_casadi, load_driver
from runtime.sim.rollout._result import RolloutResult, Workspace, _exit_for


class CompiledRollout:
    """Runs :class:`RolloutCase` s through the compiled loop (one library per process).

    Parameters
    ----------
    backend : Backend
        ``AUTO`` (default): compiled, or the serialized CasADi step in a Python
        loop after a ``RuntimeWarning`` (about 100x slower) if no compiler works;
        ``COMPILED`` raises ``BuildError`` instead; ``CASADI`` uses the Python
        loop without a warning (a reference for tests).
    cache_dir : path, optional
        Build cache (default that of :mod:`runtime.control.build`).

    Thread-safe: concurrent :meth:`run` calls use separate arrays.
    """

    def __init__(self, *, backend: Backend = Backend.AUTO,
                 cache_dir: str | os.PathLike | None = None):
        if not isinstance(backend, Backend):
            raise ValueError(f"backend={backend!r}: must be one of {[str(b) for b in Backend]}")
        self._driver: _Driver | None = None
        if backend is not Backend.CASADI:
            try:
                self._driver = load_driver(cache_dir)
            except build.BuildError as exc:
                if backend is Backend.COMPILED:
                    raise
                warnings.warn(f"nhtrack: cannot compile the rollout ({exc}); running the "
                              "serialized CasADi step in a Python loop, about 100x slower. "
                              "Install a C compiler (gcc) or set CC.", RuntimeWarning,
                              stacklevel=2)

    @property
    def backend(self) -> Backend:
        return Backend.CASADI if self._driver is None else Backend.COMPILED

    def run(self, case: RolloutCase, *, diag: bool = False,
            workspace: Workspace | None = None) -> RolloutResult:
        """Integrate ``case`` to ``t_final`` or to its first domain exit.

        Parameters
        ----------
        case : RolloutCase
        diag : bool
            Also record the controller's diagnostics at each step (slightly slower).
        workspace : Workspace, optional
            Reuse these arrays instead of allocating new ones: the result's
            arrays are then views into it, overwritten by the next run that uses
            it (for loops that keep only summaries, see ``runtime.studies.montecarlo``).
        """
        if not isinstance(case, RolloutCase):
            raise ValueError(f"case={case!r}: must be a RolloutCase")
        n = case.n_steps
        if workspace is None:
            workspace = Workspace()
        xs, tau, margins, dg = workspace.arrays(n, diag)
        table = case.path if isinstance(case.path, CurvatureTable) else None
        path_in = np.zeros(9) if table is not None else case.path.as_vector()
        inputs = [case.x0, case.controller.to_vector(), case.robot.as_vector(),
                  path_in, np.array([case.v1_ref, 0.0])]
        if self._driver is None:
            status, done = _run_casadi(case, inputs, xs, tau, margins, dg)
        else:
            done_c = ctypes.c_long(0)
            common = (_STRICT.ctypes.data, xs.ctypes.data, tau.ctypes.data, margins.ctypes.data,
                      None if dg is None else dg.ctypes.data, ctypes.byref(done_c))
            if table is None:
                status = self._driver.run(case.scheme.code, n,
                                          *[a.ctypes.data for a in inputs], case.dt, *common)
            else:
                status = self._driver.run_table(
                    case.scheme.code, n, *[a.ctypes.data for a in inputs[:3]],
                    table.coef.ctypes.data, len(table.coef), table.spacing,
                    table.length if table.closed else 0.0, inputs[4].ctypes.data, case.dt,
                    *common)
            done = done_c.value
            # Either loop: the step needs more work space than the driver has.
            if status < 0:
                raise build.BuildError("rollout driver: the step needs more work space than "
                                       "the driver provides (NHT_MAX_WORK)")
        exit_ = _exit_for(status, done, case, margins)
        return RolloutResult(case=case, t=np.arange(done + 1) * case.dt, state=xs[:done + 1],
                             tau=tau[:done], margins=margins[:done + 1],
                             diag=None if dg is None else dg[:done], exit=exit_)


_DEFAULT: dict[Backend, CompiledRollout] = {}
#: Guards _DEFAULT. Not the driver's lock: CompiledRollout() takes that one in
#: load_driver, and a threading.Lock is not reentrant (rollout() deadlocked).
_DEFAULT_LOCK = threading.Lock()


def rollout(case: RolloutCase, *, diag: bool = False, backend: Backend = Backend.AUTO
            ) -> RolloutResult:
    """Run one case with a shared :class:`CompiledRollout` (see :meth:`CompiledRollout.run`)."""
    with _DEFAULT_LOCK:
        if backend not in _DEFAULT:
            _DEFAULT[backend] = CompiledRollout(backend=backend)
        runner = _DEFAULT[backend]
    return runner.run(case, diag=diag)
