"""Scenario TOML files: :func:`load_scenario` and :func:`scenario_from_dict`."""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
from collections.abc import Mapping
from pathlib import Path as FilePath
from typing import Any

from runtime.control.params import ControllerParams, HFunction, LambdaForm, LawVariant
from runtime.sim.plant import RobotParams
from runtime.sim.scenario._integration import Integration
from runtime.sim.scenario._noise import MeasurementNoise, Saturation
from runtime.sim.scenario._path import _PATH_KEYS, PathKind, PathSpec
from runtime.sim.scenario._scenario import LARGE_R, Scenario
from runtime.sim.scenario._sections import (
    Friction,
    InitialState,
    SpeedKind,
    SpeedProfile,
    TorqueDisturbance,
)
from runtime.sim.scenario._validate import _choice

_TOP = ("name", "description", "path", "speed", "initial", "robot", "controller",
        "integration", "disturbance", "friction", "noise", "saturation")
_REQUIRED_TOP = ("path", "speed", "initial", "integration")
_ROBOT_KEYS = ("preset", "m", "I", "l", "r", "I_s", "slope")
_CTRL_FIELDS = tuple(f.name for f in dataclasses.fields(ControllerParams))
_CTRL_KEYS = ("preset", "h", "variant", *_CTRL_FIELDS)
_INTEGRATION_KEYS = tuple(f.name for f in dataclasses.fields(Integration)
                          if f.name not in ("dt_auto", "t_from_laps"))
_SPEED_KEYS = ("profile", "v", "v_end", "t_start", "duration", "amplitude", "period")
_INITIAL_KEYS = tuple(f.name for f in dataclasses.fields(InitialState))
_DIST_KEYS = tuple(f.name for f in dataclasses.fields(TorqueDisturbance))
_FRICTION_KEYS = tuple(f.name for f in dataclasses.fields(Friction))
_NOISE_KEYS = tuple(f.name for f in dataclasses.fields(MeasurementNoise))
_SATURATION_KEYS = tuple(f.name for f in dataclasses.fields(Saturation))


def _table(data: Mapping[str, Any], key: str, allowed: tuple[str, ...]) -> dict[str, Any]:
    table = data.get(key, {})
    if not isinstance(table, Mapping):
        raise ValueError(f"{key} = {table!r}: must be a table ([{key}])")
    for k in table:
        if k not in allowed:
            raise ValueError(f"{key}.{k}: unknown key; allowed: {', '.join(allowed)}")
    return dict(table)


#: A field name as ControllerParams/RobotParams print it: ``k2``, ``tau_max[1]``.
_FIELD = re.compile(r"[A-Za-z_]\w*(\[\d+\])?$")


def _section(key: str, make):
    """Construct a section's dataclass; name the section in its ValueError."""
    try:
        return make()
    except ValueError as exc:
        lines = []
        for text in str(exc).replace("; ", "\n").splitlines():
            if not (text.startswith(f"{key}.") or text.startswith(f"{key}:")
                    or text.startswith(key + " ")):
                # "k2=-1.0: must be > 0" from ControllerParams -> "controller.k2 = -1.0: ..."
                name, sep, rest = text.partition("=")
                if sep and _FIELD.match(name) and key in ("controller", "robot"):
                    text = f"{key}.{name} = {rest}"
                else:
                    text = f"{key}: {text}"
            lines.append(text)
        raise ValueError("\n".join(lines)) from None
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
    problems = []
    variant = t.pop("variant", None)
    if variant is not None:
        try:
            # The variant's kappa_ts and k_b, unless the section sets them itself.
            for k, v in LawVariant(variant).fields.items():
                t.setdefault(k, v)
        except ValueError:
            problems.append(f"controller.variant = {variant!r}: must be one of "
                            + ", ".join(repr(v.value) for v in LawVariant))
    if "lambda_form" in t:
        t["lambda_form"] = _choice("controller.lambda_form", t["lambda_form"], LambdaForm)
    if isinstance(t.get("tau_max"), (list, tuple)):  # "none" is TOML's spelling of None
        t["tau_max"] = tuple(None if x == "none" else x for x in t["tau_max"])
    if preset is not None and preset != "paper":
        problems.append(f"controller.preset = {preset!r}: must be 'paper'")
    if "R" not in t:
        R = path.path.R
        t["R"] = R if math.isfinite(R) else LARGE_R
    required = [] if preset == "paper" else [
        f.name for f in dataclasses.fields(ControllerParams)
        if f.default is dataclasses.MISSING and f.name not in t]
    if required:
        problems.append(f"controller.{required[0]}: required (or set controller.preset = "
                        "'paper'); required keys: " + ", ".join(required))
        raise ValueError("\n".join(problems))
    # ControllerParams checks every field (types included: a quoted number is refused)
    # and reports all of them; they join the problems found here.
    try:
        params = _section("controller", lambda: (
            dataclasses.replace(ControllerParams.paper(), **t) if preset == "paper"
            else ControllerParams(**t)))
    except ValueError as exc:
        problems.extend(str(exc).splitlines())
    if problems:
        raise ValueError("\n".join(problems))
    return params, h


