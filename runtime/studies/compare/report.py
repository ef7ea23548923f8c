"""The comparison's Markdown: every table and verdict number of docs/comparison.md's
generated block and the README's verdict, as functions of the results JSON
(``results/compare.json``, rendered by ``make docs``).

:func:`markdown` renders the block from the committed reference results, so the page
can be re-rendered without re-running the study (and a test checks that the page
and the JSON agree); :func:`full_table` is the one-row-per-run table of
``out/compare/compare.md``.
"""

from __future__ import annotations

import math
from pathlib import Path

from runtime.studies._docs_block import replace_block
from runtime.studies.compare import verdict

DOCS_BEGIN, DOCS_END = "<!-- compare:begin -->", "<!-- compare:end -->"


def _fmt(x, scale: float = 1.0, digits: int = 3) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    v = x * scale
    if v == 0:
        return "0"
    if abs(v) >= 10 ** digits or abs(v) < 10 ** -(digits - 1):
        return f"{v:.{max(digits - 2, 1)}e}"
    return f"{v:.{digits}g}"


def _pair(p, digits=3) -> str:
    return "-" if p is None else " / ".join(_fmt(x, digits=digits) for x in p)


def _cell(r: dict | None, key: str, scale: float = 1.0) -> str:
    if r is None:
        return ""
    if not r["completed"]:
        return f"**{r['status']}**"
    return _fmt(r.get(key), scale)


def full_table(rows: list[dict]) -> str:
    """One row per run, every headline measure."""
    head = ("| scenario | controller | status | d RMS late [mm] | d max late [mm] | "
            "theta max late [mrad] | u1-v1* max late [mm/s] | settle [s] | "
            "peak tau1 / tau2 [N m] | tau2 TV late [N m/s] | CPU median / p99 [us] | "
            "wall median [us] | rate [Hz] |")
    lines = ["### Every run\n", head, "|" + "---|" * 13]
    for r in rows:
        status = r["status"] if r["completed"] else f"**{r['status']}**"
        lines.append(
            f"| {r['scenario']} | {r['controller']} | {status} | {_fmt(r['d_rms_late'], 1e3)} "
            f"| {_fmt(r['d_max_late'], 1e3)} | {_fmt(r['theta_max_late'], 1e3)} | "
            f"{_fmt(r['u1_error_max_late'], 1e3)} | {_fmt(r['settling_time'])} | "
            f"{_pair(r['peak_tau'])} | {_fmt(r['tau2_tv_late'])} | "
            f"{_fmt(r['cpu_us_median'])} / {_fmt(r.get('cpu_us_p99'))} | "
            f"{_fmt(r['step_us_median'])} | {_fmt(r['rate_hz'], digits=4)} |")
    return "\n".join(lines)


def matrix(rows: list[dict], key: str, scale: float, title: str) -> str:
    """Scenarios down, controllers across: ``key`` of each run."""
    idx = verdict.by_key(rows)
    names = verdict.controllers(rows)
    lines = [f"| {title} | " + " | ".join(f"`{n}`" for n in names) + " |",
             "|---|" + "---|" * len(names)]
    for s in verdict.scenarios(rows):
        lines.append(f"| {s} | " + " | ".join(_cell(idx.get((s, n)), key, scale)
                                             for n in names) + " |")
    return "\n".join(lines)


