"""What one rollout runs: the scheme, the curvature family, the case (controller, robot, start)."""

from __future__ import annotations

import dataclasses
import enum
import math

import numpy as np

from runtime.control.params import ControllerParams
from runtime.sim import paths
from runtime.sim.plant import RobotParams

#: State of the rollout (``derive.rollout.STATE``; tests check they agree).
STATE = ("s", "d", "theta", "beta", "v1", "v2", "bhat", "chat", "what1", "what2")
_N_X = len(STATE)


class Scheme(enum.Enum):
    """How the controller is applied within a step; values name the step function."""

    ZOH = "rollout_step_zoh"  #: sampled data: once per step, torques held
    CONTINUOUS = "rollout_step"  #: at every RK4 stage, estimates in the RK4 state

    @property
    def code(self) -> int:
        """The driver's scheme argument."""
        return 1 if self is Scheme.ZOH else 0

    def function(self, tabulated: bool) -> str:
        """Name of the generated step (``..._poly...`` for a tabulated path)."""
        return self.value.replace("rollout_step", "rollout_step_poly") if tabulated \
            else self.value


def _finite(name: str, value, positive: bool = False) -> float:
    if isinstance(value, bool):
        raise ValueError(f"{name}={value!r}: must be a real number")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}={value!r}: must be a real number") from None
    if not math.isfinite(x) or (positive and not x > 0):
        raise ValueError(f"{name}={value!r}: must be finite" + (" and > 0" if positive else ""))
    return x


def _vector(name: str, value, n: int) -> tuple[float, ...]:
    try:
        items = tuple(value)
    except TypeError:
        raise ValueError(f"{name}={value!r}: must be a sequence of {n} numbers") from None
    if len(items) != n:
        raise ValueError(f"{name}={value!r}: must have {n} entries")
    return tuple(_finite(f"{name}[{i}]", x) for i, x in enumerate(items))


@dataclasses.dataclass(frozen=True, kw_only=True)
class CurvatureFamily:
    """Path curvature ``curv(s) = k0 + a sin(2 pi s / wavelength)`` of the compiled step.

    Parameters
    ----------
    k0 : float
        Constant part [1/m] (``1/radius`` for a ccw circle, 0 for a line).
    a : float
        Amplitude of the sinusoidal part [1/m] (default 0).
    wavelength : float
        Period in s [m], > 0 (default 1; irrelevant when ``a = 0``).
    """

    k0: float
    a: float = 0.0
    wavelength: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "k0", _finite("k0", self.k0))
        object.__setattr__(self, "a", _finite("a", self.a))
        object.__setattr__(self, "wavelength",
                           _finite("wavelength", self.wavelength, positive=True))

    @classmethod
    def from_path(cls, path: paths.Path) -> CurvatureFamily:
        """The family member of a Circle, StraightLine or SinusoidalCurvature.

        Raises ``ValueError`` for other paths (their curvature has no closed form
        in this family: use the Python loop of ``runtime.sim.loop``).
        """
        if isinstance(path, paths.Circle):
            return cls(k0=(1.0 if path.ccw else -1.0) / path.radius)
        if isinstance(path, paths.StraightLine):
            return cls(k0=0.0)
        if isinstance(path, paths.SinusoidalCurvature):
            return cls(k0=0.0, a=path.amplitude, wavelength=path.wavelength)
        raise ValueError(f"path {type(path).__name__}: not of the closed-form family (curv = "
                         "k0 + a sin(2 pi s / wavelength)); use CurvatureTable.from_path")

    def as_vector(self) -> np.ndarray:
        """The step's ``path_coef`` input ``(k0, a, lambda)``."""
        return np.array([self.k0, self.a, self.wavelength])

    @property
    def max_abs(self) -> float:
        """``max |curv|``."""
        return abs(self.k0) + abs(self.a)


