"""Simulation scenarios: frozen dataclasses and the TOML loader.

A :class:`Scenario` holds everything one closed-loop run needs: the reference
path, the speed profile ``v1*(t)``, the initial state, the true robot
(:class:`runtime.plant.RobotParams`, hidden from the controller), the
controller's parameters and ``h`` choice, the integration settings and the
optional non-parametric uncertainty (torque disturbance, friction).

:func:`load_scenario` reads a TOML file (see ``scenarios/*.toml`` and
``docs/simulation.md``); every unknown key and every invalid value raises a
``ValueError`` that names the key (``integration.dt``) and the allowed values
or range.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import tomllib
from collections.abc import Mapping
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from runtime import paths
from runtime.control.params import ControllerParams, HFunction, LambdaForm
from runtime.plant import RobotParams

#: Large tube half-width used for the controller when the path has none (a straight
#: line): Section II, "choose R to be a very large constant if curv(s) = 0".
LARGE_R = 1000.0


def _real(key: str, value: Any, *, lo: float | None = None, hi: float | None = None,
          lo_open: bool = False, hi_open: bool = False) -> float:
    """A finite real number in a range, or a ValueError naming ``key`` and the range."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{key} = {value!r}: must be a real number")
    x = float(value)
    rng = f"{'(' if lo_open else '['}{'-inf' if lo is None else f'{lo:g}'}, " \
          f"{'inf' if hi is None else f'{hi:g}'}{')' if hi_open else ']'}"
    if not math.isfinite(x):
        raise ValueError(f"{key} = {value!r}: must be finite, in {rng}")
    if lo is not None and (x <= lo if lo_open else x < lo):
        raise ValueError(f"{key} = {value!r}: must be in {rng}")
    if hi is not None and (x >= hi if hi_open else x > hi):
        raise ValueError(f"{key} = {value!r}: must be in {rng}")
    return x


def _pair(key: str, value: Any, n: int = 2) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise ValueError(f"{key} = {value!r}: must be a list of {n} real numbers")
    return tuple(_real(f"{key}[{i}]", v) for i, v in enumerate(value))


def _choice(key: str, value: Any, enum_cls: type[enum.Enum]) -> enum.Enum:
    """An enum member from its string value or (lower-case) name."""
    if isinstance(value, enum_cls):
        return value
    for m in enum_cls:
        if isinstance(value, str) and value.lower() in (str(m.value), m.name.lower()):
            return m
    allowed = [m.value if isinstance(m.value, str) else m.name.lower() for m in enum_cls]
    raise ValueError(f"{key} = {value!r}: must be one of {', '.join(map(repr, allowed))}")


def _frozen(value: Any) -> Any:
    """Lists (of lists) as tuples, so that options compare and hash by value."""
    if isinstance(value, (list, tuple, np.ndarray)):
        return tuple(_frozen(v) for v in value)
    return value


# --- path --------------------------------------------------------------------------


class PathKind(enum.Enum):
    """Reference paths of ``runtime.paths``."""

    CIRCLE = "circle"
    LINE = "line"
    SINUSOIDAL = "sinusoidal"
    WAYPOINTS = "waypoints"


#: Per kind: required keys, optional keys with defaults.
_PATH_KEYS: dict[PathKind, tuple[tuple[str, ...], dict[str, Any]]] = {
    PathKind.CIRCLE: (("radius",), {"center": (0.0, 0.0), "ccw": True}),
    PathKind.LINE: ((), {"origin": (0.0, 0.0), "heading": 0.0, "R": math.inf}),
    PathKind.SINUSOIDAL: (("amplitude", "wavelength"), {"origin": (0.0, 0.0), "heading0": 0.0}),
    PathKind.WAYPOINTS: (("points",), {}),
}


