"""The measures of one run: one row of ``physics.json``.

Late window: ``t >= case.t_late`` (10 s of 20).  Torques are the applied ones (after
the actuator limit and the drive motor's envelope).  ``slip_max``: the largest
speed of P across the chassis (the lateral slip at the rear axle, zero in the
paper's model).  ``limited_fraction``: the share of samples at which a torque was
cut by the actuator (demand above the limit or the motor's envelope) or the
steering stop was engaged; ``torque_limited_fraction`` and ``stop_fraction`` give
the two apart.  ``realtime_factor``: simulated time over the CPU time of the loop
(one core; the process's own time, so other jobs on the machine inflate it less
than a wall clock would, but do not leave it untouched).
"""

from __future__ import annotations

import math

import numpy as np

#: A run keeps tracking when it completes and its late max |d| stays below this [m]:
#: a quarter of Section V's initial offset (1 m) and five times the robustness
#: campaign's ball (5 cm).
D_TRACKING = 0.25
#: Causes of a loss of tracking (:func:`cause`), in the order they are tested.
CAUSES = ("friction", "plant", "slip", "steering_stop", "chi", "other")
#: A run is friction-limited when the path's sharpest corner needs more grip than
#: the tyres have at its speed: (v1*)^2 max|curv| / g > mu.
GRAVITY = 9.81


def _f(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def _rms(x) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else math.nan


def _max_abs(x) -> float:
    return float(np.max(np.abs(x))) if len(x) else math.nan


def friction_needed(v1_ref: float, curv_max: float) -> float:
    """The friction coefficient a steady turn at ``v1_ref`` on the sharpest corner
    needs: the lateral acceleration ``v^2 curv`` over ``g``."""
    return v1_ref * v1_ref * curv_max / GRAVITY


def tracking(row: dict) -> bool:
    """Whether the run kept tracking (completed, late max |d| below :data:`D_TRACKING`)."""
    return bool(row["completed"]) and row["d_max_late"] is not None and (
        row["d_max_late"] <= D_TRACKING)


def row(*, engine: str, controller: str, scenario: str, mu: float | None, v1_ref: float,
        beta_limit: float | None, noise: bool, t_late: float, tau_max: tuple[float, float],
        data: dict, completed: bool, status: str, reason: str, cpu_s: float,
        stats: dict, curv_max: float) -> dict:
    """The measures of a run (module docstring) from its recorded ``data``."""
    t = data["t"]
    late = t >= t_late
    lw = late if (completed and late.any()) else np.zeros_like(late)
    tau = (data["tau1"], data["tau2"])
    demand = (data["tau1_demand"], data["tau2_demand"])
    cut = np.zeros(len(t), dtype=bool)
    for i in range(2):
        cut |= np.abs(demand[i] - tau[i]) > 1e-12 * np.maximum(1.0, np.abs(demand[i]))
        if math.isfinite(tau_max[i]):
            cut |= np.abs(demand[i]) > tau_max[i]
    stop = data.get("steer_stop", np.zeros(len(t))) > 0
    limited = cut | stop
    t_end = float(t[-1]) if len(t) else 0.0
    v_lat = data.get("v_lat")
    out = {
        "engine": engine, "controller": controller, "scenario": scenario,
        "mu": mu, "v1_ref": v1_ref, "beta_limit": beta_limit, "noise": bool(noise),
        "completed": bool(completed), "status": status, "reason": reason,
        "t_end": _f(t_end),
        "d_rms_late": _f(_rms(data["d"][lw])), "d_max_late": _f(_max_abs(data["d"][lw])),
        "theta_max_late": _f(_max_abs(data["theta"][lw])),
        "slip_max": _f(_max_abs(v_lat)) if v_lat is not None else 0.0,
        "slip_max_late": _f(_max_abs(v_lat[lw])) if v_lat is not None else 0.0,
        "front_slip_max": _f(_max_abs(data["front_slip"])) if "front_slip" in data else 0.0,
        "peak_tau": [_f(_max_abs(tau[0])), _f(_max_abs(tau[1]))],
        "late_peak_tau": [_f(_max_abs(tau[0][lw])), _f(_max_abs(tau[1][lw]))],
        "limited_fraction": _f(limited.mean()) if len(t) else None,
        "torque_limited_fraction": _f(cut.mean()) if len(t) else None,
        "stop_fraction": _f(stop.mean()) if len(t) else None,
        "beta_max": _f(_max_abs(data["beta"])),
        "tilt_max": _f(_max_abs(data["tilt"])) if "tilt" in data else 0.0,
        "realtime_factor": _f(t_end / cpu_s) if cpu_s > 0 else None,
        "cpu_s": _f(cpu_s),
        "step_us_median": _f(np.median(data["step_ns"]) / 1e3) if "step_ns" in data else None,
        "friction_needed": _f(friction_needed(v1_ref, curv_max)),
    }
    if "chi_max" in stats:
        out["chi_max"] = _f(stats["chi_max"])
    out["tracking"] = tracking(out)
    out["cause"] = None if out["tracking"] else cause(out)
    return out


def cause(r: dict, plant: dict | None = None) -> str:
    """Why a run lost tracking, in the order of :data:`CAUSES`.

    * ``friction`` -- the tyres cannot hold the path's sharpest corner at this speed
      (:func:`friction_needed` above ``mu``): no controller can;
    * ``plant`` -- the same controller loses it on the project's own plant too (the row
      ``plant``: the same path, speed and noise), so the engine is not the reason;
    * ``slip`` -- the grip would do, but the rear axle slid (``slip_max`` above
      0.1 m/s, twenty times the contact's creep on Section V);
    * ``steering_stop`` -- the steering sat on its stop for more than a tenth of the run;
    * ``chi`` -- the derived law's robust gain ran away (``chi_max`` above 1e4, a
      hundred times its transient value on the project's plant);
    * ``other`` -- none of these (the row's ``reason`` says how the run ended).
    """
    mu = r["mu"]
    if mu is not None and r["friction_needed"] is not None and r["friction_needed"] > mu:
        return "friction"
    if plant is not None and not tracking(plant):
        return "plant"
    if r["slip_max"] is not None and r["slip_max"] > 0.1:
        return "slip"
    if r["stop_fraction"] is not None and r["stop_fraction"] > 0.1:
        return "steering_stop"
    if r.get("chi_max") is not None and r["chi_max"] > 1e4:
        return "chi"
    return "other"