@dataclasses.dataclass(frozen=True, eq=False)
class CurvatureTable:
    """A path's curvature as a table of interval polynomials, for the compiled rollout.

    Row ``i`` of ``coef`` holds ``c_0..c_7`` of ``curv(i h + u) = sum_m c_m u^m``,
    ``u`` in ``[0, h]``: the C^3 degree-7 Hermite interpolation of the path's
    ``(curv, curv', curv'', curv''')`` at nodes ``h`` apart
    (:class:`runtime.sim.paths.TabulatedPath`).  The compiled step evaluates the
    polynomial of the interval that holds the step's starting ``s`` (exact for the
    table; a step that crosses a node extrapolates it over ``< dt |v1|``), so any
    finite path runs in the compiled loop.

    Parameters
    ----------
    coef : array (n, 8)
    spacing : float
        ``h`` [m].
    closed : bool
        ``s`` is taken modulo ``n h`` (laps); else a state beyond ``[0, n h]`` stops
        the run (``end_of_path``).
    """

    coef: np.ndarray
    spacing: float
    closed: bool = False

    def __post_init__(self) -> None:
        c = np.ascontiguousarray(self.coef, dtype=float)
        if c.ndim != 2 or c.shape[1] != 8 or len(c) < 1 or not np.all(np.isfinite(c)):
            raise ValueError(f"coef: shape {c.shape}, expected finite (n, 8)")
        c.setflags(write=False)
        object.__setattr__(self, "coef", c)
        object.__setattr__(self, "spacing", _finite("spacing", self.spacing, positive=True))

    @classmethod
    def from_path(cls, path: paths.Path) -> CurvatureTable:
        """The table of a :class:`~runtime.sim.paths.TabulatedPath` (a CSV/spline path),
        or of any finite path tabulated at 2 cm."""
        if not isinstance(path, paths.TabulatedPath):
            path = paths.TabulatedPath.from_path(path)
        return cls(path.curvature_table(), path.spacing, path.closed)

    @property
    def length(self) -> float:
        return len(self.coef) * self.spacing

    @property
    def max_abs(self) -> float:
        """``max |curv|`` at the nodes and interval midpoints."""
        u = np.array([0.0, 0.5, 1.0]) * self.spacing
        return float(np.max(np.abs(np.polynomial.polynomial.polyval(u, self.coef.T))))


def rollout_path(path: paths.Path) -> CurvatureFamily | CurvatureTable:
    """What the compiled rollout takes for ``path``: the closed-form family for a circle,
    a line or a sinusoidal curvature, else the path's curvature table."""
    try:
        return CurvatureFamily.from_path(path)
    except ValueError:
        return CurvatureTable.from_path(path)


