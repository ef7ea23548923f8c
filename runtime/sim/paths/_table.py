"""A path given by a table of Frenet jets at uniform arc length: :class:`TabulatedPath`.

Nodes ``s_j = j h`` hold the point ``Q_j``, the (unwrapped) heading ``phi_j`` and the
curvature jet ``(curv, curv', curv'', curv''')_j``.  Between two nodes:

* the curvature is the degree-7 Hermite polynomial that matches the four values at
  both ends: ``curv`` is C^3 (``curv'''`` continuous, ``curv''''`` bounded), and the
  polynomial of each interval is what the compiled rollout takes
  (:meth:`TabulatedPath.curvature_table`);
* the point and the heading are Taylor series from the nearest node by the
  Frenet-Serret formulas (``Q' = T``, ``T' = curv N``, ``N' = -curv T``), to 5th and
  4th order: with ``|s - s_j| <= h/2 = 1 cm`` the first neglected terms are ~1e-15 m.

Memory: 25 doubles per node, 10 MB per km at the default ``h = 2 cm``.  The scalar
:meth:`~TabulatedPath.fast_project` and :meth:`~TabulatedPath.fast_curvature` are
what the closed loop calls (plain Python floats, the last node cached); the
projection is Newton warm-started at the previous ``s`` and kept on its branch
where the path comes back near itself (a jump of more than ``R/2`` along the path
is refused in favour of the closest node within ``2 R`` of the previous ``s``).
"""

from __future__ import annotations

import math

import numpy as np

from runtime.sim.paths._base import Path
from runtime.sim.paths._common import _scalar
from runtime.sim.paths._jet import frenet_coefficients
from runtime.sim.paths._projection import PROJECTION_TOL, PathProjectionError

#: Default node spacing [m].
TABLE_SPACING = 0.02
_TWO_PI = 2 * math.pi


def _hermite7(k_lo: np.ndarray, k_hi: np.ndarray, h: float) -> np.ndarray:
    """Coefficients ``c[:, m]`` of ``curv(s_j + u) = sum_m c_m u^m`` (m = 0..7) matching
    ``(curv, curv', curv'', curv''')`` at ``u = 0`` (``k_lo``) and ``u = h`` (``k_hi``)."""
    fact = np.array([1.0, 1.0, 2.0, 6.0])
    scale = h ** np.arange(4)
    g0 = k_lo * scale / fact          # a_0..a_3 of g(t) = curv(s_j + h t)
    g1 = k_hi * scale                 # g^(j)(1)
    # g^(j)(1) = sum_m a_m m!/(m-j)!: solve the 4 x 4 block of a_4..a_7.
    falling = np.array([[math.perm(m, j) for m in range(8)] for j in range(4)], dtype=float)
    rhs = g1 - g0 @ falling[:, :4].T
    a_hi = np.linalg.solve(falling[:, 4:], rhs.T).T
    a = np.hstack([g0, a_hi])
    return a / h ** np.arange(8)


