"""What the comparison's numbers say: the best laws and peers, and issue 20's targets.

Pure functions of the results (``compare.json`` or its committed subset,
``results/compare.json``), so the docs' verdict is rendered, never typed:

* the **best tuned derived law**: of the derived laws with tuned gains, the one with
  the least geometric mean of late RMS |d| over the table's scenarios (a run that did
  not complete makes a law's mean +inf);
* per scenario, the **best peer** and the best tuned derived law on late RMS |d|;
* the targets ("Done when"): a tuned peer with ``integral`` and one with
  ``adaptive_wheelbase`` in the table; the best tuned derived law's late RMS |d| no
  worse than the best peer's on every noise scenario and on the waypoint path; its
  late tau2 total variation on the noise scenarios at most twice that of the
  scenario's best peer; its far-start in-ball count at least the best peer's.
"""

from __future__ import annotations

import math

#: The scenarios with measurement noise, and those of the tracking target.
NOISE = ("circle_noise", "sinusoidal_noise")
TRACKING_TARGET = (*NOISE, "waypoints")
#: The paper's law at Section V's gains: as printed, and in its sampled-data form.
PAPER_ROWS = ("paper_printed", "sampled_printed")


def _d(r: dict | None) -> float:
    if r is None or not r.get("completed") or r.get("d_rms_late") is None:
        return math.inf
    return r["d_rms_late"]


def by_key(rows: list[dict]) -> dict[tuple[str, str], dict]:
    return {(r["scenario"], r["controller"]): r for r in rows}


def scenarios(rows: list[dict]) -> list[str]:
    return list(dict.fromkeys(r["scenario"] for r in rows))


def controllers(rows: list[dict], family: str | None = None, tuned: bool | None = None
                ) -> list[str]:
    return list(dict.fromkeys(r["controller"] for r in rows
                              if (family is None or r["family"] == family)
                              and (tuned is None or bool(r["tuned"]) == tuned)))


def best_derived(rows: list[dict]) -> str | None:
    """The tuned derived law of least geometric-mean late RMS |d| over every scenario."""
    idx = by_key(rows)
    best, score = None, math.inf
    for c in controllers(rows, "derived", True):
        vals = [_d(idx.get((s, c))) for s in scenarios(rows)]
        g = (math.exp(sum(math.log(v) for v in vals) / len(vals))
             if all(math.isfinite(v) and v > 0 for v in vals) else math.inf)
        if best is None or g < score:
            best, score = c, g
    return best


def best_of(rows: list[dict], scenario: str, family: str, tuned: bool | None = None
            ) -> dict | None:
    """The row of ``family`` (and ``tuned``) with least late RMS |d| on ``scenario``."""
    pool = [r for r in rows if r["scenario"] == scenario and r["family"] == family
            and (tuned is None or bool(r["tuned"]) == tuned) and math.isfinite(_d(r))]
    return min(pool, key=_d, default=None)


def per_scenario(rows: list[dict]) -> list[dict]:
    """Per scenario: the paper's rows, the best tuned derived law's, the best per-scenario
    tuned derived law and the best peer (name, late RMS and max |d|, late tau2 TV)."""
    idx = by_key(rows)
    law = best_derived(rows)
    out = []
    for s in scenarios(rows):
        entry = {"scenario": s}
        picks = {name: idx.get((s, name)) for name in PAPER_ROWS}
        picks["best_derived"] = idx.get((s, law)) if law else None
        picks["best_derived_here"] = best_of(rows, s, "derived", True)
        picks["best_peer"] = best_of(rows, s, "peer")
        for key, r in picks.items():
            entry[key] = None if r is None else {
                "controller": r["controller"], "d_rms_late": r.get("d_rms_late"),
                "d_max_late": r.get("d_max_late"), "tau2_tv_late": r.get("tau2_tv_late"),
                "completed": r.get("completed"), "status": r.get("status")}
        out.append(entry)
    return out


