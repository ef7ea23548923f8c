"""Figures and ``summary.md`` of the robustness campaign (:mod:`runtime.studies.robustness`).

Everything here reads the campaign's report (the JSON-able dict of
:func:`runtime.studies.robustness.run_campaign`) plus the time series the report leaves
out (sweep traces, the long run's trace); nothing is computed that the report
does not hold.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

#: Monte Carlo strata and their markers.
GROUPS = (("paper_ic", "o"), ("domain_circle", "s"), ("domain_sine", "^"))


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _floor(v, lo=1e-12):
    return np.maximum(np.asarray(v, dtype=float), lo)


def _f(v) -> float:
    """A report number as a float (None, the JSON form of NaN, as NaN)."""
    return math.nan if v is None else float(v)


def mc_figures(runs: list[dict], ball: dict, out: Path) -> list[str]:
    """Final errors vs the robot, outcome vs the initial state and chi(0), histograms."""
    plt = _plt()
    ok = [r for r in runs if r["stays_in_domain"]]
    bad = [r for r in runs if not r["stays_in_domain"]]
    files = []
    # Final errors against the robot parameters; runs that left the domain at the top.
    fig, axes = plt.subplots(3, 4, figsize=(15, 9), sharey="row")
    for row, (key, lim, label) in enumerate((("final_abs_d", ball["d"], "final |d| [m]"),
                                             ("final_abs_theta", ball["theta"],
                                              "final |theta| [rad]"),
                                             ("final_abs_u1_error", ball["u1"],
                                              "final |u1 - v1*| [m/s]"))):
        for col, p in enumerate(("l", "r", "m", "I")):
            ax = axes[row, col]
            for g, mk in GROUPS:
                sel = [r for r in ok if r["group"] == g]
                ax.scatter([r[p] for r in sel], _floor([_f(r[key]) for r in sel]), s=9,
                           marker=mk, label=g, alpha=0.7)
            top = max([lim * 10] + [_f(r[key]) for r in ok if math.isfinite(_f(r[key]))])
            ax.scatter([r[p] for r in bad], [top * 3] * len(bad), s=14, marker="x",
                       color="red", label="left the domain (plotted at top)")
            ax.axhline(lim, color="k", ls="--", lw=0.8)
            ax.set_yscale("log")
            ax.set_xlabel(p)
            if col == 0:
                ax.set_ylabel(label)
    axes[0, 0].legend(fontsize=7, loc="lower left")
    fig.suptitle(f"Monte Carlo: final errors vs the true robot ({len(ok)} in the domain, "
                 f"{len(bad)} left it; dashed: ball)")
    fig.tight_layout()
    fig.savefig(out / "mc_final_errors.png", dpi=110)
    plt.close(fig)
    files.append("mc_final_errors.png")

    # Outcome over the initial states of the domain strata.
    def colour(r):
        return "red" if not r["stays_in_domain"] else ("tab:green" if r["in_ball"]
                                                        else "orange")
    dom = [r for r in runs if r["group"] != GROUPS[0][0]]
    fig, axes = plt.subplots(1, 4, figsize=(17, 4.2))
    for ax, (a, b) in zip(axes[:3], ((1, 2), (2, 3), (1, 3)), strict=True):
        names = ("s", "d", "theta", "beta")
        ax.scatter([r["q0"][a] for r in dom], [r["q0"][b] for r in dom],
                   c=[colour(r) for r in dom], s=10)
        ax.set_xlabel(f"{names[a]}(0)")
        ax.set_ylabel(f"{names[b]}(0)")
    ax = axes[3]
    chi_ok = _floor([_f(r["chi0"]) for r in dom if r["stays_in_domain"]], 1e-3)
    chi_bad = _floor([_f(r["chi0"]) for r in dom if not r["stays_in_domain"]], 1e-3)
    bins = np.logspace(-1, 20, 43)
    ax.hist([chi_ok, chi_bad], bins=bins, stacked=True, color=["tab:green", "red"],
            label=["stays in the domain", "left the domain"])
    ax.set_xscale("log")
    ax.set_xlabel("chi(0), the robust term's gain at t = 0")
    ax.legend(fontsize=8)
    fig.suptitle("Sampled initial states: green in the ball, orange in the domain but not "
                 "the ball, red left the domain")
    fig.tight_layout()
    fig.savefig(out / "mc_initial_states.png", dpi=110)
    plt.close(fig)
    files.append("mc_initial_states.png")

    fig, axes = plt.subplots(1, 4, figsize=(16, 3.6))
    for ax, (key, label) in zip(axes, (("final_abs_d", "final |d| [m]"),
                                       ("final_abs_theta", "final |theta| [rad]"),
                                       ("final_abs_u1_error", "final |u1 - v1*| [m/s]"),
                                       ("time_to_ball", "time to the ball [s]")), strict=True):
        vals = np.array([_f(r[key]) for r in ok], dtype=float)
        vals = vals[np.isfinite(vals)]
        if key == "time_to_ball":
            ax.hist(vals, bins=30)
        else:
            ax.hist(np.log10(_floor(vals)), bins=30)
            label = "log10 " + label
        ax.set_xlabel(label)
    axes[0].set_ylabel("runs in the domain")
    fig.tight_layout()
    fig.savefig(out / "mc_histograms.png", dpi=110)
    plt.close(fig)
    files.append("mc_histograms.png")
    return files


def sweep_figure(effect: str, points: list[dict], units: str, ball: dict, out: Path) -> str:
    """Late-window errors vs the effect's size (left) and |d(t)| of each run (right);
    each point needs its ``series`` (t, abs_d)."""
    plt = _plt()
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4.2))
    xs = [p["size"] for p in points]
    ref = None
    if effect == "saturation":  # no limit is drawn as a horizontal reference
        ref = next((p for p in points if p["size"] == "unlimited"), None)
        points = [p for p in points if p["size"] != "unlimited"]
        xs = [p["size"] for p in points]
    xpos = np.array([x if x else np.nan for x in xs], dtype=float)
    positive = xpos[np.isfinite(xpos)]
    zero_x = positive.min() / 3 if positive.size else 1.0
    xpos = np.where(np.isfinite(xpos), xpos, zero_x)
    for key, label, mk in (("late_max_abs_d", "|d| [m]", "o"),
                           ("late_max_abs_theta", "|theta| [rad]", "s"),
                           ("late_max_abs_u1_error", "|u1 - v1*| [m/s]", "^"),
                           ("late_max_abs_v1_error", "|v1 - v1*| [m/s]", "v")):
        ys = _floor([_f(p[key]) for p in points])
        ax1.plot(xpos, ys, marker=mk, label=label)
        if ref is not None:
            ax1.axhline(max(_f(ref[key]), 1e-12), ls=":", lw=0.8)
    bad = [(x, p) for x, p in zip(xpos, points, strict=True) if not p["stays_in_domain"]]
    if bad:
        ax1.scatter([x for x, _ in bad], _floor([_f(p["late_max_abs_d"]) for _, p in bad]),
                    s=80, facecolors="none", edgecolors="red", label="left the domain")
    ax1.axhline(ball["d"], color="k", ls="--", lw=0.8,
                label=f"ball: d {ball['d']} m, u1 {ball['u1']} m/s")
    ax1.set_xscale("log")
    ax1.set_yscale("log")
    ax1.set_xlabel(units + (" (0 drawn at the left)" if 0 in xs else ""), fontsize=8)
    ax1.set_ylabel("late-window max")
    ax1.legend(fontsize=7)
    if effect == "saturation":
        ax1.invert_xaxis()
    for p in ([ref] if ref else []) + points:
        s = p["series"]
        ax2.plot(s["t"], _floor(s["abs_d"]), lw=0.8, label=f"{p['size']}")
    ax2.set_yscale("log")
    ax2.set_xlabel("t [s]")
    ax2.set_ylabel("|d| [m]")
    ax2.legend(fontsize=6, ncol=2, title=effect, title_fontsize=7)
    fig.suptitle(f"{effect}: steady-state error vs size (Python loop, paper scenario)")
    fig.tight_layout()
    name = f"sweep_{effect}.png"
    fig.savefig(out / name, dpi=110)
    plt.close(fig)
    return name


def design_figure(design: dict, out: Path) -> str:
    """Final |d|, |v1 - v1*| (top, linear) and late |u1 - v1*| (bottom) per design sweep."""
    plt = _plt()
    names = list(design)
    fig, axes = plt.subplots(2, len(names), figsize=(3.6 * len(names), 6.4), squeeze=False)
    for j, name in enumerate(names):
        sw = design[name]
        key = {"b0": "abs_b_minus_b0", "l": "abs_b_minus_b0", "c0": "abs_c_minus_c0"}.get(
            name, "value")
        pts = sorted(sw["points"], key=lambda p: p[key])
        x = [p[key] for p in pts]
        top, bottom = axes[0, j], axes[1, j]
        # |d| and |v1 - v1*| on linear axes: the b0 and l sweeps show a line through 0.
        for k, label in (("final_abs_d", "final |d| [m]"),
                         ("final_abs_v1_error", "final |v1 - v1*| [m/s]")):
            top.plot(x, [_f(p[k]) for p in pts], marker="o", label=label)
        bottom.plot(x, _floor([_f(p["late_max_abs_u1_error"]) for p in pts]), marker="o",
                    color="tab:green")
        bottom.set_yscale("log")
        for ax in (top, bottom):
            if name in ("delta2", "delta1"):
                ax.set_xscale("log")
        top.set_ylim(bottom=0)
        top.set_title(name, fontsize=9)
        bottom.set_xlabel(sw["x"] + ("" if key == "value" else f" (via {name})"))
    axes[0, 0].legend(fontsize=7)
    axes[1, 0].set_ylabel("late max |u1 - v1*| [m/s]")
    fig.suptitle("Ball radius vs the design parameters (compiled rollout, paper scenario)")
    fig.tight_layout()
    fig.savefig(out / "design_sweeps.png", dpi=110)
    plt.close(fig)
    return "design_sweeps.png"


def long_run_figure(lr: dict, trace: np.ndarray, out: Path) -> str:
    """Errors (log) and estimates with their intervals; ``trace`` columns are
    (t, d, theta, u1 - v1*, bhat, chat)."""
    plt = _plt()
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(11, 6), sharex=True)
    t = trace[:, 0]
    for j, label in ((1, "|d| [m]"), (2, "|theta| [rad]"), (3, "|u1 - v1*| [m/s]")):
        ax1.plot(t, _floor(np.abs(trace[:, j]), 1e-14), lw=0.6, label=label)
    ax1.set_yscale("log")
    ax1.legend(fontsize=8)
    ax1.set_title(f"{lr['t_final']:.0f} s on the circle (reference integrator)")
    ax2.plot(t, trace[:, 4], label="bhat")
    ax2.plot(t, trace[:, 5], label="chat")
    for v in lr["bhat_interval"] + lr["chat_interval"]:
        ax2.axhline(v, color="grey", ls=":", lw=0.8)
    ax2.set_xlabel("t [s]")
    ax2.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "long_run.png", dpi=110)
    plt.close(fig)
    return "long_run.png"


def _g(x, fmt=".3g") -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, fmt)


#: The generated block of docs/robustness.md.
DOCS_BEGIN, DOCS_END = "<!-- robustness:begin -->", "<!-- robustness:end -->"
#: chi(0) bins of the domain strata's table.
CHI_BINS = (0.0, 1e2, 1e3, 1e4, 1e5, math.inf)


def chi_table(runs: list[dict]) -> list[dict]:
    """Per chi(0) bin of the domain strata: runs, completed, in the ball, left the domain,
    solver failures."""
    dom = [r for r in runs if r["group"] != GROUPS[0][0]]
    out = []
    for lo, hi in zip(CHI_BINS[:-1], CHI_BINS[1:], strict=True):
        sel = [r for r in dom if r["chi0"] is not None and lo <= r["chi0"] < hi]
        out.append({"lo": lo, "hi": hi if math.isfinite(hi) else None, "runs": len(sel),
                    "completed": sum(r["stays_in_domain"] for r in sel),
                    "in_ball": sum(r["in_ball"] for r in sel),
                    "left_domain": sum(r.get("status") == "domain_error" for r in sel),
                    "solver_failure": sum(r.get("status") == "solver_failure" for r in sel)})
    return out


def compact(rep: dict) -> dict:
    """The committed subset of the report (docs/data/robustness.json): everything but the
    per-run records, plus the chi(0) table."""
    mc = rep["monte_carlo"]
    return {"settings": rep["settings"], "wall_s": rep["wall_s"],
            "monte_carlo": {"aggregate": mc["aggregate"], "chi_table": chi_table(rep["runs"]),
                            "tolerance_check": mc["tolerance_check"],
                            "refinement": mc["refinement"]},
            "sweeps": rep["sweeps"], "design": rep["design"],
            "long_run": {k: v for k, v in rep["long_run"].items() if k != "chunks"}}


def docs_markdown(rep: dict) -> str:
    """The generated block of docs/robustness.md (from the report or its compact form)."""
    text = summary_markdown(rep)
    return text.split("\n", 2)[2]  # without the title


def update_docs(path: Path, md: str, begin: str = DOCS_BEGIN, end: str = DOCS_END) -> None:
    """Replace the block between ``begin`` and ``end`` of ``path``."""
    text = path.read_text()
    a, b = text.index(begin) + len(begin), text.index(end)
    path.write_text(text[:a] + "\n" + md + "\n" + text[b:])


def summary_markdown(rep: dict) -> str:
    """``summary.md``: the tables the CLI prints."""
    mc, lines = rep["monte_carlo"], []
    lines += ["# Robustness campaign summary", "",
              f"Wall time {rep['wall_s']:.0f} s ({rep['settings'].get('cpus', '?')} processes); "
              f"ball |d| <= {rep['settings']['ball']['d']} m, "
              f"|theta| <= {rep['settings']['ball']['theta']} rad, |u1 - v1*| <= "
              f"{rep['settings']['ball']['u1']} m/s.", "", "## Monte Carlo", "",
              "Reference integrator (CVODES, default tolerances).", "",
              "| group | runs | completed | in ball | left the domain | solver failure (not "
              "established) | max final \\|d\\| | max final \\|theta\\| | max final "
              "\\|u1-v1*\\| | max final \\|v1-v1*\\| | max time to ball |",
              "|" + "---|" * 11]
    for name, a in mc["aggregate"].items():
        def mx(k, a=a):
            return _g(a[k]["max"]) if a.get(k) else "-"
        lines.append(f"| {name} | {a['runs']} | {a['stays_in_domain']} | {a['in_ball']} | "
                     f"{a['left_domain']} | {a['solver_failure']} | {mx('final_abs_d')} | "
                     f"{mx('final_abs_theta')} | {mx('final_abs_u1_error')} | "
                     f"{mx('final_abs_v1_error')} | {mx('time_to_ball')} |")
    ex = mc["aggregate"]["all"]["exits_by_reason"]
    lines += ["", "Runs not completed, by reason (a SUNDIALS flag: the integrator failed, the "
              "run's fate is not established; `domain_error`: a located exit): "
              + (", ".join(f"{k}: {v}" for k, v in ex.items()) or "none"), ""]
    chi = mc.get("chi_table") or chi_table(mc.get("runs", []))
    lines += ["| chi(0), domain strata | runs | completed | in the ball | left the domain | "
              "solver failure |", "|---|---|---|---|---|---|"]
    for b in chi:
        hi = "inf" if b["hi"] is None else f"{b['hi']:g}"
        lines.append(f"| {b['lo']:g} - {hi} | {b['runs']} | {b['completed']} | {b['in_ball']} "
                     f"| {b['left_domain']} | {b['solver_failure']} |")
    lines.append("")
    tc, rf = mc["tolerance_check"], mc["refinement"]
    tol = "/".join(f"{x:g}" for x in tc["tolerances"])
    lines += [f"Tolerance check ({len(tc['runs'])} completed runs at rtol/atol {tol}): "
              f"max change of final |d| {_g(tc['max_delta_final_abs_d'])} m, |theta| "
              f"{_g(tc['max_delta_final_abs_theta'])}, |u1-v1*| "
              f"{_g(tc['max_delta_final_abs_u1_error'])}; status changes "
              f"{tc['status_changes']}.", "",
              f"Solver failures re-run ({len(rf['runs'])}) at rtol/atol "
              f"{'/'.join(f'{x:g}' for x in rf['tolerances'])}: {rf['completed_tight']} "
              f"complete ({rf['in_ball_tight']} in the ball), {rf['domain_error_tight']} leave "
              f"the domain; sampled (law every {rep['settings']['sweep_Ts']:g} s) with "
              f"|tau_i| <= {rf['saturated_limit']:g} N m: {rf['survive_saturated']} stay in the "
              f"domain and {rf['in_ball_saturated']} end in the ball.", "",
              "## Non-parametric sweeps (paper scenario)", "",
              f"Path frame, {rep['settings']['sweep_t_final']:g} s runs "
              f"({rep['settings']['saturation_t_final']:g} s for saturation); 'late' = the "
              f"last {rep['settings']['sweep_window']:g} s; in the ball = the whole late "
              "window inside it.", "",
              "| effect | integration | last size in ball | first size out of ball | first "
              "size leaving domain | units |", "|---|---|---|---|---|---|"]
    for eff, sw in rep["sweeps"].items():
        lo = sw["lost"]
        lines.append(f"| {eff} | {sw['integration']} | {lo['last_size_in_ball']} | "
                     f"{lo['first_size_out_of_ball']} | {lo['first_size_leaving_domain']} | "
                     f"{sw['units']} |")
    for eff, sw in rep["sweeps"].items():
        lines += ["", f"### {eff}", "", "| size | status | late max \\|d\\| | late max "
                  "\\|theta\\| | late max \\|u1-v1*\\| | late max \\|v1-v1*\\| | late peak "
                  "\\|tau\\| | time to ball |", "|---|---|---|---|---|---|---|---|"]
        for p in sw["points"]:
            tau = p["late_peak_abs_tau"]
            lines.append(f"| {p['size']} | {p['status']} | {_g(p['late_max_abs_d'])} | "
                         f"{_g(p['late_max_abs_theta'])} | {_g(p['late_max_abs_u1_error'])} | "
                         f"{_g(p['late_max_abs_v1_error'])} | {_g(tau[0])}, {_g(tau[1])} | "
                         f"{_g(p['time_to_ball'])} |")
    lines += ["", "## Design sweeps (final errors at t_final)", ""]
    for name, sw in rep["design"].items():
        fit = sw.get("fit_final_abs_d")
        lines += [f"### {name} (x = {sw['x']})" + (
            f": final |d| ~ {fit['slope']:.3g} x + {fit['intercept']:.3g}" if fit else ""),
            "", "| value | x | final \\|d\\| | final \\|v1-v1*\\| | late \\|u1-v1*\\| | "
            "in ball |", "|---|---|---|---|---|---|"]
        key = {"b0": "abs_b_minus_b0", "l": "abs_b_minus_b0", "c0": "abs_c_minus_c0"}.get(
            name, "value")
        for p in sw["points"]:
            lines.append(f"| {p['value']} | {_g(p[key])} | {_g(p['final_abs_d'])} | "
                         f"{_g(p['final_abs_v1_error'])} | {_g(p['late_max_abs_u1_error'])} | "
                         f"{p['in_ball']} |")
        lines.append("")
    lr = rep["long_run"]
    f1, l1 = lr["first_minute_after_transient"], lr["last_minute"]
    lines += ["## Long run", "",
              f"{lr['t_final']:.0f} s on the reference integrator ({lr['steps']} steps, "
              f"{lr['wall_s']:.0f} s wall): {lr['status']}; all finite: {lr['all_finite']}; "
              f"estimates in their intervals: {lr['estimates_in_intervals']} (bhat "
              f"{_g(lr['bhat_range'][0], '.5f')}..{_g(lr['bhat_range'][1], '.5f')}, chat "
              f"{_g(lr['chat_range'][0], '.5f')}..{_g(lr['chat_range'][1], '.5f')}).", "",
              "| window | max \\|d\\| | max \\|theta\\| | max \\|u1-v1*\\| | max \\|v1-v1*\\| |",
              "|---|---|---|---|---|",
              f"| first minute from {f1['from']:.0f} s | {_g(f1['max_abs_d'], '.6g')} | "
              f"{_g(f1['max_abs_theta'])} | {_g(f1['max_abs_u1_error'])} | "
              f"{_g(f1['max_abs_v1_error'], '.6g')} |",
              f"| last minute from {l1['from']:.0f} s | {_g(l1['max_abs_d'], '.6g')} | "
              f"{_g(l1['max_abs_theta'])} | {_g(l1['max_abs_u1_error'])} | "
              f"{_g(l1['max_abs_v1_error'], '.6g')} |", ""]
    return "\n".join(lines)


README_BEGIN, README_END = "<!-- robustness-readme:begin -->", "<!-- robustness-readme:end -->"


def readme_markdown(rep: dict) -> str:
    """The README's robustness paragraph (its generated block), from the compact report."""
    agg = rep["monte_carlo"]["aggregate"]
    p = agg.get("paper_ic")
    dom = [agg[g] for g in ("domain_circle", "domain_sine") if g in agg]
    parts = []
    if p:
        worst = p["final_abs_d"]["max"] if p.get("final_abs_d") else None
        parts.append(f"On the reference integrator, from the paper's initial state "
                     f"{p['in_ball']} of {p['runs']} sampled robots (l, r, m, I over their "
                     f"ranges) end in the ball (|d| <= 5 cm; worst final |d| "
                     f"{_g(worst * 1e3 if worst is not None else None)} mm).")
    if dom:
        n = sum(a["runs"] for a in dom)
        parts.append(f"From initial states across the domain (|d(0)| <= 0.8 R, |theta(0)|, "
                     f"|beta(0)| <= 1.2): {sum(a['in_ball'] for a in dom)} of {n} end in the "
                     f"ball, {sum(a['left_domain'] for a in dom)} leave the domain, and for "
                     f"{sum(a['solver_failure'] for a in dom)} the integrator cannot follow the "
                     "solution (the robust gain chi reaches 1e3-1e20 there: not established).")
    lost = []
    for eff, sw in rep["sweeps"].items():
        lo = sw["lost"]
        lost.append(f"{eff} {lo['last_size_in_ball']} / {lo['first_size_out_of_ball']}")
    parts.append("Ball kept up to / lost at, per sweep: " + "; ".join(lost)
                 + " (units and integration in docs/robustness.md).")
    return " ".join(parts)
