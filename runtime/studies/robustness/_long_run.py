"""Part 4: the long run (10 minutes on the circle in chunked rollouts)."""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import tqdm

from runtime.sim.rollout import CompiledRollout, RolloutCase, Scheme, Workspace
from runtime.studies.robustness._ball import u1_error
from runtime.studies.robustness._settings import CIRCLE, Campaign


def long_run(c: Campaign) -> dict:
    """The paper's scenario for ``c.long_t_final`` s, in chunked rollouts (one core).

    A chunk restarts the rollout from the previous chunk's last state: the loop is
    autonomous (constant v1*, path by s), so chunking does not change a step.
    """
    runner, ws = CompiledRollout(), Workspace()
    case = RolloutCase.paper(scheme=Scheme.CONTINUOUS, dt=c.mc_dt, t_final=c.long_chunk)
    (bl, bu), (cl, cu) = case.controller.estimate_bounds
    n_chunks = round(c.long_t_final / c.long_chunk)
    x = case.x0
    chunks, trace = [], []
    t0 = time.perf_counter()
    every = max(1, round(0.01 / c.mc_dt))
    status = "completed"
    for i in tqdm.tqdm(range(n_chunks), desc="long run", unit="chunk", leave=False):
        k = dataclasses.replace(case, q0=x[:4], v0=x[4:6], est0=x[6:10])
        res = runner.run(k, workspace=ws)
        xs, t = res.state, i * c.long_chunk + res.t
        d, th, v1 = xs[:, 1], xs[:, 2], xs[:, 4]
        u1e = u1_error(d, th, v1, CIRCLE.k0, case.v1_ref)
        chunks.append({"t0": i * c.long_chunk, "max_abs_d": float(np.abs(d).max()),
                       "max_abs_theta": float(np.abs(th).max()),
                       "max_abs_u1_error": float(np.abs(u1e).max()),
                       "max_abs_v1_error": float(np.abs(v1 - case.v1_ref).max()),
                       "bhat": [float(xs[:, 6].min()), float(xs[:, 6].max())],
                       "chat": [float(xs[:, 7].min()), float(xs[:, 7].max())],
                       "peak_abs_tau": np.abs(res.tau).max(axis=0).tolist(),
                       "finite": bool(np.isfinite(xs).all() and np.isfinite(res.tau).all())})
        trace.append(np.column_stack([t, d, th, u1e, xs[:, 6], xs[:, 7]])[::every])
        x = xs[-1].copy()
        if not res.completed:
            status = str(res.exit)
            break
    wall = time.perf_counter() - t0
    per_min = max(1, round(60 / c.long_chunk))

    def window(sel: list[dict]) -> dict:
        return {key: max(ch[key] for ch in sel) for key in
                ("max_abs_d", "max_abs_theta", "max_abs_u1_error", "max_abs_v1_error")}

    # The first minute without the transient: the chunks after the first 10 s.
    skip = max(1, round(10 / c.long_chunk)) if len(chunks) > per_min else 1
    first = chunks[skip:per_min] or chunks[:1]
    last = chunks[-max(1, min(per_min, len(chunks) - skip)):]
    est_b = [min(ch["bhat"][0] for ch in chunks), max(ch["bhat"][1] for ch in chunks)]
    est_c = [min(ch["chat"][0] for ch in chunks), max(ch["chat"][1] for ch in chunks)]
    tr = np.concatenate(trace)
    return {
        "t_final": c.long_t_final, "dt": c.mc_dt, "steps": int(round(c.long_t_final / c.mc_dt)),
        "chunk": c.long_chunk, "status": status, "wall_s": wall,
        "all_finite": all(ch["finite"] for ch in chunks),
        "first_minute_after_transient": {"from": chunks[skip]["t0"] if len(chunks) > skip
                                         else 0.0, **window(first)},
        "last_minute": {"from": last[0]["t0"], **window(last)},
        "bhat_range": est_b, "chat_range": est_c,
        "bhat_interval": [bl, bu], "chat_interval": [cl, cu],
        "estimates_in_intervals": bool(bl <= est_b[0] and est_b[1] <= bu and cl <= est_c[0]
                                       and est_c[1] <= cu),
        "final": {"d": float(x[1]), "theta": float(x[2]), "bhat": float(x[6]),
                  "chat": float(x[7])},
        "chunks": chunks,
        "_trace": tr,
    }
