"""The waypoint path: the quintic spline through user waypoints, by arc length."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from runtime.sim.paths._base import Path
from runtime.sim.paths._common import _GL_W, _GL_X, _scalar, wrap_angle
from runtime.sim.paths._jet import _jet_deriv, _jet_div, _jet_mul, _jet_sqrt
from runtime.sim.paths._projection import PROJECTION_TOL, PathProjectionError
from runtime.sim.paths._spline import _BINOM, _SHIFT, _quintic_through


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
        # Coinciding waypoints: found by sorting (O(n log n); no n x n distance matrix).
        scale = max(1.0, float(np.max(np.abs(pts))))
        q = np.round(pts / (1e-9 * scale)).astype(np.int64)
        order = np.lexsort((q[:, 1], q[:, 0]))
        same = np.flatnonzero(np.all(q[order][1:] == q[order][:-1], axis=1))
        gaps = np.hypot(*np.diff(pts, axis=0).T)
        if same.size or np.any(gaps <= 1e-9 * scale):
            if same.size:
                i, j = sorted((int(order[same[0]]), int(order[same[0] + 1])))
            else:
                i = int(np.argmin(gaps))
                j = i + 1
            raise ValueError(f"points: waypoints {i} and {j} coincide ({pts[i].tolist()})"
                             + ("; for a closed loop use a spline path (SplinePath, "
                                "path.type = 'csv') with closed = true"
                                if (i, j) == (0, len(pts) - 1) else ""))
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

    @property
    def source_points(self) -> np.ndarray:
        """The waypoints the spline passes through [m] (drawn beside it)."""
        return np.asarray(self.points, dtype=float)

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

    def closest_point(self, x, y, s_guess=None):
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
