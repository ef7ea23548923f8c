"""The X-Y figure (the paper's Fig. 7): the reference path with its direction, the points
it was fitted to and a zoom on the fit's largest deviation, the robot's trace coloured
by |d| with its worst point after the transient marked, time marks.

Part of :mod:`runtime.sim.figures` (which re-exports :func:`xy_plot`).
"""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; never needs a display
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from runtime.sim import paths  # noqa: E402
from runtime.sim._figure_style import DPI, _Style  # noqa: E402
from runtime.sim.result import SimResult  # noqa: E402


def _path_samples(path: paths.Path, s_lo: float, s_hi: float, n: int = 2000):
    """The reference path around ``[s_lo, s_hi]``: a closed path whole once the run
    covers half a lap, else (and for an open or unbounded path) the part it covers."""
    if path.closed and s_hi - s_lo >= 0.5 * path.length:
        s = np.linspace(0.0, path.length, n)
    else:
        bounded = math.isfinite(path.length) and not path.closed
        lo = max(s_lo, 0.0) if bounded else s_lo
        hi = min(s_hi, path.length) if bounded else s_hi
        s = np.linspace(lo, hi, n)
    return s, path.position(s)


def _nice_step(span: float, n: int) -> float:
    """A round time step giving about ``n`` marks over ``span``."""
    raw = span / max(n, 1)
    mag = 10 ** math.floor(math.log10(raw)) if raw > 0 else 1.0
    return next(m * mag for m in (1, 2, 5, 10) if m * mag >= raw)


def _worst_d(result: SimResult) -> tuple[int, str]:
    """Index of the largest |d| after the initial transient (of the whole run if it never
    ends) and how to label it."""
    t, d = result.t, np.abs(result["d"])
    t_tr = result.metadata.get("stiffness", {}).get("transient_end")
    late = (t >= t_tr) if isinstance(t_tr, (int, float)) and math.isfinite(t_tr) else None
    if late is not None and np.count_nonzero(late) > 1:
        j = int(np.flatnonzero(late)[np.argmax(d[late])])
        return j, f"largest $|d|$ after the transient: {_length(d[j])} at {t[j]:.3g} s"
    j = int(np.argmax(d))
    return j, f"largest $|d|$: {_length(d[j])} at {t[j]:.3g} s"


def _length(x: float) -> str:
    return f"{1e3 * x:.3g} mm" if x < 0.1 else f"{x:.3g} m"


def _direction_marks(ax, px, py, n: int = 6) -> None:
    """Arrow heads on the path, pointing along it: a rotated triangle centred on a point
    of the path (no shaft, so nothing sticks off the path at a tight corner)."""
    tx, ty = np.gradient(px), np.gradient(py)
    for k, i in enumerate(np.linspace(0, len(px) - 1, n + 2)[1:-1].astype(int)):
        if math.hypot(tx[i], ty[i]) == 0.0:
            continue
        a = math.atan2(ty[i], tx[i])
        c, s_ = math.cos(a), math.sin(a)
        # A narrow arrow head pointing along +x, turned to the tangent (an equilateral
        # triangle would not say which way it points).
        head = [(1.0, 0.0), (-0.7, 0.55), (-0.3, 0.0), (-0.7, -0.55), (1.0, 0.0)]
        verts = [(c * hx - s_ * hy, s_ * hx + c * hy) for hx, hy in head]
        ax.plot([px[i]], [py[i]], marker=verts, ms=11, color="k", ls="none",
                zorder=4, label="direction of the path" if k == 0 else None)


def _source_points(path: paths.Path, px, py):
    """The points a path was fitted to (CSV points, waypoints), near the drawn part."""
    pts = getattr(path, "source_points", None)
    if pts is None or len(pts) == 0:
        return None
    pad = 0.05 * max(float(np.ptp(px)), float(np.ptp(py)), 1e-9)
    inside = ((pts[:, 0] >= np.min(px) - pad) & (pts[:, 0] <= np.max(px) + pad)
              & (pts[:, 1] >= np.min(py) - pad) & (pts[:, 1] <= np.max(py) + pad))
    return pts[inside] if np.any(inside) else None


def _fit_zoom(ax, path, raw, px, py, x, y) -> None:
    """An inset around the point the fitted line leaves by most: the points, the line
    and the robot there, at a scale where the smoothing's deviation shows."""
    info = path.describe() if hasattr(path, "describe") else {}
    at, dev = info.get("fit_deviation_at_xy"), info.get("fit_deviation_max")
    if at is None or not dev:
        return
    half = max(8.0 * dev, 0.05)
    cx, cy = at
    # Beside the axes, under the colour bar: inside, it would cover part of the track.
    ins = ax.inset_axes([1.14, 0.0, 0.42, 0.42])
    near = (np.abs(raw[:, 0] - cx) < half) & (np.abs(raw[:, 1] - cy) < half)
    ins.plot(raw[near, 0], raw[near, 1], "o", ms=3, color="C2", zorder=3)
    ins.plot(px, py, color="k", lw=1.0, zorder=2)
    ins.plot(x, y, color="C0", lw=1.5, alpha=0.7, zorder=1)
    ins.plot([cx], [cy], "o", ms=7, mfc="none", mec="C3", mew=1.2, zorder=4)
    ins.set_xlim(cx - half, cx + half)
    ins.set_ylim(cy - half, cy + half)
    ins.set_aspect("equal")
    ins.tick_params(labelsize=6)
    ins.set_title(f"largest fit deviation {_length(dev)}", fontsize=7)
    ins.grid(alpha=0.3)