@dataclasses.dataclass(frozen=True)
class PathSpec:
    """A reference path by kind and options; :attr:`path` is the built geometry.

    Parameters
    ----------
    kind : PathKind
        ``circle`` (radius, center=[0, 0], ccw=true), ``line`` (origin=[0, 0],
        heading=0, R=inf), ``sinusoidal`` (amplitude [1/m], wavelength [m],
        origin=[0, 0], heading0=0: ``curv(s) = amplitude sin(2 pi s / wavelength)``)
        or ``waypoints`` (points = [[x, y], ...], at least 3).
    options : mapping
        The options of that kind (missing optional ones get their defaults).
    """

    kind: PathKind
    options: Mapping[str, Any]
    path: paths.Path = dataclasses.field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        kind = _choice("path.type", self.kind, PathKind)
        object.__setattr__(self, "kind", kind)
        required, optional = _PATH_KEYS[kind]
        opts = dict(self.options)
        allowed = ["type", *required, *optional]
        for key in opts:
            if key not in allowed:
                raise ValueError(f"path.{key}: unknown key for a {kind.value} path; "
                                 f"allowed: {', '.join(allowed)}")
        for key in required:
            if key not in opts:
                raise ValueError(f"path.{key}: required for a {kind.value} path")
        full = {k: _frozen(v) for k, v in {**optional, **opts}.items()}
        full.pop("type", None)
        object.__setattr__(self, "options", full)
        object.__setattr__(self, "path", self._build(kind, full))

    @staticmethod
    def _build(kind: PathKind, o: dict[str, Any]) -> paths.Path:
        if kind is PathKind.CIRCLE:
            if not isinstance(o["ccw"], bool):
                raise ValueError(f"path.ccw = {o['ccw']!r}: must be true or false")
            return _wrapped("path", lambda: paths.Circle(
                _real("path.radius", o["radius"], lo=0, lo_open=True),
                _pair("path.center", o["center"]), o["ccw"]))
        if kind is PathKind.LINE:
            R = o["R"] if o["R"] == math.inf else _real("path.R", o["R"], lo=0, lo_open=True)
            return _wrapped("path", lambda: paths.StraightLine(
                _pair("path.origin", o["origin"]), _real("path.heading", o["heading"]), R))
        if kind is PathKind.SINUSOIDAL:
            return _wrapped("path", lambda: paths.SinusoidalCurvature(
                _real("path.amplitude", o["amplitude"]),
                _real("path.wavelength", o["wavelength"], lo=0, lo_open=True),
                _pair("path.origin", o["origin"]), _real("path.heading0", o["heading0"])))
        pts = o["points"]
        if (not isinstance(pts, (list, tuple, np.ndarray)) or len(pts) < 3
                or any(not isinstance(p, (list, tuple, np.ndarray)) or len(p) != 2 for p in pts)):
            raise ValueError(f"path.points = {pts!r}: must be a list of at least 3 [x, y] pairs")
        pts = [_pair(f"path.points[{i}]", list(p)) for i, p in enumerate(pts)]
        return _wrapped("path.points", lambda: paths.WaypointPath(np.array(pts)))

    def to_dict(self) -> dict[str, Any]:
        def plain(v):
            return [plain(x) for x in v] if isinstance(v, tuple) else v

        return {"type": self.kind.value, **{k: plain(v) for k, v in self.options.items()}}


def _wrapped(key: str, make):
    """Call ``make``; prefix a ValueError from the geometry with ``key``."""
    try:
        return make()
    except ValueError as exc:
        if str(exc).startswith(key):
            raise
        raise ValueError(f"{key}: {exc}") from None


# --- speed profile -------------------------------------------------------------------


class SpeedKind(enum.Enum):
    """Shapes of the speed reference ``v1*(t)``."""

    CONSTANT = "constant"
    RAMP = "ramp"
    SINUSOID = "sinusoid"