class TabulatedPath(Path):
    """A path defined by Frenet jets at uniform arc length (see the module docstring).

    Parameters
    ----------
    spacing : float
        Node spacing ``h`` [m]; the nodes are at ``s_j = j h``, ``j = 0..n``, and the
        path's length is ``n h``.
    points : array (n + 1, 2)
        ``Q(s_j)``.
    heading : array (n + 1,)
        Unwrapped heading ``phi(s_j)`` [rad].
    jets : array (n + 1, 4)
        ``(curv, curv', curv'', curv''')(s_j)``.
    closed : bool
        For a closed path node ``n`` is node 0 again (its heading one turn on).
    """

    def __init__(self, spacing: float, points, heading, jets, *, closed: bool = False):
        q = np.ascontiguousarray(points, dtype=float)
        phi = np.ascontiguousarray(heading, dtype=float)
        k = np.ascontiguousarray(jets, dtype=float)
        n = len(q) - 1
        if n < 1 or q.shape != (n + 1, 2) or phi.shape != (n + 1,) or k.shape != (n + 1, 4):
            raise ValueError("TabulatedPath: points (n+1, 2), heading (n+1,) and jets "
                             f"(n+1, 4) with n >= 1; got {q.shape}, {phi.shape}, {k.shape}")
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(phi)) and np.all(np.isfinite(k))):
            raise ValueError("TabulatedPath: every table entry must be finite")
        if not (math.isfinite(spacing) and spacing > 0):
            raise ValueError(f"spacing={spacing!r}: must be finite and > 0")
        self._h = float(spacing)
        self._n = n
        self._closed = bool(closed)
        self._L = n * self._h
        self._turn = float(phi[-1] - phi[0])
        s = np.arange(n + 1) * self._h
        # Node rows: s, Qx, Qy, Tx, Ty, phi, k0..k3, a3, a4, a5, b2..b5 (17 columns).
        self._nodes = np.column_stack([s, q, np.cos(phi), np.sin(phi), phi, k,
                                       frenet_coefficients(k)])
        self._coef = np.ascontiguousarray(_hermite7(k[:-1], k[1:], self._h))
        kmax = float(np.max(np.abs(self._sample_curvature())))
        self._R = math.inf if kmax == 0 else 1.0 / kmax
        self._flat_nodes = memoryview(self._nodes.ravel())
        self._flat_coef = memoryview(self._coef.ravel())
        self._node_cache = (-1, None)
        self._coef_cache = (-1, None)
        self._fast = None

    # -- construction from another path --------------------------------------------

    @classmethod
    def from_path(cls, path: Path, spacing: float = TABLE_SPACING) -> TabulatedPath:
        """Tabulate a finite (open or closed) path's exact geometry (vectorized calls)."""
        L = path.length
        if not math.isfinite(L):
            raise ValueError(f"path={path!r}: a table needs a finite length")
        n = max(1, math.ceil(L / spacing))
        s = np.linspace(0.0, L, n + 1)
        qx, qy = path.position(s)
        phi = np.asarray(path.heading(s), dtype=float)
        jets = np.column_stack([np.asarray(c, dtype=float) for c in path.curvature(s)])
        return cls(L / n, np.column_stack([qx, qy]), phi, jets, closed=path.closed)

    # -- Path interface --------------------------------------------------------------

    @property
    def length(self) -> float:
        return self._L

    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def R(self) -> float:
        return self._R

    @property
    def spacing(self) -> float:
        return self._h

    @property
    def nbytes(self) -> int:
        """Memory of the tables [bytes]."""
        return self._nodes.nbytes + self._coef.nbytes

    def _local(self, s):
        """(s within [0, L], number of whole laps) for arrays."""
        s = np.asarray(s, dtype=float)
        if self._closed:
            laps = np.floor(s / self._L)
            return s - laps * self._L, laps
        tol = 1e-9 * max(1.0, self._L)
        bad = (s < -tol) | (s > self._L + tol) | ~np.isfinite(s)
        if np.any(bad):
            raise ValueError(f"s={s[bad].ravel()[:3].tolist()}: outside [0, {self._L:.6g}] of "
                             "the open path")
        return np.clip(s, 0.0, self._L), np.zeros_like(s)

    def _sample_curvature(self) -> np.ndarray:
        """|curv| over each interval at 9 points (the max for R)."""
        u = np.linspace(0.0, self._h, 9)
        return np.polynomial.polynomial.polyval(u, self._coef.T).ravel()

    def curvature(self, s):
        sl, _ = self._local(s)
        i = np.clip(np.floor(sl / self._h).astype(int), 0, self._n - 1)
        u = sl - i * self._h
        c = self._coef[i]                         # (..., 8)
        out = []
        for _ in range(4):
            deg = c.shape[-1]
            val = c[..., deg - 1]
            for m in range(deg - 2, -1, -1):
                val = val * u + c[..., m]
            out.append(_scalar(val))
            c = c[..., 1:] * np.arange(1, deg)
        return tuple(out)

    def _taylor(self, s):
        sl, laps = self._local(s)
        j = np.clip(np.rint(sl / self._h).astype(int), 0, self._n)
        row = self._nodes[j]
        e = sl - row[..., 0]
        return row, e, laps

    def position(self, s):
        row, e, _ = self._taylor(s)
        tx, ty = row[..., 3], row[..., 4]
        a = e + e**3 * (row[..., 10] + e * (row[..., 11] + e * row[..., 12]))
        b = e**2 * (row[..., 13] + e * (row[..., 14] + e * (row[..., 15] + e * row[..., 16])))
        return (_scalar(row[..., 1] + a * tx - b * ty), _scalar(row[..., 2] + a * ty + b * tx))

    def heading(self, s):
        row, e, laps = self._taylor(s)
        k0, k1, k2, k3 = row[..., 6], row[..., 7], row[..., 8], row[..., 9]
        ph = row[..., 5] + e * (k0 + e * (k1 / 2 + e * (k2 / 6 + e * k3 / 24)))
        return _scalar(ph + laps * self._turn)

    def closest_point(self, x: float, y: float, s_guess: float | None = None):
        if s_guess is None:
            pts = self._nodes[:, 1:3]
            j = int(np.argmin((pts[:, 0] - x) ** 2 + (pts[:, 1] - y) ** 2))
            s, ok = self._newton(x, y, j * self._h)
            if not ok:
                raise PathProjectionError(f"closest point to ({x:.6g}, {y:.6g}) did not "
                                          "converge", R=self.R)
        else:
            s = self._branch(x, y, s_guess)
        qx, qy, tx, ty, ph, k = self._frame(s)
        if not self._closed and not -1e-9 <= s <= self._L + 1e-9:
            end = "start" if s < 0 else "end"
            raise PathProjectionError(f"pose ({x:.6g}, {y:.6g}): closest point is beyond the "
                                      f"{end} of the path", R=self.R)
        if self._closed and s_guess is None:
            s %= self._L
        return s, qx, qy, ph, k

    # -- scalar fast geometry (the closed loop's) -------------------------------------

    def _node(self, s: float) -> tuple:
        """Row of the node nearest to ``s`` and the lap offsets (cached)."""
        if self._closed:
            lap = math.floor(s / self._L)
            sl = s - lap * self._L
        else:
            lap = 0
            sl = s
        j = round(sl / self._h)
        if j < 0 or j > self._n:
            raise PathProjectionError(f"s = {s:.6g} m is beyond the ends [0, {self._L:.6g}] "
                                      "of the path")
        key = j + lap * (self._n + 1)
        cached_key, row = self._node_cache
        if cached_key != key:
            base = 17 * j
            row = tuple(self._flat_nodes[base:base + 17])
            if lap:
                off = lap * self._L
                row = (row[0] + off, *row[1:5], row[5] + lap * self._turn, *row[6:])
            self._node_cache = (key, row)
        return row

    def _frame(self, s: float):
        """``(Qx, Qy, Tx, Ty, heading, curv)`` at ``s`` by Taylor from the nearest node."""
        (sj, qx, qy, tx, ty, phi, k0, k1, k2, k3,
         a3, a4, a5, b2, b3, b4, b5) = self._node(s)
        e = s - sj
        e2 = e * e
        a = e + e2 * e * (a3 + e * (a4 + e * a5))
        b = e2 * (b2 + e * (b3 + e * (b4 + e * b5)))
        ph = phi + e * (k0 + e * (k1 / 2 + e * (k2 / 6 + e * k3 / 24)))
        return (qx + a * tx - b * ty, qy + a * ty + b * tx, math.cos(ph), math.sin(ph), ph,
                k0 + e * (k1 + e * (k2 / 2 + e * k3 / 6)))

    def fast_curvature(self, s: float) -> tuple[float, float, float, float]:
        """``(curv, curv', curv'', curv''')`` at ``s`` from the interval's polynomial."""
        if self._closed:
            sl = s - math.floor(s / self._L) * self._L
        else:
            sl = s
            if not -1e-9 <= sl <= self._L + 1e-9:
                raise PathProjectionError(f"s = {s:.6g} m is beyond the ends [0, "
                                          f"{self._L:.6g}] of the path")
        i = int(sl / self._h)
        if i >= self._n:
            i = self._n - 1
        elif i < 0:
            i = 0
        cached, c = self._coef_cache
        if cached != i:
            c = tuple(self._flat_coef[8 * i:8 * i + 8])
            self._coef_cache = (i, c)
        c0, c1, c2, c3, c4, c5, c6, c7 = c
        u = sl - i * self._h
        return (c0 + u * (c1 + u * (c2 + u * (c3 + u * (c4 + u * (c5 + u * (c6 + u * c7)))))),
                c1 + u * (2 * c2 + u * (3 * c3 + u * (4 * c4 + u * (5 * c5 + u * (6 * c6
                                                                              + u * 7 * c7))))),
                2 * c2 + u * (6 * c3 + u * (12 * c4 + u * (20 * c5 + u * (30 * c6
                                                                          + u * 42 * c7)))),
                6 * c3 + u * (24 * c4 + u * (60 * c5 + u * (120 * c6 + u * 210 * c7))))

    def _newton(self, x: float, y: float, s: float, max_iter: int = 30):
        tol = PROJECTION_TOL * max(1.0, math.hypot(x, y))
        frame = self._frame
        for _ in range(max_iter):
            qx, qy, tx, ty, _, k = frame(s)
            ex, ey = x - qx, y - qy
            g = ex * tx + ey * ty
            if abs(g) <= tol:
                return s, True
            d = -ex * ty + ey * tx
            slope = 1.0 - k * d
            step = g / slope if slope > 0.2 else g
            s += max(-self._h * 50, min(self._h * 50, step)) if abs(step) > 1.0 else step
            if not self._closed and not -self._h <= s <= self._L + self._h:
                return min(max(s, 0.0), self._L), False
        return s, False

    def _branch(self, x: float, y: float, s_guess: float) -> float:
        """Newton from ``s_guess``; if it fails or jumps by more than R/2 along the path
        (onto another branch where the path comes back near itself), restart from the
        closest node within 2 R (at least 1 m) of ``s_guess``."""
        s, ok = self._newton(x, y, s_guess)
        reach = min(self.R, 0.5 * self._L) if math.isfinite(self.R) else 10.0
        if ok and abs(s - s_guess) <= 0.5 * reach:
            return s
        window = max(2.0 * reach, 1.0)
        lo, hi = s_guess - window, s_guess + window
        if not self._closed:
            lo, hi = max(lo, 0.0), min(hi, self._L)
        ss = np.arange(lo, hi + self._h, self._h)
        qx, qy = self.position(ss)
        j = int(np.argmin((qx - x) ** 2 + (qy - y) ** 2))
        s, ok = self._newton(x, y, float(ss[j]))
        if not ok:
            raise PathProjectionError(f"closest point to ({x:.6g}, {y:.6g}) near s = "
                                      f"{s_guess:.6g} m did not converge", R=self.R)
        return s

    def fast_project(self, x: float, y: float, psi: float, s_guess: float | None = None
                     ) -> tuple[float, float, float]:
        """``(s, d, theta)`` of a pose, warm-started at ``s_guess`` (scalar, fast)."""
        if self._fast is None:
            from runtime.sim.paths._table_fast import make_fast_project

            self._fast = make_fast_project(self)
        return self._fast(x, y, psi, s_guess)

    def _slow_project(self, x: float, y: float, psi: float, s_guess: float | None = None
                      ) -> tuple[float, float, float]:
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(psi)):
            from runtime.sim.geometry import NonFinitePose  # noqa: PLC0415 (cycle)
            raise NonFinitePose(f"non-finite pose ({x!r}, {y!r}, {psi!r})")
        if s_guess is None:
            s, qx, qy, ph, _ = self.closest_point(x, y, None)
        else:
            s = self._branch(x, y, s_guess)
            qx, qy, _, _, ph, _ = self._frame(s)
        ex, ey = x - qx, y - qy
        d = -ex * math.sin(ph) + ey * math.cos(ph)
        if not abs(d) < self.R:
            raise PathProjectionError(
                f"pose ({x:.6g}, {y:.6g}) is {math.hypot(ex, ey):.6g} m from the path, not "
                f"closer than R = {self.R:.6g} m = 1/max|curv|: path coordinates undefined",
                distance=math.hypot(ex, ey), R=self.R)
        if not self._closed and not 0.0 <= s <= self._L:
            raise PathProjectionError(f"pose ({x:.6g}, {y:.6g}): closest point s = {s:.6g} m "
                                      f"is beyond the ends [0, {self._L:.6g}] of the path")
        return s, d, math.remainder(psi - ph, _TWO_PI)

    # -- the compiled rollout's form ----------------------------------------------------

    def curvature_table(self) -> np.ndarray:
        """The interval polynomials: row ``i`` holds ``c_0..c_7`` of ``curv(i h + u) =
        sum_m c_m u^m`` for ``u`` in ``[0, h]`` (what the compiled rollout reads)."""
        return self._coef.copy()
