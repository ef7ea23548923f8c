"""Which backend integrates a closed loop: the compiled engine, or the SX virtual machine.

:func:`make_integrators` builds the compiled driver's integrators (:mod:`._compiled`)
when it can and otherwise, after a RuntimeWarning that says why and what to install
(never silently), CasADi's integrators in the SX virtual machine (:mod:`._casadi`).
"""

from __future__ import annotations

import warnings

from runtime.control import build
from runtime.sim.engine import _compiled
from runtime.sim.engine._casadi import CasadiIntegrators
from runtime.sim.engine._model import ClosedLoop
from runtime.sim.engine._solver import EngineBackend, Integrators, Tolerances
from runtime.sim.scenario import Solver

_WARNED: set[str] = set()


def _warn_fallback(exc: Exception) -> None:
    """Say once per process and reason that the reference integrator runs in the SX VM."""
    text = str(exc)
    if text in _WARNED:
        return
    _WARNED.add(text)
    warnings.warn(
        f"nhtrack: the compiled reference integrator is not available ({text}). Falling back "
        "to CasADi's integrator in the SX virtual machine: the same results, several times "
        "slower (docs/performance.md, `make bench` -> sim_section_v_sx_s). Install a C "
        "compiler and SUNDIALS >= 6 (Debian: apt-get install libsundials-dev; or set "
        "SUNDIALS_DIR) to use the compiled engine.", RuntimeWarning, stacklevel=4)


def make_integrators(loop: ClosedLoop, solver: Solver, tol: Tolerances,
                     backend: EngineBackend = EngineBackend.AUTO) -> Integrators:
    """The integrators of ``loop``: the compiled driver (cvodes), or CasADi's in the SX
    virtual machine (idas; ``backend = CASADI``; ``AUTO`` when the compiled engine cannot
    be built, after a RuntimeWarning).

    Raises
    ------
    runtime.control.build.BuildError
        ``backend = COMPILED`` and the compiled engine cannot be built.
    ValueError
        ``backend = COMPILED`` with ``solver = IDAS`` (the compiled driver runs CVODES).
    """
    if not isinstance(backend, EngineBackend):
        raise ValueError(f"backend={backend!r}: must be one of "
                         f"{[b.value for b in EngineBackend]}")
    if solver is Solver.IDAS and backend is EngineBackend.COMPILED:
        raise ValueError("backend=compiled runs cvodes; idas (the cross-check) runs in CasADi's "
                         "SX virtual machine: use backend=auto or casadi_sx")
    if solver is Solver.IDAS or backend is EngineBackend.CASADI:
        return CasadiIntegrators(loop, solver, tol)
    try:
        return _compiled.CompiledIntegrators(loop, tol, _compiled.load(loop.structure))
    except build.BuildError as exc:
        if backend is EngineBackend.COMPILED:
            raise
        _warn_fallback(exc)
        return CasadiIntegrators(loop, solver, tol)
