"""The scenarios of the comparison, the same for every controller.

Paths and initial states are those of the project's scenarios: Section V's circle
(``Scenario.paper()``), ``scenarios/sinusoidal.toml`` and ``scenarios/waypoints.toml``
(rebuilt here from the same values, the waypoint case one metre into its path:
:data:`WAYPOINTS_S0`; so the comparison needs no files).  Every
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

Beyond the ideal (issue 20): a **load shift** (the wheelbase of the true robot steps
by -10 % at mid-run, 1.3 -> 1.17 m, inside the known interval; plant only), an
unmodelled first-order **steering actuator** (time constant :data:`STEER_LAG`) and
**far starts** (:func:`far_start_cases`: initial states sampled over the domain and
robots over the parameter box, every controller told the actuator limit
:data:`FAR_TORQUE_LIMIT`).
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np

from runtime.sim.plant import RobotParams
from runtime.sim.scenario import InitialState, Scenario, SpeedProfile, scenario_from_dict

#: Noise of the "noise" cases: (s, d, theta, beta, v1, v2) standard deviations
#: [m, m, rad, rad, m/s, rad/s], redrawn every sample: the robustness campaign's
#: unit noise (k = 1, docs/robustness.md), at which the paper's law still keeps its ball.
NOISE_SIGMA = (0.01, 0.01, 0.01, 0.01, 0.01, 0.01)
#: Torque limit of the "limited" cases [N m]: (drive, steering).
TORQUE_LIMIT = (2.0, 2.0)
#: Start of the late window [s] (after the transient; Section V settles within 1.1 s).
T_LATE = 10.0
#: Load shift: time [s] and relative change of the true wheelbase (plant only).
SHIFT_TIME, SHIFT_FACTOR = 15.0, 0.9
#: Time constant [s] of the unmodelled steering actuator (first-order lag of the torque):
#: a geared servo whose current loop is not ideal; 20 ms is 2.5x the period of the
#: peers' 5 Hz steering loop, so it is felt but does not destabilise a PD tuned without it.
STEER_LAG = 0.02
#: Arc length the waypoint case starts at [m]. The toml's s(0) = 0 puts the robot on
#: the open path's first end: a controller whose first torque is negative (the robot at
#: rest, v1 = 0) backs up by a fraction of a micrometre and the run "leaves the domain"
#: at t = Ts (s < 0, where the path and its curvature are not defined), a verdict on the
#: start rather than on the tracking. One metre in, the same for every controller.
WAYPOINTS_S0 = 1.0
#: Far starts: runs per path, horizon [s], the actuator limit every controller is told
#: [N m] (as the sampled-data campaign's, docs/robustness.md), the seed.
FAR_RUNS_PER_PATH, FAR_T_FINAL, FAR_TORQUE_LIMIT, FAR_SEED = 100, 10.0, (100.0, 100.0), 20
#: Far starts: the box of initial states (|d(0)| <= 0.8 R, |theta(0)|, |beta(0)| <= 1.2
#: rad: the robustness campaign's domain strata) and the speed reference [m/s].
FAR_D0, FAR_ANGLE0, FAR_SPEED = 0.8, 1.2, 3.0
#: Far starts: a run is in the ball if it is inside for the whole last second.
FAR_BALL_WINDOW = 1.0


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
    robot_change: tuple[float, RobotParams] | None = None
    steer_lag: float | None = None
    t_event: float | None = None

    def __post_init__(self) -> None:
        if self.steer_lag is not None and not (math.isfinite(self.steer_lag)
                                               and self.steer_lag > 0):
            raise ValueError(f"steer_lag={self.steer_lag!r}: must be None or a time "
                             "constant > 0 [s]")
        if self.robot_change is not None:
            t, robot = self.robot_change
            if not (isinstance(robot, RobotParams) and 0 < t < self.t_final):
                raise ValueError(f"robot_change={self.robot_change!r}: must be (t, "
                                 f"RobotParams) with 0 < t < t_final = {self.t_final}")


def _sinusoidal() -> Scenario:
    return scenario_from_dict({
        "name": "sinusoidal",
        "path": {"type": "sinusoidal", "amplitude": 0.15, "wavelength": 15.0},
        "speed": {"profile": "ramp", "v": 1.0, "v_end": 2.5, "t_start": 2.0, "duration": 4.0},
        "initial": {"q": [0.0, -0.8, 0.3, 0.0]},
        "controller": {"preset": "paper"},
        "integration": {"t_final": 20.0}})


def _waypoints() -> Scenario:
    """``scenarios/waypoints.toml`` started :data:`WAYPOINTS_S0` into the path."""
    return scenario_from_dict({
        "name": "waypoints",
        "path": {"type": "waypoints", "points": [[0.0, 0.0], [8.0, 3.0], [16.0, -2.0],
                                                 [24.0, 4.0], [32.0, 0.0], [40.0, 2.0]]},
        "speed": {"v": 2.0},
        "initial": {"q": [WAYPOINTS_S0, 0.5, 0.2, 0.0]},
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
             "6 waypoints at 2 m/s, q(0) = (1 m, 0.5, 0.2, 0) (one metre into the path), paper "
             "robot; ends at the end"),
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
    paper = circle.robot
    shifted = dataclasses.replace(paper, l=round(SHIFT_FACTOR * paper.l, 12))
    out += [
        Case("circle_load_shift", circle, t_final=30.0, t_late=SHIFT_TIME + 10.0,
             robot_change=(SHIFT_TIME, shifted), t_event=SHIFT_TIME, group="beyond",
             description=f"Section V circle, 30 s; at t = {SHIFT_TIME:g} s the true wheelbase "
             f"steps from {paper.l:g} to {shifted.l:g} m (a load shift, plant only); late "
             f"window t >= {SHIFT_TIME + 10:g} s"),
        Case("circle_steer_lag", circle, steer_lag=STEER_LAG, group="beyond",
             description=f"Section V circle, an unmodelled first-order steering actuator "
             f"(time constant {STEER_LAG * 1e3:g} ms) between demanded and applied torque"),
        Case("sinusoidal_steer_lag", _sinusoidal(), steer_lag=STEER_LAG, group="beyond",
             description="sinusoidal path with the same steering actuator"),
    ]
    return out


def far_start_cases(runs_per_path: int = FAR_RUNS_PER_PATH, seed: int = FAR_SEED,
                    t_final: float = FAR_T_FINAL) -> list[Case]:
    """Initial states far from the path: ``runs_per_path`` on the circle and as many on the
    sinusoidal path (``curv = 0.15 sin(2 pi s / 15 m)``, the same tube R = 5 m).

    One ``numpy.random.default_rng(seed)`` draws per run, in this order: the true robot
    uniform in the known box (l, r, m, I, I_s in [0.8, 1.4], [0.2, 0.6], [0.5, 2],
    [0.5, 2], [0.025, 0.1]), s(0) in [0, 15) m (the sinusoidal path only), d(0) in
    [-0.8 R, 0.8 R], theta(0), beta(0) in [-1.2, 1.2] rad; v(0) = 0, v1* = 3 m/s, every
    controller told the actuator limit :data:`FAR_TORQUE_LIMIT`.  The same cases for
    every controller.
    """
    rng = np.random.default_rng(seed)
    p = Scenario.paper().controller
    base = {"circle": Scenario.paper(),
            "sinusoidal": scenario_from_dict({
                "name": "far_sinusoidal",
                "path": {"type": "sinusoidal", "amplitude": 0.15, "wavelength": 15.0},
                "speed": {"v": FAR_SPEED}, "initial": {"q": [0.0, 0.0, 0.0, 0.0]},
                "controller": {"preset": "paper", "R": p.R}, "integration": {"t_final": 20.0}})}
    out = []
    for path_name, sc in base.items():
        sc = sc.replace(speed=SpeedProfile(v=FAR_SPEED))
        for i in range(runs_per_path):
            u = lambda lo, hi: float(rng.uniform(lo, hi))  # noqa: E731
            robot = RobotParams(l=u(p.l_min, p.l_max), r=u(p.r_min, p.r_max),
                                m=u(0.5, 2.0), I=u(0.5, 2.0), I_s=u(p.Is_min, p.Is_max))
            s0 = u(0.0, 15.0) if path_name == "sinusoidal" else 0.0
            R = sc.controller.R
            q0 = (s0, u(-FAR_D0 * R, FAR_D0 * R), u(-FAR_ANGLE0, FAR_ANGLE0),
                  u(-FAR_ANGLE0, FAR_ANGLE0))
            out.append(Case(f"far_{path_name}_{i:03d}",
                            sc.replace(robot=robot, initial=InitialState(q=q0)),
                            t_final=t_final, t_late=t_final - FAR_BALL_WINDOW,
                            tau_max=FAR_TORQUE_LIMIT, group="far_start",
                            description=f"far start on the {path_name} path: q(0) = "
                            f"({', '.join(f'{x:.3g}' for x in q0)}), robot l = {robot.l:.3g},"
                            f" r = {robot.r:.3g}, m = {robot.m:.3g}, I = {robot.I:.3g}, "
                            f"I_s = {robot.I_s:.3g}"))
    return out