@dataclasses.dataclass(frozen=True, kw_only=True)
class SpeedProfile:
    """Speed reference ``v1*(t)`` [m/s] and its derivative.

    ``constant``: ``v``.  ``ramp``: from ``v`` to ``v_end`` between ``t_start`` and
    ``t_start + duration`` along half a cosine (``dv1*/dt`` continuous).
    ``sinusoid``: ``v + amplitude sin(2 pi t / period)``.  Theorem 1 needs
    ``v1* >= eps_v > 0``: :attr:`minimum` is checked against the controller's
    ``eps_v`` by :class:`Scenario`.
    """

    kind: SpeedKind = SpeedKind.CONSTANT
    v: float
    v_end: float | None = None
    t_start: float = 0.0
    duration: float | None = None
    amplitude: float | None = None
    period: float | None = None

    _FIELDS = {SpeedKind.CONSTANT: (("v",), ()),
               SpeedKind.RAMP: (("v", "v_end", "duration"), ("t_start",)),
               SpeedKind.SINUSOID: (("v", "amplitude", "period"), ())}

    def __post_init__(self) -> None:
        object.__setattr__(self, "kind", _choice("speed.profile", self.kind, SpeedKind))
        required, optional = self._FIELDS[self.kind]
        for f in dataclasses.fields(self):
            if f.name == "kind":
                continue
            value = getattr(self, f.name)
            if f.name not in required + optional:
                if value != f.default:
                    raise ValueError(f"speed.{f.name}: not used by a {self.kind.value} profile; "
                                     f"allowed: {', '.join(('profile',) + required + optional)}")
                continue
            if value is None:
                raise ValueError(f"speed.{f.name}: required for a {self.kind.value} profile")
        object.__setattr__(self, "v", _real("speed.v", self.v, lo=0, lo_open=True))
        if self.kind is SpeedKind.RAMP:
            object.__setattr__(self, "v_end", _real("speed.v_end", self.v_end, lo=0, lo_open=True))
            object.__setattr__(self, "duration", _real("speed.duration", self.duration, lo=0,
                                                       lo_open=True))
            object.__setattr__(self, "t_start", _real("speed.t_start", self.t_start, lo=0))
        elif self.kind is SpeedKind.SINUSOID:
            object.__setattr__(self, "amplitude", _real("speed.amplitude", self.amplitude,
                                                        lo=0, hi=self.v, hi_open=True))
            object.__setattr__(self, "period", _real("speed.period", self.period, lo=0,
                                                     lo_open=True))

    @property
    def is_constant(self) -> bool:
        return self.kind is SpeedKind.CONSTANT

    @property
    def minimum(self) -> float:
        """Smallest value of ``v1*(t)`` over ``t >= 0``."""
        if self.kind is SpeedKind.RAMP:
            return min(self.v, self.v_end)
        if self.kind is SpeedKind.SINUSOID:
            return self.v - self.amplitude
        return self.v

    def __call__(self, t: float) -> tuple[float, float]:
        """``(v1*(t), dv1*/dt(t))``."""
        if self.kind is SpeedKind.CONSTANT:
            return self.v, 0.0
        if self.kind is SpeedKind.RAMP:
            u = (t - self.t_start) / self.duration
            if u <= 0.0:
                return self.v, 0.0
            if u >= 1.0:
                return self.v_end, 0.0
            dv = self.v_end - self.v
            return (self.v + dv * (1 - math.cos(math.pi * u)) / 2,
                    dv * math.pi / (2 * self.duration) * math.sin(math.pi * u))
        w = 2 * math.pi / self.period
        return self.v + self.amplitude * math.sin(w * t), self.amplitude * w * math.cos(w * t)

    def to_dict(self) -> dict[str, Any]:
        required, optional = self._FIELDS[self.kind]
        return {"profile": self.kind.value, **{k: getattr(self, k) for k in required + optional}}


