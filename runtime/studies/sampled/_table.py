"""The side-by-side table (``make sampled``): the paper's law and the sampled variant on
Section V at the firmware's sample periods, with and without a computation delay, on the
paper's robot and at the corners of the unknown-parameter box.

Every run is the Python loop's sampled mode (``runtime.sim.loop``, world frame):
the controller every Ts with Ts as its input, the torque held, the plant integrated
by RK4 in ceil(Ts / 250 us) substeps; a one-sample delay applies the torque
computed from x_k over [t_{k+1}, t_{k+2}].  The convergence check re-runs a subset
with the substep halved and reports how much each metric moves.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import itertools
import multiprocessing
import time
from collections.abc import Sequence

import tqdm

from runtime.control.params import LawVariant
from runtime.sim.plant import RobotParams
from runtime.sim.scenario import Scenario
from runtime.studies.sampled._limits import limit_task, limit_tasks
from runtime.studies.sampled._run import SUBSTEP, T_LATE, run_metrics, scenario, substeps

VARIANTS = (LawVariant.PAPER, LawVariant.SAMPLED)
PERIODS = (1e-3, 2e-3, 5e-3, 10e-3)
DELAYS = (0, 1)
#: Corners of the box: l, r at the controller's bounds; m, I at x0.5 and x2 of the
#: paper's (I_s = 0.05 kept: it is the plant's, not the box's).
CORNERS = dict(l=(0.8, 1.4), r=(0.2, 0.6), m=(0.5, 2.0), I=(0.5, 2.0))
#: Targets of the issue for the sampled variant on the paper's robot.
TARGETS = {"d_max_late": 6e-3, "tau2_tv_late": 1.0, "peak_tau2": 50.0}


@dataclasses.dataclass(frozen=True)
class Task:
    variant: LawVariant
    Ts: float
    delay: int
    robot: RobotParams
    substep: float = SUBSTEP

    def key(self) -> tuple:
        return (self.variant.value, self.Ts, self.delay, dataclasses.astuple(self.robot))


def robots(corners: bool = True) -> list[RobotParams]:
    """The paper's robot, then the 16 corners of the box."""
    paper = RobotParams.paper()
    out = [paper]
    if corners:
        for l, r, m, I in itertools.product(*CORNERS.values()):
            out.append(dataclasses.replace(paper, l=l, r=r, m=m, I=I))
    return out


def tasks(corners: bool = True, periods: Sequence[float] = PERIODS) -> list[Task]:
    return [Task(v, Ts, dly, rb) for rb in robots(corners) for Ts in periods
            for dly in DELAYS for v in VARIANTS]


def _check_tasks(all_tasks: list[Task]) -> list[Task]:
    """The substep-halving subset: every paper-robot row, and the sampled variant at
    every corner at the slowest rate with the delay (its hardest case)."""
    paper = RobotParams.paper()
    ts_max = max(t.Ts for t in all_tasks)
    pick = [t for t in all_tasks if t.robot == paper
            or (t.variant is LawVariant.SAMPLED and t.Ts == ts_max and t.delay == 1)]
    return [dataclasses.replace(t, substep=t.substep / 2) for t in pick]


def run_task(task: Task, t_final: float) -> dict:
    """One row (a top-level function: it runs in a worker process)."""
    sc = scenario(Scenario.paper(t_final=t_final), variant=task.variant, Ts=task.Ts,
                  delay=task.delay, robot=task.robot, substep=task.substep)
    row = {"variant": task.variant.value, "Ts": task.Ts, "delay_samples": task.delay,
           "robot": {k: getattr(task.robot, k) for k in ("l", "r", "m", "I", "I_s")},
           "substeps": substeps(task.Ts, task.substep), "dt": sc.integration.dt}
    row.update(run_metrics(sc))
    return row


def pool_map(fn, args: list[tuple], jobs: int, desc: str, cost=None) -> list:
    """``[fn(*a) for a in args]`` over ``jobs`` spawned processes (1: in this process),
    the costliest first (``cost(a)``, larger first) for a balanced pool."""
    if jobs <= 1:
        return [fn(*a) for a in tqdm.tqdm(args, desc=desc, leave=False)]
    ctx = multiprocessing.get_context("spawn")
    order = sorted(range(len(args)), key=lambda i: -cost(args[i])) if cost else range(len(args))
    out: list = [None] * len(args)
    with concurrent.futures.ProcessPoolExecutor(jobs, mp_context=ctx) as pool:
        futs = {pool.submit(fn, *args[i]): i for i in order}
        for f in tqdm.tqdm(concurrent.futures.as_completed(futs), total=len(futs),
                           desc=desc, leave=False):
            out[futs[f]] = f.result()
    return out