def scenario_from_dict(data: Mapping[str, Any], *, name: str = "scenario",
                       base_dir: str | FilePath | None = None) -> Scenario:
    """Build a :class:`Scenario` from the nested dict of a TOML file.

    ``base_dir`` is where relative file names (``path.file`` of a CSV path) are
    looked up (the TOML file's folder; default the working directory).

    Raises
    ------
    ValueError
        Naming every offending key (``section.key``) and its allowed values or
        range, one per line: all the sections are checked before it is raised.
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

    problems: list[str] = []

    def part(make):
        """Build one section; collect its ValueError (one line per problem) and go on."""
        try:
            return make()
        except ValueError as exc:
            problems.extend(str(exc).splitlines())
            return None

    def path_section():
        path_t = _table(data, "path", ("type", *sorted({k for _, (r, o) in _PATH_KEYS.items()
                                                        for k in (*r, *o)})))
        if "type" not in path_t:
            raise ValueError("path.type: required; one of "
                             + ", ".join(repr(k.value) for k in PathKind))
        kind = _choice("path.type", path_t.pop("type"), PathKind)
        if kind is PathKind.CUSTOM:
            raise ValueError("path.type = 'custom': a path object from Python only "
                             "(Scenario.replace(path=...)); in a file use 'csv' or 'waypoints'")
        return PathSpec(kind, path_t, base_dir=None if base_dir is None else str(base_dir))

    def speed_section():
        speed_t = _table(data, "speed", _SPEED_KEYS)
        kind_s = _choice("speed.profile", speed_t.pop("profile", "constant"), SpeedKind)
        if "v" not in speed_t:
            raise ValueError("speed.v: required (the speed reference [m/s], > 0)")
        return _section("speed", lambda: SpeedProfile(kind=kind_s, **speed_t))

    def integration_section():
        integ_t = _table(data, "integration", _INTEGRATION_KEYS)
        if "t_final" not in integ_t and "laps" not in integ_t:
            raise ValueError("integration.t_final: required (horizon [s], > 0), or laps = N "
                             "(N laps of a closed path at the reference speed)")
        return _section("integration", lambda: Integration(**integ_t))

    def optional(key, keys, cls):
        if key not in data:
            return None
        table = _table(data, key, keys)
        return _section(key, lambda: cls(**table))

    path = part(path_section)
    speed = part(speed_section)
    initial = part(lambda: _section("initial", lambda: InitialState(
        **_table(data, "initial", _INITIAL_KEYS))))
    robot = part(lambda: _robot(_table(data, "robot", _ROBOT_KEYS))) if "robot" in data \
        else RobotParams.paper()
    controller = h = None
    if path is not None:
        def controller_section():
            ctrl_t = _table(data, "controller", _CTRL_KEYS)
            if "controller" not in data:
                ctrl_t["preset"] = "paper"
            return _controller(ctrl_t, path)

        controller, h = part(controller_section) or (None, None)
    integration = part(integration_section)
    extras = {key: part(lambda key=key, keys=keys, cls=cls: optional(key, keys, cls))
              for key, keys, cls in (("disturbance", _DIST_KEYS, TorqueDisturbance),
                                     ("friction", _FRICTION_KEYS, Friction),
                                     ("noise", _NOISE_KEYS, MeasurementNoise),
                                     ("saturation", _SATURATION_KEYS, Saturation))}
    if problems or None in (path, speed, initial, robot, controller, integration):
        raise ValueError("\n".join(problems))
    return Scenario(name=data.get("name", name), description=data.get("description", ""),
                    path=path, speed=speed, initial=initial, robot=robot,
                    controller=controller, integration=integration, h=h, **extras)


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
        return scenario_from_dict(data, name=file.stem, base_dir=file.parent)
    except ValueError as exc:
        raise ValueError("\n".join(f"{file}: {line}" for line in str(exc).splitlines())
                         ) from None
