"""The straight line (``curv = 0``, the paper's R infinite unless capped)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from runtime.sim.paths._base import Path
from runtime.sim.paths._common import _finite_point, _scalar


@dataclasses.dataclass(frozen=True, init=False)
class StraightLine(Path):
    """Straight line through ``origin`` (``s = 0``) with constant ``heading``.

    ``d > 0`` is left of the direction of travel.  ``curv = 0``, so the paper's R
    is infinite; pass a finite ``R`` to reject poses farther than ``R`` from the
    line (Section II: "choose R to be a very large constant").

    Parameters
    ----------
    origin : (float, float)
        Point at ``s = 0``.
    heading : float
        Direction of the line [rad], finite.
    R : float
        Largest admissible ``|d|``, > 0 (``inf`` by default).

    Notes
    -----
    Stored as the fields ``origin``, ``angle`` and ``R_cap`` (``heading`` and
    ``R`` are the methods/properties of :class:`Path`).
    """

    origin: tuple[float, float]
    angle: float
    R_cap: float

    def __init__(self, origin=(0.0, 0.0), heading: float = 0.0, R: float = math.inf):
        object.__setattr__(self, "origin", _finite_point("origin", origin))
        object.__setattr__(self, "angle", heading)
        object.__setattr__(self, "R_cap", R)
        self.__post_init__()

    def __post_init__(self) -> None:
        if not math.isfinite(self.angle):
            raise ValueError(f"heading={self.angle!r}: must be finite")
        if not self.R_cap > 0:
            raise ValueError(f"R={self.R_cap!r}: must be > 0 (inf allowed)")

    @property
    def length(self) -> float:
        return math.inf

    @property
    def R(self) -> float:
        return self.R_cap

    def position(self, s):
        s = np.asarray(s, dtype=float)
        return (_scalar(self.origin[0] + s * math.cos(self.angle)),
                _scalar(self.origin[1] + s * math.sin(self.angle)))

    def heading(self, s):
        return _scalar(np.full(np.shape(s), float(self.angle)))

    def curvature(self, s):
        zero = _scalar(np.zeros(np.shape(s)))
        return zero, zero, zero, zero

    def _foot(self, x, y, s_guess):
        c, s_ = math.cos(self.angle), math.sin(self.angle)
        s = (x - self.origin[0]) * c + (y - self.origin[1]) * s_
        qx, qy = self.position(s)
        return s, float(qx), float(qy), float(self.angle), 0.0
