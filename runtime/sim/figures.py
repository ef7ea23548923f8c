"""Figures of a run (the paper's Figs. 2-7 and the torques) and an animation.

``paper_figures(result, path, out_dir)`` writes PNG files named after the
paper's figures; ``animate(result, path, file)`` writes a GIF (matplotlib's
PillowWriter) of the robot body, its steered wheel and the path.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; never needs a display
import matplotlib.animation as animation  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from runtime.sim import paths  # noqa: E402
from runtime.sim.result import SimResult  # noqa: E402

#: File names of the figures, keyed by what they show.
FIGURES = {
    "d": "fig2_d.png",
    "theta": "fig3_theta.png",
    "beta": "fig4_beta.png",
    "v1_error": "fig4b_v1_error.png",
    "bhat": "fig5_bhat.png",
    "chat": "fig6_chat.png",
    "xy": "fig7_xy.png",
    "torques": "torques.png",
}
DPI = 120


def _tail_start(t: np.ndarray) -> float:
    """Start of the zoomed inset: after the transient (a quarter of the run, >= 2 s)."""
    return min(max(2.0, 0.25 * t[-1]), 0.5 * t[-1]) if len(t) else 0.0


def _time_plot(t, y, *, ylabel: str, title: str, file: Path, inset: bool = True,
               hlines: tuple = ()) -> Path:
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(t, y, lw=1.2, color="C0")
    ax.axhline(0.0, color="0.6", lw=0.8)
    for value, style, label in hlines:
        ax.axhline(value, ls=style, color="0.3", lw=1.0, label=label)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    if hlines:
        ax.legend(loc="best", fontsize=8)
    if inset and len(t) > 10:
        t0 = _tail_start(t)
        m = t >= t0
        if m.sum() > 2:
            ins = ax.inset_axes([0.45, 0.45, 0.5, 0.4])
            ins.plot(t[m], y[m], lw=1.0, color="C0")
            ins.axhline(0.0, color="0.6", lw=0.8)
            ins.set_title(f"t >= {t0:g} s", fontsize=8)
            ins.tick_params(labelsize=7)
            ins.ticklabel_format(axis="y", style="sci", scilimits=(-2, 2))
            ins.yaxis.get_offset_text().set_fontsize(7)
            ins.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(file, dpi=DPI)
    plt.close(fig)
    return file


def _estimate_plot(t, y, *, name: str, interval, true_value: float | None, center: float,
                   ylabel: str, title: str, file: Path) -> Path:
    lo, hi = interval
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.axhspan(lo, hi, color="C2", alpha=0.08, label="projection interval")
    ax.axhline(lo, color="C2", lw=1.2, ls="--", label=f"bounds [{lo:.4g}, {hi:.4g}]")
    ax.axhline(hi, color="C2", lw=1.2, ls="--")
    ax.plot(t, y, lw=1.4, color="C0", label=name)
    ax.axhline(center, color="C1", lw=1.0, ls="-.", label=f"leakage centre {center:.4g}")
    if true_value is not None:
        ax.axhline(true_value, color="C3", lw=1.0, ls=":",
                   label=f"true value {true_value:.4g} (unknown to the controller)")
    ax.axhline(0.0, color="0.6", lw=0.8)
    span = hi - lo
    ax.set_ylim(min(0.0, lo - 0.1 * span), hi + 0.1 * span)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(file, dpi=DPI)
    plt.close(fig)
    return file


def _path_samples(path: paths.Path, s_lo: float, s_hi: float, n: int = 800):
    if path.closed:
        s = np.linspace(0.0, path.length, n)
    else:
        lo = max(s_lo, 0.0) if math.isfinite(path.length) else s_lo
        hi = min(s_hi, path.length) if math.isfinite(path.length) else s_hi
        s = np.linspace(lo, hi, n)
    return path.position(s)


def xy_plot(result: SimResult, path: paths.Path, file: Path) -> Path:
    """Desired path and the robot's path (point P) in the X-Y plane."""
    x, y = result["x"], result["y"]
    s = result["s"]
    margin = 2.0
    px, py = _path_samples(path, float(np.min(s)) - margin, float(np.max(s)) + margin)
    fig, ax = plt.subplots(figsize=(6.5, 6.5))
    ax.plot(px, py, color="0.2", lw=1.5, ls="--", label="desired path")
    ax.plot(x, y, color="C0", lw=1.4, label="real path (point P)")
    ax.plot(x[:1], y[:1], "o", color="C3", label="start")
    ax.plot(x[-1:], y[-1:], "s", color="C2", label="end")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("X [m]")
    ax.set_ylabel("Y [m]")
    ax.set_title("Desired and real path in the X-Y plane")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(file, dpi=DPI)
    plt.close(fig)
    return file


def torque_plot(result: SimResult, file: Path) -> Path:
    """Torques on a symmetric-log axis (peaks of hundreds of N m, tails near 0)."""
    t = result.t
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(t, result["tau1"], lw=1.0, label="tau1 (wheel) [N m]")
    ax.plot(t, result["tau2"], lw=1.0, label="tau2 (steering) [N m]")
    ax.set_yscale("symlog", linthresh=1e-2)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("torque [N m] (symlog)")
    ax.set_title("Control inputs (13) at the recorded samples")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(file, dpi=DPI)
    plt.close(fig)
    return file


