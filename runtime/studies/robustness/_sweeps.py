"""Part 2: non-parametric uncertainty (disturbance, friction, noise, saturation, sample
period) and the saturated re-runs of Monte Carlo failures.

Disturbance and friction are closed-form forces of the continuous-time loop: they run on
the reference integrator (CVODES).  Noise (a sensor redrawn every 1 ms), saturation and
the sample period act on a sampled law: they run in the Python loop's sampled-data mode,
the law every ``Ts`` (20 us unless the sweep is the period itself) with its torque held
while RK4 steps the plant (the stiff robust term is then the law's, evaluated once per
sample, not the integrator's)."""

from __future__ import annotations

import math
import time

import numpy as np

from runtime.control.params import ControllerParams, LawVariant
from runtime.sim.hooks import HookedController, Hooks
from runtime.sim.plant import RobotParams
from runtime.sim.rollout import CurvatureFamily
from runtime.sim.scenario import (
    Frame,
    Friction,
    InitialState,
    Mode,
    PathKind,
    PathSpec,
    Scenario,
    TorqueDisturbance,
)
from runtime.studies.robustness._ball import error_metrics, u1_error
from runtime.studies.robustness._settings import SINE, Campaign, Effect, _effect

#: Noise standard deviations at size 1: (s, d, theta, beta, v1, v2) in m, m, rad,
#: rad, m/s, rad/s, a sensor's order of magnitude (1 cm, 0.01 rad) on every channel.
NOISE_UNIT = (0.01, 0.01, 0.01, 0.01, 0.01, 0.01)
#: Sensor period of the noise (the noise is redrawn every 1 ms, held in between).
NOISE_PERIOD = 1e-3
#: Torque limit [N m] of the Python-loop re-run of sampled Monte Carlo failures: a
#: generous actuator (the paper scenario's transient asks for 681 N m, its steady state
#: for < 0.01 N m).
SATURATED_RERUN_LIMIT = 100.0
#: Frequencies [Hz] and phases of the disturbance's sinusoidal parts.
DIST_FREQ, DIST_PHASE = (0.5, 1.3), (0.0, 1.0)

SWEEP_UNITS = {
    Effect.DISTURBANCE: "bound A of each component: A/2 + (A/2) sin(2 pi f t + phi) "
                        "[N | N m]",
    Effect.FRICTION: "coulomb = viscous = F on both channels [N, N s/m | N m, N m s/rad]",
    Effect.NOISE: "k: noise sigma = k x (1 cm, 1 cm, 0.01 rad, 0.01 rad, 1 cm/s, 0.01 rad/s)",
    Effect.NOISE_SINE: "k, as noise, on the varying-curvature path",
    Effect.SATURATION: "torque limit L: |tau_i| <= L [N m] (unlimited: none)",
    Effect.SAMPLING: "control period Ts [s] (zero-order hold; plant RK4 at <= 20 us)",
}
#: How each sweep is integrated.
SWEEP_INTEGRATION = {
    Effect.DISTURBANCE: "continuous time, reference integrator (CVODES)",
    Effect.FRICTION: "continuous time, reference integrator (CVODES)",
    Effect.NOISE: "sampled data, law every 20 us, plant RK4 between samples",
    Effect.NOISE_SINE: "sampled data, law every 20 us, plant RK4 between samples",
    Effect.SATURATION: "sampled data, law every 20 us, plant RK4 between samples",
    Effect.SAMPLING: "sampled data, law every Ts, plant RK4 at <= 20 us",
}


def sweep_scenario(effect: Effect, size, c: Campaign):
    """The paper's scenario (path frame, controller every ``c.sweep_Ts``) with one effect.

    Returns ``(scenario, hooks or None)``.
    """
    effect = _effect(effect)
    Ts, dt = c.sweep_Ts, c.sweep_Ts
    if effect is Effect.SAMPLING:
        Ts = float(size)
        dt = Ts / max(1, math.ceil(Ts / 2e-5 - 1e-9))
    T = c.saturation_t_final if effect is Effect.SATURATION else c.sweep_t_final
    sc = Scenario.paper(t_final=T, frame=Frame.PATH)
    # The paper's law at every Ts (the sampled variant: runtime.studies.sampled).
    sc = sc.replace(controller=sc.controller.with_variant(LawVariant.PAPER),
                    integration={"dt": dt, "mode": Mode.SAMPLED, "Ts": Ts,
                                 "record_interval": Ts * max(1, round(1e-3 / Ts))})
    hooks = None
    if effect is Effect.DISTURBANCE and size:
        sc = sc.replace(disturbance=TorqueDisturbance(
            bias=(size / 2, size / 2), amplitude=(size / 2, size / 2), frequency=DIST_FREQ,
            phase=DIST_PHASE))
    elif effect is Effect.FRICTION and size:
        sc = sc.replace(friction=Friction(coulomb=(size, size), viscous=(size, size),
                                          limit=(1e12, 1e12)))
    elif effect in (Effect.NOISE, Effect.NOISE_SINE):
        if effect is Effect.NOISE_SINE:
            sc = sc.replace(name="sine", path=PathSpec(PathKind.SINUSOIDAL, {
                "amplitude": SINE.a, "wavelength": SINE.wavelength}))
        if size:
            hooks = Hooks(noise_sigma=tuple(size * u for u in NOISE_UNIT),
                          noise_hold=max(1, round(NOISE_PERIOD / Ts)), seed=c.seed)
    elif effect is Effect.SATURATION and math.isfinite(size):
        hooks = Hooks(torque_limit=float(size))
    return sc, hooks


