"""Scenario TOML files: :func:`load_scenario` and :func:`scenario_from_dict`."""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Mapping
from pathlib import Path as FilePath
from typing import Any

from runtime.control.params import ControllerParams, HFunction, LambdaForm
from runtime.sim.plant import RobotParams
from runtime.sim.scenario._path import _PATH_KEYS, PathKind, PathSpec
from runtime.sim.scenario._scenario import Scenario
from runtime.sim.scenario._sections import (
    Friction,
    InitialState,
    Integration,
    SpeedKind,
    SpeedProfile,
    TorqueDisturbance,
)
from runtime.sim.scenario._validate import _choice

#: Large tube half-width used for the controller when the path has none (a straight
#: line): Section II, "choose R to be a very large constant if curv(s) = 0".
LARGE_R = 1000.0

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
