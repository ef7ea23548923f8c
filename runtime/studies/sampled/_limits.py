"""Where the sampled variant's assumptions end: runs that break one of them on purpose.

The variant assumes known lower bounds of the effective inertias (``Is_min`` below the
steering inertia, ``m_min`` below the mass), a safety factor ``kappa_ts`` and a gain
``kp_ii <= (1 - 1/kappa) J_lo,i / Ts`` (docs/sampled-data.md).  Each case here is
Section V with the sampled variant at 1 ms and 10 ms, with and without the one-sample
delay, and one of them violated: the true steering inertia below ``Is_min`` (the bound
too high), the true mass below ``m_min``, ``kappa_ts`` = 1 and 4, and sample periods
beyond 10 ms where the paper's ``kp22 = 1`` exceeds the gain condition.
"""

from __future__ import annotations

import dataclasses

from runtime.control.params import LawVariant
from runtime.sim.plant import RobotParams
from runtime.sim.scenario import Scenario
from runtime.studies.sampled._run import run_metrics, scenario

#: (label, robot changes, controller changes, sample periods).
CASES = (
    *[(f"I_s = {i_s:g} (Is_min / I_s = {0.025 / i_s:g})", {"I_s": i_s}, {}, (1e-3, 1e-2))
      for i_s in (0.025, 0.0125, 0.01, 0.00625)],
    *[(f"m = {m:g} (m_min / m = {0.5 / m:g})", {"m": m}, {}, (1e-3, 1e-2))
      for m in (0.25, 0.125)],
    *[(f"kappa_ts = {k:g}", {}, {"kappa_ts": k}, (1e-3, 1e-2)) for k in (1.0, 4.0)],
    ("Ts beyond 10 ms (kp22 = 1 > Is_min / (2 Ts) = 0.625, 0.25)", {}, {}, (2e-2, 5e-2)),
)


def limit_task(i: int, Ts: float, delay: int, t_final: float) -> dict:
    label, robot, ctrl, _ = CASES[i]
    rb = dataclasses.replace(RobotParams.paper(), **robot)
    sc = scenario(Scenario.paper(t_final=t_final), variant=LawVariant.SAMPLED, Ts=Ts,
                  delay=delay, robot=rb, controller=ctrl)
    return {"case": label, "robot_changes": robot, "controller_changes": ctrl, "Ts": Ts,
            "delay_samples": delay, **run_metrics(sc)}


def limit_tasks() -> list[tuple[int, float, int]]:
    return [(i, Ts, dly) for i, (_, _, _, periods) in enumerate(CASES) for Ts in periods
            for dly in (0, 1)]
