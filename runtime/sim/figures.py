"""Figures of a run (the paper's Figs. 2-7 and the torques) and an animation.

``write_figures(result, path, out_dir, fmt="png", dpi=150)`` writes the figures
(PNG, PDF or SVG) named after the paper's figures: d, theta, beta, v1 - v1*, the
estimates, the X-Y plane and the torques (one axis per torque, linear, the
transient and after it, the period-averaged torque beside the samples).  Titles
carry the scenario's name (the paper's figure numbers for the paper scenario only);
labels are math text with units.  ``animate(result, path, file)`` writes a GIF
(matplotlib's PillowWriter) of the robot body, its steered wheel and the path.  The X-Y
figure is in ``_figure_xy``, the names and the style in ``_figure_style``.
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
from runtime.sim._figure_style import (  # noqa: E402, F401 - FIGURES, DPI: public names
    _AVERAGE,
    _SAMPLE,
    DPI,
    FIGURES,
    FORMATS,
    PAPER_NUMBERS,
    _Style,
)
from runtime.sim._figure_xy import _path_samples, xy_plot  # noqa: E402
from runtime.sim.result import SimResult  # noqa: E402


def transient_end(t: np.ndarray, result: SimResult | None = None) -> float:
    """End of the initial transient for the zooms: the simulator's estimate
    (``metadata["stiffness"]["transient_end"]``) if there is one, else a quarter of the
    run within [0.5 s, half of it]."""
    if result is not None:
        t_tr = result.metadata.get("stiffness", {}).get("transient_end")
        if isinstance(t_tr, (int, float)) and math.isfinite(t_tr) and t[0] < t_tr < t[-1]:
            return float(t_tr)
    return min(max(0.5, 0.25 * t[-1]), 0.5 * t[-1]) if len(t) else 0.0


def _clear_spot(ax, t, y) -> list[float]:
    """Where an inset (half the width, 0.4 of the height, on the right) covers the
    fewest points of the curve: upper, middle or lower right, in axes coordinates."""
    fig = ax.figure
    fig.canvas.draw()  # the limits as they will be drawn
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    u = (np.asarray(t) - x0) / (x1 - x0)
    v = (np.asarray(y) - y0) / (y1 - y0)
    spots = ([0.45, 0.45, 0.5, 0.4], [0.45, 0.1, 0.5, 0.4], [0.45, 0.28, 0.5, 0.4])
    def covered(b):
        return int(np.count_nonzero((u >= b[0] - 0.02) & (u <= b[0] + b[2] + 0.02)
                                    & (v >= b[1] - 0.04) & (v <= b[1] + b[3] + 0.04)))
    return min(spots, key=covered)


def _time_plot(t, y, *, key: str, ylabel: str, unit: str, what: str, style: _Style,
               t_tr: float, inset: bool = True) -> Path:
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(t, y, lw=1.2, color="C0")
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set_xlabel("time $t$ [s]")
    ax.set_ylabel(f"{ylabel} [{unit}]")
    ax.set_title(style.title(key, what))
    ax.grid(alpha=0.3)
    m = t >= t_tr
    if inset and m.sum() > 2 and t_tr > t[0]:
        ins = ax.inset_axes(_clear_spot(ax, t, y))
        peak = float(np.max(np.abs(y[m])))
        # Small tails in milli-units ("mm", "mrad", "mm/s") rather than an offset factor.
        scale, inset_unit = (1e3, "m" + unit) if 0 < peak < 0.1 else (1.0, unit)
        ins.plot(t[m], scale * y[m], lw=1.0, color="C0")
        ins.axhline(0.0, color="0.6", lw=0.8)
        ins.set_title(f"after the transient, $t \\geq$ {t_tr:.3g} s", fontsize=8)
        ins.set_xlabel("$t$ [s]", fontsize=7, labelpad=1)
        ins.set_ylabel(f"{ylabel} [{inset_unit}]", fontsize=7, labelpad=1)
        ins.tick_params(labelsize=7)
        ins.ticklabel_format(axis="y", style="sci", scilimits=(-2, 3))
        ins.yaxis.get_offset_text().set_fontsize(7)
        ins.grid(alpha=0.3)
    fig.tight_layout()
    return style.save(fig, key)


def _estimate_plot(t, y, *, key: str, symbol: str, of: str, interval,
                   true_value: float | None, center: float, style: _Style) -> Path:
    lo, hi = interval
    fig, ax = plt.subplots(figsize=(7.5, 5))
    ax.axhspan(lo, hi, color="C2", alpha=0.08, label="projection interval")
    ax.axhline(lo, color="C2", lw=1.2, ls="--", label=f"bounds [{lo:.4g}, {hi:.4g}] 1/m")
    ax.axhline(hi, color="C2", lw=1.2, ls="--")
    ax.plot(t, y, lw=1.4, color="C0", label=f"${symbol}$")
    ax.axhline(center, color="C1", lw=1.0, ls="-.", label=f"leakage centre {center:.4g} 1/m")
    if true_value is not None:
        ax.axhline(true_value, color="C3", lw=1.0, ls=":",
                   label=f"true ${of}$ = {true_value:.4g} 1/m (unknown to the controller)")
    span = hi - lo
    ax.set_ylim(lo - 0.1 * span, hi + 0.1 * span)
    ax.set_xlabel("time $t$ [s]")
    ax.set_ylabel(f"${symbol}$ [1/m]")
    ax.set_title(style.title(key, f"estimate ${symbol}$ of ${of}$"))
    ax.grid(alpha=0.3)
    # Under the axes: inside, the legend covered a bound or the estimate.
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, fontsize=8,
              frameon=False)
    fig.tight_layout()
    return style.save(fig, key)


def torque_plot(result: SimResult, file: Path | None = None, *,
                style: _Style | None = None) -> Path:
    """One axis per torque on linear scales: the transient (left) and after it (right);
    the samples (grey) beside the average over each recording period (blue)."""
    if style is None:
        style = _Style(Path(file).parent, Path(file).suffix[1:] or "png", DPI, "")
    t = result.t
    t_tr = transient_end(t, result)
    period = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    peaks = result.metadata.get("peaks", {})
    fig, axes = plt.subplots(2, 2, figsize=(9, 5.5), sharex="col")
    windows = ((t <= t_tr, f"transient, $t \\leq$ {t_tr:.3g} s"),
               (t >= t_tr, f"after the transient, $t \\geq$ {t_tr:.3g} s"))
    for row, (name, symbol, what) in enumerate((("tau1", r"\tau_1", "wheel"),
                                                ("tau2", r"\tau_2", "steering"))):
        sample, avg = result[name], result[f"{name}_avg"]
        for col, (m, label) in enumerate(windows):
            ax = axes[row, col]
            if m.sum() > 1:
                ax.plot(t[m], sample[m], **_SAMPLE, label="sample")
                ax.plot(t[m], avg[m], **_AVERAGE,
                        label=f"mean over each {1000 * period:.3g} ms")
                if col == 1:  # scale to the mean: the samples may chatter far beyond it
                    lo, hi = np.min(avg[m]), np.max(avg[m])
                    pad = 0.1 * max(hi - lo, 1e-6) + 1e-6
                    ax.set_ylim(lo - 5 * pad, hi + 5 * pad)
            ax.axhline(0.0, color="0.7", lw=0.6)
            ax.grid(alpha=0.3)
            if row == 0:
                ax.set_title(label, fontsize=9)
            if row == 1:
                ax.set_xlabel("time $t$ [s]")
            ax.set_ylabel(f"${symbol}$ ({what}) [N m]")
            ax.ticklabel_format(axis="y", style="sci", scilimits=(-2, 4))
        pk = peaks.get(name)
        if pk:  # the reference integrator's extrema, located between the samples
            for tk, xk in ((pk["t_max"], pk["max"]), (pk["t_min"], pk["min"])):
                ax = axes[row, 0 if tk <= t_tr else 1]
                ax.plot([tk], [xk], "v", ms=5, color="C3", zorder=4)
            axes[row, 0].text(0.98, 0.95, f"extrema {pk['min']:.4g} / {pk['max']:.4g} N m",
                              transform=axes[row, 0].transAxes, ha="right", va="top",
                              fontsize=7, color="C3",
                              bbox=dict(fc="w", ec="none", alpha=0.8, pad=1))
    handles = [plt.Line2D([], [], **_SAMPLE, label="sample"),
               plt.Line2D([], [], **_AVERAGE, label=f"mean over each {1000 * period:.3g} ms")]
    if peaks.get("tau1") or peaks.get("tau2"):
        handles.append(plt.Line2D([], [], marker="v", ms=5, color="C3", ls="none",
                                  label="extrema between the samples (reference integrator)"))
    fig.suptitle(style.title("torques", "control inputs (13)"), fontsize=11)
    # One legend for the figure, under the axes: inside, it covered the transient.
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8,
               frameon=False)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    return style.save(fig, "torques")


def write_figures(result: SimResult, path: paths.Path, out_dir: str | Path, *,
                  fmt: str = "png", dpi: int = DPI) -> dict[str, Path]:
    """Every figure of what the run has, keyed as :data:`FIGURES`: all of them from two
    samples on; before that only the path (with the reason the run stopped)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    style = _Style(out, fmt, dpi, result.metadata.get("scenario", {}).get("name", ""))
    if len(result) < 2:
        return {"xy": xy_plot(result, path, style=style)}
    t = result.t
    t_tr = transient_end(t, result)
    meta = result.metadata
    robot = meta.get("scenario", {}).get("robot", {})
    ctrl = meta.get("scenario", {}).get("controller", {})
    (b_l, b_u), (c_l, c_u) = meta["estimate_bounds"]
    common = dict(style=style, t_tr=t_tr)
    return {
        "d": _time_plot(t, result["d"], key="d", ylabel="$d$", unit="m",
                        what="lateral offset $d$ from the path", **common),
        "theta": _time_plot(t, result["theta"], key="theta", ylabel=r"$\theta$", unit="rad",
                            what=r"heading error $\theta$", **common),
        "beta": _time_plot(t, result["beta"], key="beta", ylabel=r"$\beta$", unit="rad",
                           what=r"steering angle $\beta$", inset=False, **common),
        "v1_error": _time_plot(t, result.v1_error, key="v1_error", ylabel="$v_1 - v_1^*$",
                               unit="m/s", what="speed error $v_1 - v_1^*$", **common),
        "bhat": _estimate_plot(t, result["bhat"], key="bhat", symbol=r"\hat b", of="b = 1/l",
                               interval=(b_l, b_u),
                               true_value=1 / robot["l"] if "l" in robot else None,
                               center=ctrl.get("b0", math.nan), style=style),
        "chat": _estimate_plot(t, result["chat"], key="chat", symbol=r"\hat c", of="c = 1/r",
                               interval=(c_l, c_u),
                               true_value=1 / robot["r"] if "r" in robot else None,
                               center=ctrl.get("c0", math.nan), style=style),
        "xy": xy_plot(result, path, style=style),
        "torques": torque_plot(result, style=style),
    }


def paper_figures(result: SimResult, path: paths.Path, out_dir: str | Path) -> dict[str, Path]:
    """Figs. 2-7 and the torques as PNG (:func:`write_figures` with the defaults)."""
    return write_figures(result, path, out_dir)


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
    _, (px, py) = _path_samples(path, float(np.min(s)) - 2, float(np.max(s)) + 2)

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