# --- initial state ---------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, kw_only=True)
class InitialState:
    """Initial robot state and estimates.

    Give the configuration either in path coordinates, ``q = (s, d, theta, beta)``
    (as the paper does), or as a world pose ``pose = (x, y, psi)`` with ``beta``.
    ``bhat``/``chat`` default to the controller's ``b0``/``c0`` (the paper's choice).
    """

    q: tuple[float, float, float, float] | None = None
    pose: tuple[float, float, float] | None = None
    beta: float | None = None
    v: tuple[float, float] = (0.0, 0.0)
    bhat: float | None = None
    chat: float | None = None

    def __post_init__(self) -> None:
        if (self.q is None) == (self.pose is None):
            raise ValueError("initial: give exactly one of q = [s, d, theta, beta] or "
                             "pose = [x, y, psi] (with beta)")
        if self.q is not None:
            if self.beta is not None:
                raise ValueError("initial.beta: only with pose (q already holds beta)")
            q = _pair("initial.q", self.q, 4)
            for i, name in ((2, "theta"), (3, "beta")):
                _real(f"initial.q[{i}] ({name})", q[i], lo=-math.pi / 2, hi=math.pi / 2,
                      lo_open=True, hi_open=True)
            object.__setattr__(self, "q", q)
        else:
            object.__setattr__(self, "pose", _pair("initial.pose", self.pose, 3))
            if self.beta is None:
                raise ValueError("initial.beta: required with pose")
            object.__setattr__(self, "beta", _real("initial.beta", self.beta, lo=-math.pi / 2,
                                                   hi=math.pi / 2, lo_open=True, hi_open=True))
        object.__setattr__(self, "v", _pair("initial.v", self.v))
        for name in ("bhat", "chat"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, _real(f"initial.{name}", getattr(self, name)))

    def to_dict(self) -> dict[str, Any]:
        out = {k: (list(v) if isinstance(v, tuple) else v)
               for k, v in dataclasses.asdict(self).items() if v is not None}
        return out


# --- integration ---------------------------------------------------------------------


class Mode(enum.Enum):
    """How the controller is applied."""

    #: Controller evaluated at every RK4 stage, estimates integrated with est_dot.
    CONTINUOUS = "continuous"
    #: Controller every Ts, torques held (ZOH), estimates advanced by est_next.
    SAMPLED = "sampled"


class Frame(enum.Enum):
    """Coordinates of the integrated robot model."""

    #: World frame (x, y, psi, beta, v1, v2); (s, d, theta) measured by projection.
    WORLD = "world"
    #: Path frame, model (1): (s, d, theta, beta, v1, v2) directly (cross-check).
    PATH = "path"


def _steps(key: str, interval: float, dt: float) -> int:
    """``interval / dt`` as an integer, or a ValueError naming ``key``."""
    n = round(interval / dt)
    if n < 1 or abs(n * dt - interval) > 1e-9 * interval:
        raise ValueError(f"{key} = {interval!r}: must be a positive integer multiple of "
                         f"integration.dt = {dt!r}")
    return n


@dataclasses.dataclass(frozen=True, kw_only=True)
class Integration:
    """Fixed-step RK4 settings.

    Parameters
    ----------
    t_final : float
        Horizon [s], > 0.
    dt : float
        RK4 step [s] (default 1 ms), in (0, 0.1].  In sampled mode the plant's step.
    mode : Mode
        ``continuous`` (default) or ``sampled``.
    Ts : float, optional
        Controller period [s] of the sampled mode, a multiple of ``dt``.
    frame : Frame
        ``world`` (default; the reference) or ``path`` (model (1), cross-check).
    record_interval : float, optional
        Spacing of the recorded samples [s], a multiple of ``dt`` (of ``Ts`` in
        sampled mode); default the multiple of ``dt`` (``Ts``) nearest to 1 ms.
    """

    t_final: float
    dt: float = 1e-3
    mode: Mode = Mode.CONTINUOUS
    Ts: float | None = None
    frame: Frame = Frame.WORLD
    record_interval: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "t_final", _real("integration.t_final", self.t_final, lo=0,
                                                  lo_open=True))
        object.__setattr__(self, "dt", _real("integration.dt", self.dt, lo=0, hi=0.1,
                                             lo_open=True))
        object.__setattr__(self, "mode", _choice("integration.mode", self.mode, Mode))
        object.__setattr__(self, "frame", _choice("integration.frame", self.frame, Frame))
        if self.mode is Mode.SAMPLED:
            if self.Ts is None:
                raise ValueError("integration.Ts: required in sampled mode (controller period "
                                 "[s], a multiple of integration.dt)")
            object.__setattr__(self, "Ts", _real("integration.Ts", self.Ts, lo=0, lo_open=True))
            _steps("integration.Ts", self.Ts, self.dt)
        elif self.Ts is not None:
            raise ValueError("integration.Ts: only used with mode = 'sampled'")
        base = self.Ts if self.mode is Mode.SAMPLED else self.dt
        if self.record_interval is None:
            object.__setattr__(self, "record_interval", base * max(1, round(1e-3 / base)))
        else:
            object.__setattr__(self, "record_interval", _real(
                "integration.record_interval", self.record_interval, lo=0, lo_open=True))
            _steps("integration.record_interval", self.record_interval, base)
        if self.t_final < self.dt:
            raise ValueError(f"integration.t_final = {self.t_final!r}: must be >= "
                             f"integration.dt = {self.dt!r}")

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
        out = {"t_final": self.t_final, "dt": self.dt, "mode": self.mode.value,
               "frame": self.frame.value, "record_interval": self.record_interval}
        if self.Ts is not None:
            out["Ts"] = self.Ts
        return out


