"""A smoothing quintic spline through x, y points (P-spline), solved as a sparse banded system.

The curve ``r(u) = sum_j c_j B_j(u)`` uses quintic B-splines on uniform knots of
spacing ``knot_spacing`` in the chord-length parameter ``u`` (periodic for a closed
path).  Its coefficients minimize

    sum_i |r(u_i) - p_i|^2  +  lam * sum_j |Delta^3 c_j|^2,

the third difference of the coefficients standing for ``int |r'''|^2`` (Eilers and
Marx's P-splines).  With ``lam = (knot_spacing / point_spacing) (L_s /
knot_spacing)^6`` the smoothing acts as a low-pass filter of the centre line with
cutoff wavelength ``~ 2 pi L_s``: ``L_s = smoothing`` [m] is a length the user can
reason about (wiggles much shorter than it are removed, bends much longer are
kept).  ``smoothing = 0`` is a least-squares fit on the knots (an interpolation when
there are as many knots as points).

A quintic spline is C^4, so ``curv'''`` (which needs ``r''''``) is continuous and
bounded; the smoothing bounds it further.  The normal equations are banded
(bandwidth 5 + 3, plus the wrap-around corners of a periodic basis): SciPy's sparse
LU (SuperLU) solves them in O(n); a 5,000-point path takes milliseconds.  SciPy is
used for that solver and for the B-spline evaluation (de Boor), both long-tested.
"""

from __future__ import annotations

import math

import numpy as np

DEGREE = 5
PENALTY_ORDER = 3


def _scipy():
    try:
        import scipy.interpolate  # noqa: F401
        import scipy.sparse
        import scipy.sparse.linalg  # noqa: F401
    except ImportError:  # pragma: no cover - scipy is a dependency
        raise ImportError("nhtrack: a CSV/spline path needs SciPy (pip install scipy)") from None
    return scipy


class SmoothingFit:
    """The fitted curve ``r(u)`` for ``u`` in ``[0, U]`` (periodic when closed)."""

    def __init__(self, points: np.ndarray, *, closed: bool, knot_spacing: float,
                 smoothing: float):
        sp = _scipy()
        pts = np.asarray(points, dtype=float)
        chords = np.hypot(*np.diff(np.vstack([pts, pts[:1]]) if closed else pts, axis=0).T)
        u = np.concatenate([[0.0], np.cumsum(chords)])
        U = float(u[-1])
        u_data = u[:-1] if closed else u
        k = DEGREE
        n_int = max(1 if not closed else k + 1, round(U / knot_spacing))
        dk = U / n_int
        knots = dk * np.arange(-k, n_int + k + 1)
        # The base interval as the knots give it: dk * n_int may round below U, and the
        # spline (extrapolate=False) and design_matrix refuse a site beyond it (an open
        # path's last point was refused).
        U = float(knots[k + n_int])
        # Design matrix on the extended knots; a closed path folds the last k
        # coefficients onto the first k (periodic basis).
        B = sp.interpolate.BSpline.design_matrix(np.clip(u_data, 0.0, U), knots, k).tocoo()
        n_coef = n_int if closed else n_int + k
        cols = B.col % n_int if closed else B.col
        B = sp.sparse.csr_matrix((B.data, (B.row, cols)), shape=(len(u_data), n_coef))
        D = _difference(n_coef, PENALTY_ORDER, periodic=closed, sparse=sp.sparse)
        point_spacing = U / max(1, len(chords))
        # A floor keeps the least-squares fit (smoothing = 0) from wiggling between sites
        # that do not line up with the knots; it moves the curve by ~1e-7 of a wiggle.
        lam = max((dk / point_spacing) * (smoothing / dk) ** (2 * PENALTY_ORDER), 1e-6)
        A = (B.T @ B + lam * (D.T @ D)).tocsc()
        lu = sp.sparse.linalg.splu(A)
        coef = np.column_stack([lu.solve(B.T @ pts[:, i]) for i in range(2)])
        if closed:
            coef = np.vstack([coef, coef[:k]])
        self.spline = sp.interpolate.BSpline(knots, coef, k, extrapolate=False)
        self.derivs = [self.spline] + [self.spline.derivative(m) for m in range(1, 6)]
        self.U, self.closed, self.knot_spacing = U, closed, dk
        self.u_data, self.points = u_data, pts
        residual = np.hypot(*(self.spline(np.clip(u_data, 0, U)) - pts).T)
        #: distance of each point from the fitted curve at its parameter [m]
        self.residual = residual
        self.max_deviation = float(np.max(residual))
        self.rms_deviation = float(np.sqrt(np.mean(residual**2)))

    def __call__(self, u: np.ndarray, nu: int = 0) -> np.ndarray:
        """``d^nu r / du^nu`` at ``u`` (clipped to ``[0, U]``), shape ``u.shape + (2,)``."""
        return self.derivs[nu](np.clip(u, 0.0, self.U))


def _difference(n: int, order: int, *, periodic: bool, sparse):
    """The ``order``-th difference operator on ``n`` coefficients (sparse)."""
    w = np.array([(-1) ** (order - i) * math.comb(order, i) for i in range(order + 1)],
                 dtype=float)
    rows = n if periodic else n - order
    r = np.repeat(np.arange(rows), order + 1)
    c = (np.arange(rows)[:, None] + np.arange(order + 1)[None, :]).ravel()
    if periodic:
        c %= n
    return sparse.csr_matrix((np.tile(w, rows), (r, c)), shape=(rows, n))
