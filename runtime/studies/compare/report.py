"""The comparison's Markdown tables and figures."""

from __future__ import annotations

from pathlib import Path

import numpy as np

#: Reference controller of the ratios (the paper's law in its variant for ZOH loops).
REFERENCE = "paper_sampled"
DOCS_BEGIN, DOCS_END = "<!-- compare:begin -->", "<!-- compare:end -->"
_COLORS = {"paper_sampled": "tab:red", "paper_zoh": "tab:orange", "nmpc": "tab:blue",
           "pure_pursuit": "tab:green", "stanley": "tab:purple"}


def _fmt(x, scale: float = 1.0, digits: int = 3) -> str:
    if x is None:
        return "-"
    v = x * scale
    if v == 0:
        return "0"
    if abs(v) >= 10 ** digits or abs(v) < 10 ** -(digits - 1):
        return f"{v:.{max(digits - 2, 1)}e}"
    return f"{v:.{digits}g}"


def _pair(p, digits=3) -> str:
    return "-" if p is None else " / ".join(_fmt(x, digits=digits) for x in p)


def results_table(rows: list[dict]) -> str:
    head = ("| scenario | controller | status | d RMS late [mm] | d max late [mm] | "
            "theta max late [mrad] | u1-v1* max late [mm/s] | settle [s] | "
            "peak tau1 / tau2 [N m] | tau2 TV late [N m/s] | step median / p99 [us] | "
            "rate [Hz] |")
    lines = [head, "|" + "---|" * 12]
    for r in rows:
        status = r["status"] if r["completed"] else f"**{r['status']}**"
        lines.append(
            f"| {r['scenario']} | {r['controller']} | {status} | {_fmt(r['d_rms_late'], 1e3)} "
            f"| {_fmt(r['d_max_late'], 1e3)} | {_fmt(r['theta_max_late'], 1e3)} | "
            f"{_fmt(r['u1_error_max_late'], 1e3)} | {_fmt(r['settling_time'])} | "
            f"{_pair(r['peak_tau'])} | {_fmt(r['tau2_tv_late'])} | "
            f"{_fmt(r['step_us_median'])} / {_fmt(r['step_us_p99'])} | "
            f"{_fmt(r['rate_hz'], digits=4)} |")
    return "\n".join(lines)


def mpc_table(rows: list[dict]) -> str:
    lines = ["| scenario | solves | solve median / p99 / max [ms] | solve CPU median / p99 "
             "[ms] | IPOPT iterations median / max | failed solves | low-level call median "
             "[us] | CPU load |", "|" + "---|" * 8]
    for r in rows:
        if r["controller"] != "nmpc" or "solves" not in r:
            continue
        lines.append(f"| {r['scenario']} | {r['solves']} | {_fmt(r['solve_ms_median'])} / "
                     f"{_fmt(r['solve_ms_p99'])} / {_fmt(r['solve_ms_max'])} | "
                     f"{_fmt(r['solve_cpu_ms_median'])} / {_fmt(r['solve_cpu_ms_p99'])} | "
                     f"{_fmt(r['iterations_median'])} / {r['iterations_max']} | "
                     f"{r['solve_failures']} | {_fmt(r['lowlevel_us_median'])} | "
                     f"{_fmt(r['cpu_load'] * 100 if r['cpu_load'] is not None else None)} % |")
    return "\n".join(lines)


def best_table(rows: list[dict]) -> str:
    """Per scenario: the best controller, and the best peer (not the paper's law), on late
    RMS |d| and on median step time, each with its ratio to :data:`REFERENCE` (its value
    over the reference's)."""
    lines = [f"| scenario | best on tracking (d RMS late) | / {REFERENCE} | best peer on "
             f"tracking | / {REFERENCE} | best on compute (step median) | / {REFERENCE} | "
             f"best peer on compute | / {REFERENCE} | failed runs |", "|" + "---|" * 10]
    for sc in dict.fromkeys(r["scenario"] for r in rows):
        rs = [r for r in rows if r["scenario"] == sc]
        ok = [r for r in rs if r["completed"] and r["d_rms_late"] is not None]
        peers = [r for r in ok if not r["controller"].startswith("paper")]
        ref = next((r for r in rs if r["controller"] == REFERENCE and r["completed"]), None)
        failed = ", ".join(f"{r['controller']} ({r['status']})" for r in rs
                           if not r["completed"]) or "none"
        cells = []
        for key, unit, scale in (("d_rms_late", "mm", 1e3), ("step_us_median", "us", 1.0)):
            for pool in (ok, peers):
                if not pool:
                    cells += ["-", "-"]
                    continue
                best = min(pool, key=lambda r, key=key: r[key])
                ratio = "-" if ref is None or not ref[key] else f"{best[key] / ref[key]:.3g}"
                cells += [f"{best['controller']} ({_fmt(best[key], scale)} {unit})", ratio]
        lines.append(f"| {sc} | " + " | ".join(cells) + f" | {failed} |")
    return "\n".join(lines)


