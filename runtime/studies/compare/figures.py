"""The comparison's figures: one page per scenario (d, tau1, tau2 of every controller) and
the error-against-compute scatter."""

from __future__ import annotations

from pathlib import Path

import numpy as np

#: Colours by controller family (derived laws warm, peers cool), cycled within a family.
_WARM = ("tab:red", "tab:orange", "tab:brown", "tab:pink", "gold", "darkred", "salmon")
_COOL = ("tab:blue", "tab:green", "tab:purple", "tab:cyan", "tab:olive", "navy")


def _colors(rows: list[dict]) -> dict[str, str]:
    out, n = {}, {"derived": 0, "peer": 0}
    for r in rows:
        c = r["controller"]
        if c in out:
            continue
        fam = r.get("family", "peer")
        pal = _WARM if fam == "derived" else _COOL
        out[c] = pal[n[fam] % len(pal)]
        n[fam] += 1
    return out


def figures(case_list, rows: list[dict], traces: dict, out: Path) -> list[str]:
    """One page per scenario (d, tau1, tau2 of every controller) and the scatter."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = []
    colors = _colors(rows)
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
            kw = dict(color=colors.get(ctrl), lw=0.9, label=label,
                      zorder=1 if ctrl == "paper_printed" else 2,
                      alpha=0.6 if ctrl == "paper_printed" else 1.0,
                      ls="-" if r.get("family") == "derived" else "--")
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
        axes[0].legend(fontsize=7, ncol=4)
        axes[0].set_title(f"{case.name}: {case.description}", fontsize=9)
        fig.tight_layout()
        name = f"case_{case.name}.png"
        fig.savefig(out / name, dpi=110)
        plt.close(fig)
        names.append(name)
    fig, ax = plt.subplots(figsize=(7.5, 5.5))
    for ctrl in controllers:
        pts = [(r["cpu_us_median"], r["d_rms_late"]) for r in rows
               if r["controller"] == ctrl and r["completed"] and r["d_rms_late"]]
        if pts:
            x, y = np.array(pts).T
            ax.scatter(x, y, color=colors.get(ctrl), label=ctrl, s=22, alpha=0.8)
        bad = [r["cpu_us_median"] for r in rows if r["controller"] == ctrl and not
               r["completed"] and r["cpu_us_median"]]
        if bad:
            ax.scatter(bad, [1.0] * len(bad), color=colors.get(ctrl), marker="x", s=40)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("CPU time per update, median [us]")
    ax.set_ylabel("late RMS |d| [m]   (x at 1 m: run did not complete)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax.set_title("Tracking error against compute time, every scenario", fontsize=10)
    fig.tight_layout()
    fig.savefig(out / "scatter_error_vs_compute.png", dpi=110)
    plt.close(fig)
    names.append("scatter_error_vs_compute.png")
    return names


