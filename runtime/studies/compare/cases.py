"""The scenarios of the comparison, the same for every controller.

Paths and initial states are those of the project's scenarios: Section V's circle
(``Scenario.paper()``), ``scenarios/sinusoidal.toml`` and ``scenarios/waypoints.toml``
(rebuilt here from the same values, so the comparison needs no files).  Every
case runs the controllers every ``Ts = 1 ms`` (zero-order hold; the MPC updates
at its own slower rate inside that) and integrates the plant by RK4 at
``Ts / substeps``.

Corners of the parameter box: l in {0.8, 1.4}, r in {0.2, 0.6}, m, I in {0.5, 2}
(x0.5 and x2 of the paper's 1).  The full product is 16 robots; the comparison
runs the half fraction 2^(4-1) with ``I`` at the level of the product ``l r m``
(signs), a resolution-IV design: each parameter at both ends four times, main
effects not confounded with each other or with two-factor interactions.  The
nominal model of the peers sits at the centre of the box (l = 1.1, r = 0.4,
m = I = 1.25).
"""

from __future__ import annotations

import dataclasses
import itertools
import math

from runtime.sim.plant import RobotParams
from runtime.sim.scenario import Scenario, scenario_from_dict

#: Noise of the "noise" cases: (s, d, theta, beta, v1, v2) standard deviations
#: [m, m, rad, rad, m/s, rad/s], redrawn every sample: the robustness campaign's
#: unit noise (k = 1, docs/robustness.md), at which the paper's law still keeps its ball.
NOISE_SIGMA = (0.01, 0.01, 0.01, 0.01, 0.01, 0.01)
#: Torque limit of the "limited" cases [N m]: (drive, steering).
TORQUE_LIMIT = (2.0, 2.0)
#: Start of the late window [s] (after the transient; Section V settles within 1.1 s).
T_LATE = 10.0


@dataclasses.dataclass(frozen=True)
class Case:
    """One scenario of the comparison.

    ``scenario`` carries the path, speed profile, initial state, the true robot
    (used only by the plant) and the paper's controller parameters (the knowledge
    every controller gets); its ``integration`` section is not used.
    """

    name: str
    scenario: Scenario
    t_final: float = 20.0
    Ts: float = 1e-3
    substeps: int = 4
    noise_sigma: tuple[float, ...] | None = None
    tau_max: tuple[float, float] = (math.inf, math.inf)
    seed: int = 0
    t_late: float = T_LATE
    group: str = "path"
    description: str = ""


def _sinusoidal() -> Scenario:
    return scenario_from_dict({
        "name": "sinusoidal",
        "path": {"type": "sinusoidal", "amplitude": 0.15, "wavelength": 15.0},
        "speed": {"profile": "ramp", "v": 1.0, "v_end": 2.5, "t_start": 2.0, "duration": 4.0},
        "initial": {"q": [0.0, -0.8, 0.3, 0.0]},
        "controller": {"preset": "paper"},
        "integration": {"t_final": 20.0}})


def _waypoints() -> Scenario:
    return scenario_from_dict({
        "name": "waypoints",
        "path": {"type": "waypoints", "points": [[0.0, 0.0], [8.0, 3.0], [16.0, -2.0],
                                                 [24.0, 4.0], [32.0, 0.0], [40.0, 2.0]]},
        "speed": {"v": 2.0},
        "initial": {"q": [0.0, 0.5, 0.2, 0.0]},
        "controller": {"preset": "paper"},
        "integration": {"t_final": 30.0}})


def corner_robots() -> list[tuple[str, RobotParams]]:
    """The 8 robots of the half fraction (module docstring), with short names."""
    out = []
    for sl, sr, sm in itertools.product((-1, 1), repeat=3):
        si = sl * sr * sm
        robot = RobotParams(l=(0.8, 1.4)[sl > 0], r=(0.2, 0.6)[sr > 0], m=(0.5, 2.0)[sm > 0],
                            I=(0.5, 2.0)[si > 0])
        name = (f"l{robot.l:g}_r{robot.r:g}_m{robot.m:g}_I{robot.I:g}")
        out.append((name, robot))
    return out


def cases(quick: bool = False) -> list[Case]:
    """Every case of ``make compare`` (``quick``: the nominal circle only, 8 s)."""
    circle = Scenario.paper()
    if quick:
        return [Case("circle", circle, t_final=8.0, t_late=4.0,
                     description="Section V circle, paper robot")]
    out = [
        Case("circle", circle, description="Section V: circle R = 5 m, 3 m/s, q(0) = "
             "(0, 1, -0.7328, -0.041), paper robot (l = 1.3, r = 0.4, m = I = 1)"),
        Case("sinusoidal", _sinusoidal(), description="curv = 0.15 sin(2 pi s / 15 m), "
             "speed ramp 1 -> 2.5 m/s, q(0) = (0, -0.8, 0.3, 0), paper robot"),
        Case("waypoints", _waypoints(), t_final=30.0, description="quintic spline through "
             "6 waypoints at 2 m/s, q(0) = (0, 0.5, 0.2, 0), paper robot; ends at the end"),
        Case("circle_noise", circle, noise_sigma=NOISE_SIGMA, group="uncertainty",
             description="Section V circle, noise sigma = 1 cm / 0.01 rad / 1 cm/s / "
             "0.01 rad/s on (s, d, theta, beta, v1, v2), every sample"),
        Case("sinusoidal_noise", _sinusoidal(), noise_sigma=NOISE_SIGMA, group="uncertainty",
             description="sinusoidal path with the same noise (s-noise acts via curv(s))"),
        Case("circle_limit", circle, tau_max=TORQUE_LIMIT, group="uncertainty",
             description=f"Section V circle, |tau_i| <= {TORQUE_LIMIT[0]:g} N m"),
    ]
    for name, robot in corner_robots():
        out.append(Case(f"circle_{name}", circle.replace(robot=robot), group="corner",
                        description=f"Section V circle, robot at a corner: {name}"))
    return out
