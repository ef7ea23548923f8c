"""Reference paths (C) of Section II: Frenet geometry and projection of a pose.

A path gives, at arc length ``s``, the point ``Q(s)``, the tangent angle
``heading(s)`` of ``T(s)``, the curvature ``curv(s)`` with its first three
derivatives in ``s`` (the controller differentiates ``curv(q1)``), and
``project(x, y, psi) -> (s, d, theta)``: the paper's path coordinates of the
robot, ``d`` being the coordinate of P along the left normal ``N(s)`` (``T``
turned by +90 degrees) and ``theta = psi - heading(s)`` wrapped into (-pi, pi].
They are defined while P is closer than ``R = 1/max|curv|`` to the path; farther
away :class:`PathProjectionError` is raised.

Paths: :class:`Circle` (Section V), :class:`StraightLine`,
:class:`SinusoidalCurvature` and :class:`WaypointPath`.  numpy only.
"""

from __future__ import annotations

import abc
import dataclasses
import math

import numpy as np

# Gauss-Legendre rule on [0, 1]; 16 nodes integrate polynomials of degree 31
# exactly, and the smooth integrands here (speed of a quintic, cos/sin of a
# slowly turning heading) to rounding on the short intervals they are used on.
_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)
_GL_X = (_GL_X + 1.0) / 2.0
_GL_W = _GL_W / 2.0

#: Tangent-condition tolerance of :meth:`Path.project`, relative to max(1 m, |P|).
PROJECTION_TOL = 1e-13


class PathProjectionError(ValueError):
    """The pose has no path coordinates: farther than ``R`` from the path, beyond
    the end of an open path, or the closest-point iteration did not converge."""

    def __init__(self, message: str, distance: float = math.nan, R: float = math.nan):
        super().__init__(message)
        self.distance = distance
        self.R = R


def wrap_angle(angle):
    """Wrap an angle (scalar or array) into (-pi, pi]."""
    return math.pi - np.mod(math.pi - np.asarray(angle, dtype=float), 2 * math.pi)


def _finite_point(name: str, value) -> tuple[float, float]:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (2,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}={value!r}: must be a finite (x, y) pair")
    return (float(arr[0]), float(arr[1]))


def _scalar(values):
    """Return numpy scalars for 0-d results, arrays otherwise."""
    return values[()] if np.ndim(values) == 0 else values


