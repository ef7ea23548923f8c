"""Agreement first: Section V on MuJoCo and on the project's own plant, from the same state.

The check of the model and of the torque mapping, before any friction or stop is
swept.  The MuJoCo car is set as close to the paper's assumptions as a physical
car gets (:func:`agreement_car`): high friction (no tyre slides), the centre of mass
at ground level (traction shifts no load, so Section V's launch does not lift the
front wheel of a 1 kg robot), no steering stop, no torque limit
and an ideal torque source (the paper's), a small physics step.  The project's
plant runs the comparison's 1 kHz ZOH loop (RK4 at 50 us).  Both run the same
:class:`~.controllers.LawTracker` (the sampled variant, Section V's gains, not tuned
to either).

What remains is what the physical car has and the paper's robot has not; each is
switched off in turn (:data:`VARIANTS`) to say how much of the difference it makes:
the contact's compliance (MuJoCo's soft contact creeps below the friction limit),
the wheels' spin inertia, and the centre of mass ahead of P (a Coriolis force
``m a psi_dot^2`` on the drive; the paper's robot has its mass at P).  The halving
of the physics step (and the plant's RK4 step) shows the figures are converged.
"""

from __future__ import annotations

import math

import numpy as np

from runtime.sim.mujoco_car import CarOptions
from runtime.sim.scenario import Scenario
from runtime.studies.compare.cases import Case
from runtime.studies.compare.loop import run_case
from runtime.studies.physics import controllers
from runtime.studies.physics.loop import PhysicsCase, run_mujoco

#: The controller of the agreement (the derived law's sampled variant, Section V's gains).
CONTROLLER = controllers.LAW
#: After the transient [s] (Section V settles within ~1.1 s on the plant).
T_TRANSIENT = 2.0
T_FINAL = 20.0
#: Friction of the agreement: no tyre slides in Section V (a peak traction of ~110 N on
#: a front load of 1-5 N, the variants' and the car's, needs mu > 22-112).
MU_HIGH = 1000.0
#: Physics step of the agreement [s] and of its halving check.
TIMESTEP, TIMESTEP_HALF = 1e-4, 5e-5
#: Plant RK4 substeps per 1 ms period (50 us) and the cross-check's (12.5 us).
PLANT_SUBSTEPS, PLANT_SUBSTEPS_FINE = 20, 80
#: Modelling differences removed from the agreement car, one kind at a time and then
#: all: the contact's compliance (its time constant: 5 ms -> 1.25 ms -> 0.3 ms, the last
#: at a 0.05 ms step since MuJoCo wants at least two steps per time constant), the
#: wheels' spin inertia (1 % -> 0.1 % of m per wheel), and the centre of mass moved
#: to 0.1 l ahead of P (with light wheels: with 1 % wheels at axle height, Section V's
#: launch of ~110 N then lifts the lightly loaded front wheel).
VARIANTS = {
    "contact_1.25ms": dict(contact_timeconst=1.25e-3),
    "contact_0.3ms": dict(contact_timeconst=3e-4, timestep=5e-5),
    "light_wheels": dict(wheel_mass_fraction=1e-3, fork_mass_fraction=1e-3),
    "light_wheels_mass_near_P": dict(wheel_mass_fraction=1e-3, fork_mass_fraction=1e-3,
                                     front_load=0.1),
    "all": dict(contact_timeconst=3e-4, timestep=5e-5, wheel_mass_fraction=1e-3,
                fork_mass_fraction=1e-3, front_load=0.1),
}
#: Output grid of the traces [s].
TRACE_DT = 0.01
_CHANNELS = ("d", "theta", "beta", "tau1", "tau2")


def agreement_car(**changes) -> CarOptions:
    """The MuJoCo car of the agreement (module docstring), with ``changes``."""
    base = dict(mu=MU_HIGH, steer_limit=None, timestep=TIMESTEP, com_height=0.0,
                drive_no_load_speed=None)
    base.update(changes)
    return CarOptions(**base)


def _mujoco(car: CarOptions, t_final: float):
    sc = Scenario.paper()
    case = PhysicsCase("section_v", sc, car, t_final=t_final)
    return run_mujoco(case, lambda k: controllers.make(CONTROLLER, k))


