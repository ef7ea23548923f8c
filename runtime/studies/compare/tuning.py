"""The one tuning procedure of the peers (``python -m runtime.studies.compare.tuning``).

Same effort for every peer, once, on the nominal robot, never per scenario:

1. Low-level loops: pole placement on the nominal actuator models
   (:mod:`.lowlevel`), shared by pure pursuit, Stanley and the MPC.
2. Each peer's two main parameters on a grid of 12 points (4 x 3 on geometric
   ladders, :data:`LADDERS`), one run per point on the *tuning case*
   (:func:`tuning_case`): the nominal robot (the midpoints l = 1.1, r = 0.4,
   m = I = 1.25, I_s = 0.0625) on a path that is not one of the comparison's
   (curv = 0.1 sin(2 pi s / 20 m), 2.5 m/s, from d = 0.8 m, theta = -0.6 rad: an
   approach onto the path, then varying curvature),
   15 s at 1 kHz, with the comparison's sensor noise (:data:`.cases.NOISE_SIGMA`,
   another seed): a robot is tuned with its sensors.
3. Cost ``J = RMS(d) + T_SPEED RMS(v1 - v1*) + RMS(tau2) / K_EFFORT`` over the
   whole run (transient and steady state both count; 1 cm/s of RMS speed error and
   1 N m of RMS steering torque weigh as much as 1 cm of RMS path error,
   :data:`T_SPEED`, :data:`K_EFFORT`).  Without the effort term the cost falls
   monotonically with every peer's gain, to settings (Stanley k = 32) whose
   steering torque under the noise is ten times that of the usual ones; without
   the speed term an MPC that stops on the path scores well.  A run that leaves
   the domain or does not finish costs +inf.
4. If the best point lies on an edge of the grid and beats the best interior
   point by more than :data:`EDGE_MARGIN`, the grid is re-centred on it and the
   new points are run (at most :data:`MAX_ROUNDS` rounds).  Along the flat ridges
   of these costs (k / (k_soft + v) for Stanley, q_d / r_db for the MPC) a 1 %
   gain does not move the grid.

The point of least cost is the peer's setting, committed as the module constants
(:data:`.pure_pursuit.K_LD` ...); ``tuning.json`` says whether a re-run still picks
them.  The paper's law is not tuned: it runs with the gains of Section V.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from runtime.sim.scenario import scenario_from_dict
from runtime.studies.compare import nmpc, pure_pursuit, stanley
from runtime.studies.compare.cases import NOISE_SIGMA, Case
from runtime.studies.compare.loop import run_case
from runtime.studies.compare.metrics import jsonable

#: Per peer: two parameters, each on a geometric ladder ``base * ratio**i`` of which
#: a window of ``n`` rungs starting at ``i0`` is the first grid (4 x 3 = 12 points).
LADDERS = {
    "pure_pursuit": (("k_ld", 0.1, 2.0, 4, -1), ("L0", 0.5, 2.0, 3, -1)),
    "stanley": (("k", 2.0, 2.0, 4, -1), ("k_soft", 1.0, 2.0, 3, -1)),
    "nmpc": (("q_d", 10.0, 10.0, 4, -1), ("r_db", 0.1, 10.0, 3, -1)),
}
#: Weight of the steering effort in the cost [N m per m of RMS d].
K_EFFORT = 100.0
#: Weight of the speed error in the cost [s: m of RMS d per m/s of RMS v1 - v1*].
T_SPEED = 1.0
#: Seed of the tuning run's noise (the comparison's cases use 0).
TUNING_SEED = 1
#: Rounds at most: a round whose best point lies on an edge of the window (in an axis)
#: re-centres that axis' window on it and runs the new points.
MAX_ROUNDS = 2
#: Relative improvement an edge point needs over the best interior one to move the grid.
EDGE_MARGIN = 0.01


def committed(peer: str) -> tuple[float, float]:
    """The setting the modules carry (the result of this procedure, committed)."""
    return {"pure_pursuit": (pure_pursuit.K_LD, pure_pursuit.L0),
            "stanley": (stanley.K, stanley.K_SOFT),
            "nmpc": (nmpc.WEIGHTS["q_d"], nmpc.WEIGHTS["r_db"])}[peer]


def tuning_case() -> Case:
    """The nominal robot on the tuning path (module docstring)."""
    sc = scenario_from_dict({
        "name": "tuning",
        "path": {"type": "sinusoidal", "amplitude": 0.1, "wavelength": 20.0},
        "speed": {"v": 2.5},
        "initial": {"q": [0.0, 0.8, -0.6, 0.0]},
        "robot": {"m": 1.25, "I": 1.25, "l": 1.1, "r": 0.4, "I_s": 0.0625},
        "controller": {"preset": "paper"},
        "integration": {"t_final": 15.0}})
    return Case("tuning", sc, t_final=15.0, t_late=7.5, group="tuning",
                noise_sigma=NOISE_SIGMA, seed=TUNING_SEED)


def make(peer: str, values: tuple[float, float]):
    """A constructor of ``peer`` with its two tuned parameters set to ``values``."""
    a, b = values
    if peer == "pure_pursuit":
        return lambda know: pure_pursuit.PurePursuit(know, k_ld=a, L0=b)
    if peer == "stanley":
        return lambda know: stanley.Stanley(know, k=a, k_soft=b)
    if peer == "nmpc":
        return lambda know: nmpc.NMPC(know, weights=dict(nmpc.WEIGHTS, q_d=a, r_db=b))
    raise ValueError(f"peer={peer!r}: one of {sorted(LADDERS)}")


def cost(peer: str, values: tuple[float, float], case: Case | None = None) -> dict:
    case = tuning_case() if case is None else case
    run = run_case(case, make(peer, values))
    rms_d = float(np.sqrt(np.mean(run.data["d"]**2)))
    rms_tau2 = float(np.sqrt(np.mean(run.data["tau2"]**2)))
    rms_v = float(np.sqrt(np.mean((run.data["v1"] - run.data["v_ref"])**2)))
    J = rms_d + T_SPEED * rms_v + rms_tau2 / K_EFFORT if run.completed else math.inf
    return {"peer": peer, "values": list(values), "cost": J, "rms_d": rms_d, "rms_v": rms_v,
            "rms_tau2": rms_tau2, "status": run.status, "reason": run.reason}


def _value(ladder, i: int) -> float:
    _, base, ratio, _, _ = ladder
    return float(round(base * ratio**i, 12))


def tune(peer: str, pool=None) -> dict:
    """Run ``peer``'s grid search; returns every point, the best and the committed one."""
    ax, ay = LADDERS[peer]
    win = [ax[4], ay[4]]
    done: dict[tuple[int, int], dict] = {}
    rounds = 0
    while True:
        rounds += 1
        idx = [(i, j) for i in range(win[0], win[0] + ax[3])
               for j in range(win[1], win[1] + ay[3]) if (i, j) not in done]
        args = [(peer, (_value(ax, i), _value(ay, j))) for i, j in idx]
        res = list(pool.starmap(cost, args)) if pool is not None else [cost(*a) for a in args]
        done.update(zip(idx, res, strict=True))
        window = [(i, j) for i in range(win[0], win[0] + ax[3])
                  for j in range(win[1], win[1] + ay[3])]
        bi, bj = min(window, key=lambda k: done[k]["cost"])
        inner = [k for k in window if win[0] < k[0] < win[0] + ax[3] - 1
                 and win[1] < k[1] < win[1] + ay[3] - 1]
        j_inner = min(done[k]["cost"] for k in inner)
        clear = done[(bi, bj)]["cost"] < (1 - EDGE_MARGIN) * j_inner
        moved = False
        for a, (lad, b) in enumerate(((ax, bi), (ay, bj))):
            n = lad[3]
            if (b == win[a] or b == win[a] + n - 1) and clear and rounds < MAX_ROUNDS:
                new = b - n // 2
                moved |= new != win[a]
                win[a] = new
        if not moved:
            break
    best = done[(bi, bj)]
    mine = committed(peer)
    return {"peer": peer, "parameters": [ax[0], ay[0]], "rounds": rounds,
            "points": sorted(done.values(), key=lambda r: r["values"]),
            "best": best["values"], "best_cost": best["cost"],
            "best_on_edge": bi in (win[0], win[0] + ax[3] - 1) or bj in (win[1],
                                                                       win[1] + ay[3] - 1),
            "committed": list(mine), "committed_is_best": bool(np.allclose(best["values"], mine))}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out/compare"))
    ap.add_argument("--processes", type=int, default=2)
    args = ap.parse_args(argv)
    import multiprocessing as mp
    with mp.get_context("spawn").Pool(args.processes) as pool:
        report = {peer: tune(peer, pool) for peer in LADDERS}
    args.out.mkdir(parents=True, exist_ok=True)
    for peer, r in report.items():
        best = dict(zip(r["parameters"], r["best"], strict=True))
        print(f"{peer} ({r['rounds']} rounds): best {best} (J {r['best_cost']:.4g} m); "
              f"committed {r['committed']}"
              f"{'' if r['committed_is_best'] else '  <-- differs'}")
        for p in r["points"]:
            print(f"   {p['values']}  J {p['cost']:.4g}  RMS d {p['rms_d']:.4g}  RMS dv "
                  f"{p['rms_v']:.3g}  RMS tau2 {p['rms_tau2']:.3g}  {p['status']}")
    (args.out / "tuning.json").write_text(json.dumps(jsonable(report), indent=1,
                                                     allow_nan=False))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
