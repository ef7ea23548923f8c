"""Part 4: the long run (10 minutes on the circle), on the reference integrator."""

from __future__ import annotations

import time

import numpy as np

from runtime.sim.rollout import RolloutCase, Scheme
from runtime.studies.robustness._ball import u1_error
from runtime.studies.robustness._reference import scenario_of
from runtime.studies.robustness._settings import CIRCLE, Campaign

#: Output grid of the long run [s] (the figure's resolution; the solver's steps are its own).
LONG_RECORD = 0.01


def long_run(c: Campaign) -> dict:
    """The paper's scenario for ``c.long_t_final`` s in one CVODES run (default tolerances),
    reported per ``c.long_chunk`` s window (the first minute after the transient, the last)."""
    from runtime.sim.engine import run

    case = RolloutCase.paper(scheme=Scheme.CONTINUOUS, dt=LONG_RECORD, t_final=c.long_t_final)
    (bl, bu), (cl, cu) = case.controller.estimate_bounds
    t0 = time.perf_counter()
    res = run(scenario_of("long", case, record_interval=LONG_RECORD))
    wall = time.perf_counter() - t0
    t, d, th, v1 = res.t, res["d"], res["theta"], res["v1"]
    bhat, chat = res["bhat"], res["chat"]
    u1e = u1_error(d, th, v1, CIRCLE.k0, case.v1_ref)
    tau = np.abs(np.column_stack([res["tau1"], res["tau2"]]))
    n_chunks = max(1, round(t[-1] / c.long_chunk)) if len(t) else 0
    chunks = []
    for i in range(n_chunks):
        sel = (t >= i * c.long_chunk) & (t <= (i + 1) * c.long_chunk)
        if not sel.any():
            continue
        chunks.append({"t0": i * c.long_chunk, "max_abs_d": float(np.abs(d[sel]).max()),
                       "max_abs_theta": float(np.abs(th[sel]).max()),
                       "max_abs_u1_error": float(np.abs(u1e[sel]).max()),
                       "max_abs_v1_error": float(np.abs(v1[sel] - case.v1_ref).max()),
                       "bhat": [float(bhat[sel].min()), float(bhat[sel].max())],
                       "chat": [float(chat[sel].min()), float(chat[sel].max())],
                       "peak_abs_tau": tau[sel].max(axis=0).tolist(),
                       "finite": bool(np.isfinite(d[sel]).all() and np.isfinite(tau[sel]).all())})
    per_min = max(1, round(60 / c.long_chunk))

    def window(sel: list[dict]) -> dict:
        return {key: max(ch[key] for ch in sel) for key in
                ("max_abs_d", "max_abs_theta", "max_abs_u1_error", "max_abs_v1_error")}

    # The first minute without the transient: the chunks after the first 10 s.
    skip = max(1, round(10 / c.long_chunk)) if len(chunks) > per_min else 1
    first = chunks[skip:per_min] or chunks[:1]
    last = chunks[-max(1, min(per_min, len(chunks) - skip)):]
    est_b = [float(bhat.min()), float(bhat.max())]
    est_c = [float(chat.min()), float(chat.max())]
    return {
        "t_final": c.long_t_final, "integrator": res.metadata["integrator"],
        "record_interval": LONG_RECORD, "steps": res.metadata["integrator"].get("steps"),
        "chunk": c.long_chunk, "status": res.status.value, "reason": res.reason,
        "wall_s": wall, "all_finite": all(ch["finite"] for ch in chunks),
        "first_minute_after_transient": {"from": chunks[skip]["t0"] if len(chunks) > skip
                                         else 0.0, **window(first)},
        "last_minute": {"from": last[0]["t0"], **window(last)},
        "bhat_range": est_b, "chat_range": est_c,
        "bhat_interval": [bl, bu], "chat_interval": [cl, cu],
        "estimates_in_intervals": bool(bl <= est_b[0] and est_b[1] <= bu and cl <= est_c[0]
                                       and est_c[1] <= cu),
        "final": {"d": float(d[-1]), "theta": float(th[-1]), "bhat": float(bhat[-1]),
                  "chat": float(chat[-1])},
        "chunks": chunks,
        "_trace": np.column_stack([t, d, th, u1e, bhat, chat]),
    }
