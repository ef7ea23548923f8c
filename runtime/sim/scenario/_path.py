"""The ``[path]`` section: a reference path by kind and options (built with runtime.sim.paths)."""

from __future__ import annotations

import dataclasses
import enum
import math
from collections.abc import Mapping
from pathlib import Path as FilePath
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
    #: A centre line from a CSV file of x, y points (:class:`runtime.sim.paths.SplinePath`).
    CSV = "csv"
    #: A :class:`runtime.sim.paths.Path` object given from Python (no TOML form).
    CUSTOM = "custom"


#: Per kind: required keys, optional keys with defaults.
_PATH_KEYS: dict[PathKind, tuple[tuple[str, ...], dict[str, Any]]] = {
    PathKind.CIRCLE: (("radius",), {"center": (0.0, 0.0), "ccw": True}),
    PathKind.LINE: ((), {"origin": (0.0, 0.0), "heading": 0.0, "R": math.inf}),
    PathKind.SINUSOIDAL: (("amplitude", "wavelength"), {"origin": (0.0, 0.0), "heading0": 0.0}),
    PathKind.WAYPOINTS: (("points",), {}),
    PathKind.CSV: (("file",), {"closed": "auto", "scale": 1.0, "smoothing": 1.0,
                               "spacing": "auto", "min_radius": 1.0,
                               "max_deviation": "auto"}),
    PathKind.CUSTOM: ((), {}),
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
        or ``waypoints`` (points = [[x, y], ...], at least 3) or ``csv`` (file = "x, y
        points.csv", relative to the TOML file, the format of docs/tracks.md; closed =
        "auto" (the ends within a few spacings) / true / false, scale = 1, smoothing = 1
        [m after scale], spacing = "auto" (median point spacing) [m], min_radius = 1 [m],
        max_deviation = "auto" / a length [m] / "none": see
        :class:`runtime.sim.paths.SplinePath`), or
        ``custom`` (a :class:`runtime.sim.paths.Path` object: :meth:`PathSpec.of`).
    options : mapping
        The options of that kind (missing optional ones get their defaults).
    """

    kind: PathKind
    options: Mapping[str, Any]
    #: Folder that relative file names in the options are relative to (the TOML's).
    base_dir: str | None = dataclasses.field(default=None, repr=False, compare=False)
    path: paths.Path = dataclasses.field(init=False, repr=False, compare=False)

    @classmethod
    def of(cls, path: paths.Path) -> PathSpec:
        """A spec around a path object of one's own (any :class:`runtime.sim.paths.Path`)."""
        if not isinstance(path, paths.Path):
            raise ValueError(f"path={path!r}: must be a runtime.sim.paths.Path")
        spec = cls(PathKind.CUSTOM, {})
        object.__setattr__(spec, "path", path)
        return spec

    def __post_init__(self) -> None:
        kind = _choice("path.type", self.kind, PathKind)
        if kind is PathKind.CUSTOM:
            object.__setattr__(self, "kind", kind)
            object.__setattr__(self, "options", {})
            return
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
        object.__setattr__(self, "path", self._build(kind, full, self.base_dir))

    @staticmethod
    def _build(kind: PathKind, o: dict[str, Any], base_dir: str | None = None) -> paths.Path:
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
        if kind is PathKind.CSV:
            return _csv_path(o, base_dir)
        pts = o["points"]
        if (not isinstance(pts, (list, tuple, np.ndarray)) or len(pts) < 3
                or any(not isinstance(p, (list, tuple, np.ndarray)) or len(p) != 2 for p in pts)):
            raise ValueError(f"path.points = {pts!r}: must be a list of at least 3 [x, y] pairs")
        pts = [_pair(f"path.points[{i}]", list(p)) for i, p in enumerate(pts)]
        return _wrapped("path.points", lambda: paths.WaypointPath(np.array(pts)))

    def to_dict(self) -> dict[str, Any]:
        def plain(v):
            return [plain(x) for x in v] if isinstance(v, tuple) else v

        out = {"type": self.kind.value, **{k: plain(v) for k, v in self.options.items()}}
        if self.kind is PathKind.CSV and self.base_dir is not None:
            out["file"] = str(FilePath(self.base_dir, self.options["file"]).resolve())
        if self.kind is PathKind.CUSTOM:
            out["class"] = type(self.path).__qualname__
        return out

    def describe(self) -> dict[str, Any]:
        """What the path is: kind, length, closed, R (and, for a spline path, the
        bounds of the curvature's derivatives and the fit's deviation)."""
        p = self.path
        info = p.describe() if hasattr(p, "describe") else {}
        return {"kind": self.kind.value, "length": p.length, "closed": p.closed, "R": p.R,
                **info}


def _wrapped(key: str, make):
    """Call ``make``; prefix a ValueError from the geometry with ``key``."""
    try:
        return make()
    except ValueError as exc:
        if str(exc).startswith(key):
            raise
        raise ValueError(f"{key}: {exc}") from None


def _csv_path(o: dict[str, Any], base_dir: str | None) -> paths.Path:
    """``[path] type = "csv"``: the file relative to the TOML file's folder."""
    file = o["file"]
    if not isinstance(file, str) or not file:
        raise ValueError(f"path.file = {file!r}: must be a file name (relative to the "
                         "scenario file)")
    full = FilePath(file) if base_dir is None else FilePath(base_dir) / file
    if not full.is_file():
        raise ValueError(f"path.file = {file!r}: no such file ({full})")
    closed = o["closed"]
    if closed == "auto":
        closed = None
    elif not isinstance(closed, bool):
        raise ValueError(f"path.closed = {closed!r}: must be true, false or 'auto'")
    spacing = o["spacing"]
    if spacing == "auto":
        spacing = None
    else:
        spacing = _real("path.spacing", spacing, lo=0, lo_open=True)
    dev = o["max_deviation"]
    if dev == "none":
        dev = None
    elif isinstance(dev, str) and dev != "auto":
        raise ValueError(f"path.max_deviation = {dev!r}: must be a length > 0 [m], 'auto' or "
                         "'none'")
    elif dev != "auto":
        dev = _real("path.max_deviation", dev, lo=0, lo_open=True)
    kwargs = dict(closed=closed, scale=_real("path.scale", o["scale"], lo=0, lo_open=True),
                  smoothing=_real("path.smoothing", o["smoothing"], lo=0),
                  spacing=spacing, min_radius=_real("path.min_radius", o["min_radius"], lo=0),
                  max_deviation=dev)
    return _wrapped("path", lambda: paths.SplinePath.from_csv(full, **kwargs))
