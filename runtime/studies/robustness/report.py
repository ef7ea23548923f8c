"""Figures of the robustness campaign (:mod:`runtime.studies.robustness`); ``summary.md``
and the generated blocks of the docs are :mod:`._markdown` (re-exported here).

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


from runtime.studies.robustness._markdown import (  # noqa: E402  (re-exported)
    CHI_BINS,
    DOCS_BEGIN,
    DOCS_END,
    chi_table,
    compact,
    docs_markdown,
    summary_markdown,
    update_docs,
)

__all__ = ["CHI_BINS", "DOCS_BEGIN", "DOCS_END", "chi_table",
           "compact", "design_figure", "docs_markdown", "long_run_figure", "mc_figures",
           "summary_markdown", "sweep_figure", "update_docs"]
