"""A Section-V-like case per vehicle: the paper's gains and start, a circle of R = 5 m.

The paper's Section V: v1* = 3 m/s on a circle of radius 5 m, q(0) = (0, 1,
-0.7328, -0.041), all gains 1, Kp = I, delta1 = delta2 = 0.1, gamma = 1, b0 = 0.91
= bhat(0), c0 = 2 = chat(0), l = 1.3 in [0.8, 1.4], r = 0.4 in [0.2, 0.6]. Each
vehicle starts the same way (1 m off the path, heading -0.7328 rad, steering
-0.041 rad, a trailer aligned with its car) with bounds and true lengths of its
own (:data:`PLANT`, :data:`BOUNDS`). ``circle_figures`` runs the kinematic closed
loop (``derive.pipeline.kinematic_loop``), ``circle_dynamic_figures`` the dynamic
one (``derive.pipeline.dynamic_loop``, from rest), and both read the steady state
off the end against the geometry's prediction (docs/vehicles.md). Phase B moves
these cases into scenarios/ (PHASE_B.md).
"""

from __future__ import annotations

import numpy as np
import sympy as sp

from derive.pipeline.assemble import VehicleBuild, controller_params
from derive.pipeline.chain import Chain
from derive.pipeline.dynamic_loop import circle_dynamic_run
from derive.pipeline.kinematic_loop import KinematicRun, circle_run, lyapunov_envelope
from derive.pipeline.symbols import curv

V1_REF = 3.0
RADIUS = 5.0
T_END = 20.0

#: The plants' true physical parameters (derive.pipeline.lagrange's theta_plant): the
#: paper's car (m = 1, I = 1, l = 1.3, r = 0.4, docs/plant.md's I_s = 0.05); a 10 kg
#: differential drive with its mass centre 5 cm ahead of the axle; a 1 kg trailer.
PLANT: dict[str, dict[str, float]] = {
    "front_drive_car": {"m": 1.0, "I": 1.0, "I_s": 0.05, "l": 1.3, "r": 0.4, "slope": 0.0},
    "rear_drive_car": {"m": 1.0, "I": 1.0, "I_s": 0.05, "l": 1.3, "r": 0.4, "slope": 0.0},
    "diff_drive": {"m": 10.0, "I": 0.5, "a": 0.05, "r": 0.1, "W": 0.5, "slope": 0.0},
    "car_trailer": {"m": 1.0, "I": 1.0, "I_s": 0.05, "l": 1.3, "r": 0.4, "m_t": 1.0,
                    "I_t": 0.5, "L_trailer": 1.5, "slope": 0.0},
}

#: The lengths the steady state depends on (the issue's ``geometry``), from PLANT.
TRUE_GEOMETRY: dict[str, dict[str, float]] = {
    name: {k: PLANT[name][k] for k in keys} for name, keys in (
        ("front_drive_car", ("l",)), ("rear_drive_car", ("l",)), ("diff_drive", ("r", "W")),
        ("car_trailer", ("l", "L_trailer")))
}

#: Known bounds and centres of the unknowns (the controller's knowledge).
BOUNDS: dict[str, dict[str, float]] = {
    "front_drive_car": {"l_min": 0.8, "l_max": 1.4, "r_min": 0.2, "r_max": 0.6,
                        "b0": 0.91, "c0": 2.0},
    "rear_drive_car": {"l_min": 0.8, "l_max": 1.4, "r_min": 0.2, "r_max": 0.6,
                       "b0": 0.91, "c0": 2.0},
    "diff_drive": {"r_min": 0.05, "r_max": 0.15, "W_min": 0.4, "W_max": 0.6,
                   "c0": 8.0, "w0": 2.0},
    "car_trailer": {"l_min": 0.8, "l_max": 1.4, "r_min": 0.2, "r_max": 0.6,
                    "b0": 0.91, "c0": 2.0, "L_trailer": 1.5},
}

_PAPER = {"kp11": 1.0, "kp12": 0.0, "kp22": 1.0, "delta1": 0.1, "delta2": 0.1,
          "R": RADIUS, "eps_v": 0.1, "lambda_paper": 0.0, "kappa_ts": 0.0, "k_b": 0.0,
          "tau_max1": 1e30, "tau_max2": 1e30, "tau_plausible": 1e30,
          "m_min": 0.5, "Is_min": 0.025, "I_min": 0.05}


def parameters(chain: Chain) -> dict[str, float]:
    """Every run-time parameter of the vehicle's law at its Section V value."""
    veh = chain.vehicle
    values = {**_PAPER, **BOUNDS[veh.name]}
    values.update({str(k): 1.0 for k in chain.gains})
    for u in (*veh.drift_parameters, *veh.input_gains):
        values[str(u.gain)] = 1.0
    values.update({str(s): x for s, x in zip(veh.dynamics.bounds.params,
                                             veh.dynamics.bounds.defaults, strict=True)})
    missing = [str(p) for p in controller_params(chain) if str(p) not in values]
    if missing:
        raise ValueError(f"no Section V value for {missing}")
    return values


def start(chain: Chain) -> list[float]:
    """q(0): s = 0, d = 1, heading error -0.7328, articulation 0, steering -0.041."""
    q0 = [0.0, 1.0, -0.7328]
    extra = {"beta": -0.041, "psi": 0.0, "phi": -0.041}
    return q0 + [extra[str(x)] for x in chain.vehicle.q[3:]]


