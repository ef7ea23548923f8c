"""The path interface: a smooth planar curve parametrized by arc length."""

from __future__ import annotations

import abc

import numpy as np

from runtime.sim.paths._common import _scalar
from runtime.sim.paths._projection import path_coordinates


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
        return path_coordinates(self, x, y, psi, s_guess)
