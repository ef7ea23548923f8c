"""The offset-free law against the paper's on the cases where the paper's law keeps an offset.

    python -m runtime.studies.offset_free [--out out/offset_free] [--docs docs/offset-free-law.md]

``LawVariant.OFFSET_FREE`` (docs/offset-free-law.md) is exact at every steady state of
the closed loop on constant curvature: d = theta = 0, v1 = v1*, bhat = 1/l, the constant
force carried by the offset estimates what. This study runs it and the paper's law
(``LawVariant.PAPER``: the law as printed, k_b = 0, delta1 = 0.1; in the 1 kHz loop also
``LawVariant.SAMPLED``, the paper's law with the boundary layer sized for Ts, which is
the paper's law at Ts = 0 and the one to compare with in sampled data) on

* Section V's circle (R = 5 m, v1* = 3 m/s, q(0) = (0, 1, -0.7328, -0.041)) with the
  true wheelbase l = 1.3, and at the ends of the known interval, l = 0.8 and 1.4;
* the same circle with the 1 kHz scenario's friction (Coulomb + viscous, a constant
  force at constant speed; its sinusoidal disturbance is left out: it is not constant);
* a straight line up a slope (0.05 rad along world x, integrated in the world frame),
  g_slope_max = 0.5 m/s^2 in both laws so that chi covers the slope's force;

each for ``T_FINAL`` seconds, continuous time on the reference integrator (CVODES) at
its default tolerances and ten times tighter, and as a 1 kHz sampled-data loop (ZOH,
the plant in RK4 steps of 0.1 ms and of 0.05 ms). Reported per run: the largest |d|,
|u1 - v1*| = |u~1| and |theta| over the last ``T_LATE`` seconds, the final bhat against
1/l, the final offset estimates, the estimates' range over the run (inside their
boxes), and the peak |tau| over the run and over the late window. Written to
``out/offset_free/offset_free.json`` and, with ``--docs``, into the page's marked block.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import re
import sys
import time
from pathlib import Path

import numpy as np

from runtime.control.params import ControllerParams, LawVariant
from runtime.sim.loop import simulate
from runtime.sim.plant import RobotParams
from runtime.sim.result import SimResult
from runtime.sim.scenario import Frame, Friction, Mode, PathKind, PathSpec, Scenario
from runtime.studies._docs_block import replace_block
from runtime.studies._json import clean

T_FINAL = 60.0  #: [s]
T_LATE = 10.0  #: [s] the late window is the last T_LATE seconds
LAWS = (LawVariant.PAPER, LawVariant.SAMPLED, LawVariant.OFFSET_FREE)
#: Laws whose continuous-time runs are another law's: the sampled variant is the paper's
#: law at Ts = 0 (kappa_ts acts only at Ts > 0).
SAMPLED_ONLY = (LawVariant.SAMPLED,)
#: The reference integrator's default tolerances, then ten times tighter.
TOLERANCES = ((1e-10, 1e-12), (1e-11, 1e-13))
#: The sampled-data loop: the controller at 1 kHz, the plant's RK4 step and half of it.
TS, PLANT_STEPS = 1e-3, (1e-4, 5e-5)
#: The 1 kHz scenario's friction (scenarios/circle_sampled_1khz.toml).
FRICTION = Friction(coulomb=(0.2, 0.05), viscous=(0.1, 0.02), v_eps=0.01, limit=(2.0, 1.0))
SLOPE = 0.05  #: [rad] along world x
SLOPE_G_MAX = 0.5  #: [m/s^2] g_slope_max of both laws on the slope (>= 9.81 sin(0.05))

BEGIN, END = "<!-- offset-free-sim:begin -->", "<!-- offset-free-sim:end -->"


@dataclasses.dataclass(frozen=True)
class Case:
    """One plant and path of the study."""

    name: str
    l: float = 1.3
    friction: bool = False
    slope: bool = False


CASES = (Case("circle, l = 1.3"), Case("circle, l = 0.8", l=0.8),
         Case("circle, l = 1.4", l=1.4), Case("circle, l = 1.3, friction", friction=True),
         Case("line up a 0.05 rad slope", slope=True))


def scenario(case: Case, law: LawVariant) -> Scenario:
    """The case as a scenario under ``law`` (continuous time, path frame unless sloped)."""
    sc = Scenario.paper(t_final=T_FINAL)
    ctrl = ControllerParams.paper().with_variant(law)
    robot = dataclasses.replace(RobotParams.paper(), l=case.l)
    changes = {}
    if case.slope:
        # A straight line along world x, uphill; the robot 1 m to its left, heading -0.3.
        sc = sc.replace(path=PathSpec(PathKind.LINE, {}))
        ctrl = dataclasses.replace(ctrl, R=sc.controller.R, g_slope_max=SLOPE_G_MAX)
        robot = dataclasses.replace(robot, slope=SLOPE)
        changes["initial"] = dataclasses.replace(sc.initial, q=(0.0, 1.0, -0.3, 0.0))
        changes["integration"] = dict(frame=Frame.WORLD)
    else:
        ctrl = dataclasses.replace(ctrl, R=sc.controller.R)
    if case.friction:
        changes["friction"] = FRICTION
    return sc.replace(controller=ctrl, robot=robot, **changes)


def _late_max(res: SimResult, name: str) -> float:
    late = res.t >= res.t[-1] - T_LATE
    return float(np.max(np.abs(res[name][late])))


def figures(res: SimResult, sc: Scenario) -> dict:
    """The reported figures of one run (``res`` must have completed)."""
    lo, hi = sc.controller.estimate_box
    late = res.t >= res.t[-1] - T_LATE
    est = {n: (float(np.min(res[n])), float(np.max(res[n])))
           for n in ("bhat", "chat", "what1", "what2")}
    inside = all(lo[i] <= est[n][0] and est[n][1] <= hi[i]
                 for i, n in enumerate(("bhat", "chat", "what1", "what2")))
    f = res.final()
    return {
        "t_end": float(res.t[-1]),
        "late_max_abs_d_mm": 1e3 * _late_max(res, "d"),
        "late_max_abs_u_tilde1_mm_s": 1e3 * _late_max(res, "u_tilde1"),
        "late_max_abs_theta": _late_max(res, "theta"),
        "final_d_mm": 1e3 * float(f["d"]),
        "final_bhat": float(f["bhat"]), "one_over_l": 1 / sc.robot.l,
        "final_what1": float(f["what1"]), "final_what2": float(f["what2"]),
        "estimate_ranges": est, "estimates_inside_box": bool(inside),
        "peak_abs_tau1": float(np.max(np.abs(res["tau1"]))),
        "peak_abs_tau2": float(np.max(np.abs(res["tau2"]))),
        "late_max_abs_tau1": float(np.max(np.abs(res["tau1"][late]))),
        "late_max_abs_tau2": float(np.max(np.abs(res["tau2"][late]))),
    }


def _run(sc: Scenario, **integration) -> SimResult:
    res = simulate(sc.replace(integration=integration))
    if not res.ok:
        raise RuntimeError(f"{sc.name}: {res.status.value}: {res.reason}")
    return res


def run_case(case: Case, law: LawVariant) -> dict:
    """Every run of one case and law: two tolerances, two plant steps at 1 kHz."""
    sc = scenario(case, law)
    out: dict = {}
    for rtol, atol in (() if law in SAMPLED_ONLY else TOLERANCES):
        t0 = time.perf_counter()
        res = _run(sc, rtol=rtol, atol=atol, record_interval=1e-2)
        out[f"continuous, rtol={rtol:g}"] = {**figures(res, sc),
                                             "wall_s": time.perf_counter() - t0}
    for dt in PLANT_STEPS:
        t0 = time.perf_counter()
        res = _run(sc, mode=Mode.SAMPLED, Ts=TS, dt=dt, solver="rk4", record_interval=1e-2)
        out[f"sampled 1 kHz, plant dt={dt:g}"] = {**figures(res, sc),
                                                  "wall_s": time.perf_counter() - t0}
    return out


def run_study(cases=CASES, laws=LAWS) -> dict:
    rows = {}
    for case in cases:
        rows[case.name] = {law.value: run_case(case, law) for law in laws}
    return {"t_final": T_FINAL, "t_late": T_LATE, "Ts": TS, "plant_steps": list(PLANT_STEPS),
            "tolerances": [list(t) for t in TOLERANCES],
            "laws": {law.value: ControllerParams.paper().with_variant(law).to_vector().tolist()
                     for law in laws},
            "friction": dataclasses.asdict(FRICTION), "slope": SLOPE,
            "slope_g_max": SLOPE_G_MAX, "cases": rows}


def _g(x: float) -> str:
    return f"{x:.3g}"


def markdown(study: dict) -> str:
    """The block between the page's markers: one table per case, the JSON it came from."""
    # Rendered from the JSON as the page stores it (sorted keys), so that the page's
    # block renders back to itself.
    study = json.loads(json.dumps(clean(study), sort_keys=True))
    parts = [""]
    for case, laws in study["cases"].items():
        runs = list(dict.fromkeys(r for by_run in laws.values() for r in by_run))
        parts += [f"**{case}** (late window: the last {_g(study['t_late'])} s of "
                  f"{_g(study['t_final'])} s)", "",
                  "| law | run | late max abs d [mm] | late max abs u~1 [mm/s] | final bhat "
                  "(1/l) | final what1, what2 | estimates in box | peak abs tau1, tau2 [N m] "
                  "| late max abs tau1, tau2 [N m] |", "|---|---|---|---|---|---|---|---|---|"]
        for law, by_run in laws.items():
            for run in (r for r in runs if r in by_run):
                r = by_run[run]
                parts.append(
                    f"| {law} | {run} | {_g(r['late_max_abs_d_mm'])} | "
                    f"{_g(r['late_max_abs_u_tilde1_mm_s'])} | {r['final_bhat']:.6f} "
                    f"({r['one_over_l']:.6f}) | {_g(r['final_what1'])}, {_g(r['final_what2'])}"
                    f" | {'yes' if r['estimates_inside_box'] else 'NO'} | "
                    f"{_g(r['peak_abs_tau1'])}, {_g(r['peak_abs_tau2'])} | "
                    f"{_g(r['late_max_abs_tau1'])}, {_g(r['late_max_abs_tau2'])} |")
        parts.append("")
    block = json.dumps(clean(study), indent=1, sort_keys=True)
    return "\n".join([*parts, "```json offset_free_sim", block, "```", ""])


def write_docs(path: Path, study: dict) -> None:
    """Render ``study`` into the page's marked block."""
    replace_block(path, BEGIN, END, markdown(study))


def stated(page: str) -> dict:
    """The JSON block of the page."""
    m = re.search(r"```json offset_free_sim\n(.*?)\n```", page, re.S)
    if m is None:
        raise ValueError("the page has no offset_free_sim block: run `make offset-free`")
    return json.loads(m.group(1))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m runtime.studies.offset_free",
                                 description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=Path("out/offset_free"))
    ap.add_argument("--docs", type=Path, default=None,
                    help="also render the table into this page's marked block")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    study = run_study()
    study["wall_time_s"] = time.perf_counter() - t0
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "offset_free.json").write_text(json.dumps(clean(study), indent=1) + "\n")
    if args.docs is not None:
        write_docs(args.docs, study)
    print(f"offset_free: wrote {args.out / 'offset_free.json'} in {study['wall_time_s']:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