def failures(rows: list[dict]) -> str:
    bad = [r for r in rows if not r["completed"] or r.get("solve_failures")]
    if not bad:
        return "Every run completed (or reached the end of its open path)."
    out = []
    for r in bad:
        why = r["reason"] or "; ".join(r.get("failures", []))
        out.append(f"- {r['scenario']} / {r['controller']}: {r['status']}: {why}")
    return "\n".join(out)


def markdown(rep: dict) -> str:
    rows = rep["rows"]
    parts = [
        "### Results (one row per controller and scenario)\n", results_table(rows), "",
        "Late window: t >= 10 s.  `settle`: first time after which the run stays in the "
        "ball (|d| <= 5 cm, |theta| <= 0.05 rad, |u1 - v1*| <= 5 cm/s) to its end.  "
        "`step`: controller wall time per update at its own rate.\n",
        "### NMPC solver\n", mpc_table(rows), "",
        "### Best per scenario\n", best_table(rows), "",
        "### Runs that failed, or solves that did\n", failures(rows), "",
        f"`make compare` wall time: {rep['wall_s']:.0f} s.", ""]
    return "\n".join(parts)


def update_docs(path: Path, md: str) -> None:
    """Replace the block between :data:`DOCS_BEGIN` and :data:`DOCS_END` of ``path``."""
    text = path.read_text()
    a, b = text.index(DOCS_BEGIN) + len(DOCS_BEGIN), text.index(DOCS_END)
    path.write_text(text[:a] + "\n" + md + "\n" + text[b:])


def figures(case_list, rows: list[dict], traces: dict, out: Path) -> list[str]:
    """One page per scenario (d, tau1, tau2 of every controller) and the scatter."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = []
    status = {(r["scenario"], r["controller"]): r for r in rows}
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    for case in case_list:
        fig, axes = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
        for ctrl in controllers:
            tr = traces.get((case.name, ctrl))
            if tr is None:
                continue
            r = status[(case.name, ctrl)]
            label = ctrl + ("" if r["completed"] else f" ({r['status']})")
            # the printed law chatters at 1 kHz: drawn underneath, so the others stay visible
            kw = dict(color=_COLORS.get(ctrl), lw=0.9, label=label,
                      zorder=1 if ctrl == "paper_zoh" else 2,
                      alpha=0.6 if ctrl == "paper_zoh" else 1.0)
            axes[0].plot(tr["t"], tr["d"], **kw)
            axes[1].plot(tr["t"], tr["tau1"], **kw)
            axes[2].plot(tr["t"], tr["tau2"], **kw)
        axes[0].set_ylabel("d [m]")
        axes[0].set_yscale("symlog", linthresh=1e-2)
        for ax, lab in ((axes[1], "tau1 [N m]"), (axes[2], "tau2 [N m]")):
            ax.set_ylabel(lab)
            ax.set_yscale("symlog", linthresh=1.0)
        for ax in axes:
            ax.grid(alpha=0.3)
            ax.axvline(case.t_late, color="k", lw=0.5, ls=":")
        axes[2].set_xlabel("t [s]")
        axes[0].legend(fontsize=8, ncol=3)
        axes[0].set_title(f"{case.name}: {case.description}", fontsize=9)
        fig.tight_layout()
        name = f"case_{case.name}.png"
        fig.savefig(out / name, dpi=110)
        plt.close(fig)
        names.append(name)
    fig, ax = plt.subplots(figsize=(7.5, 5.5))
    for ctrl in controllers:
        pts = [(r["step_us_median"], r["d_rms_late"]) for r in rows
               if r["controller"] == ctrl and r["completed"] and r["d_rms_late"]]
        if pts:
            x, y = np.array(pts).T
            ax.scatter(x, y, color=_COLORS.get(ctrl), label=ctrl, s=22, alpha=0.8)
        bad = [r["step_us_median"] for r in rows if r["controller"] == ctrl and not
               r["completed"] and r["step_us_median"]]
        if bad:
            ax.scatter(bad, [1.0] * len(bad), color=_COLORS.get(ctrl), marker="x", s=40)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("compute time per update, median [us]")
    ax.set_ylabel("late RMS |d| [m]   (x at 1 m: run did not complete)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax.set_title("Tracking error against compute time, every scenario", fontsize=10)
    fig.tight_layout()
    fig.savefig(out / "scatter_error_vs_compute.png", dpi=110)
    plt.close(fig)
    names.append("scatter_error_vs_compute.png")
    return names


