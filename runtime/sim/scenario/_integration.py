"""The ``[integration]`` section: mode, frame, solver, step and tolerances."""

from __future__ import annotations

import dataclasses
import enum
import math
from typing import Any

from runtime.sim.scenario._validate import _choice, _real, _steps


class Mode(enum.Enum):
    """How the controller is applied."""

    #: Controller evaluated at every RK4 stage, estimates integrated with est_dot.
    CONTINUOUS = "continuous"
    #: Controller every Ts, torques held (ZOH), estimates advanced by est_next.
    SAMPLED = "sampled"


class Frame(enum.Enum):
    """Coordinates of the integrated robot model."""

    #: World frame (x, y, psi, beta, v1, v2); (s, d, theta) measured by projection
    #: (the cross-check; the only frame for a slope).
    WORLD = "world"
    #: Path frame, model (1): (s, d, theta, beta, v1, v2) directly (the reference:
    #: d is a state, not a difference of two positions; docs/simulation.md).
    PATH = "path"


class Solver(enum.Enum):
    """How a run is integrated (``integration.solver``)."""

    #: The reference: CVODES (SUNDIALS BDF, variable step and order) through CasADi,
    #: Jacobian by automatic differentiation, error control by ``rtol``/``atol``
    #: (``runtime.sim.engine``).  Continuous mode only.
    CVODES = "cvodes"
    #: SUNDIALS' IDAS on the same right-hand side: the reference's cross-check.
    IDAS = "idas"
    #: Fixed-step classical RK4 at ``dt`` in the Python loop (``runtime.sim.loop``);
    #: the only choice in sampled mode (the plant between samples).
    RK4 = "rk4"


#: Default tolerances of the variable-step solvers: a decade tighter than where every
#: reported figure of Section V stops moving (docs/simulation.md, "Tolerances").
DEFAULT_RTOL, DEFAULT_ATOL = 1e-10, 1e-12


#: First step of an automatic ``dt`` in continuous mode [s]: it resolves Section V with a
#: factor 2 (``docs/simulation.md``); :func:`runtime.sim.loop.simulate` refines it further
#: when the stiffness estimate of the run asks for it.
AUTO_DT = 2e-5
#: Largest automatic plant step in sampled mode [s].
AUTO_PLANT_DT = 1e-4