def paper_figures(result: SimResult, path: paths.Path, out_dir: str | Path) -> dict[str, Path]:
    """Write Figs. 2-7 (d, theta, beta, v1 - v1*, bhat, chat, X-Y) and the torques.

    Returns the written files keyed as :data:`FIGURES`.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t = result.t
    meta = result.metadata
    robot = meta.get("scenario", {}).get("robot", {})
    ctrl = meta.get("scenario", {}).get("controller", {})
    (b_l, b_u), (c_l, c_u) = meta["estimate_bounds"]
    files = {
        "d": _time_plot(t, result["d"], ylabel="d [m]", title="Fig. 2: response of d",
                        file=out / FIGURES["d"]),
        "theta": _time_plot(t, result["theta"], ylabel="theta [rad]",
                            title="Fig. 3: response of theta", file=out / FIGURES["theta"]),
        "beta": _time_plot(t, result["beta"], ylabel="beta [rad]",
                           title="Fig. 4 (caption): response of beta (steering angle)",
                           file=out / FIGURES["beta"], inset=False),
        "v1_error": _time_plot(t, result.v1_error, ylabel="v1 - v1* [m/s]",
                               title="Fig. 4 (text): response of v1 - v1*",
                               file=out / FIGURES["v1_error"]),
        "bhat": _estimate_plot(t, result["bhat"], name="bhat", interval=(b_l, b_u),
                               true_value=1 / robot["l"] if "l" in robot else None,
                               center=ctrl.get("b0", math.nan), ylabel="bhat [1/m]",
                               title="Fig. 5: response of bhat (estimate of b = 1/l)",
                               file=out / FIGURES["bhat"]),
        "chat": _estimate_plot(t, result["chat"], name="chat", interval=(c_l, c_u),
                               true_value=1 / robot["r"] if "r" in robot else None,
                               center=ctrl.get("c0", math.nan), ylabel="chat [1/m]",
                               title="Fig. 6: response of chat (estimate of c = 1/r)",
                               file=out / FIGURES["chat"]),
        "xy": xy_plot(result, path, out / FIGURES["xy"]),
        "torques": torque_plot(result, out / FIGURES["torques"]),
    }
    return files


def _robot_outline(x, y, psi, beta, l, r):
    """Body polygon, rear axle segment and steered front wheel segment."""
    c, s = math.cos(psi), math.sin(psi)
    w = 0.35 * l  # half track width, for the drawing only
    fx, fy = x + l * c, y + l * s
    nx, ny = -s, c
    body = np.array([[x - 0.15 * l * c + w * nx, y - 0.15 * l * s + w * ny],
                     [fx + 0.15 * l * c + 0.5 * w * nx, fy + 0.15 * l * s + 0.5 * w * ny],
                     [fx + 0.15 * l * c - 0.5 * w * nx, fy + 0.15 * l * s - 0.5 * w * ny],
                     [x - 0.15 * l * c - w * nx, y - 0.15 * l * s - w * ny]])
    rear = np.array([[x + w * nx - r * c, y + w * ny - r * s], [x + w * nx + r * c,
                     y + w * ny + r * s], [np.nan, np.nan], [x - w * nx - r * c,
                     y - w * ny - r * s], [x - w * nx + r * c, y - w * ny + r * s]])
    cw, sw = math.cos(psi + beta), math.sin(psi + beta)
    front = np.array([[fx - r * cw, fy - r * sw], [fx + r * cw, fy + r * sw]])
    return body, rear, front


def animate(result: SimResult, path: paths.Path, file: str | Path, *, fps: int = 20,
            duration: float | None = None, max_frames: int = 300) -> Path:
    """GIF of the robot (body, rear wheels, steered front wheel) following the path.

    ``duration`` [s] of the animation (default: real time, capped by ``max_frames``).
    """
    file = Path(file)
    t = result.t
    robot = result.metadata.get("scenario", {}).get("robot", {})
    l, r = float(robot.get("l", 1.3)), float(robot.get("r", 0.4))
    span = float(t[-1] - t[0]) if len(t) > 1 else 0.0
    n_frames = int(min(max_frames, max(2, round((duration or span) * fps))))
    idx = np.unique(np.linspace(0, len(t) - 1, n_frames).round().astype(int))
    x, y, psi, beta = result["x"], result["y"], result["psi"], result["beta"]
    s = result["s"]
    px, py = _path_samples(path, float(np.min(s)) - 2, float(np.max(s)) + 2)

    fig, ax = plt.subplots(figsize=(6, 6))
    ax.plot(px, py, color="0.3", lw=1.2, ls="--", label="desired path")
    trail, = ax.plot([], [], color="C0", lw=1.2, label="real path (P)")
    body_patch = plt.Polygon(np.zeros((4, 2)), closed=True, fc="C1", ec="k", alpha=0.6)
    ax.add_patch(body_patch)
    rear_line, = ax.plot([], [], color="k", lw=3)
    front_line, = ax.plot([], [], color="C3", lw=3, label="steered wheel")
    label = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", fontsize=9)
    pad = 1.5 * l
    ax.set_xlim(min(np.min(x), np.min(px)) - pad, max(np.max(x), np.max(px)) + pad)
    ax.set_ylim(min(np.min(y), np.min(py)) - pad, max(np.max(y), np.max(py)) + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("X [m]")
    ax.set_ylabel("Y [m]")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)

    def draw(k):
        i = idx[k]
        body, rear, front = _robot_outline(x[i], y[i], psi[i], beta[i], l, r)
        body_patch.set_xy(body)
        rear_line.set_data(rear[:, 0], rear[:, 1])
        front_line.set_data(front[:, 0], front[:, 1])
        trail.set_data(x[:i + 1], y[:i + 1])
        label.set_text(f"t = {t[i]:5.2f} s   d = {result['d'][i]:+.3f} m   "
                       f"beta = {beta[i]:+.3f} rad")
        return body_patch, rear_line, front_line, trail, label

    anim = animation.FuncAnimation(fig, draw, frames=len(idx), blit=False)
    anim.save(file, writer=animation.PillowWriter(fps=fps), dpi=80)
    plt.close(fig)
    return file
