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

from runtime.studies.compare.metrics import _f, _max_abs, _rms

#: A run keeps tracking when it completes and its late max |d| stays below this [m]:
#: a quarter of Section V's initial offset (1 m) and five times the robustness
#: campaign's ball (5 cm).
D_TRACKING = 0.25
#: Causes of a loss of tracking (:func:`cause`), in the order they are tested.
CAUSES = ("friction", "plant", "slip", "steering_stop", "chi", "other")
#: Lateral slip of P [m/s] above which the rear axle slides rather than creeps: well
#: above the contact's creep below the friction limit (the agreement, docs/physics.md).
SLIP_SLIDING = 0.1
#: The derived law's robust gain chi above which it has run away: far above its values
#: in Section V's transient on the project's plant (docs/sampled-data.md).
CHI_RUNAWAY = 1e4
#: The window before the loss of tracking in which its cause is looked for [s].
LOSS_WINDOW = 1.0
#: A run is friction-limited when the path's sharpest corner needs more grip than
#: the tyres have at its speed: (v1*)^2 max|curv| / g > mu.
GRAVITY = 9.81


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
    out.update(_loss_window(data, completed, stats, t_late))
    out["tracking"] = tracking(out)
    out["cause"] = None if out["tracking"] else cause(out)
    return out


def _loss_window(data: dict, completed: bool, stats: dict, t_late: float) -> dict:
    """When tracking was lost and what the car did in the second before.

    ``t_lost``: the start of the excursion of |d| above :data:`D_TRACKING` that makes
    the run lose tracking (the first one reaching into the late window of a completed
    run; the one the run ends in otherwise, or the run's end if it stops inside the
    bound), ``None`` if the run keeps tracking.  Over ``[t_lost - LOSS_WINDOW, t_lost]``:
    the largest lateral slip of P, the share of samples on the steering stop and with
    a torque cut, and (for the law) the largest chi.
    """
    t, d = data["t"], np.abs(data["d"])
    if not len(t):
        return {"t_lost": None}
    above = d > D_TRACKING
    if completed:
        late_above = np.nonzero(above & (t >= t_late))[0]
        if not len(late_above):
            return {"t_lost": None}
        i = int(late_above[0])
    elif above[-1]:
        i = len(t) - 1
    else:
        i = None
    if i is None:
        t_lost = float(t[-1])
    else:
        below = np.nonzero(~above[:i + 1])[0]
        t_lost = float(t[below[-1] + 1] if len(below) else t[0])
    w = (t >= t_lost - LOSS_WINDOW) & (t <= t_lost)
    out = {"t_lost": t_lost,
           "slip_at_loss": _f(_max_abs(data["v_lat"][w])) if "v_lat" in data else 0.0,
           "stop_at_loss": _f(np.mean(data["steer_stop"][w] > 0)) if "steer_stop" in data
           else 0.0}
    cut = np.zeros(int(w.sum()), dtype=bool)
    for k in ("1", "2"):
        cut |= np.abs(data[f"tau{k}_demand"][w] - data[f"tau{k}"][w]) > 1e-12
    out["torque_cut_at_loss"] = _f(cut.mean()) if len(cut) else None
    chi = stats.get("chi")
    if chi is not None and len(chi):
        chi = np.asarray(chi)[:len(t)]
        wc = w[:len(chi)]
        out["chi_at_loss"] = _f(np.max(chi[wc])) if wc.any() else None
    return out


def cause(r: dict, plant: dict | None = None) -> str:
    """Why a run lost tracking, in the order of :data:`CAUSES`.

    * ``friction`` -- the tyres cannot hold the path's sharpest corner at this speed
      (:func:`friction_needed` above ``mu``): no controller can;
    * ``plant`` -- the same controller loses it on the project's own plant too (the row
      ``plant``: the same path, speed and noise), so the engine is not the reason;
    * ``slip`` -- the grip would do, but in the second before the loss the rear axle
      slid (lateral slip of P above :data:`SLIP_SLIDING`);
    * ``steering_stop`` -- in that second the steering sat on its stop more than half
      of the time;
    * ``chi`` -- in that second the derived law's robust gain ran away (above
      :data:`CHI_RUNAWAY`);
    * ``other`` -- none of these (the row's ``reason`` says how the run ended).
    """
    mu = r["mu"]
    if mu is not None and r["friction_needed"] is not None and r["friction_needed"] > mu:
        return "friction"
    if plant is not None and not tracking(plant):
        return "plant"
    if (r.get("slip_at_loss") or 0.0) > SLIP_SLIDING:
        return "slip"
    if (r.get("stop_at_loss") or 0.0) > 0.5:
        return "steering_stop"
    if (r.get("chi_at_loss") or 0.0) > CHI_RUNAWAY:
        return "chi"
    return "other"