class Path(abc.ABC):
    """A smooth planar curve parametrized by arc length ``s``."""

    @property
    @abc.abstractmethod
    def length(self) -> float:
        """Arc length: finite for open or closed paths, ``math.inf`` if unbounded."""

    @property
    def closed(self) -> bool:
        """True for a closed path: ``s`` is periodic with period :attr:`length`."""
        return False

    @property
    @abc.abstractmethod
    def R(self) -> float:
        """``1 / max|curv|``: the paper's R of Section II (``inf`` allowed)."""

    @abc.abstractmethod
    def position(self, s):
        """Point ``Q(s) = (x, y)`` on the path (arrays shaped like ``s``)."""

    @abc.abstractmethod
    def heading(self, s):
        """Angle of the unit tangent ``T(s)``, continuous in ``s``."""

    @abc.abstractmethod
    def curvature(self, s):
        """``(curv, curv', curv'', curv''')`` at ``s``, derivatives in ``s``."""

    @abc.abstractmethod
    def _foot(self, x: float, y: float, s_guess: float | None):
        """Closest point: ``(s, qx, qy, heading, curv)`` (or raise PathProjectionError)."""

    def normal(self, s):
        """Left unit normal ``N(s)``, ``T(s)`` turned by +90 degrees."""
        phi = np.asarray(self.heading(s), dtype=float)
        return _scalar(-np.sin(phi)), _scalar(np.cos(phi))

    def project(self, x: float, y: float, psi: float,
                s_guess: float | None = None) -> tuple[float, float, float]:
        """Path coordinates ``(s, d, theta)`` of the pose ``(x, y, psi)`` of P.

        Parameters
        ----------
        x, y : float
            Position of P in the world frame.
        psi : float
            Heading of the robot (direction of PF).
        s_guess : float, optional
            Warm start (the previous ``s`` in closed loop): Newton iterations from
            it, so ``s`` stays on the same branch.  Without it a coarse global
            search picks the closest point first.

        Returns
        -------
        s, d, theta : float
            Arc length of the closest point (in ``[0, length)`` for a closed path
            without ``s_guess``), signed offset along ``N(s)``, ``wrap(psi -
            heading(s))`` in (-pi, pi].

        Raises
        ------
        PathProjectionError
            If P is not closer than :attr:`R` to the path (Section II), lies beyond
            an end of an open path, or the iteration fails.
        """
        values = np.array([x, y, psi] + ([] if s_guess is None else [s_guess]), dtype=float)
        if not np.all(np.isfinite(values)):
            raise ValueError(f"project(x={x!r}, y={y!r}, psi={psi!r}, s_guess={s_guess!r}): "
                             "arguments must be finite")
        s, qx, qy, phi, _ = self._foot(float(x), float(y),
                                       None if s_guess is None else float(s_guess))
        ex, ey = x - qx, y - qy
        distance = math.hypot(ex, ey)
        if not distance < self.R:
            raise PathProjectionError(
                f"pose ({x:.6g}, {y:.6g}) is {distance:.6g} m from the path, not closer "
                f"than R = {self.R:.6g} m = 1/max|curv|: path coordinates undefined",
                distance=distance, R=self.R)
        d = -math.sin(phi) * ex + math.cos(phi) * ey
        return float(s), float(d), float(wrap_angle(psi - phi))


def _tangent_residual(x, y, qx, qy, phi) -> float:
    """``(P - Q) . T`` relative to ``max(1 m, |P|)``: zero at the closest point."""
    return abs((x - qx) * math.cos(phi) + (y - qy) * math.sin(phi)) / max(1.0, math.hypot(x, y))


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


def _newton_foot(frame, x, y, s0, max_iter=30):
    """Newton on the tangent condition ``g(s) = (P - Q(s)) . T(s) = 0``.

    ``g'(s) = -(1 - curv d)``, negative inside the tube ``|d| < R``; outside it a
    plain gradient step is taken.  Once the residual is below
    :data:`PROJECTION_TOL` one more step is taken (quadratic convergence takes
    it to rounding).  Returns ``(s, qx, qy, phi, curv, converged)``.
    """
    s, polished = s0, False
    for _ in range(max_iter):
        qx, qy, phi, curv = frame(s)
        ex, ey = x - qx, y - qy
        c, sn = math.cos(phi), math.sin(phi)
        if _tangent_residual(x, y, qx, qy, phi) <= PROJECTION_TOL:
            if polished:
                return s, qx, qy, phi, curv, True
            polished = True
        slope = 1.0 - curv * (-sn * ex + c * ey)
        g = ex * c + ey * sn
        s = s + (g / slope if slope > 0.2 else g)
    qx, qy, phi, curv = frame(s)
    return s, qx, qy, phi, curv, _tangent_residual(x, y, qx, qy, phi) <= PROJECTION_TOL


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


# --- Waypoint path: quintic spline through the waypoints --------------------

_DEG = 5
# _BINOM[k, m] = C(m, k): Taylor coefficient k at tau0 of tau**m is C(m, k) tau0**(m-k).
_BINOM = np.array([[math.comb(m, k) for m in range(_DEG + 1)] for k in range(_DEG + 1)],
                  dtype=float)
_SHIFT = np.maximum(np.arange(_DEG + 1)[None, :] - np.arange(_DEG + 1)[:, None], 0)
# _FALLING[j, k] = k! / (k - j)!: j-th derivative of tau**k at tau = 1.
_FALLING = np.array([[math.perm(k, j) for k in range(_DEG + 1)] for j in range(_DEG + 1)],
                    dtype=float)