def xy_plot(result: SimResult, path: paths.Path, file: Path | None = None, *,
            style: _Style | None = None) -> Path:
    """Reference path and the robot's path (point P) in the X-Y plane: the points the path
    was fitted to (a CSV's, waypoints), the path with its direction, the robot's trace
    coloured by |d| with its worst point (after the transient) marked, time marks."""
    from matplotlib.collections import LineCollection
    from matplotlib.colors import LogNorm

    if style is None:
        style = _Style(Path(file).parent, Path(file).suffix[1:] or "png", DPI, "")
    t, x, y = result.t, result["x"], result["y"]
    fig, ax = plt.subplots(figsize=(7.0, 7.4))
    if len(t):
        s = result["s"]
        margin = max(2.0, 0.2 * float(np.ptp(s)))
        s_ref, (px, py) = _path_samples(path, float(np.min(s)) - margin,
                                        float(np.max(s)) + margin)
    else:
        L = path.length if math.isfinite(path.length) else 20.0
        s_ref, (px, py) = _path_samples(path, 0.0, L)
    px, py = np.asarray(px), np.asarray(py)
    raw = _source_points(path, px, py)
    if raw is not None:
        few = len(raw) <= 200  # a few waypoints drawn above the line, a survey below it
        what = ("CSV points (the line is fitted to them)" if isinstance(path, paths.SplinePath)
                else "waypoints")
        ax.plot(raw[:, 0], raw[:, 1], "o" if few else ".", ms=6 if few else 2.5, color="C2",
                mec="k" if few else "none", mew=0.5, zorder=5 if few else 1, label=what)
    ax.plot(px, py, color="k", lw=1.0, zorder=3, label="reference path")
    _direction_marks(ax, px, py)
    if len(t) > 1:
        d = np.abs(result["d"])
        seg = np.stack([np.column_stack([x[:-1], y[:-1]]), np.column_stack([x[1:], y[1:]])],
                       axis=1)
        top = max(float(np.max(d)), 1e-9)
        norm = LogNorm(vmin=max(float(np.min(d[d > 0])) if np.any(d > 0) else top * 1e-3,
                                top * 1e-4), vmax=top)
        lc = LineCollection(seg, cmap="viridis", norm=norm, lw=3.0, zorder=2,
                            capstyle="round")
        lc.set_array(np.maximum(0.5 * (d[:-1] + d[1:]), norm.vmin))
        ax.add_collection(lc)
        zoom = raw is not None and bool(path.describe().get("fit_deviation_max")) \
            if hasattr(path, "describe") else False
        bar = fig.colorbar(lc, ax=ax, shrink=0.5 if zoom else 0.7, pad=0.02,
                           anchor=(0.0, 1.0) if zoom else (0.0, 0.5))
        bar.set_label("robot (point $P$): $|d|$ [m]")
        j, label = _worst_d(result)
        ax.plot([x[j]], [y[j]], marker="X", ms=10, color="C3", mec="k", mew=0.6, ls="none",
                zorder=7, label=label)
        step = _nice_step(t[-1] - t[0], 8)
        marks = np.arange(math.ceil(t[0] / step) * step, t[-1] + 1e-9, step)
        idx = np.unique(np.searchsorted(t, marks).clip(0, len(t) - 1))
        ax.plot(x[idx], y[idx], "o", ms=4, color="w", mec="k", mew=0.6, zorder=5, ls="none",
                label=f"robot every {step:g} s")
        # Label the marks that stand apart (2.5 % of the drawing's extent or more).
        span = max(float(np.ptp(np.concatenate([x, px]))),
                   float(np.ptp(np.concatenate([y, py]))), 1e-9)
        last = None
        for i in idx:
            if last is not None and math.hypot(x[i] - x[last], y[i] - y[last]) < 0.025 * span:
                continue
            ax.annotate(f"{t[i]:g} s", (x[i], y[i]), textcoords="offset points",
                        xytext=(4, 4), fontsize=7, zorder=6)
            last = i
    if len(t):
        ax.plot(x[:1], y[:1], "o", color="C3", ms=7, zorder=6, ls="none", label="start")
        ax.plot(x[-1:], y[-1:], "s", color="C1", ms=6, zorder=6, ls="none", label="end")
    else:
        ax.text(0.5, 0.5, "the run stopped before its first sample:\n"
                + textwrap.fill(result.reason, 60), transform=ax.transAxes, ha="center",
                va="center", fontsize=8, color="C3")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("$X$ [m]")
    ax.set_ylabel("$Y$ [m]")
    ax.set_title(style.title("xy", "reference and robot path"))
    if raw is not None and len(t) > 1:
        _fit_zoom(ax, path, raw, px, py, x, y)
    ax.grid(alpha=0.3)
    # Below the axes: a legend inside would cover part of the path or the trace.
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=2, fontsize=8,
              frameon=False)
    fig.tight_layout()
    return style.save(fig, "xy")
