"""The circle of Section V."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from runtime.sim.paths._base import Path
from runtime.sim.paths._common import _finite_point, _scalar


@dataclasses.dataclass(frozen=True)
class Circle(Path):
    """Circle of Section V.

    ``s = 0`` at ``center + (radius, 0)``; counter-clockwise (``ccw=True``) the
    heading at ``s = 0`` is +pi/2, ``curv = +1/radius`` and ``d > 0`` is inside the
    circle (``N`` points to the centre); clockwise ``curv = -1/radius`` and
    ``d > 0`` is outside.  The paper's ``q(0) = [0, 1, -0.7328, -0.041]`` on the
    ccw circle of radius 5 is P at ``(4, 0)`` with ``psi = pi/2 - 0.7328``.

    Parameters
    ----------
    radius : float
        Radius [m], finite and > 0.
    center : (float, float)
        Centre of the circle.
    ccw : bool
        Direction of increasing ``s``.
    """

    radius: float
    center: tuple[float, float] = (0.0, 0.0)
    ccw: bool = True

    def __post_init__(self) -> None:
        if not (math.isfinite(self.radius) and self.radius > 0):
            raise ValueError(f"radius={self.radius!r}: must be finite and > 0")
        object.__setattr__(self, "center", _finite_point("center", self.center))
        if not isinstance(self.ccw, bool):
            raise ValueError(f"ccw={self.ccw!r}: must be True or False")

    @property
    def _sign(self) -> float:
        return 1.0 if self.ccw else -1.0

    @property
    def length(self) -> float:
        return 2 * math.pi * self.radius

    @property
    def closed(self) -> bool:
        return True

    @property
    def R(self) -> float:
        return self.radius

    def position(self, s):
        angle = self._sign * np.asarray(s, dtype=float) / self.radius
        return (_scalar(self.center[0] + self.radius * np.cos(angle)),
                _scalar(self.center[1] + self.radius * np.sin(angle)))

    def heading(self, s):
        return _scalar(self._sign * (np.asarray(s, dtype=float) / self.radius + math.pi / 2))

    def curvature(self, s):
        shape = np.shape(s)
        zero = _scalar(np.zeros(shape))
        return _scalar(np.full(shape, self._sign / self.radius)), zero, zero, zero

    def _foot(self, x, y, s_guess):
        angle = math.atan2(y - self.center[1], x - self.center[0])
        s = (self._sign * angle * self.radius) % self.length
        if s_guess is not None:
            s += self.length * round((s_guess - s) / self.length)
        qx, qy = self.position(s)
        return s, float(qx), float(qy), float(self.heading(s)), self._sign / self.radius
