"""The interface every controller of the comparison implements.

A :class:`Tracker` is built from a :class:`~.knowledge.Knowledge` (never the true
robot), is reset once with the first :class:`~.knowledge.Measurement` and then
called every base period ``Ts`` with the newest one; it returns the demanded
torques ``(tau1, tau2)`` (the loop applies the actuator limit).  ``updated`` says
whether the call ran the controller's own update (a controller slower than
``Ts``, the MPC, only runs its low-level loops in between): the loop times every
call and reports the compute time per update and per low-level call separately.
"""

from __future__ import annotations

import abc

from runtime.studies.compare.knowledge import Knowledge, Measurement
from runtime.studies.compare.lowlevel import LowLevel
from runtime.studies.compare.pathframe import PathFrame


class Tracker(abc.ABC):
    """A path-tracking controller with torque outputs."""

    #: Short name used in the tables ("pure_pursuit", "stanley", ...).
    name: str = ""
    #: How the update is implemented, named beside its CPU time in the tables.
    implementation: str = "Python"

    def __init__(self, know: Knowledge):
        self.know = know
        self.updated = True

    @property
    def rate_hz(self) -> float:
        """Rate of the controller's own update [Hz] (default: every base period)."""
        return 1.0 / self.know.Ts

    @abc.abstractmethod
    def reset(self, m: Measurement) -> None:
        """Initialise internal state from the first measurement."""

    @abc.abstractmethod
    def step(self, m: Measurement) -> tuple[float, float]:
        """Demanded torques ``(tau1, tau2)`` [N m] for the next period."""

    def stats(self) -> dict:
        """Controller-specific figures for the report (solve times, estimates, ...)."""
        return {}

    def setpoints(self) -> tuple[float, float]:
        """The last ``(v_ref, beta_ref)`` handed to the low-level loops (NaN if none)."""
        return float("nan"), float("nan")


class SteeringTracker(Tracker):
    """A geometric steering law followed by the low-level loops (pure pursuit, Stanley):
    the speed set point is ``v1*(t)``, the steering set point :meth:`steering`'s, and
    :class:`~.lowlevel.LowLevel` turns both into torques.  Built from the nominal robot
    (``l`` the midpoint wheelbase) and the path's own frame."""

    def __init__(self, know: Knowledge):
        super().__init__(know)
        self.l = know.nominal.l
        self.geo = PathFrame(know.path)
        self.low = LowLevel.for_knowledge(know)
        self._set = (float("nan"), float("nan"))

    @abc.abstractmethod
    def steering(self, m: Measurement) -> float:
        """The steering set point ``beta_ref`` [rad] for this measurement."""

    def reset(self, m: Measurement) -> None:
        self.low.reset()

    def step(self, m: Measurement) -> tuple[float, float]:
        beta_ref = self.steering(m)
        self._set = (m.v_ref, beta_ref)
        return self.low.torques(m.v_ref, beta_ref, m.v1, m.beta, m.v2)

    def setpoints(self) -> tuple[float, float]:
        return self._set
