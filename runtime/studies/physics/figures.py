"""The physics study's figures: the agreement, the sweep's maps, the slip, a lap.

Matplotlib only (the Agg backend); MuJoCo's own renderer is in :mod:`.render`.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

#: One colour per row of the study (the derived laws in reds and oranges, the peers apart).
_COLORS = {"sampled_printed": "tab:red", "sampled_tuned": "tab:orange",
           "offset_free_printed": "tab:brown",
           "offset_free_tuned": "tab:pink", "lqr": "tab:cyan", "lqr_adaptive": "tab:olive",
           "nmpc_offset_free": "tab:blue", "pure_pursuit": "tab:green", "stanley": "tab:purple"}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def agreement_figure(agreement: dict, out: Path) -> Path:
    """d, theta, beta, tau1, tau2 on MuJoCo and on the plant, and their differences."""
    plt = _plt()
    mj, pl = agreement["traces"]["mujoco"], agreement["traces"]["plant"]
    names = (("d", "d [m]"), ("theta", "theta [rad]"), ("beta", "beta [rad]"),
             ("tau1", "tau1 [N m]"), ("tau2", "tau2 [N m]"))
    fig, axes = plt.subplots(len(names), 2, figsize=(11, 11), sharex=True)
    t = np.asarray(mj["t"])
    n = min(len(t), len(pl["t"]))
    for i, (k, label) in enumerate(names):
        a, b = np.asarray(mj[k][:n]), np.asarray(pl[k][:n])
        axes[i, 0].plot(t[:n], b, color="k", lw=1.6, label="project's plant (RK4, 1 kHz ZOH)")
        axes[i, 0].plot(t[:n], a, color="tab:red", lw=0.9, ls="--", label="MuJoCo")
        axes[i, 0].set_ylabel(label)
        axes[i, 1].semilogy(t[:n], np.abs(a - b) + 1e-12, color="tab:red", lw=0.9)
        axes[i, 1].set_ylabel(f"|{k} MuJoCo - plant|")
        for ax in axes[i]:
            ax.axvline(agreement["t_transient"], color="0.6", lw=0.8, ls=":")
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    axes[-1, 0].set_xlabel("t [s]")
    axes[-1, 1].set_xlabel("t [s]")
    fig.suptitle(f"Section V on MuJoCo (mu = {agreement['car']['mu']:g}, no stop, centre of "
                 "mass at the ground) and on the project's plant, the sampled law at 1 kHz")
    fig.tight_layout()
    path = out / "agreement.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _cell(r: dict) -> tuple[float, str]:
    """Colour value (log10 late RMS |d| in mm) and label of a row."""
    if not r["completed"]:
        return math.nan, {"left_domain": "left", "rolled_over": "roll", "refused": "ref",
                          "failed": "fail", "nonfinite": "nan"}.get(r["status"], r["status"])
    mm = r["d_rms_late"] * 1e3
    return math.log10(max(mm, 1e-3)), (f"{mm:.3g}" if mm < 1e3 else f"{mm:.0f}")


def sweep_figure(rows: list[dict], scenario: str, controllers: list[str], mu: list[float],
                 speeds: list[float], out: Path) -> Path:
    """Late RMS |d| over (mu, v1*) for every controller and condition on one path."""
    plt = _plt()
    conds = (("stop 0.6 rad, no noise", 0.6, False), ("no stop, no noise", None, False),
             ("stop 0.6 rad, sensor noise", 0.6, True))
    fig, axes = plt.subplots(len(controllers), len(conds), figsize=(12, 2.6 * len(controllers)),
                             squeeze=False)
    index = {(r["controller"], r["mu"], r["v1_ref"], r["beta_limit"], r["noise"]): r
             for r in rows if r["engine"] == "mujoco" and r["scenario"] == scenario}
    im = None
    for i, c in enumerate(controllers):
        for j, (title, lim, noise) in enumerate(conds):
            ax = axes[i, j]
            grid = np.full((len(speeds), len(mu)), np.nan)
            for a, v in enumerate(speeds):
                for b, m in enumerate(mu):
                    r = index.get((c, m, v, lim, noise))
                    if r is None:
                        continue
                    val, label = _cell(r)
                    grid[a, b] = val
                    lost = not r["tracking"]
                    ax.text(b, a, label + ("*" if lost and r["completed"] else ""),
                            ha="center", va="center", fontsize=7,
                            color="k" if not lost else "tab:red")
            im = ax.imshow(grid, origin="lower", cmap="viridis_r", vmin=0, vmax=4,
                           aspect="auto")
            ax.set_xticks(range(len(mu)), [f"{m:g}" for m in mu])
            ax.set_yticks(range(len(speeds)), [f"{v:g}" for v in speeds])
            if i == len(controllers) - 1:
                ax.set_xlabel("friction mu")
            if j == 0:
                ax.set_ylabel(f"{c}\nv1* [m/s]")
            if i == 0:
                ax.set_title(title, fontsize=9)
    if im is not None:
        cb = fig.colorbar(im, ax=axes, shrink=0.6)
        cb.set_label("log10 late RMS |d| [mm]")
    fig.suptitle(f"{scenario}: late RMS |d| [mm] on MuJoCo (red: tracking lost; * completed "
                 "but late max |d| above the tracking bound; left/roll: run ended)", fontsize=9)
    path = out / f"sweep_{scenario}.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def slip_figure(rows: list[dict], scenarios: list[str], controllers: list[str],
                speeds: list[float], out: Path) -> Path:
    """Largest lateral slip of P against mu (stop 0.6, no noise), per path and speed."""
    plt = _plt()
    fig, axes = plt.subplots(1, len(scenarios), figsize=(4.2 * len(scenarios), 3.6),
                             squeeze=False)
    styles = dict(zip(speeds, ("-", "--", ":"), strict=False))
    for j, sc in enumerate(scenarios):
        ax = axes[0, j]
        for c in controllers:
            for v in speeds:
                pts = sorted((r["mu"], r["slip_max"]) for r in rows
                             if r["engine"] == "mujoco" and r["scenario"] == sc
                             and r["controller"] == c and r["v1_ref"] == v
                             and r["beta_limit"] == 0.6 and not r["noise"]
                             and r["slip_max"] is not None)
                if pts:
                    ax.semilogy(*zip(*pts, strict=True), styles[v], marker="o", ms=3,
                                color=_COLORS.get(c, "k"),
                                label=f"{c}, {v:g} m/s" if j == 0 else None)
        ax.set_title(sc)
        ax.set_xlabel("friction mu")
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("max lateral slip of P [m/s]")
    fig.legend(fontsize=7, loc="upper center", ncol=6)
    fig.tight_layout(rect=(0, 0, 1, 0.74))
    path = out / "slip.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def lap_animation(lap: dict, path_xy: np.ndarray, out: Path, l: float, every: int = 250,
                  fps: int = 20) -> Path:
    """A top view of a recorded MuJoCo lap (matplotlib, GIF): the path, the trail of P,
    the car as its chassis line PF, the steered wheel and the rear axle."""
    plt = _plt()
    from matplotlib.animation import FuncAnimation, PillowWriter

    x, y, psi, beta, t = (np.asarray(lap[k]) for k in ("x", "y", "psi", "beta", "t"))
    fig, ax = plt.subplots(figsize=(5.5, 5.5))
    ax.plot(path_xy[:, 0], path_xy[:, 1], color="0.6", lw=1.0)
    ax.set_aspect("equal")
    pad = 2.0
    ax.set_xlim(min(path_xy[:, 0].min(), x.min()) - pad, max(path_xy[:, 0].max(), x.max()) + pad)
    ax.set_ylim(min(path_xy[:, 1].min(), y.min()) - pad, max(path_xy[:, 1].max(), y.max()) + pad)
    trail, = ax.plot([], [], color="tab:red", lw=1.0)
    body, = ax.plot([], [], color="tab:blue", lw=3)
    wheel, = ax.plot([], [], color="k", lw=3)
    axle, = ax.plot([], [], color="tab:blue", lw=2)
    label = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", fontsize=8)
    ax.set_title(lap.get("title", "MuJoCo lap"), fontsize=9)
    frames = range(0, len(t), every)

    def draw(i):
        fx, fy = x[i] + l * math.cos(psi[i]), y[i] + l * math.sin(psi[i])
        trail.set_data(x[:i + 1], y[:i + 1])
        body.set_data([x[i], fx], [y[i], fy])
        h = 0.35 * l
        a = psi[i] + beta[i]
        wheel.set_data([fx - h * math.cos(a), fx + h * math.cos(a)],
                       [fy - h * math.sin(a), fy + h * math.sin(a)])
        nx, ny = -math.sin(psi[i]), math.cos(psi[i])
        axle.set_data([x[i] - 0.3 * l * nx, x[i] + 0.3 * l * nx],
                      [y[i] - 0.3 * l * ny, y[i] + 0.3 * l * ny])
        label.set_text(f"t = {t[i]:5.1f} s   d = {lap['d'][i] * 1e3:7.1f} mm   "
                       f"beta = {beta[i]:+.2f} rad")
        return trail, body, wheel, axle, label

    anim = FuncAnimation(fig, draw, frames=frames, blit=True)
    path = out / "lap.gif"
    anim.save(path, writer=PillowWriter(fps=fps), dpi=80)
    plt.close(fig)
    return path
