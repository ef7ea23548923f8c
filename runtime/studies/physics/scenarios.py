"""The paths, speeds and cars of the physics study, and the sweep's design.

Paths and initial states are the project's: Section V's circle (``Scenario.paper()``,
q(0) = (0, 1, -0.7328, -0.041)), the sinusoidal path of ``scenarios/sinusoidal.toml``
(curv = 0.15 sin(2 pi s / 15 m), q(0) = (0, -0.8, 0.3, 0)) and the closed track of
``examples/data/track.csv`` as ``scenarios/csv_track.toml`` builds it (smoothing 1 m,
q(0) = (0, 0.5, 0.1, 0)); the speed reference is a constant ``v1*`` from rest.  The
true robot is the paper's (m = I = 1, l = 1.3, r = 0.4, I_s = 0.05).

The sweep (:func:`design`): friction ``mu`` in :data:`MU`, speed ``v1*`` in
:data:`SPEEDS`, the steering stop at :data:`BETA_LIMIT` or none, on every path.
Without sensor noise the full factorial (4 x 3 x 2 = 24 runs per path and
controller); with the comparison's noise only with the stop (the car as built:
4 x 3 = 12), so 36 MuJoCo runs per path and controller.  The project's own plant
has neither friction nor a stop: it runs every speed with and without noise (6 per
path and controller), the reference each MuJoCo row is read against.  Every run:
20 s, the comparison's actuator limit (2 N m per channel, known to every controller).
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
from pathlib import Path

from runtime.sim.mujoco_car import CarOptions
from runtime.sim.scenario import Scenario, SpeedProfile, scenario_from_dict
from runtime.studies.compare.cases import NOISE_SIGMA, TORQUE_LIMIT

#: The sweep's factors.
MU = (1.0, 0.6, 0.3, 0.15)
SPEEDS = (1.0, 3.0, 5.0)
BETA_LIMIT = 0.6
#: Run length and start of the late window [s].
T_FINAL, T_LATE = 20.0, 10.0
#: The physics step of the sweep [s]: the car's default, two per 1 ms control period
#: (the halving check is in :mod:`.convergence`).
TIMESTEP = CarOptions().timestep
#: Seed of the sensor noise: the same draws for every controller, engine and setting.
SEED = 0
#: The track of examples/ (relative to the repository root).
TRACK_CSV = Path("examples") / "data" / "track.csv"
PATHS = ("circle", "sinusoidal", "track")


def repository_root() -> Path:
    return Path(__file__).resolve().parents[3]


@functools.cache
def base_scenario(name: str) -> Scenario:
    """The path, initial state, robot and controller parameters of ``name``."""
    if name == "circle":
        return Scenario.paper()
    if name == "sinusoidal":
        return scenario_from_dict({
            "name": "sinusoidal",
            "path": {"type": "sinusoidal", "amplitude": 0.15, "wavelength": 15.0},
            "speed": {"v": 1.0}, "initial": {"q": [0.0, -0.8, 0.3, 0.0]},
            "controller": {"preset": "paper"}, "integration": {"t_final": T_FINAL}})
    if name == "track":
        file = repository_root() / TRACK_CSV
        if not file.is_file():
            raise ValueError(f"track: {file} not found (the study reads the CSV track of "
                             "examples/data/; run it from a clone of the repository)")
        return scenario_from_dict({
            "name": "track",
            "path": {"type": "csv", "file": str(file), "closed": True, "smoothing": 1.0},
            "speed": {"v": 1.0}, "initial": {"q": [0.0, 0.5, 0.1, 0.0]},
            "controller": {"preset": "paper"}, "integration": {"t_final": T_FINAL}})
    raise ValueError(f"scenario={name!r}: must be one of {list(PATHS)}")


def scenario(name: str, v1_ref: float) -> Scenario:
    """``name`` at the constant speed reference ``v1_ref`` [m/s]."""
    return base_scenario(name).replace(speed=SpeedProfile(v=v1_ref))


@functools.cache
def curvature_max(name: str) -> float:
    """The largest |curv| of the path (1/R of its sharpest corner)."""
    return 1.0 / base_scenario(name).path.path.R


@dataclasses.dataclass(frozen=True)
class Run:
    """One run of the sweep: which engine, controller, path and setting."""

    engine: str  # "mujoco" or "plant"
    controller: str
    scenario: str
    v1_ref: float
    noise: bool
    mu: float | None = None
    beta_limit: float | None = None

    def car(self, timestep: float = TIMESTEP) -> CarOptions:
        if self.engine != "mujoco":
            raise ValueError(f"engine={self.engine!r}: only a MuJoCo run has a car")
        return CarOptions(mu=self.mu, steer_limit=self.beta_limit, timestep=timestep)

    @property
    def tau_max(self) -> tuple[float, float]:
        return TORQUE_LIMIT

    @property
    def noise_sigma(self) -> tuple[float, ...] | None:
        return NOISE_SIGMA if self.noise else None

    @property
    def key(self) -> str:
        lim = "none" if self.beta_limit is None else f"{self.beta_limit:g}"
        mu = "-" if self.mu is None else f"{self.mu:g}"
        return (f"{self.engine}/{self.controller}/{self.scenario}/mu{mu}/v{self.v1_ref:g}/"
                f"stop{lim}/{'noise' if self.noise else 'clean'}")


def design(controllers, paths=PATHS, mu=MU, speeds=SPEEDS, quick: bool = False) -> list[Run]:
    """The runs of the sweep (module docstring); ``quick``: the circle at mu in {1, 0.3},
    3 m/s, with the stop, no noise, and the plant at 3 m/s (a smoke test)."""
    runs = []
    if quick:
        paths, mu, speeds = ("circle",), (1.0, 0.3), (3.0,)
    for ctrl, path in itertools.product(controllers, paths):
        for v in speeds:
            runs.append(Run("plant", ctrl, path, v, noise=False))
            if not quick:
                runs.append(Run("plant", ctrl, path, v, noise=True))
            for m in mu:
                for lim in ((BETA_LIMIT,) if quick else (BETA_LIMIT, None)):
                    runs.append(Run("mujoco", ctrl, path, v, noise=False, mu=m, beta_limit=lim))
                if not quick:
                    runs.append(Run("mujoco", ctrl, path, v, noise=True, mu=m,
                                    beta_limit=BETA_LIMIT))
    return runs

