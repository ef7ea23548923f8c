"""What a rollout returns: the trajectory, why it stopped, and reusable trajectory arrays."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from runtime.control import artifacts, build, errors
from runtime.sim.rollout._case import _N_X, STATE, RolloutCase

_N_MARGIN = len(artifacts.layout().margins)
_N_DIAG = len(artifacts.manifest()["diag"])


@dataclasses.dataclass(frozen=True)
class DomainExit:
    """Why a rollout stopped early."""

    reason: str  #: margin name (manifest ``domain_margins``) or ``"nonfinite"``
    condition: str  #: the failed condition, e.g. ``"|beta| < pi/2"``
    time: float  #: time of the offending state (or of the step that overflowed)
    step: int
    margin: float  #: value of the failed margin (NaN for ``"nonfinite"``)

    def __str__(self) -> str:
        if self.reason == "end_of_path":
            return f"reached the end of the open path at t = {self.time:.6g} s"
        if self.reason == "nonfinite":
            return (f"non-finite state or torque in the step at t = {self.time:.6g} s: "
                    f"{self.condition} fails")
        return (f"left the domain at t = {self.time:.6g} s: {self.condition} fails "
                f"(margin {self.reason} = {self.margin:.6g})")


@dataclasses.dataclass(frozen=True, eq=False)
class RolloutResult:
    """Trajectory of one rollout; arrays cover the states that were reached.

    ``state[k]`` is the state at ``t[k]``; ``tau[k]`` and ``diag`` rows are the
    torques and diagnostics of the step from ``t[k]`` (one row fewer);
    ``margins[k]`` the domain margins at ``state[k]``.
    """

    case: RolloutCase
    t: np.ndarray  #: (n+1,)
    state: np.ndarray  #: (n+1, 10), columns :data:`STATE`
    tau: np.ndarray  #: (n, 2)
    margins: np.ndarray  #: (n+1, n_margins), manifest order
    diag: np.ndarray | None  #: (n, n_diag), manifest order, if requested
    exit: DomainExit | None  #: None if the run reached t_final inside the domain

    @property
    def completed(self) -> bool:
        return self.exit is None

    def __getitem__(self, name: str) -> np.ndarray:
        """A state column (``"d"``, ``"bhat"``, ...), ``"tau1"``/``"tau2"`` or a diagnostic."""
        if name in STATE:
            return self.state[:, STATE.index(name)]
        if name in ("tau1", "tau2"):
            return self.tau[:, int(name[-1]) - 1]
        diag_names = artifacts.manifest()["diag"]
        if name in diag_names:
            if self.diag is None:
                raise KeyError(f"{name!r}: run with diag=True to record diagnostics")
            return self.diag[:, diag_names.index(name)]
        margins = [m.name for m in artifacts.layout().margins]
        if name in margins:
            return self.margins[:, margins.index(name)]
        raise KeyError(f"{name!r}: not a state, torque, diagnostic or margin name")


def _exit_for(status: int, step: int, case: RolloutCase, margins: np.ndarray
              ) -> DomainExit | None:
    if status == errors.Status.OK:
        return None
    t = step * case.dt
    if status == errors.Status.NONFINITE_OUTPUT:
        return DomainExit("nonfinite", "finite state and torques", t, step, math.nan)
    if status == 4:  # the driver's NHT_END_OF_PATH
        return DomainExit("end_of_path", "s within the open path", t, step, math.nan)
    k = status - errors.DOMAIN_STATUS_BASE
    lay = artifacts.layout()
    if not 0 <= k < len(lay.margins):
        raise build.BuildError(f"rollout driver returned unknown status {status}")
    mg = lay.margins[k]
    return DomainExit(mg.name, mg.condition, t, step, float(margins[step, k]))


class Workspace:
    """Trajectory arrays reused across runs (grown on demand, never shrunk).

    Fresh multi-megabyte arrays cost page faults on first touch, and threads
    that fault concurrently serialize on the process's memory map: reusing one
    workspace per thread keeps a batch of runs on both cores.
    """

    def __init__(self) -> None:
        self._n = -1
        self._diag = False
        self._arrays: tuple[np.ndarray, ...] = ()

    def arrays(self, n: int, diag: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                   np.ndarray | None]:
        """``(states, tau, margins, diag or None)`` with room for ``n`` steps."""
        if n > self._n or (diag and not self._diag):
            self._n, self._diag = max(n, self._n), diag or self._diag
            m = self._n
            self._arrays = (np.empty((m + 1, _N_X)), np.empty((m, 2)),
                            np.empty((m + 1, _N_MARGIN)),
                            np.empty((m, _N_DIAG)) if self._diag else None)
        xs, tau, margins, dg = self._arrays
        return xs[:n + 1], tau[:n], margins[:n + 1], (dg[:n] if diag else None)
