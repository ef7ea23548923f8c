"""The :class:`Scenario`: one closed-loop run, its consistency checks and the paper's preset."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from runtime.control.params import ControllerParams, HFunction
from runtime.sim.paths import Path, PathProjectionError
from runtime.sim.plant import RobotParams
from runtime.sim.scenario._integration import Frame, Integration
from runtime.sim.scenario._noise import MeasurementNoise, Saturation
from runtime.sim.scenario._path import PathKind, PathSpec
from runtime.sim.scenario._sections import Friction, InitialState, SpeedProfile, TorqueDisturbance
from runtime.sim.scenario._validate import _choice

#: The sections :meth:`Scenario.replace` takes as a mapping, and their classes.
_SECTIONS = {"path": PathSpec, "speed": SpeedProfile, "initial": InitialState,
             "robot": RobotParams, "controller": ControllerParams, "integration": Integration,
             "disturbance": TorqueDisturbance, "friction": Friction,
             "noise": MeasurementNoise, "saturation": Saturation}

#: Tube half-width for a path without curvature (a straight line): Section II, "choose R
#: to be a very large constant if curv(s) = 0".
LARGE_R = 1000.0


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
    noise: MeasurementNoise | None = None
    saturation: Saturation | None = None
    description: str = ""

    def __post_init__(self) -> None:
        if isinstance(self.path, Path):  # a path object of one's own
            object.__setattr__(self, "path", PathSpec.of(self.path))
        checks = (("path", PathSpec), ("speed", SpeedProfile), ("initial", InitialState),
                  ("robot", RobotParams), ("controller", ControllerParams),
                  ("integration", Integration))
        for name, cls in checks:
            if not isinstance(getattr(self, name), cls):
                raise ValueError(f"{name}: must be a {cls.__name__}")
        for name, cls in (("disturbance", TorqueDisturbance), ("friction", Friction),
                          ("noise", MeasurementNoise), ("saturation", Saturation)):
            if getattr(self, name) is not None and not isinstance(getattr(self, name), cls):
                raise ValueError(f"{name}: must be a {cls.__name__} or None")
        object.__setattr__(self, "h", _choice("controller.h", self.h, HFunction))
        if self.integration.t_final is None:  # laps = N: the horizon from the path
            object.__setattr__(self, "integration", self._laps_horizon())
        problems = self._problems()
        if problems:
            raise ValueError("\n".join(problems))

    def _laps_horizon(self) -> Integration:
        """``integration.laps`` as a horizon: the time the reference takes for that many
        lengths of the (closed) path at the speed profile."""
        integ, path = self.integration, self.path.path
        if not path.closed or not math.isfinite(path.length):
            raise ValueError(f"integration.laps = {integ.laps:g}: the path is not closed "
                             f"({self.path.kind.value}: an open path ends with end_of_path); "
                             "set integration.t_final")
        t_final = self.speed.time_to_travel(integ.laps * path.length)
        return dataclasses.replace(integ, t_final=t_final, t_from_laps=True)

    def _problems(self) -> list[str]:
        """Every inconsistency between the sections, each in the scenario's own keys."""
        problems = []
        c = self.controller
        path = self.path.path
        path_R = path.R
        if c.R > path_R * (1 + 1e-12):
            problems.append(f"controller.R = {c.R!r}: must be <= the path's R = 1/max|curv| "
                            f"= {path_R:.6g} (Section II: the projection is undefined beyond)")
        if self.h is HFunction.IDENTITY and self.path.kind is not PathKind.LINE:
            problems.append(f"controller.h = 'identity': only for a straight path (curv = 0, "
                            f"Section IV.B); path.type is {self.path.kind.value!r}: use 'tan'")
        if self.speed.minimum < c.eps_v:
            problems.append(f"speed: the profile drops to {self.speed.minimum:g} m/s, below "
                            f"controller.eps_v = {c.eps_v:g} (Theorem 1 needs v1* >= eps_v > 0)")
        (b_l, b_u), (c_l, c_u) = c.estimate_bounds
        for name, value, lo, hi in (("bhat", self.bhat0, b_l, b_u),
                                    ("chat", self.chat0, c_l, c_u)):
            if not lo <= value <= hi:
                problems.append(f"initial.{name} = {value!r}: must be in the projection "
                                f"interval [{lo:.6g}, {hi:.6g}]")
        if self.integration.frame is Frame.PATH and self.robot.slope != 0.0:
            problems.append("integration.frame = 'path': the path-frame model supports flat "
                            f"ground only, robot.slope = {self.robot.slope!r} must be 0")
        if not problems:
            problems += initial_domain_problems(self)
        return problems

    @property
    def bhat0(self) -> float:
        return self.controller.b0 if self.initial.bhat is None else self.initial.bhat

    @property
    def chat0(self) -> float:
        return self.controller.c0 if self.initial.chat is None else self.initial.chat

    @property
    def est0(self) -> np.ndarray:
        """The initial estimates (the controller's ``est``): the controller's
        :meth:`~runtime.control.params.ControllerParams.initial_estimates` with
        ``initial.bhat``, ``initial.chat`` where the scenario sets them."""
        est = self.controller.initial_estimates()
        est[0], est[1] = self.bhat0, self.chat0
        return est

    @classmethod
    def paper(cls, *, t_final: float = 20.0, dt: float = 2e-5,
              frame: Frame = Frame.PATH) -> Scenario:
        """Section V: circle R = 5 m, v1* = 3 m/s, q(0) = [0, 1, -0.7328, -0.041], 20 s.

        Integrated by CVODES (the default ``integration.solver``) in the path frame,
        the reference: ``d`` is a state there, while in the world frame it is the
        difference of two O(R) positions and costs the tolerance times R
        (``docs/simulation.md``, "World frame").  ``dt = 20 us`` is the step of the
        RK4 cross-check (``solver = 'rk4'``): the robust term's boundary layer
        ``|u_tilde| < delta2 / chi`` is stiff (rate ~ chi^2 / (delta2 I_s), with
        chi ~ 17 after the transient) and RK4 needs ``dt < ~50 us`` to resolve it;
        at 1 ms the steering torque limit-cycles.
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
        """A copy with fields changed.  Every section takes its object or a mapping of the
        fields to change (the TOML keys): ``integration=dict(rtol=1e-11)``,
        ``initial=dict(q=[0, 0.5, 0, 0])``, ``speed=dict(v=2)``,
        ``controller=dict(k2=2)``, ``path=dict(smoothing=0.5)`` (``type`` in the mapping
        starts a path of that kind), ``friction=dict(...)``.

        ``path=`` also takes any :class:`runtime.sim.paths.Path`; if the controller's R
        was the old path's R (the default), it follows the new path's R (capped at
        :data:`LARGE_R` for a straight line), as the TOML loader does.  A horizon given
        in laps follows a new path or speed.
        """
        for name in _SECTIONS:
            if isinstance(changes.get(name), Mapping):
                changes[name] = self._section_from_mapping(name, dict(changes[name]))
        if "path" in changes:
            new = changes["path"]
            new = PathSpec.of(new) if isinstance(new, Path) else new
            changes["path"] = new
            old_R, c = self.path.path.R, changes.get("controller", self.controller)
            if isinstance(new, PathSpec) and isinstance(c, ControllerParams) and (
                    c.R == old_R or (not math.isfinite(old_R) and c.R == LARGE_R)):
                R = new.path.R
                changes["controller"] = dataclasses.replace(
                    c, R=R if math.isfinite(R) else LARGE_R)
        integ = changes.get("integration", self.integration)
        if isinstance(integ, Integration) and integ.t_from_laps and (
                "path" in changes or "speed" in changes):
            changes["integration"] = dataclasses.replace(integ, t_final=None,
                                                         t_from_laps=False)
        return dataclasses.replace(self, **changes)

    def _section_from_mapping(self, name: str, new: dict[str, Any]):
        """A section built from ``new``: the current one with those fields changed."""
        old = getattr(self, name)
        try:
            if name == "path":
                kind = new.pop("type", None)
                if kind is None:
                    if old.kind is PathKind.CUSTOM:
                        raise ValueError("path: a Path object of one's own has no fields to "
                                         "change; give path=dict(type=..., ...) or a Path")
                    return PathSpec(old.kind, {**old.options, **new}, base_dir=old.base_dir)
                return PathSpec(kind, new, base_dir=old.base_dir)
            if name == "integration":
                if "dt" in new and "dt_auto" not in new:
                    new["dt_auto"] = new["dt"] is None  # a given step is no longer automatic
                if "laps" in new and "t_final" not in new:
                    new["t_final"], new["t_from_laps"] = None, False
                elif "t_final" in new and "laps" not in new:
                    new["laps"], new["t_from_laps"] = None, False
            if name == "initial":  # q and pose exclude each other
                if "q" in new:
                    new.setdefault("pose", None)
                    new.setdefault("beta", None)
                elif "pose" in new:
                    new.setdefault("q", None)
            if name == "speed" and "profile" in new:
                new["kind"] = new.pop("profile")
                if new["kind"] != old.kind and new["kind"] != old.kind.value:
                    return SpeedProfile(**new)
            if name == "controller" and "variant" in new:
                old = old.with_variant(new.pop("variant"))
            if old is None:
                return _SECTIONS[name](**new)
            return dataclasses.replace(old, **new)
        except TypeError as exc:  # a field the section does not have
            fields = [f.name for f in dataclasses.fields(_SECTIONS[name]) if f.init]
            raise ValueError(f"{name}: {exc}; the fields are {', '.join(fields)}") from None

    def to_dict(self) -> dict[str, Any]:
        """The scenario as the nested dict of its TOML form (also the results' metadata)."""
        c = self.controller
        ctrl = {f.name: getattr(c, f.name) for f in dataclasses.fields(c)}
        ctrl["Kp"] = [list(row) for row in c.Kp]
        ctrl["tau_max"] = list(c.tau_max)
        ctrl["lambda_form"] = c.lambda_form.name.lower()
        # TOML has no null: a channel without a torque limit is "none".
        ctrl["tau_max"] = ["none" if t is None else t for t in c.tau_max]
        ctrl["h"] = self.h.value
        out = {"name": self.name, "description": self.description,
               "path": self.path.to_dict(), "speed": self.speed.to_dict(),
               "initial": self.initial.to_dict(), "robot": dataclasses.asdict(self.robot),
               "controller": ctrl, "integration": self.integration.to_dict()}
        if self.disturbance is not None:
            out["disturbance"] = self.disturbance.to_dict()
        if self.friction is not None:
            out["friction"] = self.friction.to_dict()
        if self.noise is not None:
            out["noise"] = self.noise.to_dict()
        if self.saturation is not None:
            out["saturation"] = self.saturation.to_dict()
        return out


def initial_domain_problems(sc: Scenario) -> list[str]:
    """The controller's domain at the initial state, in the terms the scenario used.

    Checked before the first step: ``|d| < R`` (``controller.R``), ``1 - curv d > 0``,
    ``|theta| < pi/2`` and, for a ``pose``, that P has path coordinates at all (closer
    than R to the path, not beyond an end of an open path).  Each message names the
    key (``initial.q[1] (d)`` or ``initial.pose``), the value written and by how much
    it misses.
    """
    init, c, path = sc.initial, sc.controller, sc.path.path
    out = []
    if init.q is not None:
        s, d, th, _ = init.q
        key = "initial.q"
        L = path.length
        if math.isfinite(L) and not path.closed and not 0.0 <= s < L:
            return [f"initial.q[0] (s) = {s:g}: must be in [0, {L:.6g}) m, the open path's "
                    "arc length"]
        d_key = f"initial.q[1] (d) = {d:g}"
    else:
        x, y, psi = init.pose
        key = f"initial.pose = [{x:g}, {y:g}, {psi:g}]"
        try:
            s, d, th = path.project(x, y, psi)
        except PathProjectionError as exc:
            if math.isfinite(exc.distance):
                return [f"{key}: P is {exc.distance:.4g} m from the path, not closer than "
                        f"R = {exc.R:.4g} m = 1/max|curv| (Section II): no path coordinates; "
                        "start closer to the path"]
            return [f"{key}: no path coordinates ({exc})"]
        d_key = f"{key}: d = {d:.4g} m"
        if not abs(th) < math.pi / 2:
            out.append(f"{key}: theta = psi - heading = {th:.4g} rad, must satisfy "
                       f"|theta| < pi/2 (by {abs(th) - math.pi / 2:.3g} rad): turn psi "
                       "towards the direction of the path")
    if not abs(d) < c.R:
        out.append(f"{d_key}: outside the tube |d| < R = {c.R:g} m (controller.R) by "
                   f"{abs(d) - c.R:.4g} m")
    curv = float(path.curvature(s)[0])
    if not 1.0 - curv * d > 0.0:
        out.append(f"{d_key}: 1 - curv d = 1 - {curv:.4g} * {d:.4g} = {1 - curv * d:.4g}, "
                   "must be > 0 (P at or beyond the centre of curvature)")
    return out