def _cost(args: tuple) -> float:
    # The sampled variant completes; the paper's law mostly stops early.
    task = args[0]
    return (task.variant is not LawVariant.PAPER) * 1e6 + substeps(task.Ts, task.substep)


def run_all(todo: list[Task], t_final: float, jobs: int, desc: str) -> list[dict]:
    """Rows in task order, over ``jobs`` processes (1: in this process)."""
    return pool_map(run_task, [(t, t_final) for t in todo], jobs, desc, _cost)


_METRICS = ("d_max_late", "theta_max_late", "tau2_tv_late", "t_ball")


def convergence(rows: list[dict], halved: list[dict]) -> dict:
    """How much each metric moves when the plant substep is halved."""
    index = {(r["variant"], r["Ts"], r["delay_samples"], tuple(r["robot"].values())): r
             for r in rows}
    pairs = []
    for h in halved:
        a = index[(h["variant"], h["Ts"], h["delay_samples"], tuple(h["robot"].values()))]
        pair = {"variant": h["variant"], "Ts": h["Ts"], "delay_samples": h["delay_samples"],
                "robot": h["robot"], "completed": [a["completed"], h["completed"]],
                "t_end": [a["t_end"], h["t_end"]]}
        for k in _METRICS:
            pair[k] = _delta(a[k], h[k])
        pair["peak_tau"] = [_delta(x, y) for x, y in zip(a["peak_tau"], h["peak_tau"],
                                                          strict=True)]
        pairs.append(pair)
    both = [p for p in pairs if all(p["completed"])]
    sampled = [p for p in both if p["variant"] == LawVariant.SAMPLED.value]
    paper = [p for p in both if p["variant"] == LawVariant.PAPER.value]
    return {"runs": pairs, "status_changes": sum(p["completed"][0] != p["completed"][1]
                                                 for p in pairs),
            "sampled": _worst(sampled, index), "paper": _worst(paper, index)}


def _worst(pairs: list[dict], index: dict) -> dict:
    """Largest absolute change of each metric, largest relative change of the peaks."""
    out = {k: max((p[k] for p in pairs if p[k] is not None), default=None) for k in _METRICS}
    out["peak_tau_rel"] = [max((p["peak_tau"][i] / max(1e-12, index[(
        p["variant"], p["Ts"], p["delay_samples"], tuple(p["robot"].values()))]["peak_tau"][i])
        for p in pairs), default=None) for i in (0, 1)]
    out["runs"] = len(pairs)
    return out


def _delta(a, b):
    if a is None or b is None:
        return None
    return abs(a - b)


def targets(rows: list[dict]) -> dict:
    """The issue's targets for the sampled variant on the paper's robot, row by row."""
    paper = {k: getattr(RobotParams.paper(), k) for k in ("l", "r", "m", "I", "I_s")}
    sel = [r for r in rows if r["variant"] == LawVariant.SAMPLED.value and r["robot"] == paper]
    checks = []
    for r in sel:
        ok = {"completed": r["completed"],
              **{k: r[k] is not None and r[k] <= TARGETS[k]
                 for k in ("d_max_late", "tau2_tv_late")},
              "peak_tau2": r["peak_tau"][1] is not None
              and r["peak_tau"][1] <= TARGETS["peak_tau2"]}
        checks.append({"Ts": r["Ts"], "delay_samples": r["delay_samples"], **ok,
                       "all": all(ok.values())})
    return {"targets": TARGETS, "rows": checks, "all_hold": all(c["all"] for c in checks)}


def build(t_final: float = 20.0, *, corners: bool = True, jobs: int = 2,
          periods: Sequence[float] = PERIODS, check: bool = True) -> dict:
    """Every row, the convergence check and the targets."""
    t0 = time.perf_counter()
    todo = tasks(corners, periods)
    rows = run_all(todo, t_final, jobs, "sampled table")
    conv = lim = None
    if check:
        halved = run_all(_check_tasks(todo), t_final, jobs, "substep/2 check")
        conv = convergence(rows, halved)
        lim = pool_map(limit_task, [(*a, t_final) for a in limit_tasks()], jobs, "limits",
                       lambda a: 1 / a[1])
    return {"settings": {"t_final": t_final, "t_late": T_LATE, "substep": SUBSTEP,
                         "periods": list(periods), "delays": list(DELAYS),
                         "variants": [v.value for v in VARIANTS], "corners": corners,
                         "frame": "world", "jobs": jobs,
                         "controller": "ControllerParams.paper().with_variant(variant)"},
            "rows": rows, "convergence": conv, "targets": targets(rows), "limits": lim,
            "wall_s": time.perf_counter() - t0}
