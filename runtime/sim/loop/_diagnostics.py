"""Checks on a finished run: the stiffness of the robust term against the step, and the
agreement of a world-frame and a path-frame run."""

from __future__ import annotations

import numpy as np

from runtime.sim.loop._common import RK4_STABILITY
from runtime.sim.result import SimResult
from runtime.sim.scenario import Mode, Scenario


def stiffness(result: SimResult, sc: Scenario) -> dict[str, float]:
    """How stiff the robust term's boundary layer is, against the step in use.

    Inside ``|u_tilde| < delta2 / chi`` the term ``Delta = -chi^2 u_tilde /
    (chi |u_tilde| + delta2)`` acts as a gain ``chi^2 / delta2``; on the steering
    channel, whose inertia is about ``I_s``, that is a rate ``lambda ~ (kp22 +
    chi^2 / delta2) / I_s``.  RK4 needs ``lambda dt < 2.785``, a zero-order hold
    ``lambda Ts < 2``; beyond, the torques chatter (a numerical or sampling
    limit cycle, not the continuous closed loop).  Evaluated over the second half
    of the run, after the transient.
    """
    t = result.t
    if len(t) < 2 or "chi" not in result.channels:
        return {}
    late = t >= t[0] + (t[-1] - t[0]) / 2
    chi = float(np.nanmax(result["chi"][late]))
    c = sc.controller
    rate = (c.Kp[1][1] + chi**2 / c.delta2) / sc.robot.I_s
    integ = sc.integration
    out = {"chi_max_late": chi, "rate_estimate": rate}
    if integ.mode is Mode.SAMPLED:
        # The held torque does not feed back within a sample: only Ts matters.
        out.update(zoh_Ts_limit=2.0 / rate, Ts_times_rate=integ.Ts * rate,
                   resolved=bool(integ.Ts * rate < 2.0))
    else:
        out.update(rk4_dt_limit=RK4_STABILITY / rate, dt_times_rate=integ.dt * rate,
                   resolved=bool(integ.dt * rate < RK4_STABILITY))
    return out


def frame_agreement(world: SimResult, path: SimResult) -> dict[str, float]:
    """Largest absolute difference of each channel between a world-frame and a
    path-frame run of the same scenario, over their common samples."""
    n = min(len(world), len(path))
    if n == 0 or not np.allclose(world.t[:n], path.t[:n], rtol=0, atol=1e-9):
        raise ValueError("the two runs do not share their sample times")
    names = ("s", "d", "theta", "beta", "v1", "v2", "bhat", "chat", "x", "y", "psi",
             "tau1", "tau2")
    out = {name: float(np.max(np.abs(world[name][:n] - path[name][:n]))) for name in names}
    out["final"] = {name: float(abs(world[name][n - 1] - path[name][n - 1])) for name in names}
    return out
