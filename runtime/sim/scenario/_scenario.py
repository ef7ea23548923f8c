"""The :class:`Scenario`: one closed-loop run, its consistency checks and the paper's preset."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from runtime.control.params import ControllerParams, HFunction
from runtime.sim.plant import RobotParams
from runtime.sim.scenario._path import PathKind, PathSpec
from runtime.sim.scenario._sections import (
    Frame,
    Friction,
    InitialState,
    Integration,
    SpeedProfile,
    TorqueDisturbance,
)
from runtime.sim.scenario._validate import _choice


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