# --- uncertainty -----------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, kw_only=True)
class TorqueDisturbance:
    """Bounded generalized disturbance ``bias + amplitude sin(2 pi frequency t + phase)``.

    Two components (wheel, steering) [N m], added to ``B tau`` in (2).  Bounded by
    ``|bias| + |amplitude|``.
    """

    bias: tuple[float, float] = (0.0, 0.0)
    amplitude: tuple[float, float] = (0.0, 0.0)
    frequency: tuple[float, float] = (1.0, 1.0)
    phase: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("bias", "amplitude", "frequency", "phase"):
            object.__setattr__(self, name, _pair(f"disturbance.{name}", getattr(self, name)))
        for i in range(2):
            _real(f"disturbance.frequency[{i}]", self.frequency[i], lo=0)

    def __call__(self, t: float) -> tuple[float, float]:
        b, a, f, p = self.bias, self.amplitude, self.frequency, self.phase
        return (b[0] + a[0] * math.sin(2 * math.pi * f[0] * t + p[0]),
                b[1] + a[1] * math.sin(2 * math.pi * f[1] * t + p[1]))

    @property
    def bound(self) -> tuple[float, float]:
        return tuple(abs(b) + abs(a) for b, a in zip(self.bias, self.amplitude, strict=True))

    def to_dict(self) -> dict[str, Any]:
        return {k: list(v) for k, v in dataclasses.asdict(self).items()}


@dataclasses.dataclass(frozen=True, kw_only=True)
class Friction:
    """Coulomb + viscous friction on (v1, v2), saturated at ``limit``.

    ``f_i = -clip(coulomb_i tanh(v_i / v_eps) + viscous_i v_i, -limit_i, limit_i)``
    (generalized forces [N, N m]).  ``tanh`` smooths the Coulomb sign over
    ``|v| < v_eps`` so that RK4 stays accurate; ``limit`` keeps it bounded.
    """

    coulomb: tuple[float, float] = (0.0, 0.0)
    viscous: tuple[float, float] = (0.0, 0.0)
    v_eps: float = 0.01
    limit: tuple[float, float] = (10.0, 10.0)

    def __post_init__(self) -> None:
        for name in ("coulomb", "viscous", "limit"):
            vals = _pair(f"friction.{name}", getattr(self, name))
            for i, x in enumerate(vals):
                _real(f"friction.{name}[{i}]", x, lo=0)
            object.__setattr__(self, name, vals)
        object.__setattr__(self, "v_eps", _real("friction.v_eps", self.v_eps, lo=0,
                                                lo_open=True))

    def __call__(self, v1: float, v2: float) -> tuple[float, float]:
        c, k, lim, e = self.coulomb, self.viscous, self.limit, self.v_eps
        f1 = c[0] * math.tanh(v1 / e) + k[0] * v1
        f2 = c[1] * math.tanh(v2 / e) + k[1] * v2
        return -min(max(f1, -lim[0]), lim[0]), -min(max(f2, -lim[1]), lim[1])

    def to_dict(self) -> dict[str, Any]:
        out = {k: list(v) if isinstance(v, tuple) else v
               for k, v in dataclasses.asdict(self).items()}
        return out


