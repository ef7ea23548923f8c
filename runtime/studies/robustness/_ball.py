"""The target set of the tracking errors and the error metrics every part reports."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from runtime.sim.rollout import CurvatureFamily


@dataclasses.dataclass(frozen=True, kw_only=True)
class Ball:
    """Target set of the tracking errors: ``|d| <= d``, ``|theta| <= theta``,
    ``|u1 - v1*| <= u1``.

    The default (5 cm, 0.05 rad, 5 cm/s) is the paper scenario's steady-state
    error (|d| = 5.36 mm at |b - b0| = 0.14) scaled to the largest mismatch of the
    sampled robots (|b - b0| <= 0.34, x2.4: ~13 mm) with a further ~4x margin;
    theta and u1 - v1* settle far below it (1e-9 rad, 3e-8 m/s).
    """

    d: float = 0.05
    theta: float = 0.05
    u1: float = 0.05

    def __post_init__(self) -> None:
        for name in ("d", "theta", "u1"):
            v = getattr(self, name)
            if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v)
                                           and v > 0):
                raise ValueError(f"ball.{name}={v!r}: must be finite and > 0")

    def inside(self, d, theta, u1_err) -> np.ndarray:
        return ((np.abs(d) <= self.d) & (np.abs(theta) <= self.theta)
                & (np.abs(u1_err) <= self.u1))


def u1_error(d, theta, v1, curv, v1_ref):
    """``u1 - v1*`` with ``u1 = v1 cos(theta) / (1 - curv d)``, the speed along the path."""
    return np.asarray(v1) * np.cos(theta) / (1.0 - np.asarray(curv) * d) - v1_ref


def time_to_ball(t: np.ndarray, inside: np.ndarray) -> float:
    """First time after which ``inside`` holds to the end (NaN if it does not at the end)."""
    if len(inside) == 0 or not inside[-1]:
        return math.nan
    out = np.flatnonzero(~inside)
    return 0.0 if out.size == 0 else float(t[out[-1] + 1])


def _curv(path: CurvatureFamily, s):
    return path.k0 + path.a * np.sin(2 * math.pi * np.asarray(s) / path.wavelength)


def _curv_jet(path: CurvatureFamily, s: np.ndarray) -> np.ndarray:
    """``(curv, curv', curv'', curv''')`` at ``s`` (rows), the controller's path input."""
    w = 2 * math.pi / path.wavelength
    sn, cs = np.sin(w * s), np.cos(w * s)
    a = path.a
    return np.stack([path.k0 + a * sn, a * w * cs, -a * w**2 * sn, -a * w**3 * cs], axis=-1)


def error_metrics(t, d, theta, v1, u1e, v1_ref, ball: Ball, window: float) -> dict:
    """Final and late-window (``t >= t_end - window``) errors, time to the ball."""
    late = t >= t[-1] - window
    return {
        "final_abs_d": float(abs(d[-1])), "final_abs_theta": float(abs(theta[-1])),
        "final_abs_u1_error": float(abs(u1e[-1])),
        "final_abs_v1_error": float(abs(v1[-1] - v1_ref)),
        "late_max_abs_d": float(np.abs(d[late]).max()),
        "late_max_abs_theta": float(np.abs(theta[late]).max()),
        "late_max_abs_u1_error": float(np.abs(u1e[late]).max()),
        "late_max_abs_v1_error": float(np.abs(v1[late] - v1_ref).max()),
        "time_to_ball": time_to_ball(t, ball.inside(d, theta, u1e)),
    }