@dataclasses.dataclass(frozen=True, kw_only=True)
class Integration:
    """How a run is integrated and sampled.

    Parameters
    ----------
    t_final : float
        Horizon [s], > 0.  Give it or ``laps``.
    laps : float, optional
        The run lasts this many laps of a closed path at the reference speed (> 0):
        ``t_final`` becomes the time at which ``int v1* dt`` reaches ``laps`` times the
        path's length (set by :class:`~runtime.sim.scenario.Scenario`, which knows the
        path and the speed profile).
    dt : float or None
        RK4 step [s], in (0, 0.1].  In sampled mode the plant's step; with ``solver =
        cvodes/idas`` only the base of ``record_interval``.  ``None`` (or ``"auto"`` in
        TOML, the default) chooses it: :data:`AUTO_DT` in continuous mode, where an RK4
        run (the engine does not apply, or ``solver = "rk4"``) is then checked against
        the stiffness estimate and re-run with a smaller step while it is not resolved
        (``dt_auto`` is then True); in sampled mode the largest step <=
        :data:`AUTO_PLANT_DT` that divides ``Ts`` (the held torque is not stiff).
    mode : Mode
        ``continuous`` (default) or ``sampled``.
    Ts : float, optional
        Controller period [s] of the sampled mode, a multiple of ``dt``.
    frame : Frame
        ``path`` (default; model (1), the reference) or ``world`` (the pose projected
        on the path: the cross-check, and the only frame on a slope).
    record_interval : float, optional
        Spacing of the recorded samples [s], a multiple of ``dt`` (of ``Ts`` in
        sampled mode); default the multiple of ``dt`` (``Ts``) nearest to 1 ms.
        With ``cvodes``/``idas`` the output grid of the solver's dense output.
    solver : Solver, optional
        ``cvodes``, ``idas`` or ``rk4``; default (None): ``cvodes`` in continuous mode
        where ``runtime.sim.engine`` has the scenario's closed loop in closed form
        (else ``rk4``, and the result says why), ``rk4`` in sampled mode.
    rtol, atol : float
        Relative and absolute tolerances of ``cvodes``/``idas`` (default 1e-10, 1e-12).
    delay_samples : int
        Computation delay of the sampled mode in samples, >= 0 (default 0): the
        torque computed from the state at t_k is applied over
        [t_{k+n}, t_{k+n+1}] (zero torque before the first one arrives).
    """

    t_final: float | None = None
    laps: float | None = None
    dt: float | None = None
    mode: Mode = Mode.CONTINUOUS
    Ts: float | None = None
    frame: Frame = Frame.PATH
    record_interval: float | None = None
    solver: Solver | None = None
    rtol: float = DEFAULT_RTOL
    atol: float = DEFAULT_ATOL
    delay_samples: int = 0
    #: True when ``dt`` was chosen (not given): set by ``dt = None``, kept by a
    #: ``replace`` that leaves ``dt`` alone (:meth:`Scenario.replace`).
    dt_auto: bool = dataclasses.field(default=False, repr=False)
    #: True when ``t_final`` was computed from ``laps`` (by :class:`Scenario`).
    t_from_laps: bool = dataclasses.field(default=False, repr=False)

    def __post_init__(self) -> None:
        if self.laps is not None:
            object.__setattr__(self, "laps", _real("integration.laps", self.laps, lo=0,
                                                   lo_open=True))
            if self.t_final is not None and not self.t_from_laps:
                raise ValueError(f"integration.laps = {self.laps:g} and integration.t_final = "
                                 f"{self.t_final!r}: give one of them (laps sets t_final)")
        elif self.t_final is None:
            raise ValueError("integration.t_final: required (horizon [s], > 0), or laps = N "
                             "(N laps of a closed path at the reference speed)")
        elif self.t_from_laps:
            object.__setattr__(self, "t_from_laps", False)
        if self.t_final is not None:
            object.__setattr__(self, "t_final", _real("integration.t_final", self.t_final,
                                                      lo=0, lo_open=True))
        object.__setattr__(self, "mode", _choice("integration.mode", self.mode, Mode))
        if self.dt is None or self.dt == "auto":
            object.__setattr__(self, "dt_auto", True)
            if self.mode is Mode.SAMPLED and isinstance(self.Ts, (int, float)) \
                    and not isinstance(self.Ts, bool) and self.Ts > 0:
                dt = self.Ts / math.ceil(self.Ts / AUTO_PLANT_DT * (1 - 1e-12))
            else:
                dt = AUTO_DT
            if isinstance(self.t_final, float) and self.t_final < dt:
                dt = self.t_final
            object.__setattr__(self, "dt", dt)
        object.__setattr__(self, "dt", _real("integration.dt", self.dt, lo=0, hi=0.1,
                                             lo_open=True))
        object.__setattr__(self, "frame", _choice("integration.frame", self.frame, Frame))
        if self.mode is Mode.SAMPLED:
            if self.Ts is None:
                raise ValueError("integration.Ts: required in sampled mode (controller period "
                                 "[s], a multiple of integration.dt)")
            object.__setattr__(self, "Ts", _real("integration.Ts", self.Ts, lo=0, lo_open=True))
            _steps("integration.Ts", self.Ts, self.dt)
        elif self.Ts is not None:
            raise ValueError("integration.Ts: only used with mode = 'sampled'")
        n = self.delay_samples
        if isinstance(n, bool) or not isinstance(n, int) or n < 0:
            raise ValueError(f"integration.delay_samples = {n!r}: must be an integer >= 0")
        if n and self.mode is not Mode.SAMPLED:
            raise ValueError("integration.delay_samples: only used with mode = 'sampled'")
        base = self.Ts if self.mode is Mode.SAMPLED else self.dt
        if self.record_interval is None:
            object.__setattr__(self, "record_interval", base * max(1, round(1e-3 / base)))
        else:
            object.__setattr__(self, "record_interval", _real(
                "integration.record_interval", self.record_interval, lo=0, lo_open=True))
            _steps("integration.record_interval", self.record_interval, base)
        if self.t_final is not None and self.t_final < self.dt:
            raise ValueError(f"integration.t_final = {self.t_final!r}: must be >= "
                             f"integration.dt = {self.dt!r}")
        if self.solver is not None:
            object.__setattr__(self, "solver", _choice("integration.solver", self.solver,
                                                       Solver))
            if self.mode is Mode.SAMPLED and self.solver is not Solver.RK4:
                raise ValueError(f"integration.solver = {self.solver.value!r}: sampled mode "
                                 "steps the plant between samples with RK4 at dt; use 'rk4' "
                                 "or leave it out")
        object.__setattr__(self, "rtol", _real("integration.rtol", self.rtol, lo=0, hi=1e-2,
                                               lo_open=True))
        object.__setattr__(self, "atol", _real("integration.atol", self.atol, lo=0, hi=1.0,
                                               lo_open=True))

    @property
    def steps(self) -> int:
        """Number of RK4 steps (the horizon rounded to a whole number of steps)."""
        return max(1, round(self.t_final / self.dt))

    @property
    def substeps(self) -> int:
        """Plant steps per controller period (1 in continuous mode)."""
        return _steps("integration.Ts", self.Ts, self.dt) if self.mode is Mode.SAMPLED else 1

    @property
    def record_every(self) -> int:
        """Steps between recorded samples."""
        return _steps("integration.record_interval", self.record_interval, self.dt)

    def to_dict(self) -> dict[str, Any]:
        length = {"laps": self.laps} if self.laps is not None else {"t_final": self.t_final}
        out = {**length, "dt": "auto" if self.dt_auto else self.dt,
               "mode": self.mode.value, "frame": self.frame.value,
               "record_interval": self.record_interval, "rtol": self.rtol, "atol": self.atol}
        if self.Ts is not None:
            out["Ts"] = self.Ts
        if self.solver is not None:
            out["solver"] = self.solver.value
        if self.delay_samples:
            out["delay_samples"] = self.delay_samples
        return out