def truth(chain: Chain) -> dict[str, float]:
    """The drift parameters' true values (b = 1/l for the cars)."""
    plant = PLANT[chain.vehicle.name]
    subs = {p: plant[str(p)] for p in chain.vehicle.dynamics.parameters}
    return {str(p.symbol): float(p.plant_value.subs(subs)) for p in chain.vehicle.drift_parameters}


def circle_figures(chain: Chain, *, rtol: float = 1e-10, atol: float = 1e-12
                   ) -> tuple[KinematicRun, dict]:
    """The kinematic loop from Section V's start on the circle, and its figures."""
    veh = chain.vehicle
    p = parameters(chain)
    b = truth(chain)
    est0 = [p[str(u.center)] for u in veh.drift_parameters]
    run = circle_run(chain, p, b, start(chain), est0, v1_ref=V1_REF, radius=RADIUS,
                     t_end=T_END, rtol=rtol, atol=atol)
    envelope = lyapunov_envelope(chain, p, b, V1_REF, float(run.V[0]), run.t)
    final = dict(zip(run.state_names, run.q[-1], strict=True))
    geo = TRUE_GEOMETRY[veh.name]
    values = {**final, **geo, "v1": veh_speed(chain, final), "v2": float(run.u2[-1])}
    d_late = run.late("d", T_END - 5.0)
    figures = {
        "d_final": final["d"], "d_max_late": float(np.max(np.abs(d_late))),
        "d_rms_late": float(np.sqrt(np.mean(d_late**2))),
        "V_excess_over_envelope": float(np.max(run.V - envelope)),
        "est_final": [float(x) for x in run.est[-1]] if run.est.size else [],
        "measured": veh.steady_state.measure(values),
        "predicted_R": veh.steady_state.predict(RADIUS, geo),
        "predicted_R_minus_d": veh.steady_state.predict(RADIUS - final["d"], geo),
        "max_abs": {n: float(np.max(np.abs(run.q[:, i])))
                    for i, n in enumerate(run.state_names) if i > 0},
    }
    return run, figures


def veh_speed(chain: Chain, state: dict[str, float]) -> float:
    """v1 = psi1(q) u1 with u1 = v1* and the path's curvature 1/R."""
    veh = chain.vehicle
    subs = {x: state[str(x)] for x in veh.q}
    return float(sp.sympify(veh.psi[0]).subs(curv, 1 / RADIUS).subs(subs)) * V1_REF



def circle_dynamic_figures(build: VehicleBuild, *, rtol: float = 1e-10, atol: float = 1e-12
                           ) -> dict:
    """The dynamic loop (compiled law on the derived plant) from Section V's start, at rest."""
    chain, veh = build.chain, build.vehicle
    p = parameters(chain)
    est0 = [p[str(u.center)] for u in (*veh.drift_parameters, *veh.input_gains)]
    run = circle_dynamic_run(build, p, PLANT[veh.name], start(chain), est0, v1_ref=V1_REF,
                             radius=RADIUS, t_end=T_END, rtol=rtol, atol=atol)
    final = dict(zip(run.state_names, run.q[-1], strict=True))
    geo = TRUE_GEOMETRY[veh.name]
    values = {**final, **geo, "v1": float(run.v[-1, 0]), "v2": float(run.v[-1, 1])}
    late = run.t >= T_END - 5.0
    d_late = run.q[late, 1]
    lo, hi = np.array(_estimate_bounds(chain, p, 0)), np.array(_estimate_bounds(chain, p, 1))
    return {
        "d_final": final["d"], "d_max_late": float(np.max(np.abs(d_late))),
        "d_rms_late": float(np.sqrt(np.mean(d_late**2))),
        "u1_minus_ref_final": float(run.v[-1, 0] / veh_speed(chain, final) * V1_REF - V1_REF),
        "est_final": [float(x) for x in run.est[-1]],
        # The projection holds the estimates on their bounds in sliding mode; CVODES
        # resolves it to about 1e-8 (the largest excursion outside [lower, upper]).
        "est_bound_excursion": float(max(np.max(lo - run.est), np.max(run.est - hi), 0.0)),
        "tau_max_abs": [float(x) for x in np.max(np.abs(run.tau), axis=0)],
        "tau_late_max_abs": [float(x) for x in np.max(np.abs(run.tau[late]), axis=0)],
        "measured": veh.steady_state.measure(values),
        "predicted_R": veh.steady_state.predict(RADIUS, geo),
        "predicted_R_minus_d": veh.steady_state.predict(RADIUS - final["d"], geo),
        "max_abs": {n: float(np.max(np.abs(run.q[:, i])))
                    for i, n in enumerate(run.state_names) if i > 0},
    }


def _estimate_bounds(chain: Chain, p: dict[str, float], which: int) -> list[float]:
    values = {sym: p[str(sym)] for kb in chain.vehicle.known_bounds
              for sym in (kb.lower, kb.upper)}
    return [float((u.lower, u.upper)[which].subs(values))
            for u in (*chain.vehicle.drift_parameters, *chain.vehicle.input_gains)]