def controllers_table(ref: dict) -> str:
    """Per controller: family, variant, features, tuned, the implementation and its compute."""
    rows = ref["rows"]
    lines = ["| controller | family | variant | features | tuned | implementation | rate [Hz] "
             "| CPU per update, median over scenarios [us] | p99, worst scenario [us] |",
             "|---|---|---|---|---|---|---|---|---|"]
    for n in verdict.controllers(rows):
        rs = [r for r in rows if r["controller"] == n and r.get("cpu_us_median") is not None]
        med = sorted(r["cpu_us_median"] for r in rs)
        p99 = max((r.get("cpu_us_p99") or 0.0 for r in rs), default=None)
        r0 = next(r for r in rows if r["controller"] == n)
        mid = med[len(med) // 2] if med else None
        lines.append(f"| `{n}` | {r0['family']} | {r0['variant'] or '-'} | "
                     f"{', '.join(r0['features'])} | {'yes' if r0['tuned'] else 'no'} | "
                     f"{r0['implementation']} | {_fmt(r0['rate_hz'], digits=4)} | "
                     f"{_fmt(mid)} | {_fmt(p99)} |")
    return "\n".join(lines)


def headline_table(ref: dict) -> str:
    """Late RMS / max |d| per scenario: the paper's law, the best tuned derived law, the best
    peer."""
    ps = verdict.per_scenario(ref["rows"])
    law = verdict.best_derived(ref["rows"])
    cols = [("paper_printed", "`paper_printed`"), ("sampled_printed", "`sampled_printed`"),
            ("best_derived", f"best tuned derived law (`{law}`)"),
            ("best_peer", "best peer on the scenario")]
    lines = ["| scenario | " + " | ".join(f"{c} late RMS / max \\|d\\| [mm]" for _, c in cols)
             + " |", "|---|" + "---|" * len(cols)]
    for e in ps:
        cells = []
        for key, _ in cols:
            r = e[key]
            if r is None:
                cells.append("-")
            elif not r["completed"]:
                cells.append(f"{r['controller']}: **{r['status']}**" if key == "best_peer"
                             else f"**{r['status']}**")
            else:
                v = f"{_fmt(r['d_rms_late'], 1e3)} / {_fmt(r['d_max_late'], 1e3)}"
                cells.append(f"`{r['controller']}` {v}" if key == "best_peer" else v)
        lines.append(f"| {e['scenario']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def far_table(ref: dict) -> str:
    far = ref.get("far_starts", [])
    if not far:
        return "No far starts were run."
    lines = ["| controller | family | runs | in the ball | fraction | in the ball, demand "
             "within the limit | completed (stayed in the domain) |", "|---" * 7 + "|"]
    for f in far:
        frac = f["in_ball"] / f["runs"] if f["runs"] else None
        lines.append(f"| `{f['controller']}` | {f['family']} | {f['runs']} | {f['in_ball']} | "
                     f"{_fmt(frac)} | {f['limit_respected']} | {f['completed']} |")
    return "\n".join(lines)


def far_reused_text(ref: dict) -> str:
    """Which controllers' far starts an earlier run gave (``--far-from``), if any."""
    fr = ref.get("far_reused")
    if not fr:
        return ""
    names = ", ".join(f"`{n}`" for n in fr["controllers"])
    return (f"The far starts of {names} are taken over from an earlier run of the same cases "
            f"with the same gains (`--far-from {fr['from']}`); a plain `make compare` "
            "re-runs every one.\n")


def tuning_table(ref: dict) -> str:
    tun = ref.get("tuning", {})
    if not tun:
        return "No tuning results are committed."
    lines = ["| controller | parameters (start -> pick) | cost at the start | cost at the pick "
             "| settings evaluated / budget |", "|---|---|---|---|---|"]
    for name, r in tun.items():
        start = {p["name"]: p["start"] for p in r["parameters"]}
        pars = ", ".join(f"{k} {_fmt(start[k])} -> {_fmt(v)}" for k, v in r["pick"].items())
        lines.append(f"| `{name}` | {pars} | {_fmt(r['start_cost'], 1e3)} mm | "
                     f"{_fmt(r['pick_cost'], 1e3)} mm | {r['evaluated']} / {r['budget']} |")
    return "\n".join(lines)


def targets_text(ref: dict) -> str:
    t = verdict.targets(ref)
    yes = lambda ok: "**met**" if ok else "**not met**"  # noqa: E731
    law = t["best_derived"]
    lines = [f"Best tuned derived law (least geometric mean of late RMS |d| over the "
             f"scenarios): `{law}`.", ""]
    for feat in ("integral", "adaptive_wheelbase"):
        x = t[f"tuned_peer_with_{feat}"]
        lines.append(f"- A tuned peer with `{feat}` in the table: {yes(x['met'])} "
                     f"({', '.join(f'`{c}`' for c in x['controllers']) or 'none'}).")
    tr = t["tracking"]
    lines.append(f"- Late RMS |d| of `{law}` no worse than the best peer's on the noise "
                 f"scenarios and the waypoint path: {yes(tr['met'])}.")
    for s in tr["scenarios"]:
        lines.append(f"  - {s['scenario']}: {_fmt(s['derived_d_rms_late'], 1e3)} mm against "
                     f"`{s['peer']}` {_fmt(s['peer_d_rms_late'], 1e3)} mm (ratio "
                     f"{_fmt(s['ratio'])}).")
    sm = t["smoothness"]
    lines.append(f"- Late tau2 total variation of `{law}` under noise at most twice the best "
                 f"peer's: {yes(sm['met'])}.")
    for s in sm["scenarios"]:
        lines.append(f"  - {s['scenario']}: {_fmt(s['derived_tv'])} N m/s against "
                     f"`{s['peer']}` {_fmt(s['peer_tv'])} N m/s (ratio {_fmt(s['ratio'])}).")
    fs = t["far_starts"]
    lines.append(f"- Far-start in-ball count of `{law}` at least the best peer's: "
                 f"{yes(fs['met'])} ({fs['derived_in_ball']} of {fs['runs']} against "
                 f"`{fs['peer']}` {fs['peer_in_ball']}).")
    return "\n".join(lines)


def findings_text(ref: dict) -> str:
    """The findings, every number read from ``ref``."""
    sm = verdict.summary(ref)
    n = len(sm["wins"])
    out = [f"- **Who tracks best.** Of the {n} scenarios, a derived law has the least late RMS "
           f"|d| on {sm['derived_wins']} and a peer on {sm['peer_wins']}."]
    by: dict[str, list[str]] = {}
    for w in sm["wins"]:
        by.setdefault(w["controller"], []).append(w["scenario"])
    for c, ss in by.items():
        out.append(f"  - `{c}`: {', '.join(ss)}.")
    fb = sm["family_best"]
    if "derived" in fb and "peer" in fb:
        a, b = fb["derived"], fb["peer"]
        ratio = (a["geomean_d_rms_late"] / b["geomean_d_rms_late"]
                 if math.isfinite(a["geomean_d_rms_late"]) and math.isfinite(
                     b["geomean_d_rms_late"]) else None)
        out.append(f"- **Over all scenarios** (geometric mean of late RMS |d|): the best derived "
                   f"law `{a['controller']}` {_fmt(a['geomean_d_rms_late'], 1e3)} mm, the best "
                   f"peer `{b['controller']}` {_fmt(b['geomean_d_rms_late'], 1e3)} mm (ratio "
                   f"{_fmt(ratio)}).")
    for t in sm["tuned_vs_printed"]:
        out.append(f"- **Tuning `{t['printed']}`** -> `{t['tuned']}`: geometric mean "
                   f"{_fmt(t['geomean_printed'], 1e3)} -> {_fmt(t['geomean_tuned'], 1e3)} mm "
                   f"(ratio {_fmt(t['ratio'])}).")
    impl: dict[str, list[str]] = {}
    for c, v in sm["cpu"].items():
        impl.setdefault(v["implementation"], []).append(f"`{c}` {_fmt(v['cpu_us_median'])}")
    out.append("- **CPU per update** (median over the scenarios, us): " + "; ".join(
        f"{k}: {', '.join(v)}" for k, v in impl.items()) + ".")
    if sm["far"]:
        best = max(sm["far"], key=lambda f: f["in_ball"])
        out.append(f"- **Far starts**: the most runs in the ball: `{best['controller']}` "
                   f"({best['in_ball']} of {best['runs']}); per controller in the table below.")
    if sm["failed"]:
        out.append("- **Runs that did not complete**: " + "; ".join(
            f"`{f['controller']}` on {f['scenario']} ({f['status']})" for f in sm["failed"])
            + ".")
    else:
        out.append("- Every run of the table completed.")
    return "\n".join(out)


def check_text(ref: dict) -> str:
    sc = ref.get("substep_check") or {}
    if not sc.get("max_rel_change"):
        return "Not run."
    a, b = sc["substeps"]
    worst = ", ".join(f"{k} {_fmt(v)}" for k, v in sc["max_rel_change"].items())
    return (f"{', '.join(sc['scenarios'])} re-run by every controller with {b} instead of {a} "
            f"RK4 substeps per period: the largest relative change over the controllers: "
            f"{worst}; runs whose status changed: {sc['status_changes']}.")


def mpc_table(rows: list[dict]) -> str:
    lines = ["| scenario | controller | solves | solve CPU median / p99 [ms] | IPOPT iterations "
             "median / max | failed solves |", "|---|---|---|---|---|---|"]
    for r in rows:
        if r.get("solve_cpu_ms_median") is None:
            continue
        lines.append(f"| {r['scenario']} | `{r['controller']}` | {r.get('solves', '-')} | "
                     f"{_fmt(r['solve_cpu_ms_median'])} / {_fmt(r['solve_cpu_ms_p99'])} | "
                     f"{_fmt(r['iterations_median'])} / {r['iterations_max']} | "
                     f"{r['solve_failures']} |")
    return "\n".join(lines) if len(lines) > 2 else "No MPC in this run."


def failures(rows: list[dict]) -> str:
    bad = [r for r in rows if not r["completed"]]
    if not bad:
        return "Every run completed (or reached the end of its open path)."
    return "\n".join(f"- {r['scenario']} / `{r['controller']}`: {r['status']}: {r['reason']}"
                     for r in bad)


def markdown(ref: dict) -> str:
    """The generated block of docs/comparison.md from the reference results ``ref``."""
    rows = ref["rows"]
    s = ref["settings"]
    pending = s.get("pending_derived") or []
    parts = [
        "### Verdict (issue 20's targets)\n", targets_text(ref), "",
        "### Findings\n", findings_text(ref), "",
        "### Late RMS / max |d|: the paper's law, the best tuned derived law, the best peer\n",
        headline_table(ref), "",
        "### Late RMS |d| [mm] (t >= t_late; a failed run shows its status)\n",
        matrix(rows, "d_rms_late", 1e3, "scenario"), "",
        "### Late max |d| [mm]\n", matrix(rows, "d_max_late", 1e3, "scenario"), "",
        "### Late steering-torque variation [N m/s] (total variation of tau2 per second)\n",
        matrix(rows, "tau2_tv_late", 1.0, "scenario"), "",
        "### Late max |u1 - v1*| [mm/s]\n", matrix(rows, "u1_error_max_late", 1e3, "scenario"),
        "",
        "### Settling time into the ball [s]\n", matrix(rows, "settling_time", 1.0, "scenario"),
        "",
        "### Far starts\n", far_table(ref), "", far_reused_text(ref),
        "### The controllers and their compute\n", controllers_table(ref), "",
        f"CPU time: `time.thread_time_ns` around each update (the timer pair alone reads "
        f"{_fmt(s['timer_overhead_us'])} us); load average at the start "
        f"{', '.join(_fmt(x) for x in s['machine']['load_average'])} on "
        f"{s['machine']['cpus']} cores.\n",
        "### Convergence in the plant's step\n", check_text(ref), "",
        "### Tuning picks (`make compare-tune`)\n", tuning_table(ref), "",
        "### MPC solves\n", mpc_table(rows), "",
        "### Runs that did not complete\n", failures(rows), "",
        ("Derived laws registered but not in this build's `LawVariant`: "
         + ", ".join(f"`{p}`" for p in pending) + "." if pending else
         "Every registered derived law is in the table."), "",
        f"Wall time of the run: {ref['wall_s']:.0f} s.", ""]
    return "\n".join(parts)


def readme_markdown(ref: dict) -> str:
    """The README's verdict paragraph (its generated block), from ``ref``."""
    t, sm = verdict.targets(ref), verdict.summary(ref)
    law = t["best_derived"]
    fb = sm["family_best"]
    parts = [f"Late RMS |d| is smallest for a peer on {sm['peer_wins']} of the "
             f"{len(sm['wins'])} scenarios and for a derived law on {sm['derived_wins']}."]
    if "peer" in fb and "derived" in fb:
        parts.append(f"Geometric mean over the scenarios: best derived law `"
                     f"{fb['derived']['controller']}` "
                     f"{_fmt(fb['derived']['geomean_d_rms_late'], 1e3)} mm, best peer `"
                     f"{fb['peer']['controller']}` {_fmt(fb['peer']['geomean_d_rms_late'], 1e3)}"
                     " mm.")
    if law:
        tr = ", ".join(f"{s['scenario']} {_fmt(s['derived_d_rms_late'], 1e3)} against "
                       f"{_fmt(s['peer_d_rms_late'], 1e3)} mm" for s in t["tracking"]["scenarios"])
        tv = ", ".join(f"{s['scenario']} x{_fmt(s['ratio'])}" for s in t["smoothness"]["scenarios"])
        fs = t["far_starts"]
        yes = lambda ok: "met" if ok else "not met"  # noqa: E731
        parts.append(f"Issue 20's targets for the best tuned derived law `{law}`: late RMS "
                     f"|d| no worse than the best peer's under noise and on the waypoints "
                     f"{yes(t['tracking']['met'])} ({tr}); late steering-torque variation "
                     f"under noise within twice the best peer's {yes(t['smoothness']['met'])} "
                     f"({tv}); far starts in the ball at least the best peer's "
                     f"{yes(fs['met'])} ({fs['derived_in_ball']} of {fs['runs']} against "
                     f"`{fs['peer']}` {fs['peer_in_ball']}).")
    return " ".join(parts)


def update_docs(path: Path, md: str) -> None:
    """Replace the block between :data:`DOCS_BEGIN` and :data:`DOCS_END` of ``path``."""
    replace_block(path, DOCS_BEGIN, DOCS_END, md + "\n")


def figures(*args, **kwargs) -> list[str]:
    """The figures (:func:`.figures.figures`)."""
    from runtime.studies.compare.figures import figures as draw
    return draw(*args, **kwargs)