def _jet_mul(a, b):
    """Product of truncated Taylor series (coefficients along axis 0)."""
    n = min(len(a), len(b))
    return np.array([sum(a[j] * b[k - j] for j in range(k + 1)) for k in range(n)])


def _jet_div(a, b):
    n = min(len(a), len(b))
    c = []
    for k in range(n):
        c.append((a[k] - sum(b[j] * c[k - j] for j in range(1, k + 1))) / b[0])
    return np.array(c)


def _jet_sqrt(a):
    c = [np.sqrt(a[0])]
    for k in range(1, len(a)):
        c.append((a[k] - sum(c[j] * c[k - j] for j in range(1, k))) / (2 * c[0]))
    return np.array(c)


def _jet_deriv(a):
    return np.array([(k + 1) * a[k + 1] for k in range(len(a) - 1)])


def _quintic_through(points: np.ndarray) -> np.ndarray:
    """Natural quintic spline through ``points``, chord-length knots.

    C^4 at the waypoints (so curv, curv', curv'' are continuous) and
    ``r''' = r'''' = 0`` at both ends (the quintic analogue of the natural cubic:
    it minimizes the integral of ``|r'''|^2``).  Returns coefficients
    ``c[segment, k, xy]`` of the local polynomial in ``tau`` in [0, 1].
    """
    h = np.hypot(*np.diff(points, axis=0).T)
    ns = len(h)
    A = np.zeros((6 * ns, 6 * ns))
    rhs = np.zeros((6 * ns, 2))
    row = 0

    def put(seg, weights):
        A[row, 6 * seg:6 * seg + 6] += weights

    for i in range(ns):
        put(i, _FALLING[0] * (np.arange(6) == 0))
        rhs[row] = points[i]
        row += 1
        put(i, np.ones(6))
        rhs[row] = points[i + 1]
        row += 1
    for i in range(1, ns):
        for j in range(1, 5):  # d^j r / dt^j continuous, scaled by h_i^j
            put(i - 1, (h[i] / h[i - 1]) ** j * _FALLING[j])
            put(i, -math.factorial(j) * (np.arange(6) == j))
            row += 1
    for j in (3, 4):
        put(0, math.factorial(j) * (np.arange(6) == j))
        row += 1
        put(ns - 1, _FALLING[j])
        row += 1
    return np.linalg.solve(A, rhs).reshape(ns, 6, 2)


