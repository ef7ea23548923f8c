"""The physics study's summary: the committed small JSON, from the full ``physics.json``.

:func:`summarize` keeps what the docs render (``out/physics/summary.json``; ``python -m
docsgen refresh physics`` commits it as ``results/physics.json``): the agreement and
the halving check without their traces, one cell per (controller, path, speed,
condition) with the plant's and every friction's verdict and late error, where each
controller first loses tracking, the runs that keep tracking, the real-time factor.
:func:`verdicts` decides tracking and its cause again from the rows
(:func:`.metrics.cause`), so a changed rule needs no new runs.
"""

from __future__ import annotations

import math
import statistics

from runtime.studies.physics import metrics

#: The conditions of the sweep: (name, steering stop, noise).
CONDITIONS = (("stop", 0.6, False), ("no_stop", None, False), ("stop_noise", 0.6, True))


def _r(x, digits: int = 4):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return None
    if isinstance(x, float):
        return float(f"{x:.{digits}g}")
    return x


def _condition(row: dict) -> str | None:
    for name, lim, noise in CONDITIONS:
        if row["beta_limit"] == lim and row["noise"] == noise:
            return name
    return None


def summarize(full: dict) -> dict:
    """The small summary of the full report (module docstring)."""
    rows = verdicts(full["rows"])
    mus = full["settings"]["mu"]
    speeds = full["settings"]["speeds"]
    controllers = full["settings"]["controllers"]
    scenarios = full["settings"]["scenarios"]
    cells = []
    for c in controllers:
        for sc in scenarios:
            for v in speeds:
                for cond, _lim, noise in CONDITIONS:
                    plant = [r for r in rows if r["engine"] == "plant" and r["controller"] == c
                             and r["scenario"] == sc and r["v1_ref"] == v
                             and r["noise"] == noise]
                    cell = {"controller": c, "scenario": sc, "v1_ref": v, "condition": cond,
                            "plant": _brief(plant[0]) if plant else None, "mujoco": {}}
                    for r in rows:
                        if (r["engine"] == "mujoco" and r["controller"] == c
                                and r["scenario"] == sc and r["v1_ref"] == v
                                and _condition(r) == cond):
                            cell["mujoco"][f"{r['mu']:g}"] = _brief(r)
                    cells.append(cell)
    first = []
    for c in controllers:
        for sc in scenarios:
            for cond, _, _ in CONDITIONS:
                per_speed = {}
                for v in speeds:
                    cell = next(x for x in cells if x["controller"] == c and x["scenario"] == sc
                                and x["v1_ref"] == v and x["condition"] == cond)
                    lost = None
                    for m in sorted(mus, reverse=True):
                        b = cell["mujoco"].get(f"{m:g}")
                        if b is not None and not b["tracking"]:
                            lost = {"mu": m, "cause": b["cause"], "status": b["status"]}
                            break
                    per_speed[f"{v:g}"] = lost
                losses = [(x["mu"], -float(v), x) for v, x in per_speed.items() if x]
                top = max(losses, key=lambda t: (t[0], t[1]), default=None)
                first.append({"controller": c, "scenario": sc, "condition": cond,
                              "per_speed": per_speed,
                              "first": None if top is None else {
                                  "mu": top[0], "v1_ref": -top[1], "cause": top[2]["cause"],
                                  "status": top[2]["status"]}})
    law = [r["realtime_factor"] for r in rows if r["engine"] == "mujoco"
           and r["controller"] in full["settings"]["compiled_controllers"]
           and r["realtime_factor"] is not None]
    agreement = {k: v for k, v in full["agreement"].items() if k != "traces"}
    # Lists, not dicts, where the order is the report's (a results file sorts its keys).
    agreement["variants"] = [{"name": k, **v} for k, v in agreement["variants"].items()]
    conv = {k: v for k, v in full["convergence"].items() if k != "rows"}
    conv["measures"] = [{"name": k, **v} for k, v in conv["measures"].items()]
    causes = {}
    for r in rows:
        if r["engine"] == "mujoco" and not r["tracking"]:
            key = f"{r['controller']}/{r['cause']}"
            causes[key] = causes.get(key, 0) + 1
    counts = {}
    for c in controllers:
        for cond, _, _ in CONDITIONS:
            mine = [r for r in rows if r["engine"] == "mujoco" and r["controller"] == c
                    and _condition(r) == cond]
            feasible = [r for r in mine if r["friction_needed"] <= r["mu"]]
            counts[f"{c}/{cond}"] = {
                "runs": len(mine), "tracking": sum(r["tracking"] for r in mine),
                "feasible": len(feasible),
                "tracking_feasible": sum(r["tracking"] for r in feasible)}
        plant = [r for r in rows if r["engine"] == "plant" and r["controller"] == c]
        counts[f"{c}/plant"] = {"runs": len(plant), "tracking": sum(r["tracking"] for r in plant)}
    return {
        "counts": counts,
        "agreement": _round(agreement),
        "convergence": _round(conv),
        "cells": cells, "first_loss": first,
        "friction_needed": {sc: {f"{v:g}": _r(full["settings"]["friction_needed"][sc][f"{v:g}"])
                                 for v in speeds} for sc in scenarios},
        "realtime": {"law_runs": len(law),
                     "law_median": _r(statistics.median(law)) if law else None,
                     "law_min": _r(min(law)) if law else None,
                     "law_max": _r(max(law)) if law else None,
                     "dedicated": _round(full.get("realtime", {})),
                     "loadavg": full["settings"].get("loadavg")},
        "loss_causes": causes,
        "settings": _round({k: v for k, v in full["settings"].items()
                            if k not in ("friction_needed",)}),
        "wall_s": _r(full.get("wall_s")),
    }


def verdicts(rows: list[dict]) -> list[dict]:
    """The rows with ``tracking`` and ``cause`` decided again (:func:`.metrics.cause`, with
    the plant's row of the same controller, path, speed and noise)."""
    plant = {(r["controller"], r["scenario"], r["v1_ref"], r["noise"]): r for r in rows
             if r["engine"] == "plant"}
    out = []
    for r in rows:
        r = dict(r)
        r["tracking"] = metrics.tracking(r)
        p = plant.get((r["controller"], r["scenario"], r["v1_ref"], r["noise"]))
        r["cause"] = None if r["tracking"] else metrics.cause(
            r, p if r["engine"] == "mujoco" else None)
        out.append(r)
    return out


def _brief(r: dict) -> dict:
    return {"tracking": r["tracking"], "cause": r["cause"], "status": r["status"],
            "d_rms_late": _r(r["d_rms_late"]), "d_max_late": _r(r["d_max_late"]),
            "slip_max": _r(r["slip_max"]), "beta_max": _r(r["beta_max"]),
            "limited_fraction": _r(r["limited_fraction"]),
            "stop_fraction": _r(r["stop_fraction"]),
            "late_peak_tau": [_r(x) for x in r["late_peak_tau"]],
            "chi_max": _r(r.get("chi_max")), "t_end": _r(r["t_end"])}


def _round(obj):
    if isinstance(obj, dict):
        return {k: _round(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_round(v) for v in obj]
    return _r(obj)