# --- scenario --------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, kw_only=True)
class Scenario:
    """One closed-loop run.  See :func:`load_scenario` for the TOML form."""

    name: str
    path: PathSpec
    speed: SpeedProfile
    initial: InitialState
    robot: RobotParams
    controller: ControllerParams
    integration: Integration
    h: HFunction = HFunction.TAN
    disturbance: TorqueDisturbance | None = None
    friction: Friction | None = None
    description: str = ""

    def __post_init__(self) -> None:
        checks = (("path", PathSpec), ("speed", SpeedProfile), ("initial", InitialState),
                  ("robot", RobotParams), ("controller", ControllerParams),
                  ("integration", Integration))
        for name, cls in checks:
            if not isinstance(getattr(self, name), cls):
                raise ValueError(f"{name}: must be a {cls.__name__}")
        object.__setattr__(self, "h", _choice("controller.h", self.h, HFunction))
        c = self.controller
        path_R = self.path.path.R
        if c.R > path_R * (1 + 1e-12):
            raise ValueError(f"controller.R = {c.R!r}: must be <= the path's R = 1/max|curv| "
                             f"= {path_R:.6g} (Section II: the projection is undefined beyond)")
        if self.h is HFunction.IDENTITY and self.path.kind is not PathKind.LINE:
            raise ValueError(f"controller.h = 'identity': only for a straight path (curv = 0, "
                             f"Section IV.B); path.type is {self.path.kind.value!r}: use 'tan'")
        if self.speed.minimum < c.eps_v:
            raise ValueError(f"speed: the profile drops to {self.speed.minimum:g} m/s, below "
                             f"controller.eps_v = {c.eps_v:g} (Theorem 1 needs v1* >= eps_v > 0)")
        (b_l, b_u), (c_l, c_u) = c.estimate_bounds
        for name, value, lo, hi in (("bhat", self.bhat0, b_l, b_u),
                                    ("chat", self.chat0, c_l, c_u)):
            if not lo <= value <= hi:
                raise ValueError(f"initial.{name} = {value!r}: must be in the projection "
                                 f"interval [{lo:.6g}, {hi:.6g}]")
        if self.integration.frame is Frame.PATH and self.robot.slope != 0.0:
            raise ValueError("integration.frame = 'path': the path-frame model supports flat "
                             f"ground only, robot.slope = {self.robot.slope!r} must be 0")

    @property
    def bhat0(self) -> float:
        return self.controller.b0 if self.initial.bhat is None else self.initial.bhat

    @property
    def chat0(self) -> float:
        return self.controller.c0 if self.initial.chat is None else self.initial.chat

    @classmethod
    def paper(cls, *, t_final: float = 20.0, dt: float = 2e-5,
              frame: Frame = Frame.WORLD) -> Scenario:
        """Section V: circle R = 5 m, v1* = 3 m/s, q(0) = [0, 1, -0.7328, -0.041], 20 s.

        ``dt = 20 us``, not 1 ms: the robust term's boundary layer
        ``|u_tilde| < delta2 / chi`` is stiff (rate ~ chi^2 / (delta2 I_s), with
        chi ~ 17 after the transient) and RK4 needs ``dt < ~50 us`` to resolve it;
        at 1 ms the steering torque limit-cycles (``docs/simulation.md``).
        """
        return cls(
            name="paper",
            description="Section V of the paper: circle of radius 5 m at 3 m/s",
            path=PathSpec(PathKind.CIRCLE, {"radius": 5.0}),
            speed=SpeedProfile(v=3.0),
            initial=InitialState(q=(0.0, 1.0, -0.7328, -0.041), v=(0.0, 0.0),
                                 bhat=0.91, chat=2.0),
            robot=RobotParams.paper(),
            controller=ControllerParams.paper(),
            integration=Integration(t_final=t_final, dt=dt, frame=frame),
        )

    def replace(self, **changes) -> Scenario:
        """A copy with fields changed; ``integration=dict(...)`` updates the settings."""
        if isinstance(changes.get("integration"), Mapping):
            changes["integration"] = dataclasses.replace(self.integration,
                                                         **changes["integration"])
        if isinstance(changes.get("controller"), Mapping):
            changes["controller"] = dataclasses.replace(self.controller, **changes["controller"])
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """The scenario as the nested dict of its TOML form (also the results' metadata)."""
        c = self.controller
        ctrl = {f.name: getattr(c, f.name) for f in dataclasses.fields(c)}
        ctrl["Kp"] = [list(row) for row in c.Kp]
        ctrl["lambda_form"] = c.lambda_form.name.lower()
        ctrl["h"] = self.h.value
        out = {"name": self.name, "description": self.description,
               "path": self.path.to_dict(), "speed": self.speed.to_dict(),
               "initial": self.initial.to_dict(), "robot": dataclasses.asdict(self.robot),
               "controller": ctrl, "integration": self.integration.to_dict()}
        if self.disturbance is not None:
            out["disturbance"] = self.disturbance.to_dict()
        if self.friction is not None:
            out["friction"] = self.friction.to_dict()
        return out


