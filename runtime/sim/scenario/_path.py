"""The ``[path]`` section: a reference path by kind and options (built with runtime.sim.paths)."""

from __future__ import annotations

import dataclasses
import enum
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from runtime.sim import paths
from runtime.sim.scenario._validate import _choice, _frozen, _pair, _real


class PathKind(enum.Enum):
    """Reference paths of ``runtime.sim.paths``."""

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
