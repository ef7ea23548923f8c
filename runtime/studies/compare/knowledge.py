"""What every controller of the comparison may know, and what it measures.

The separation the comparison rests on: a controller is built from a
:class:`Knowledge` only, which is made from the paper's
:class:`~runtime.control.params.ControllerParams` (the *bounds* l_min..l_max,
r_min..r_max, m_min..m_max, Is_min..Is_max), the reference path, the speed
profile, the control period and the actuator limit.  The true robot
(:class:`runtime.sim.plant.RobotParams`) stays with the plant in :mod:`._loop`;
no module of a controller imports it (``tests/test_compare.py`` checks).

The peers' model parameters are the midpoints of the known intervals
(:class:`Nominal`); the paper's law uses the intervals themselves.
"""

from __future__ import annotations

import dataclasses
import math

from runtime.control.params import ControllerParams
from runtime.sim import paths
from runtime.sim.scenario import SpeedProfile

#: Lower bound of the yaw inertia I [kg m^2]: the bound functions carry only I_max;
#: the robustness campaign samples I in [0.5, 2] like m, so the same interval is used.
I_MIN = 0.5
#: Largest steering angle any controller commands [rad] (a mechanical stop well
#: inside the paper's domain |beta| < pi/2; the paper's own law reaches 0.76 rad in
#: the Section V transient).
BETA_MAX = 1.0


@dataclasses.dataclass(frozen=True)
class Nominal:
    """The peers' model of the robot: the midpoints of the known intervals."""

    l: float
    r: float
    m: float
    I: float
    I_s: float

    @classmethod
    def from_params(cls, p: ControllerParams) -> Nominal:
        mid = lambda lo, hi: 0.5 * (lo + hi)  # noqa: E731
        return cls(l=mid(p.l_min, p.l_max), r=mid(p.r_min, p.r_max), m=mid(p.m_min, p.m_max),
                   I=mid(I_MIN, p.I_max), I_s=mid(p.Is_min, p.Is_max))


@dataclasses.dataclass(frozen=True)
class Knowledge:
    """Everything a controller is given (never the true robot).

    Parameters
    ----------
    params : ControllerParams
        The paper's parameters and known bounds (the peers read only the bounds).
    path : runtime.sim.paths.Path
        The reference path (known to every controller, as in any path tracker).
    speed : SpeedProfile
        The speed reference v1*(t).
    Ts : float
        The base control period [s] (1 kHz in the comparison).
    tau_max : (float, float)
        Actuator limits [N m], +inf for none; every controller knows them (anti-windup).
    """

    params: ControllerParams
    path: paths.Path
    speed: SpeedProfile
    Ts: float
    tau_max: tuple[float, float] = (math.inf, math.inf)

    @property
    def nominal(self) -> Nominal:
        return Nominal.from_params(self.params)


class Measurement:
    """One sample of the sensors, written in place by the loop every ``Ts``.

    ``s, d, theta`` are the path coordinates of P from the localisation (the pose
    projected on the path), ``beta, v1, v2`` the encoders; with measurement noise
    all six carry it.  ``x, y, psi`` is the pose *consistent with the measured*
    ``(s, d, theta)`` (``P = Q(s) + d N(s)``, ``psi = heading(s) + theta``), so a
    peer that works in the world frame sees exactly the same data.  ``curv`` is
    ``(curv, curv', curv'', curv''')`` of the path at the measured ``s``; ``v_ref,
    v_ref_dot`` the speed reference at ``t``.
    """

    __slots__ = ("t", "s", "d", "theta", "beta", "v1", "v2", "x", "y", "psi", "curv",
                 "v_ref", "v_ref_dot")

    def __init__(self) -> None:
        self.t = self.s = self.d = self.theta = self.beta = self.v1 = self.v2 = 0.0
        self.x = self.y = self.psi = 0.0
        self.curv = (0.0, 0.0, 0.0, 0.0)
        self.v_ref = self.v_ref_dot = 0.0