# --- TOML ----------------------------------------------------------------------------

_TOP = ("name", "description", "path", "speed", "initial", "robot", "controller",
        "integration", "disturbance", "friction")
_REQUIRED_TOP = ("path", "speed", "initial", "integration")
_ROBOT_KEYS = ("preset", "m", "I", "l", "r", "I_s", "slope")
_CTRL_FIELDS = tuple(f.name for f in dataclasses.fields(ControllerParams))
_CTRL_KEYS = ("preset", "h", *_CTRL_FIELDS)
_INTEGRATION_KEYS = tuple(f.name for f in dataclasses.fields(Integration))
_SPEED_KEYS = ("profile", "v", "v_end", "t_start", "duration", "amplitude", "period")
_INITIAL_KEYS = tuple(f.name for f in dataclasses.fields(InitialState))
_DIST_KEYS = tuple(f.name for f in dataclasses.fields(TorqueDisturbance))
_FRICTION_KEYS = tuple(f.name for f in dataclasses.fields(Friction))


def _table(data: Mapping[str, Any], key: str, allowed: tuple[str, ...]) -> dict[str, Any]:
    table = data.get(key, {})
    if not isinstance(table, Mapping):
        raise ValueError(f"{key} = {table!r}: must be a table ([{key}])")
    for k in table:
        if k not in allowed:
            raise ValueError(f"{key}.{k}: unknown key; allowed: {', '.join(allowed)}")
    return dict(table)


def _section(key: str, make):
    """Construct a section's dataclass; name the section in its ValueError."""
    try:
        return make()
    except ValueError as exc:
        text = str(exc)
        if text.startswith(f"{key}.") or text.startswith(f"{key}:") or text.startswith(key + " "):
            raise
        raise ValueError(f"{key}: {text}") from None
    except TypeError as exc:  # a dataclass got an argument it does not know
        raise ValueError(f"{key}: {exc}") from None


def _robot(t: dict[str, Any]) -> RobotParams:
    preset = t.pop("preset", None)
    if preset is not None and preset != "paper":
        raise ValueError(f"robot.preset = {preset!r}: must be 'paper'")
    if preset == "paper":
        return _section("robot", lambda: dataclasses.replace(RobotParams.paper(), **t))
    missing = [k for k in ("m", "I", "l", "r") if k not in t]
    if missing:
        raise ValueError(f"robot.{missing[0]}: required (or set robot.preset = 'paper')")
    return _section("robot", lambda: RobotParams(**t))