def _plant(substeps: int, t_final: float):
    sc = Scenario.paper()
    case = Case("section_v", sc, t_final=t_final, substeps=substeps)
    return run_case(case, lambda k: controllers.make(CONTROLLER, k))


def compare_runs(mj: dict, pl: dict, t_transient: float = T_TRANSIENT) -> dict:
    """Max |mujoco - plant| of d, theta, beta, tau1, tau2 after and during the transient,
    final values and peak torques of each."""
    n = min(len(mj["t"]), len(pl["t"]))
    if np.max(np.abs(mj["t"][:n] - pl["t"][:n])) > 1e-9:
        raise ValueError("the two runs are not on the same sample grid")
    late = mj["t"][:n] >= t_transient
    out = {"t_compared": float(mj["t"][n - 1])}
    for k in _CHANNELS:
        diff = np.abs(mj[k][:n] - pl[k][:n])
        out[f"{k}_max_diff_late"] = float(diff[late].max()) if late.any() else math.nan
        out[f"{k}_max_diff_transient"] = float(diff[~late].max())
        out[f"{k}_final"] = [float(mj[k][n - 1]), float(pl[k][n - 1])]
    out["peak_tau_mujoco"] = [float(np.max(np.abs(mj["tau1"]))),
                              float(np.max(np.abs(mj["tau2"])))]
    out["peak_tau_plant"] = [float(np.max(np.abs(pl["tau1"]))),
                             float(np.max(np.abs(pl["tau2"])))]
    out["peak_tau_diff"] = [abs(a - b) for a, b in zip(out["peak_tau_mujoco"],
                                                       out["peak_tau_plant"], strict=True)]
    if "v_lat" in mj:
        out["slip_max_late"] = float(np.max(np.abs(mj["v_lat"][:n][late])))
        out["front_slip_max_late"] = float(np.max(mj["front_slip"][:n][late]))
        out["tilt_max"] = float(np.max(mj["tilt"]))
    return out


def _trace(data: dict, every: int) -> dict:
    return {k: data[k][::every].tolist() for k in ("t",) + _CHANNELS}


def agreement(t_final: float = T_FINAL, log=print) -> dict:
    """The agreement's figures (module docstring) and the traces for its figure."""
    log("agreement: the project's plant (RK4 50 us and 12.5 us)")
    plant = _plant(PLANT_SUBSTEPS, t_final)
    plant_fine = _plant(PLANT_SUBSTEPS_FINE, t_final)
    log("agreement: MuJoCo (0.1 ms and 0.05 ms)")
    mj = _mujoco(agreement_car(), t_final)
    mj_half = _mujoco(agreement_car(timestep=TIMESTEP_HALF), t_final)
    for run in (plant, plant_fine, mj, mj_half):
        if not run.completed:
            raise RuntimeError(f"agreement: a Section V run did not complete: {run.reason}")
    out = {
        "controller": CONTROLLER, "t_transient": T_TRANSIENT, "t_final": t_final,
        "car": {"mu": MU_HIGH, "timestep": TIMESTEP, "com_height": 0.0,
                "steer_limit": None, "drive": "ideal torque source", "tau_max": None,
                "contact_timeconst": agreement_car().contact_timeconst,
                "wheel_mass_fraction": agreement_car().wheel_mass_fraction,
                "front_load": agreement_car().front_load},
        "plant": {"integrator": "RK4", "dt": 1e-3 / PLANT_SUBSTEPS, "Ts": 1e-3},
        **compare_runs(mj.data, plant.data),
        "realtime_factor_mujoco": mj.realtime_factor,
        "convergence": {
            "mujoco_halved": compare_runs(mj_half.data, mj.data),
            "plant_refined": compare_runs(plant_fine.data, plant.data),
        },
        "variants": {},
    }
    for name, changes in VARIANTS.items():
        log(f"agreement: variant {name}")
        run = _mujoco(agreement_car(**changes), t_final)
        if not run.completed:
            out["variants"][name] = {"changes": changes, "status": run.status,
                                     "reason": run.reason}
            continue
        out["variants"][name] = {"changes": changes, **compare_runs(run.data, plant.data)}
    every = round(TRACE_DT / 1e-3)
    out["traces"] = {"mujoco": _trace(mj.data, every), "plant": _trace(plant.data, every)}
    return out
