"""Checks on a finished run: the stiffness of the robust term against the step, and the
agreement of a world-frame and a path-frame run."""

from __future__ import annotations

import numpy as np

from runtime.sim.loop._common import RK4_STABILITY
from runtime.sim.result import SimResult
from runtime.sim.scenario import Mode, Scenario

#: Ball of the tracking errors ``max(|d| [m], |theta| [rad], |v1 - v1*| [m/s])`` whose first
#: entry marks the end of the initial transient (the ball of ``runtime.studies.montecarlo``).
TRANSIENT_BALL = 0.05
#: The transient ends at this multiple of the ball's first entry time (the robust gain
#: chi decays a little after the errors: on Section V it is back to ~12 at 1.5x).
TRANSIENT_FACTOR = 1.5


def transient_end(result: SimResult) -> float:
    """End of the initial transient: ``TRANSIENT_FACTOR`` times the first time the errors
    ``max(|d|, |theta|, |v1 - v1*|)`` enter the ball ``TRANSIENT_BALL``; NaN if never."""
    if len(result) == 0:
        return float("nan")
    t = result.t
    e = np.maximum(np.maximum(np.abs(result["d"]), np.abs(result["theta"])),
                   np.abs(result.v1_error))
    inside = np.flatnonzero(e <= TRANSIENT_BALL)
    if inside.size == 0:
        return float("nan")
    return float(t[0] + TRANSIENT_FACTOR * (t[inside[0]] - t[0]))


def stiffness(result: SimResult, sc: Scenario) -> dict[str, float]:
    """How stiff the robust term's boundary layer is, against the step in use.

    Inside ``|u_tilde| < delta2 / chi`` the term ``Delta = -chi^2 u_tilde /
    (chi |u_tilde| + delta2)`` acts as a gain ``chi^2 / delta2``; on the steering
    channel, whose inertia is about ``I_s``, that is a rate ``lambda ~ (kp22 +
    chi^2 / delta2) / I_s`` (in sampled mode ``delta2`` is the law's sampled-data width
    ``max(delta2, kappa_ts chi^2 Ts / Is_min)``).  RK4 needs ``lambda dt < 2.785``, a
    zero-order hold
    ``lambda Ts < 2``; beyond, the torques chatter (a numerical or sampling
    limit cycle, not the continuous closed loop).

    ``chi`` is its maximum over the whole run after the initial transient
    (:func:`transient_end`), corners and hairpins included: the initial transient
    chatters at any affordable step and the states are insensitive to it
    (``docs/simulation.md``), a corner repeats every lap.  The width is the one the law
    used (the recorded ``delta2_eff2``: the sampled variant's layer keeps ``lambda Ts``
    below ``I_s / (kappa_ts Is_min)`` plus the Kp share, docs/sampled-data.md).  A run
    that never leaves its transient (too short, or stopped) cannot be assessed:
    ``resolved`` is None and ``assessable`` False, with the reason.
    """
    t = result.t
    integ = sc.integration
    sampled = integ.mode is Mode.SAMPLED
    step_name, step = ("Ts", integ.Ts) if sampled else ("dt", integ.dt)
    variable = result.metadata.get("integrator", {}).get("name") in ("cvodes", "idas")
    # A variable-step solver has no step to hold against the rate (only what applies).
    base = {} if variable and not sampled else {"step": step_name, "step_value": step}
    if len(t) < 2 or "chi" not in result.channels:
        return {**base, "assessable": False, "resolved": None,
                "why": f"{len(t)} recorded samples: nothing to assess"}
    t_tr = transient_end(result)
    if not np.isfinite(t_tr):
        return {**base, "assessable": False, "resolved": None, "transient_end": None,
                "why": "the run never leaves its initial transient (the errors "
                       f"max(|d|, |theta|, |v1 - v1*|) never enter {TRANSIENT_BALL:g})"}
    late = t >= t_tr
    if np.count_nonzero(late) < 2:
        return {**base, "assessable": False, "resolved": None, "transient_end": t_tr,
                "why": f"the run ends within its initial transient (t < {t_tr:.3g} s)"}
    chi_late = result["chi"][late]
    j = int(np.nanargmax(chi_late))
    chi = float(chi_late[j])
    c = sc.controller
    # The width the law used: delta2, or the sampled variant's delta2_eff (>= delta2).
    width = result["delta2_eff2"][late] if "delta2_eff2" in result.channels else c.delta2
    gain = float(np.nanmax(chi_late**2 / width))
    rate = (c.Kp[1][1] + gain) / sc.robot.I_s
    out = {**base, "assessable": True, "transient_end": t_tr, "chi_max_late": chi,
           "t_chi_max": float(t[late][j]), "rate_estimate": rate}
    if sampled:
        # The held torque does not feed back within a sample: only Ts matters.
        out.update(zoh_Ts_limit=2.0 / rate, Ts_times_rate=integ.Ts * rate,
                   step_limit=2.0 / rate, resolved=bool(integ.Ts * rate < 2.0))
    elif variable:
        # A variable-step implicit solver is not step-limited by the stiff term.
        out.update(resolved=True, note="variable-step BDF (error-controlled): no step limit")
    else:
        out.update(rk4_dt_limit=RK4_STABILITY / rate, dt_times_rate=integ.dt * rate,
                   step_limit=RK4_STABILITY / rate,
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
