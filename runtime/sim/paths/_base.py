"""The path interface: a smooth planar curve parametrized by arc length.

What a path must provide (subclass :class:`Path`), all in metres and radians:

=====================  ==================================================================
``length``             arc length; ``math.inf`` for an unbounded path
``closed``             True for a closed loop (``s`` periodic with period ``length``)
``R``                  ``1 / max|curv|`` (the paper's R; ``inf`` for a straight line)
``position(s)``        ``Q(s) = (x, y)``
``heading(s)``         angle of the unit tangent ``T(s)``, continuous in ``s``
``curvature(s)``       ``(curv, curv', curv'', curv''')``, derivatives in ``s``
``closest_point``      ``(x, y, s_guess) -> (s, qx, qy, heading, curv)`` of the foot
=====================  ==================================================================

``position``, ``heading`` and ``curvature`` take arrays (numpy broadcasting) and
scalars.  ``curv'''`` must exist and be bounded: the controller differentiates
``curv(q1)`` three times (``alpha5`` and its derivative in ``chi``).
:meth:`Path.closest_point` has a default (Newton on the tangent condition from
``s_guess``, a sampled global search without it); a path with a closed form or a
faster search overrides it.  :meth:`Path.project` (the paper's ``(s, d, theta)``) and
:meth:`Path.normal` come with the base class.

The simulator accepts any such path (``runtime.sim.paths.as_path_spec`` wraps it for a
:class:`~runtime.sim.scenario.Scenario`); the closed loop calls the fast scalar form
of :func:`runtime.sim.geometry.fast_geometry`, which tabulates a finite path
(:class:`~runtime.sim.paths.TabulatedPath`); the compiled rollout takes that table's
curvature polynomials.
"""

from __future__ import annotations

import abc
import math

import numpy as np

from runtime.sim.paths._common import _scalar
from runtime.sim.paths._projection import PathProjectionError, _newton_foot, path_coordinates


class Path(abc.ABC):
    """A smooth planar curve parametrized by arc length ``s`` (see the module docstring)."""

    @property
    @abc.abstractmethod
    def length(self) -> float:
        """Arc length: finite for open or closed paths, ``math.inf`` if unbounded."""

    @property
    def closed(self) -> bool:
        """True for a closed path: ``s`` is periodic with period :attr:`length`."""
        return False

    @property
    def R(self) -> float:
        """``1 / max|curv|``: the paper's R of Section II (``inf`` allowed).

        The default samples the curvature of a finite path every 1 cm (at least 2000
        samples); an unbounded path must override it.
        """
        if not math.isfinite(self.length):
            raise NotImplementedError("an unbounded path must define R")
        s = np.linspace(0.0, self.length, max(2001, math.ceil(self.length / 0.01) + 1))
        kmax = float(np.max(np.abs(np.asarray(self.curvature(s)[0], dtype=float))))
        return math.inf if kmax == 0 else 1.0 / kmax

    @abc.abstractmethod
    def position(self, s):
        """Point ``Q(s) = (x, y)`` on the path (arrays shaped like ``s``)."""

    @abc.abstractmethod
    def heading(self, s):
        """Angle of the unit tangent ``T(s)``, continuous in ``s``."""

    @abc.abstractmethod
    def curvature(self, s):
        """``(curv, curv', curv'', curv''')`` at ``s``, derivatives in ``s``."""

    def closest_point(self, x: float, y: float, s_guess: float | None = None):
        """Foot of the perpendicular from ``(x, y)``: ``(s, qx, qy, heading, curv)``.

        Newton on ``(P - Q(s)) . T(s) = 0`` from ``s_guess`` (the previous ``s`` in
        closed loop, which keeps it on its branch); without a guess, from the closest of
        samples every ``min(R, 1 m) / 8`` along a finite path.  Raises
        :class:`PathProjectionError` if it does not converge or the foot lies beyond an
        end of an open path.
        """
        def frame(s):
            qx, qy = self.position(s)
            return float(qx), float(qy), float(self.heading(s)), float(self.curvature(s)[0])

        L = self.length
        if s_guess is None:
            if not math.isfinite(L):
                raise PathProjectionError("an unbounded path needs s_guess (or its own "
                                          "closest_point)")
            step = min(self.R, 1.0) / 8
            ss = np.linspace(0.0, L, max(64, math.ceil(L / step) + 1))
            px, py = self.position(ss)
            s_guess = float(ss[int(np.argmin((np.asarray(px) - x) ** 2
                                             + (np.asarray(py) - y) ** 2))])
        s, qx, qy, phi, curv, ok = _newton_foot(frame, x, y, s_guess)
        if not ok:
            raise PathProjectionError(f"closest point to ({x:.6g}, {y:.6g}) did not converge",
                                      R=self.R)
        if math.isfinite(L) and not self.closed and not 0.0 <= s <= L:
            raise PathProjectionError(f"pose ({x:.6g}, {y:.6g}): closest point is beyond an "
                                      "end of the path", R=self.R)
        return s, qx, qy, phi, curv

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
        return path_coordinates(self, x, y, psi, s_guess)