def sweep_point(effect: Effect, size, c: Campaign) -> dict:
    """One run of a sweep (a top-level function: it runs in a worker process): the sweep's
    scenario, in continuous time on the reference integrator where the effect is a
    closed-form force (:data:`SWEEP_INTEGRATION`)."""
    sc, hooks = sweep_scenario(effect, size, c)
    if _effect(effect) in (Effect.DISTURBANCE, Effect.FRICTION):
        sc = sc.replace(integration={"mode": Mode.CONTINUOUS, "Ts": None,
                                     "record_interval": 1e-3})
    return {"effect": effect.value, "size": size if math.isfinite(size) else "unlimited",
            **simulate_point(sc, hooks, c)}


def saturated_rerun(run: dict, limit: float, c: Campaign) -> dict:
    """A Monte Carlo run (its record) in the Python loop with ``|tau_i| <= limit``:
    the controller every ``c.sweep_Ts``, ``c.sweep_t_final`` s."""
    path = CurvatureFamily(**run["path"])
    spec = (PathSpec(PathKind.CIRCLE, {"radius": 1 / path.k0}) if path.a == 0 else
            PathSpec(PathKind.SINUSOIDAL, {"amplitude": path.a, "wavelength": path.wavelength}))
    sc = Scenario.paper(t_final=c.sweep_t_final, frame=Frame.PATH).replace(
        name=f"run{run['index']}", path=spec,
        initial=InitialState(q=run["q0"], v=run["v0"], bhat=run["est0"][0],
                             chat=run["est0"][1]),
        robot=RobotParams(l=run["l"], r=run["r"], m=run["m"], I=run["I"]),
        controller=ControllerParams.paper().with_variant(LawVariant.PAPER),
        integration={"dt": c.sweep_Ts, "mode": Mode.SAMPLED, "Ts": c.sweep_Ts,
                     "record_interval": c.sweep_Ts * max(1, round(1e-3 / c.sweep_Ts))})
    rec = simulate_point(sc, Hooks(torque_limit=limit), c)
    rec.pop("series")
    return {"index": run["index"], "torque_limit": limit, **rec}


def simulate_point(sc, hooks: Hooks | None, c: Campaign) -> dict:
    """Run a scenario in the Python loop (with hooks) and summarize it."""
    from runtime.sim.loop import simulate

    ctrl = None if hooks is None else HookedController(sc.controller, sc.h, hooks=hooks)
    t0 = time.perf_counter()
    res = simulate(sc, controller=ctrl)
    t, d, th, v1 = res.t, res["d"], res["theta"], res["v1"]
    v1_ref = sc.speed(0.0)[0]
    u1e = u1_error(d, th, v1, res["curv"], v1_ref)
    continuous = sc.integration.mode is Mode.CONTINUOUS
    rec = {"status": res.status.value, "reason": res.reason,
           "stays_in_domain": res.status.ok, "t_end": float(t[-1]),
           "wall_s": time.perf_counter() - t0,
           "integrator": res.metadata["integrator"]["name"],
           "Ts": None if continuous else sc.integration.Ts,
           "dt": None if continuous else sc.integration.dt}
    rec.update(error_metrics(t, d, th, v1, u1e, v1_ref, c.ball, c.sweep_window))
    ext = res.metadata["extrema"]
    rec["peak_abs_tau"] = [max(abs(v) for v in ext[k]) for k in ("tau1", "tau2")]
    late = t >= t[-1] - c.sweep_window
    rec["late_peak_abs_tau"] = [float(np.abs(res[k][late]).max()) for k in ("tau1", "tau2")]
    rec["bhat_range"], rec["chat_range"] = ext["bhat"], ext["chat"]
    rec["in_ball"] = bool(res.status.ok and rec["late_max_abs_d"] <= c.ball.d
                          and rec["late_max_abs_theta"] <= c.ball.theta
                          and rec["late_max_abs_u1_error"] <= c.ball.u1)
    if hooks is not None and hooks.torque_limit is not None:
        k = ctrl.kernels[-1]
        rec["saturated_fraction"] = k.saturated_calls / max(1, k.calls)
        rec["peak_demand"] = k.peak_demand
    keep = np.unique(np.linspace(0, len(t) - 1, min(len(t), 1000)).astype(int))
    rec["series"] = {"t": t[keep].tolist(), "abs_d": np.abs(d[keep]).tolist(),
                     "abs_u1_error": np.abs(u1e[keep]).tolist()}
    return rec


def _lost_at(points: list[dict]) -> dict:
    """First sizes (in order of growing severity) out of the ball / out of the domain."""
    out_ball = next((p["size"] for p in points if not p["in_ball"]), None)
    out_dom = next((p["size"] for p in points if not p["stays_in_domain"]), None)
    last_in = None
    for p in points:
        if not p["in_ball"]:
            break
        last_in = p["size"]
    return {"last_size_in_ball": last_in, "first_size_out_of_ball": out_ball,
            "first_size_leaving_domain": out_dom}
