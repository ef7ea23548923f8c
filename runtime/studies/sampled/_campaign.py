"""Parts of the robustness campaign re-run with the sampled variant (``make sampled-campaign``).

Side by side with the paper's law, in the Python loop's sampled mode:

1. **Sample-rate sweep**: the paper's scenario with the controller every Ts (the
   campaign's Ts list, plant RK4 at <= 20 us, 10 s, path frame), with and without a
   one-sample delay for the variant.
2. **Initial states across the domain**: the campaign's 400 sampled initial states
   and robots (circle and varying curvature, ``runtime.studies.robustness.mc_cases``),
   at Ts = 1 ms with a 100 N m limit per channel in the law (``tau_max``: the update
   laws held while limited), 10 s, plant substeps of 250 us.
3. **Disturbance and noise sweeps** at Ts = 1 ms (the campaign's sizes; plant
   substeps of 250 us).

Writes ``campaign.json``, ``campaign.md`` and figures into ``<out>/campaign/``
(``<law>/sweep_<effect>.png`` with the campaign's figure code, ``domain_<law>.png``).
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import json
import math
import multiprocessing
import time
from pathlib import Path

import numpy as np
import tqdm

from runtime.control.params import LawVariant
from runtime.sim.plant import RobotParams
from runtime.sim.rollout import RolloutCase
from runtime.sim.scenario import Frame, InitialState, Mode, PathKind, PathSpec, Scenario
from runtime.studies.robustness import Ball
from runtime.studies.robustness._monte_carlo import Group, _chi, mc_cases
from runtime.studies.robustness._settings import Campaign, Effect
from runtime.studies.robustness._sweeps import SWEEP_UNITS, _lost_at, simulate_point, sweep_scenario
from runtime.studies.sampled._run import run_metrics, substeps

#: The firmware rate of parts 2 and 3, and its plant substep.
TS_FIRMWARE = 1e-3
SUBSTEP = 2.5e-4
#: Part 2's torque limit per channel [N m] (the campaign's saturated re-runs used it).
TORQUE_LIMIT = 100.0
DOMAIN_T_FINAL = 10.0
#: Laws of each part: (label, variant, delay samples).
SWEEP_LAWS = (("paper", LawVariant.PAPER, 0), ("sampled", LawVariant.SAMPLED, 0),
              ("sampled_delay1", LawVariant.SAMPLED, 1))
FIRMWARE_LAWS = (("paper", LawVariant.PAPER, 0), ("sampled", LawVariant.SAMPLED, 0))
EFFECTS = (Effect.DISTURBANCE, Effect.NOISE, Effect.NOISE_SINE)


def _campaign(quick: bool) -> Campaign:
    return Campaign.quick() if quick else Campaign.full()


def sweep_task(effect: str, size, label: str, variant: str, delay: int, quick: bool) -> dict:
    """One sweep point (a worker-process entry)."""
    c = _campaign(quick)
    effect = Effect(effect)
    if effect is not Effect.SAMPLING:
        c = dataclasses.replace(c, sweep_Ts=TS_FIRMWARE)
    sc, hooks = sweep_scenario(effect, size, c)
    integ = {"delay_samples": delay}
    if effect is not Effect.SAMPLING:  # the campaign's sampling sweep keeps dt <= 20 us
        integ["dt"] = TS_FIRMWARE / substeps(TS_FIRMWARE, SUBSTEP)
    sc = sc.replace(controller=sc.controller.with_variant(variant), integration=integ)
    rec = simulate_point(sc, hooks, c)
    return {"effect": effect.value, "size": size, "law": label, "variant": variant,
            "delay_samples": delay, **rec}


def domain_scenario(case: RolloutCase, variant: str, t_final: float) -> Scenario:
    """A campaign Monte Carlo case at the firmware rate with the torque limit in the law."""
    p = case.path
    spec = (PathSpec(PathKind.CIRCLE, {"radius": 1 / p.k0}) if p.a == 0 else
            PathSpec(PathKind.SINUSOIDAL, {"amplitude": p.a, "wavelength": p.wavelength}))
    n = substeps(TS_FIRMWARE, SUBSTEP)
    ctrl = dataclasses.replace(case.controller.with_variant(variant),
                               tau_max=(TORQUE_LIMIT, TORQUE_LIMIT))
    return Scenario.paper(t_final=t_final, frame=Frame.PATH).replace(
        name="domain", path=spec, robot=case.robot, controller=ctrl,
        initial=InitialState(q=case.q0, v=case.v0, bhat=case.est0[0], chat=case.est0[1]),
        integration={"mode": Mode.SAMPLED, "Ts": TS_FIRMWARE, "dt": TS_FIRMWARE / n,
                     "record_interval": TS_FIRMWARE})


def domain_task(index: int, label: str, variant: str, quick: bool) -> dict:
    """One initial state of part 2 (a worker-process entry)."""
    group, case = _domain_cases(quick)[index]
    t_final = 2.0 if quick else DOMAIN_T_FINAL
    rec = run_metrics(domain_scenario(case, variant, t_final), ball=Ball(),
                      t_late=t_final - 5.0 if t_final > 5.0 else t_final / 2)
    rb = case.robot
    return {"index": index, "group": group.value, "law": label, "variant": variant,
            "l": rb.l, "r": rb.r, "m": rb.m, "I": rb.I, "q0": list(case.q0),
            "path": dataclasses.asdict(case.path), **rec}


_CASES: dict[bool, list] = {}


def _domain_cases(quick: bool) -> list[tuple[Group, RolloutCase]]:
    if quick not in _CASES:
        _CASES[quick] = [(g, k) for g, k in mc_cases(_campaign(quick)) if g is not Group.PAPER_IC]
    return _CASES[quick]


def _pool_task(kind: str, args: tuple):
    return sweep_task(*args) if kind == "sweep" else domain_task(*args)


def _run(tasks: list[tuple[str, tuple]], jobs: int, desc: str) -> list[dict]:
    if jobs <= 1:
        return [_pool_task(k, a) for k, a in tqdm.tqdm(tasks, desc=desc, leave=False)]
    ctx = multiprocessing.get_context("spawn")
    out: list[dict | None] = [None] * len(tasks)
    with concurrent.futures.ProcessPoolExecutor(jobs, mp_context=ctx) as pool:
        futs = {pool.submit(_pool_task, k, a): i for i, (k, a) in enumerate(tasks)}
        for f in tqdm.tqdm(concurrent.futures.as_completed(futs), total=len(futs), desc=desc,
                           leave=False):
            out[futs[f]] = f.result()
    return out  # type: ignore[return-value]


def _domain_summary(runs: list[dict], chi0: np.ndarray) -> dict:
    out = {}
    for label in {r["law"] for r in runs}:
        sel = [r for r in runs if r["law"] == label]
        for r in sel:
            r["chi0"] = float(chi0[r["index"]])
        agg = {}
        for group in [None, Group.CIRCLE.value, Group.SINE.value]:
            g = [r for r in sel if group is None or r["group"] == group]
            exits: dict[str, int] = {}
            for r in g:
                if not r["completed"]:
                    key = r["reason"].split(":")[0] or r["status"]
                    exits[key] = exits.get(key, 0) + 1
            done = [r for r in g if r["completed"]]
            agg[group or "all"] = {
                "runs": len(g), "completed": len(done),
                "in_ball": sum(r["in_ball"] for r in g), "exits": exits,
                "exit_times": [min((r["t_end"] for r in g if not r["completed"]), default=None),
                               max((r["t_end"] for r in g if not r["completed"]),
                                   default=None)],
                "max_final_abs_d_completed": max((r["final_abs_d"] for r in done),
                                                 default=None),
                "max_t_ball": max((r["t_ball"] for r in done if r["t_ball"] is not None),
                                  default=None),
                "limited_fraction_median": (float(np.median([r["limited_fraction"]
                                                             for r in g]))
                                            if g else None)}
        edges = [0, 1e2, 1e3, 1e4, 1e5, math.inf]
        agg["by_chi0"] = [{"chi0": [lo, hi], "runs": sum(lo <= r["chi0"] < hi for r in sel),
                           "completed": sum(lo <= r["chi0"] < hi and r["completed"] for r in sel),
                           "in_ball": sum(lo <= r["chi0"] < hi and r["in_ball"] for r in sel)}
                          for lo, hi in zip(edges[:-1], edges[1:], strict=True)]
        out[label] = agg
    return out


def _domain_figure(runs: list[dict], label: str, out: Path) -> str:
    from runtime.studies.robustness.report import _plt

    plt = _plt()
    sel = [r for r in runs if r["law"] == label]
    colour = ["tab:green" if r["in_ball"] else ("orange" if r["completed"] else "red")
              for r in sel]
    fig, axes = plt.subplots(1, 4, figsize=(17, 4.2))
    names = ("s", "d", "theta", "beta")
    for ax, (a, b) in zip(axes[:3], ((1, 2), (2, 3), (1, 3)), strict=True):
        ax.scatter([r["q0"][a] for r in sel], [r["q0"][b] for r in sel], c=colour, s=10)
        ax.set_xlabel(f"{names[a]}(0)")
        ax.set_ylabel(f"{names[b]}(0)")
    ax = axes[3]
    bins = np.logspace(-1, 20, 43)
    ok = [max(r["chi0"], 1e-3) for r in sel if r["in_ball"]]
    bad = [max(r["chi0"], 1e-3) for r in sel if not r["in_ball"]]
    ax.hist([ok, bad], bins=bins, stacked=True, color=["tab:green", "red"],
            label=["ends in the ball", "does not"])
    ax.set_xscale("log")
    ax.set_xlabel("chi(0)")
    ax.legend(fontsize=8)
    fig.suptitle(f"{label} law at 1 kHz, |tau_i| <= {TORQUE_LIMIT:g} N m: green ends in the "
                 "ball, orange in the domain, red left it")
    fig.tight_layout()
    name = f"domain_{label}.png"
    fig.savefig(out / name, dpi=110)
    plt.close(fig)
    return name


def run_campaign(out: Path, *, jobs: int = 2, quick: bool = False) -> dict:
    """Every part; writes ``campaign.json``, ``campaign.md`` and figures into ``out/campaign``."""
    from runtime.studies._json import clean
    from runtime.studies.robustness import report
    from runtime.studies.sampled._campaign_md import campaign_markdown

    t0 = time.perf_counter()
    c = _campaign(quick)
    folder = out / "campaign"
    folder.mkdir(parents=True, exist_ok=True)
    tasks = [("sweep", (Effect.SAMPLING.value, Ts, lab, v.value, dly, quick))
             for lab, v, dly in SWEEP_LAWS for Ts in c.sizes[Effect.SAMPLING]]
    tasks += [("sweep", (eff.value, size, lab, v.value, 0, quick))
              for eff in EFFECTS for lab, v, _ in FIRMWARE_LAWS for size in c.sizes[eff]]
    n_dom = len(_domain_cases(quick))
    tasks += [("domain", (i, lab, v.value, quick)) for lab, v, _ in FIRMWARE_LAWS
              for i in range(n_dom)]
    recs = _run(tasks, jobs, "sampled campaign")
    points = [r for r in recs if "effect" in r]
    dom = [r for r in recs if "effect" not in r]
    cases = [k for _, k in _domain_cases(quick)]
    chi0 = _chi(cases, np.array([k.x0 for k in cases]))
    domain = _domain_summary(dom, chi0)
    ball = dataclasses.asdict(Ball())
    sweeps, figures = {}, []
    for eff in (Effect.SAMPLING, *EFFECTS):
        for lab in {p["law"] for p in points if p["effect"] == eff.value}:
            pts = [p for p in points if p["effect"] == eff.value and p["law"] == lab]
            sub = folder / lab
            sub.mkdir(exist_ok=True)
            units = SWEEP_UNITS[eff] + ("" if eff is Effect.SAMPLING else
                                        f"; Ts = {TS_FIRMWARE * 1e3:g} ms")
            figures.append(f"{lab}/" + report.sweep_figure(eff.value, pts, units, ball, sub))
            for p in pts:
                p.pop("series")
            sweeps.setdefault(eff.value, {})[lab] = {"points": pts, "lost": _lost_at(pts)}
    figures += [_domain_figure(dom, lab, folder) for lab, _, _ in FIRMWARE_LAWS]
    rep = clean({"settings": {"quick": quick, "firmware_Ts": TS_FIRMWARE, "substep": SUBSTEP,
                              "torque_limit": TORQUE_LIMIT, "domain_t_final": DOMAIN_T_FINAL,
                              "sweep_t_final": c.sweep_t_final, "ball": ball,
                              "robot": dataclasses.asdict(RobotParams.paper())},
                 "sweeps": sweeps, "domain": {"summary": domain, "runs": dom},
                 "figures": figures, "wall_s": time.perf_counter() - t0})
    (folder / "campaign.json").write_text(json.dumps(rep, indent=1) + "\n")
    (folder / "campaign.md").write_text(campaign_markdown(rep))
    return rep