def targets(ref: dict) -> dict:
    """Issue 20's targets, each with the numbers that decide it."""
    rows, far = ref["rows"], ref.get("far_starts", [])
    idx = by_key(rows)
    law = best_derived(rows)
    peers = [r for r in rows if r["family"] == "peer" and r["tuned"]]
    out: dict = {"best_derived": law}
    for feat in ("integral", "adaptive_wheelbase"):
        names = sorted({r["controller"] for r in peers if feat in r["features"]})
        out[f"tuned_peer_with_{feat}"] = {"met": bool(names), "controllers": names}
    track = []
    for s in TRACKING_TARGET:
        mine, peer = idx.get((s, law)) if law else None, best_of(rows, s, "peer")
        if mine is None and peer is None:
            continue
        a, b = _d(mine), _d(peer)
        track.append({"scenario": s, "derived": law, "derived_d_rms_late": a,
                      "peer": peer["controller"] if peer else None, "peer_d_rms_late": b,
                      "ratio": a / b if b and math.isfinite(a) and math.isfinite(b) else None,
                      "met": a <= b})
    out["tracking"] = {"met": bool(track) and all(t["met"] for t in track), "scenarios": track}
    tv = []
    for s in NOISE:
        mine, peer = idx.get((s, law)) if law else None, best_of(rows, s, "peer")
        if mine is None or peer is None:
            continue
        a, b = mine.get("tau2_tv_late"), peer.get("tau2_tv_late")
        ok = a is not None and b is not None and a <= 2 * b
        tv.append({"scenario": s, "derived": law, "derived_tv": a, "peer": peer["controller"],
                   "peer_tv": b, "ratio": a / b if (a is not None and b) else None, "met": ok})
    out["smoothness"] = {"met": bool(tv) and all(t["met"] for t in tv), "scenarios": tv}
    f_law = next((f for f in far if f["controller"] == law), None)
    f_peer = max((f for f in far if f["family"] == "peer"), key=lambda f: f["in_ball"],
                 default=None)
    out["far_starts"] = {
        "met": bool(f_law and f_peer and f_law["in_ball"] >= f_peer["in_ball"]),
        "derived": law, "derived_in_ball": f_law["in_ball"] if f_law else None,
        "runs": f_law["runs"] if f_law else None,
        "peer": f_peer["controller"] if f_peer else None,
        "peer_in_ball": f_peer["in_ball"] if f_peer else None}
    return out


def geomean_d(rows: list[dict], controller: str) -> float:
    """Geometric mean of ``controller``'s late RMS |d| over the scenarios (+inf if a run
    did not complete)."""
    idx = by_key(rows)
    vals = [_d(idx.get((s, controller))) for s in scenarios(rows)]
    if not vals or not all(math.isfinite(v) and v > 0 for v in vals):
        return math.inf
    return math.exp(sum(math.log(v) for v in vals) / len(vals))


def summary(ref: dict) -> dict:
    """The numbers the findings quote: who wins each scenario, the families' best overall,
    tuned against printed, compute by implementation, far starts, failures."""
    rows = ref["rows"]
    wins = []
    for s in scenarios(rows):
        pool = [r for r in rows if r["scenario"] == s and math.isfinite(_d(r))]
        if pool:
            w = min(pool, key=_d)
            wins.append({"scenario": s, "controller": w["controller"], "family": w["family"],
                         "d_rms_late": w["d_rms_late"]})
    overall = {c: geomean_d(rows, c) for c in controllers(rows)}
    fam_best = {}
    for fam in ("derived", "peer"):
        cands = {c: g for c, g in overall.items() if idx_family(rows, c) == fam}
        if cands:
            c = min(cands, key=cands.get)
            fam_best[fam] = {"controller": c, "geomean_d_rms_late": cands[c]}
    tuned_vs_printed = []
    for c in controllers(rows, "derived", True):
        base = c.rsplit("_tuned", 1)[0] + "_printed"
        if base in overall:
            a, b = overall[c], overall[base]
            tuned_vs_printed.append({"tuned": c, "printed": base, "geomean_tuned": a,
                                     "geomean_printed": b,
                                     "ratio": a / b if math.isfinite(a) and math.isfinite(b)
                                     else None})
    cpu = {}
    for c in controllers(rows):
        vals = sorted(r["cpu_us_median"] for r in rows
                      if r["controller"] == c and r.get("cpu_us_median") is not None)
        first = next(r for r in rows if r["controller"] == c)
        cpu[c] = {"implementation": first["implementation"], "rate_hz": first["rate_hz"],
                  "cpu_us_median": vals[len(vals) // 2] if vals else None}
    failed = [{"scenario": r["scenario"], "controller": r["controller"], "status": r["status"]}
              for r in rows if not r["completed"]]
    return {"wins": wins, "derived_wins": sum(w["family"] == "derived" for w in wins),
            "peer_wins": sum(w["family"] == "peer" for w in wins), "overall": overall,
            "family_best": fam_best, "tuned_vs_printed": tuned_vs_printed, "cpu": cpu,
            "failed": failed, "far": ref.get("far_starts", [])}


def idx_family(rows: list[dict], controller: str) -> str:
    return next(r["family"] for r in rows if r["controller"] == controller)