@dataclasses.dataclass(frozen=True, kw_only=True)
class RolloutCase:
    """One closed-loop run: controller, true robot, path, initial state, horizon.

    Parameters
    ----------
    controller : ControllerParams
        What the controller knows (gains, bounds).
    robot : RobotParams
        The true robot (flat ground: ``slope = 0``, the path-frame model has no heading).
    path : CurvatureFamily or CurvatureTable
        The reference path's curvature (:func:`rollout_path` of a path).
    q0 : (s, d, theta, beta)
        Initial path coordinates and steering angle.
    v0 : (v1, v2)
        Initial velocities.
    est0 : (bhat, chat, what1, what2) or (bhat, chat)
        Initial estimates (``ControllerParams.initial_estimates()``, or the scenario's
        ``est0``); the short form (bhat, chat) starts the offset estimates at 0.
    v1_ref : float
        Constant speed reference v1* [m/s] (its derivative is 0).
    dt : float
        Step [s], > 0 (the control period for ZOH).
    t_final : float
        Horizon [s], > 0, a whole number of steps (to 1e-9 relative).
    scheme : Scheme
        ``ZOH`` (default) or ``CONTINUOUS``.
    """

    controller: ControllerParams
    robot: RobotParams
    path: CurvatureFamily | CurvatureTable
    q0: tuple[float, float, float, float]
    v0: tuple[float, float]
    est0: tuple[float, ...]
    v1_ref: float
    dt: float
    t_final: float
    scheme: Scheme = Scheme.ZOH

    def __post_init__(self) -> None:
        if isinstance(self.path, paths.Path):
            object.__setattr__(self, "path", rollout_path(self.path))
        for name, cls in (("controller", ControllerParams), ("robot", RobotParams),
                          ("path", (CurvatureFamily, CurvatureTable)), ("scheme", Scheme)):
            if not isinstance(getattr(self, name), cls):
                what = " or ".join(c.__name__ for c in (cls if isinstance(cls, tuple) else (cls,)))
                raise ValueError(f"{name}: must be a {what}, got {type(getattr(self, name))}")
        if self.robot.slope != 0.0:
            raise ValueError(f"robot.slope={self.robot.slope!r}: the path-frame rollout "
                             "supports flat ground only (slope = 0)")
        try:
            n_est = 2 if len(self.est0) == 2 else 4
        except TypeError:
            n_est = 4
        for name, n in (("q0", 4), ("v0", 2), ("est0", n_est)):
            object.__setattr__(self, name, _vector(name, getattr(self, name), n))
        if n_est == 2:
            object.__setattr__(self, "est0", (*self.est0, 0.0, 0.0))
        for name in ("v1_ref", "dt", "t_final"):
            object.__setattr__(self, name, _finite(name, getattr(self, name), positive=True))
        n = self.t_final / self.dt
        if abs(n - round(n)) > 1e-9 * max(1.0, n):
            raise ValueError(f"t_final={self.t_final!r}: must be a whole number of steps "
                             f"dt={self.dt!r} (t_final/dt = {n!r})")

    @property
    def n_steps(self) -> int:
        return int(round(self.t_final / self.dt))

    @property
    def x0(self) -> np.ndarray:
        """Initial rollout state ``(q0, v0, est0)``."""
        return np.array([*self.q0, *self.v0, *self.est0])

    @classmethod
    def from_scenario(cls, scenario) -> RolloutCase:
        """The case of a :class:`runtime.sim.scenario.Scenario` the compiled loop can run.

        It must use h = tan, a constant speed, no disturbance, friction, noise or
        saturation, initial path coordinates ``q`` (a ``pose`` is projected) and, in
        sampled mode, ``Ts == dt``; any path runs (:func:`rollout_path`); the run is in
        the path frame
        (``runtime.sim.loop`` with ``frame = path`` is the same loop in Python).
        """
        from runtime.control.params import HFunction
        from runtime.sim.scenario import Mode

        sc, integ = scenario, scenario.integration
        why = []
        if sc.h is not HFunction.TAN:
            why.append("h must be tan")
        if not sc.speed.is_constant:
            why.append("the speed must be constant")
        if any(getattr(sc, k, None) is not None for k in ("disturbance", "friction", "noise",
                                                            "saturation")):
            why.append("no disturbance, friction, noise or saturation")
        if integ.mode is Mode.SAMPLED and abs(integ.Ts - integ.dt) > 1e-12 * integ.dt:
            why.append("Ts must equal dt")
        if why:
            raise ValueError(f"scenario {sc.name!r} is not a compiled-rollout case: "
                             + "; ".join(why))
        q0 = sc.initial.q
        if q0 is None:
            s, d, th = sc.path.path.project(*sc.initial.pose)
            q0 = (s, d, th, sc.initial.beta)
        return cls(controller=sc.controller, robot=sc.robot,
                   path=rollout_path(sc.path.path), q0=q0,
                   v0=sc.initial.v, est0=tuple(sc.est0), v1_ref=sc.speed(0.0)[0],
                   dt=integ.dt, t_final=integ.dt * integ.steps,
                   scheme=Scheme.ZOH if integ.mode is Mode.SAMPLED else Scheme.CONTINUOUS)

    @classmethod
    def paper(cls, *, scheme: Scheme = Scheme.ZOH, dt: float = 1e-3,
              t_final: float = 20.0, robot: RobotParams | None = None) -> RolloutCase:
        """Section V: ccw circle R = 5 m, v1* = 3 m/s, q(0) = (0, 1, -0.7328, -0.041),
        v(0) = 0, bhat(0) = 0.91, chat(0) = 2, the paper's gains and true robot."""
        return cls(controller=ControllerParams.paper(),
                   robot=RobotParams.paper() if robot is None else robot,
                   path=CurvatureFamily(k0=1 / 5.0), q0=(0.0, 1.0, -0.7328, -0.041),
                   v0=(0.0, 0.0), est0=(0.91, 2.0), v1_ref=3.0, dt=dt, t_final=t_final,
                   scheme=scheme)