def _controller(t: dict[str, Any], path: PathSpec) -> tuple[ControllerParams, HFunction]:
    preset = t.pop("preset", None)
    h = _choice("controller.h", t.pop("h", "tan"), HFunction)
    if "lambda_form" in t:
        t["lambda_form"] = _choice("controller.lambda_form", t["lambda_form"], LambdaForm)
    for k, v in t.items():
        if k not in ("Kp", "lambda_form") and (isinstance(v, bool)
                                               or not isinstance(v, (int, float))):
            raise ValueError(f"controller.{k} = {v!r}: must be a real number")
    if preset is not None and preset != "paper":
        raise ValueError(f"controller.preset = {preset!r}: must be 'paper'")
    if "R" not in t:
        R = path.path.R
        t["R"] = R if math.isfinite(R) else LARGE_R
    if preset == "paper":
        return _section("controller",
                        lambda: dataclasses.replace(ControllerParams.paper(), **t)), h
    required = [f.name for f in dataclasses.fields(ControllerParams)
                if f.default is dataclasses.MISSING and f.name not in t]
    if required:
        raise ValueError(f"controller.{required[0]}: required (or set controller.preset = "
                         "'paper'); required keys: " + ", ".join(required))
    return _section("controller", lambda: ControllerParams(**t)), h


def scenario_from_dict(data: Mapping[str, Any], *, name: str = "scenario") -> Scenario:
    """Build a :class:`Scenario` from the nested dict of a TOML file.

    Raises
    ------
    ValueError
        Naming the offending key (``section.key``) and its allowed values or range.
    """
    if not isinstance(data, Mapping):
        raise ValueError("scenario: must be a table of sections")
    for k in data:
        if k not in _TOP:
            raise ValueError(f"{k}: unknown section or key; allowed: {', '.join(_TOP)}")
    for k in _REQUIRED_TOP:
        if k not in data:
            raise ValueError(f"[{k}]: required section is missing")
    for k in ("name", "description"):
        if k in data and not isinstance(data[k], str):
            raise ValueError(f"{k} = {data[k]!r}: must be a string")

    path_t = _table(data, "path", ("type", *sorted({k for _, (r, o) in _PATH_KEYS.items()
                                                    for k in (*r, *o)})))
    if "type" not in path_t:
        raise ValueError("path.type: required; one of "
                         + ", ".join(repr(k.value) for k in PathKind))
    kind = _choice("path.type", path_t.pop("type"), PathKind)
    path = PathSpec(kind, path_t)

    speed_t = _table(data, "speed", _SPEED_KEYS)
    kind_s = _choice("speed.profile", speed_t.pop("profile", "constant"), SpeedKind)
    if "v" not in speed_t:
        raise ValueError("speed.v: required (the speed reference [m/s], > 0)")
    speed = _section("speed", lambda: SpeedProfile(kind=kind_s, **speed_t))

    init_t = _table(data, "initial", _INITIAL_KEYS)
    initial = _section("initial", lambda: InitialState(**init_t))

    robot = _robot(_table(data, "robot", _ROBOT_KEYS)) if "robot" in data \
        else RobotParams.paper()
    ctrl_t = _table(data, "controller", _CTRL_KEYS)
    if "controller" not in data:
        ctrl_t["preset"] = "paper"
    controller, h = _controller(ctrl_t, path)

    integ_t = _table(data, "integration", _INTEGRATION_KEYS)
    if "t_final" not in integ_t:
        raise ValueError("integration.t_final: required (horizon [s], > 0)")
    integration = _section("integration", lambda: Integration(**integ_t))

    disturbance = friction = None
    if "disturbance" in data:
        dist_t = _table(data, "disturbance", _DIST_KEYS)
        disturbance = _section("disturbance", lambda: TorqueDisturbance(**dist_t))
    if "friction" in data:
        fr_t = _table(data, "friction", _FRICTION_KEYS)
        friction = _section("friction", lambda: Friction(**fr_t))
    return Scenario(name=data.get("name", name), description=data.get("description", ""),
                    path=path, speed=speed, initial=initial, robot=robot,
                    controller=controller, integration=integration, h=h,
                    disturbance=disturbance, friction=friction)


def load_scenario(file: str | FilePath) -> Scenario:
    """Read a scenario TOML file.

    Raises
    ------
    ValueError
        Not valid TOML, or an invalid key or value (the message names the file
        and the key).
    OSError
        The file cannot be read.
    """
    file = FilePath(file)
    try:
        data = tomllib.loads(file.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{file}: not valid TOML: {exc}") from None
    try:
        return scenario_from_dict(data, name=file.stem)
    except ValueError as exc:
        raise ValueError(f"{file}: {exc}") from None