@dataclasses.dataclass(frozen=True, eq=False)
class WaypointPath(Path):
    """Smooth open path through user waypoints, ``s`` in ``[0, length]``.

    A natural quintic spline (chord-length knots, C^4) passes through the
    waypoints, so ``curv``, ``curv'``, ``curv''`` are continuous (``curv'''`` jumps
    at the waypoints).  It is reparametrized by arc length numerically: arc
    length by 16-point Gauss-Legendre on 8 sub-intervals per segment, ``s ->
    tau`` by Newton on that quadrature (converged to rounding), and the
    derivatives of ``curv`` in ``s`` by truncated Taylor arithmetic on the exact
    polynomial derivatives.  ``s = 0`` is at the first waypoint, ``d > 0`` left.
    Measured: ``s -> tau -> s`` round trip and positions at the waypoints exact to
    ~4e-15; ``R`` from a 32-per-segment scan refined by Newton.  Outside ``[0,
    length]`` the geometry raises ``ValueError`` and ``project`` raises
    :class:`PathProjectionError`.

    Parameters
    ----------
    points : array_like, shape (n, 2)
        At least 3 finite waypoints, no two equal.

    Raises
    ------
    ValueError
        Invalid waypoints, or waypoints so sharp that the spline has a cusp.
    """

    points: np.ndarray
    _coef: np.ndarray = dataclasses.field(init=False, repr=False)
    _sub_s: np.ndarray = dataclasses.field(init=False, repr=False)
    _sub_phi: np.ndarray = dataclasses.field(init=False, repr=False)
    _samples: np.ndarray = dataclasses.field(init=False, repr=False)
    _R: float = dataclasses.field(init=False, repr=False)
    _dcoef_x: np.ndarray = dataclasses.field(init=False, repr=False)
    _dcoef_y: np.ndarray = dataclasses.field(init=False, repr=False)
    _sub_speed: np.ndarray = dataclasses.field(init=False, repr=False)
    _rows: tuple = dataclasses.field(init=False, repr=False)
    _chord: tuple = dataclasses.field(init=False, repr=False)

    _K = 8    # arc-length sub-intervals per segment
    _M = 32   # samples per segment for the coarse search and the checks

    def __post_init__(self) -> None:
        try:
            pts = np.array(self.points, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"points: not an (n, 2) array of numbers ({exc})") from None
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise ValueError(f"points: shape {pts.shape}, expected (n, 2) with n >= 3")
        if len(pts) < 3:
            raise ValueError(f"points: {len(pts)} waypoints, at least 3 are needed")
        if not np.all(np.isfinite(pts)):
            raise ValueError("points: all coordinates must be finite, got "
                             f"{pts[~np.all(np.isfinite(pts), axis=1)].tolist()}")
        gaps = np.hypot(*(pts[:, None, :] - pts[None, :, :]).transpose(2, 0, 1))
        scale = max(1.0, float(np.max(np.abs(pts))))
        gaps[np.diag_indices(len(pts))] = np.inf
        if np.min(gaps) <= 1e-9 * scale:
            i, j = np.unravel_index(np.argmin(gaps), gaps.shape)
            raise ValueError(f"points: waypoints {min(i, j)} and {max(i, j)} coincide "
                             f"({pts[i].tolist()})")
        pts.setflags(write=False)
        object.__setattr__(self, "points", pts)
        coef = _quintic_through(pts)
        object.__setattr__(self, "_coef", coef)
        dcoef = coef[:, 1:, :] * np.arange(1, 6)[:, None]
        object.__setattr__(self, "_dcoef_x", np.ascontiguousarray(dcoef[..., 0]))
        object.__setattr__(self, "_dcoef_y", np.ascontiguousarray(dcoef[..., 1]))
        # Python floats, highest degree first, for the scalar Horner in _point.
        object.__setattr__(self, "_rows", tuple(map(tuple, coef[:, ::-1, :].tolist())))
        object.__setattr__(self, "_chord", tuple(np.hypot(*np.diff(pts, axis=0).T).tolist()))
        self._tabulate()

    # -- polynomial evaluation -------------------------------------------------

    def _taylor(self, seg, tau):
        """Taylor coefficients of r at tau: shape (6, N, 2), coefficient k = r^(k)/k!."""
        powers = np.asarray(tau, dtype=float)[:, None, None] ** _SHIFT   # (N, 6, 6)
        return np.einsum("km,nkm,nmx->knx", _BINOM, powers, self._coef[seg])

    def _speed(self, seg, tau):
        """|dr/dtau| at ``tau`` (shape ``seg.shape`` or ``seg.shape + (m,)``)."""
        tau = np.asarray(tau, dtype=float)
        seg = np.asarray(seg)
        extra = (None,) if tau.ndim > seg.ndim else ()  # several taus per segment entry
        cx, cy = self._dcoef_x[seg], self._dcoef_y[seg]   # (..., 5), low degree first
        ax = cx[(..., 4) + extra]
        ay = cy[(..., 4) + extra]
        for k in (3, 2, 1, 0):
            ax = ax * tau + cx[(..., k) + extra]
            ay = ay * tau + cy[(..., k) + extra]
        return np.hypot(ax, ay)

    def _arc(self, seg, a, b):
        """Arc length from tau = a to tau = b on segment seg (vectorized)."""
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        taus = a[..., None] + (b - a)[..., None] * _GL_X
        return (b - a) * np.sum(_GL_W * self._speed(seg, taus), axis=-1)

    def _curv_tau(self, seg, tau):
        """Taylor coefficients (in tau) of curv and of the speed, orders 0..3."""
        t = self._taylor(seg, tau)
        x1, y1 = _jet_deriv(t[..., 0]), _jet_deriv(t[..., 1])
        x2, y2 = _jet_deriv(x1), _jet_deriv(y1)
        speed = _jet_sqrt(_jet_mul(x1, x1) + _jet_mul(y1, y1))
        cross = _jet_mul(x1, y2) - _jet_mul(y1, x2)
        return _jet_div(cross, _jet_mul(_jet_mul(speed, speed), speed)), speed

    # -- tables ------------------------------------------------------------------

    def _tabulate(self) -> None:
        ns, K, M = len(self._coef), self._K, self._M
        seg = np.repeat(np.arange(ns), K)
        sub = np.tile(np.arange(K), ns)
        lengths = self._arc(seg, sub / K, (sub + 1) / K).reshape(ns, K)
        sub_s = np.concatenate([[0.0], np.cumsum(lengths)])
        object.__setattr__(self, "_sub_s", sub_s)
        object.__setattr__(self, "_sub_speed", np.column_stack(
            [self._speed(seg, sub / K), self._speed(seg, (sub + 1) / K)]))

        chord = np.array(self._chord)
        seg_m = np.repeat(np.arange(ns), M + 1)
        tau_m = np.tile(np.linspace(0.0, 1.0, M + 1), ns)
        speed = self._speed(seg_m, tau_m).reshape(ns, M + 1)
        if np.min(speed / chord[:, None]) < 0.05:
            i = int(np.argmin(np.min(speed / chord[:, None], axis=1)))
            raise ValueError(f"points: the spline nearly has a cusp between waypoints {i} "
                             f"and {i + 1}; add intermediate waypoints")
        curv_m = self._curv_tau(seg_m, tau_m)[0][0]
        object.__setattr__(self, "_samples", np.column_stack(
            [self._taylor(seg_m, tau_m)[0], seg_m, tau_m]))

        # Unwrapped heading at the sub-knots: integrate curv ds between them and
        # snap to the exact tangent angle.
        seg_k = np.repeat(np.arange(ns), K + 1)
        tau_k = np.tile(np.linspace(0.0, 1.0, K + 1), ns)
        t1 = self._taylor(seg_k, tau_k)[1]
        raw = np.arctan2(t1[:, 1], t1[:, 0]).reshape(ns, K + 1)
        taus = (sub[:, None] + _GL_X) / K
        segs = np.broadcast_to(seg[:, None], taus.shape)
        kappa = self._curv_tau(segs.ravel(), taus.ravel())[0][0].reshape(taus.shape)
        w = _GL_W / K * self._speed(seg, taus)
        turn = np.sum(w * kappa, axis=1)
        if np.max(np.sum(w * np.abs(kappa), axis=1)) > math.pi / 2:
            raise ValueError("points: the spline turns by more than pi/2 within 1/8 of a "
                             "segment; add intermediate waypoints")
        phi = np.empty(ns * K + 1)
        phi[0] = raw[0, 0]
        flat_raw = np.concatenate([raw[:, :K].ravel(), [raw[-1, K]]])
        for n in range(ns * K):
            guess = phi[n] + turn[n]
            phi[n + 1] = flat_raw[n + 1] + 2 * math.pi * round((guess - flat_raw[n + 1])
                                                                 / (2 * math.pi))
        object.__setattr__(self, "_sub_phi", phi)

        # max |curv|: best sample per segment, refined by Newton on dcurv/dtau = 0.
        seg_r = np.arange(ns)
        tau_r = tau_m.reshape(ns, M + 1)[seg_r, np.argmax(np.abs(curv_m.reshape(ns, M + 1)), 1)]
        for _ in range(8):
            k = self._curv_tau(seg_r, tau_r)[0]
            step = np.where(np.abs(k[2]) > 0, -k[1] / (2 * np.where(k[2] == 0, 1, k[2])), 0)
            tau_r = np.clip(tau_r + step, 0.0, 1.0)
        kmax = max(float(np.max(np.abs(curv_m))),
                   float(np.max(np.abs(self._curv_tau(seg_r, tau_r)[0][0]))))
        object.__setattr__(self, "_R", math.inf if kmax == 0 else 1.0 / kmax)

    # -- arc length <-> (segment, tau) -------------------------------------------

    def _s_of(self, seg, tau):
        """Arc length at (segment, tau), from the sub-knot table."""
        sub = np.clip(np.floor(np.asarray(tau) * self._K).astype(int), 0, self._K - 1)
        return self._sub_s[seg * self._K + sub] + self._arc(seg, sub / self._K, tau)

    def _locate(self, s):
        """(segment, tau) of arc lengths s, by Newton on the quadrature."""
        s = np.asarray(s, dtype=float)
        tol = 1e-9 * max(1.0, self.length)
        if np.any(s < -tol) or np.any(s > self.length + tol) or not np.all(np.isfinite(s)):
            bad = s[(s < -tol) | (s > self.length + tol) | ~np.isfinite(s)]
            raise ValueError(f"s={bad.ravel()[:3].tolist()}: outside [0, {self.length:.6g}] "
                             "of the waypoint path")
        s = np.clip(s, 0.0, self.length).ravel()
        n = np.clip(np.searchsorted(self._sub_s, s, side="right") - 1, 0, len(self._sub_s) - 2)
        seg, sub = n // self._K, n % self._K
        lo, hi = sub / self._K, (sub + 1) / self._K
        s0, s1 = self._sub_s[n], self._sub_s[n + 1]
        # Cubic Hermite inverse (values and d tau/ds = 1/speed at the sub-knots):
        # error ~1e-6 in tau, then Newton doubles the digits per step.
        ds = s1 - s0
        u = (s - s0) / ds
        m0, m1 = ds / self._sub_speed[n, 0], ds / self._sub_speed[n, 1]
        tau = (lo * (1 + 2 * u) * (1 - u) ** 2 + m0 * u * (1 - u) ** 2
               + hi * u * u * (3 - 2 * u) - m1 * u * u * (1 - u))
        for _ in range(8):
            step = (s0 + self._arc(seg, lo, tau) - s) / self._speed(seg, tau)
            tau = np.clip(tau - step, lo, hi)
            if np.max(np.abs(step)) < 1e-14:
                break
        return seg, tau, n

    def _heading_at(self, seg, tau, n):
        t1 = self._taylor(seg, tau)[1]
        ref = self._sub_phi[n]
        return ref + wrap_angle(np.arctan2(t1[:, 1], t1[:, 0]) - ref)

    # -- Path interface ------------------------------------------------------------

    @property
    def length(self) -> float:
        return float(self._sub_s[-1])

    @property
    def R(self) -> float:
        return self._R

    def position(self, s):
        seg, tau, _ = self._locate(s)
        xy = self._taylor(seg, tau)[0]
        shape = np.shape(s)
        return _scalar(xy[:, 0].reshape(shape)), _scalar(xy[:, 1].reshape(shape))

    def heading(self, s):
        seg, tau, n = self._locate(s)
        return _scalar(self._heading_at(seg, tau, n).reshape(np.shape(s)))

    def curvature(self, s):
        seg, tau, _ = self._locate(s)
        k, speed = self._curv_tau(seg, tau)
        # d/ds = (1 / speed) d/dtau, applied to the Taylor series in tau.
        derivs = [k]
        for _ in range(3):
            derivs.append(_jet_div(_jet_deriv(derivs[-1]), speed))
        shape = np.shape(s)
        return tuple(_scalar(d[0].reshape(shape)) for d in derivs)

    def _point(self, seg: int, tau: float):
        """Scalar r, dr/dtau, d2r/dtau2 by Horner (the Newton loop's hot path)."""
        p0x = p0y = p1x = p1y = p2x = p2y = 0.0
        for cx, cy in self._rows[seg]:
            p2x, p2y = p2x * tau + p1x, p2y * tau + p1y
            p1x, p1y = p1x * tau + p0x, p1y * tau + p0y
            p0x, p0y = p0x * tau + cx, p0y * tau + cy
        return p0x, p0y, p1x, p1y, 2 * p2x, 2 * p2y

    def _tau_guess(self, s: float) -> tuple[int, float]:
        """(segment, tau) of s by linear interpolation in the sub-knot table."""
        s = min(max(s, 0.0), self.length)
        n = min(int(np.searchsorted(self._sub_s, s, side="right")) - 1, len(self._sub_s) - 2)
        seg, sub = divmod(n, self._K)
        frac = (s - self._sub_s[n]) / (self._sub_s[n + 1] - self._sub_s[n])
        return seg, (sub + frac) / self._K

    def _newton_tau(self, x, y, seg, tau, max_iter=30):
        """Closest point by Newton in the spline parameter, crossing segments.

        Stops one step after the tangent residual is below :data:`PROJECTION_TOL`.
        Returns ``(seg, tau, converged)``; not converged when pinned at an end.
        """
        last = len(self._rows) - 1
        scale = max(1.0, math.hypot(x, y))
        polished = False
        for _ in range(max_iter):
            qx, qy, dx, dy, ddx, ddy = self._point(seg, tau)
            ex, ey = x - qx, y - qy
            speed2 = dx * dx + dy * dy
            g = ex * dx + ey * dy
            if abs(g) / math.sqrt(speed2) <= PROJECTION_TOL * scale:
                if polished:
                    return seg, tau, True
                polished = True
            slope = speed2 - (ex * ddx + ey * ddy)
            new = tau + (g / slope if slope > 0.2 * speed2 else g / speed2)
            if new > 1.0 and seg < last:
                # dr/dt is continuous and dr/dtau = chord * dr/dt on each segment
                seg, new = seg + 1, (new - 1.0) * self._chord[seg] / self._chord[seg + 1]
            elif new < 0.0 and seg > 0:
                seg, new = seg - 1, 1.0 + new * self._chord[seg] / self._chord[seg - 1]
            new = min(max(new, 0.0), 1.0)
            if new == tau:
                return seg, tau, polished
            tau = new
        return seg, tau, False

    def _foot(self, x, y, s_guess):
        start = None if s_guess is None else self._tau_guess(s_guess)
        ok = False
        if start is not None:
            seg, tau, ok = self._newton_tau(x, y, *start)
        if not ok:
            px, py, seg_m, tau_m = self._samples.T
            j = int(np.argmin(np.hypot(px - x, py - y)))
            seg, tau, ok = self._newton_tau(x, y, int(seg_m[j]), float(tau_m[j]))
        if not ok:
            if (seg, tau) in ((0, 0.0), (len(self._rows) - 1, 1.0)):
                end = "start" if tau == 0.0 else "end"
                raise PathProjectionError(
                    f"pose ({x:.6g}, {y:.6g}): closest point is beyond the {end} of the "
                    "waypoint path", R=self.R)
            raise PathProjectionError(f"closest point to ({x:.6g}, {y:.6g}) did not converge",
                                      R=self.R)
        qx, qy, dx, dy, ddx, ddy = self._point(seg, tau)
        sub = min(int(tau * self._K), self._K - 1)
        n = seg * self._K + sub
        s = float(self._sub_s[n] + self._arc(seg, sub / self._K, tau))
        ref = self._sub_phi[n]
        phi = ref + float(wrap_angle(math.atan2(dy, dx) - ref))
        curv = (dx * ddy - dy * ddx) / math.hypot(dx, dy) ** 3
        return s, qx, qy, phi, curv
