"""The path of sinusoidal curvature ``curv(s) = a sin(2 pi s / wavelength)``."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from runtime.sim.paths._base import Path
from runtime.sim.paths._common import _GL_W, _GL_X, _finite_point, _scalar
from runtime.sim.paths._projection import PathProjectionError, _newton_foot


@dataclasses.dataclass(frozen=True, eq=False)
class SinusoidalCurvature(Path):
    """Path with curvature ``curv(s) = amplitude * sin(2 pi s / wavelength)``.

    Heading is closed-form, ``heading0 + (a / w)(1 - cos(w s))`` with ``w = 2 pi /
    wavelength``.  Position is the integral of ``(cos, sin)(heading)``: a table over
    one wavelength (at most ``R/8`` between nodes, 16-point Gauss-Legendre per
    interval) plus 16-point Gauss-Legendre from the nearest node, so positions are
    exact to rounding (~1e-15 relative).  The heading is periodic, so
    ``Q(s + wavelength) = Q(s) + drift``: defined for all real ``s``,
    ``length = inf``.  ``s = 0`` is at ``origin`` with heading ``heading0``.

    Parameters
    ----------
    amplitude : float
        Curvature amplitude ``a`` [1/m], finite.
    wavelength : float
        Period of the curvature in ``s`` [m], finite and > 0.
    origin : (float, float)
        Point at ``s = 0``.
    heading0 : float
        Heading at ``s = 0`` [rad].
    """

    amplitude: float
    wavelength: float
    origin: tuple[float, float] = (0.0, 0.0)
    heading0: float = 0.0
    _nodes: np.ndarray = dataclasses.field(init=False, repr=False)
    _table: np.ndarray = dataclasses.field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not math.isfinite(self.amplitude):
            raise ValueError(f"amplitude={self.amplitude!r}: must be finite")
        if not (math.isfinite(self.wavelength) and self.wavelength > 0):
            raise ValueError(f"wavelength={self.wavelength!r}: must be finite and > 0")
        if not math.isfinite(self.heading0):
            raise ValueError(f"heading0={self.heading0!r}: must be finite")
        object.__setattr__(self, "origin", _finite_point("origin", self.origin))
        n = max(64, math.ceil(8 * self.wavelength * abs(self.amplitude)))
        nodes = np.linspace(0.0, self.wavelength, n + 1)
        steps = self._integral(nodes[:-1], nodes[1:])
        table = np.vstack([np.zeros(2), np.cumsum(steps, axis=0)])
        object.__setattr__(self, "_nodes", nodes)
        object.__setattr__(self, "_table", table)
        drift = float(np.hypot(*table[-1]))
        # The drift per period is wavelength * |J0(a / w)|: near a zero of J0 the
        # path almost closes on itself and the global search would be unbounded.
        if drift < 1e-3 * self.wavelength:
            raise ValueError(f"amplitude={self.amplitude!r}, wavelength={self.wavelength!r}: "
                             f"the path nearly closes on itself (drift {drift:.3g} m per "
                             "wavelength < 1e-3 wavelength); change the amplitude")

    @property
    def _omega(self) -> float:
        return 2 * math.pi / self.wavelength

    @property
    def length(self) -> float:
        return math.inf

    @property
    def R(self) -> float:
        return math.inf if self.amplitude == 0 else 1.0 / abs(self.amplitude)

    def _heading_local(self, s):
        return self.heading0 + self.amplitude / self._omega * (1 - np.cos(self._omega * s))

    def _integral(self, a, b) -> np.ndarray:
        """``int_a^b (cos, sin)(heading)`` by Gauss-Legendre, rows per interval."""
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        s = a[..., None] + (b - a)[..., None] * _GL_X
        phi = self._heading_local(s)
        w = (b - a)[..., None] * _GL_W
        return np.stack([np.sum(w * np.cos(phi), -1), np.sum(w * np.sin(phi), -1)], -1)

    def position(self, s):
        s = np.asarray(s, dtype=float)
        period = np.floor(s / self.wavelength)
        local = s - period * self.wavelength
        j = np.clip(np.searchsorted(self._nodes, local, side="right") - 1,
                    0, len(self._nodes) - 2)
        xy = (self._table[j] + self._integral(self._nodes[j], local)
              + period[..., None] * self._table[-1])
        return _scalar(self.origin[0] + xy[..., 0]), _scalar(self.origin[1] + xy[..., 1])

    def heading(self, s):
        return _scalar(self._heading_local(np.asarray(s, dtype=float)))

    def curvature(self, s):
        a, w = self.amplitude, self._omega
        ws = w * np.asarray(s, dtype=float)
        sin, cos = np.sin(ws), np.cos(ws)
        return (_scalar(a * sin), _scalar(a * w * cos), _scalar(-a * w**2 * sin),
                _scalar(-a * w**3 * cos))

    def _frame(self, s):
        """Scalar (qx, qy, heading, curv) for the Newton iteration."""
        period = math.floor(s / self.wavelength)
        local = s - period * self.wavelength
        j = min(max(int(local / self._nodes[1]), 0), len(self._nodes) - 2)
        start = self._nodes[j]
        t = start + (local - start) * _GL_X
        phi_t = self._heading_local(t)
        w = (local - start) * _GL_W
        qx = (self.origin[0] + self._table[j, 0] + period * self._table[-1, 0]
              + float(w @ np.cos(phi_t)))
        qy = (self.origin[1] + self._table[j, 1] + period * self._table[-1, 1]
              + float(w @ np.sin(phi_t)))
        ws = self._omega * s
        return (qx, qy, self.heading0 + self.amplitude / self._omega * (1 - math.cos(ws)),
                self.amplitude * math.sin(ws))

    def _coarse(self, x, y) -> float:
        """Closest table node over the periods that can hold the closest point."""
        px, py = x - self.origin[0], y - self.origin[1]
        drift = self._table[-1]
        dd = float(drift @ drift)
        k0 = math.floor((px * drift[0] + py * drift[1]) / dd)
        reach = float(np.max(np.hypot(*self._table.T))) + self._nodes[1]

        def nearest(periods):
            pts = periods[:, None, None] * drift + self._table[None, :, :]
            dist = np.hypot(pts[..., 0] - px, pts[..., 1] - py)
            k, j = np.unravel_index(np.argmin(dist), dist.shape)
            return float(dist[k, j]), periods[k] * self.wavelength + self._nodes[j]

        best, _ = nearest(np.arange(k0 - 1, k0 + 2, dtype=float))
        # Period k lies in the disc of radius `reach` about k * drift.
        radius = best + reach
        kc = (px * drift[0] + py * drift[1]) / dd
        perp2 = max(px * px + py * py - kc * kc * dd, 0.0)
        half = math.sqrt(max(radius * radius - perp2, 0.0) / dd)
        periods = np.arange(math.floor(kc - half) - 1, math.ceil(kc + half) + 1, dtype=float)
        return nearest(periods)[1]

    def _foot(self, x, y, s_guess):
        if s_guess is not None:
            *foot, ok = _newton_foot(self._frame, x, y, s_guess)
            if ok and abs(foot[0] - s_guess) < self.wavelength:
                return tuple(foot)
        *foot, ok = _newton_foot(self._frame, x, y, self._coarse(x, y))
        if not ok:
            raise PathProjectionError(f"closest point to ({x:.6g}, {y:.6g}) did not converge",
                                      R=self.R)
        return tuple(foot)
