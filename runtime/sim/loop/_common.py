"""Pieces both loops share: the recorded channels, the stop signal, the recorder, helpers."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from runtime.control import artifacts
from runtime.sim import paths
from runtime.sim.result import BASE_CHANNELS, RunStatus
from runtime.sim.scenario import Scenario

#: Signature of a user disturbance: generalized forces from (t, beta, v1, v2).
Disturbance = Callable[[float, float, float, float], tuple[float, float]]

#: Negative real-axis stability limit of classical RK4 (|lambda| dt < 2.785).
RK4_STABILITY = 2.785
#: An open path ends this far [m] before its last point (the closest point must
#: stay strictly inside the path for the projection to be defined).
END_MARGIN = 0.01

_DIAG = artifacts.layout().output("diag").entries
CHANNELS = BASE_CHANNELS + _DIAG


class _Stop(Exception):
    def __init__(self, status: RunStatus, reason: str):
        super().__init__(reason)
        self.status, self.reason = status, reason


# --- helpers -------------------------------------------------------------------------


def world_pose(path: paths.Path, s, d, theta):
    """World pose ``(x, y, psi)`` of path coordinates: ``P = Q(s) + d N(s)``,
    ``psi = heading(s) + theta`` (arrays or scalars)."""
    qx, qy = path.position(s)
    nx, ny = path.normal(s)
    return (np.asarray(qx + d * nx, dtype=float), np.asarray(qy + d * ny, dtype=float),
            np.asarray(path.heading(s) + theta, dtype=float))


def uncertainty(scenario: Scenario, extra: Disturbance | None = None) -> Disturbance | None:
    """The scenario's disturbance + friction (+ ``extra``) as one function, or None."""
    parts = []
    if scenario.disturbance is not None:
        dist = scenario.disturbance
        parts.append(lambda t, beta, v1, v2: dist(t))
    if scenario.friction is not None:
        fr = scenario.friction
        parts.append(lambda t, beta, v1, v2: fr(v1, v2))
    if extra is not None:
        parts.append(extra)
    if not parts:
        return None
    if len(parts) == 1:
        return parts[0]
    if len(parts) == 2:
        first, second = parts

        def both(t, beta, v1, v2):
            a, b = first(t, beta, v1, v2)
            c, d = second(t, beta, v1, v2)
            return a + c, b + d

        return both

    def total(t, beta, v1, v2):
        f1 = f2 = 0.0
        for p in parts:
            a, b = p(t, beta, v1, v2)
            f1 += a
            f2 += b
        return f1, f2

    return total


class _Recorder:
    """Preallocated rows of all channels; a row per recorded sample."""

    def __init__(self, n_rows: int):
        self.data = np.full((n_rows, len(CHANNELS)), np.nan)
        self.t = np.full(n_rows, np.nan)
        self.n = 0
        self._base = len(BASE_CHANNELS)

    def add(self, t: float, base: tuple, diag: np.ndarray) -> None:
        i = self.n
        self.t[i] = t
        self.data[i, :self._base] = base
        self.data[i, self._base:] = diag
        self.n = i + 1

    def channels(self) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        rows = self.data[:self.n]
        return self.t[:self.n].copy(), {name: rows[:, j].copy()
                                        for j, name in enumerate(CHANNELS)}
