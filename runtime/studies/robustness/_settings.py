"""Campaign settings: the two paths, the sweep effects, :class:`Campaign` (full and quick)."""

from __future__ import annotations

import dataclasses
import enum
import math

from runtime.sim.rollout import CurvatureFamily
from runtime.studies.robustness._ball import Ball

#: The paper's circle (R = 5 m, ccw) and the varying-curvature path of the campaign:
#: curv = 0.15 sin(2 pi s / 15 m), so |curv| <= 0.15 < 1/R for the controller's R = 5 m
#: (the same tube as the circle; 1 - curv d >= 0.25 inside it).
CIRCLE = CurvatureFamily(k0=0.2)
SINE = CurvatureFamily(k0=0.0, a=0.15, wavelength=15.0)


class Effect(enum.StrEnum):
    """Non-parametric uncertainties of the Python-loop sweeps (part 2)."""

    DISTURBANCE = "disturbance"
    FRICTION = "friction"
    NOISE = "noise"
    NOISE_SINE = "noise_sine"  #: the noise sweep on the varying-curvature path
    SATURATION = "saturation"
    SAMPLING = "sampling"


#: Parameters of the design sweeps (part 3).
DESIGN_PARAMS = ("delta2", "b0", "c0", "delta1", "l")


@dataclasses.dataclass(frozen=True, kw_only=True)
class Campaign:
    """Sizes of every part; :meth:`full` is ``make robustness``, :meth:`quick` the test's."""

    n_paper_ic: int  #: Monte Carlo runs from the paper's initial state (circle)
    n_domain: int  #: runs with sampled initial states, on each path
    record_interval: float  #: output grid of the reference runs (parts 1, 3, 4) [s]
    mc_t_final: float
    window: float  #: late window of the "steady-state" metrics [s]
    n_dt_check: int  #: completed runs re-run at tolerances ten times tighter
    n_refine: int  #: solver failures re-run at tolerances a hundred times tighter
    sweep_t_final: float
    saturation_t_final: float  #: longer: a low torque limit slows the transient down
    sweep_window: float
    sweep_Ts: float  #: controller period of the Python-loop sweeps
    sizes: dict  #: Effect -> sizes, in order of growing severity
    design: dict  #: name in DESIGN_PARAMS -> values
    design_t_final: float
    long_t_final: float
    long_chunk: float
    ball: Ball = Ball()
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("n_paper_ic", "n_domain", "n_dt_check", "n_refine", "seed"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ValueError(f"{name}={v!r}: must be an integer >= 0")
        for name in ("record_interval", "mc_t_final", "window", "sweep_t_final",
                     "saturation_t_final", "sweep_window", "sweep_Ts", "design_t_final",
                     "long_t_final", "long_chunk"):
            v = getattr(self, name)
            if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v)
                                           and v > 0):
                raise ValueError(f"{name}={v!r}: must be finite and > 0")
        if self.window > self.mc_t_final or self.sweep_window > self.sweep_t_final:
            raise ValueError("window, sweep_window: must not exceed mc_t_final, sweep_t_final")
        if self.long_chunk > self.long_t_final:
            raise ValueError(f"long_chunk={self.long_chunk!r}: must be <= long_t_final")
        object.__setattr__(self, "sizes", {_effect(k): list(v) for k, v in self.sizes.items()})
        for k in self.design:
            if k not in DESIGN_PARAMS:
                raise ValueError(f"design parameter {k!r}: must be one of {DESIGN_PARAMS}")
        if not isinstance(self.ball, Ball):
            raise ValueError(f"ball={self.ball!r}: must be a Ball")

    @classmethod
    def full(cls, seed: int = 0) -> Campaign:
        return cls(
            n_paper_ic=100, n_domain=200, record_interval=1e-3, mc_t_final=20.0, window=5.0,
            n_dt_check=16, n_refine=24,
            sweep_t_final=10.0, saturation_t_final=20.0, sweep_window=5.0, sweep_Ts=2e-5,
            sizes={
                "disturbance": [0, 0.1, 0.3, 1, 3, 10, 15, 20, 30, 100, 300],
                "friction": [0, 0.1, 0.3, 1, 3, 5, 7, 10, 30, 100],
                "noise": [0, 0.01, 0.03, 0.1, 0.3, 1, 2, 3, 10],
                "noise_sine": [0, 0.01, 0.03, 0.1, 0.3, 1, 2, 3, 10],
                "saturation": [math.inf, 1000, 300, 100, 30, 10, 3, 1, 0.3, 0.2, 0.1],
                "sampling": [2e-5, 3e-5, 4e-5, 5e-5, 1e-4, 2e-4, 5e-4, 1e-3, 1.25e-3,
                             1.5e-3, 1.75e-3, 2e-3, 5e-3, 1e-2, 2e-2, 5e-2],
            },
            design={"delta2": [0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0],
                    "b0": [0.72, 0.769, 0.82, 0.87, 0.91, 0.97, 1.07, 1.17, 1.24],
                    "c0": [1.7, 2.0, 2.25, 2.5, 3.0, 3.5, 4.0, 4.5, 4.9],
                    "delta1": [0.03, 0.1, 0.3, 1.0],
                    "l": [0.8, 0.9, 1.0, 1.1, 1.2, 1.3, 1.4]},
            design_t_final=20.0, long_t_final=600.0, long_chunk=10.0, seed=seed)

    @classmethod
    def quick(cls, seed: int = 1) -> Campaign:
        """The test's campaign.  Its seed (1) draws domain states that the reference
        integrator settles or gives up on within seconds; seed 0's first varying-curvature
        state completes only after ~2e5 steps (minutes), fine for a campaign, not a test."""
        return cls(
            n_paper_ic=2, n_domain=3, record_interval=1e-3, mc_t_final=2.5, window=1.0,
            n_dt_check=1, n_refine=1,
            sweep_t_final=2.0, saturation_t_final=2.0, sweep_window=1.0, sweep_Ts=2e-5,
            sizes={"disturbance": [0, 10], "friction": [0, 10], "noise": [0, 1],
                   "noise_sine": [0, 1], "saturation": [math.inf, 10],
                   "sampling": [2e-5, 1e-3, 1e-2]},
            design={"delta2": [0.5], "b0": [0.769], "c0": [2.5], "delta1": [1.0],
                    "l": [1.0]},
            design_t_final=3.0, long_t_final=20.0, long_chunk=5.0, seed=seed)


def _effect(value) -> Effect:
    try:
        return Effect(value)
    except ValueError:
        raise ValueError(f"effect={value!r}: must be one of {[e.value for e in Effect]}"
                         ) from None
