"""What the MuJoCo car adds to :class:`~runtime.sim.plant.RobotParams`: the options of the build.

The paper's model is planar; a physics engine needs what the paper leaves out: where
the weight sits (the driven front wheel needs a load to push), the height of the
centre of mass, the rear track, the wheels' own masses, the ground's friction, the
steering stop, and the engine's own step and contact stiffness.  Every one of them
is a field here with its default and the reason for it; :func:`.car_mjcf` turns
``RobotParams`` + ``CarOptions`` into MJCF.
"""

from __future__ import annotations

import dataclasses
import enum
import math


class Integrator(enum.Enum):
    """MuJoCo's time integrator (``<option integrator=...>``)."""

    EULER = "Euler"  #: semi-implicit Euler, MuJoCo's default
    IMPLICITFAST = "implicitfast"  #: implicit in the velocity-dependent forces, no Coriolis
    RK4 = "RK4"  #: fourth-order Runge-Kutta (four evaluations per step)


@dataclasses.dataclass(frozen=True, kw_only=True)
class CarOptions:
    """Build options of the MuJoCo car (the robot itself is a :class:`RobotParams`).

    Parameters
    ----------
    mu : float
        Coulomb friction coefficient of the tyre-ground contact, > 0 (MuJoCo takes
        the larger of the two geoms' coefficients; ground and wheels both get ``mu``).
    steer_limit : float or None
        Mechanical stop of the steering hinge, ``|beta| <= steer_limit`` [rad], in
        (0, pi/2); ``None``: no stop (the paper's model; the run ends where the
        paper's domain |beta| < pi/2 does).
    timestep : float
        MuJoCo's physics step [s], in (0, 1e-3]: the controller period must be a
        whole number of steps.  Default 0.5 ms, two per 1 kHz control period (the
        physics study halves it to check the figures it reports).
    front_load : float
        Share of the weight the front wheel carries at rest, in (0, 1): the centre
        of mass sits ``front_load * l`` ahead of P.  The paper's model puts the mass
        at P, which leaves a driven front wheel without load (it could not push);
        0.5 by default.  It adds ``m a psi_dot^2`` (``a`` the offset) to the drive
        channel, a Coriolis force the paper's law treats as unknown dynamics.
    com_height : float or None
        Height of the chassis' centre of mass above the ground [m], >= 0; ``None``:
        half the wheel radius (a chassis slung between the wheels).  Traction at the
        ground and the centre of mass above it shift the load between the wheels
        (a hard launch lifts the front wheel); at 0 nothing shifts, the planar
        model's assumption.
    track : float
        Rear track width [m], > 0: the two passive rear wheels sit at +-track/2 on
        the rear axle, P (the rear-axle midpoint) between them.
    wheel_mass_fraction : float
        Mass of each wheel as a share of ``m``, in (0, 0.2): a thin disc of radius
        r, so its spin inertia is ``m_w r^2 / 2``; the three spins add about
        ``1.5 * wheel_mass_fraction * m`` to the mass the drive accelerates.
    fork_mass_fraction : float
        Mass of the steering fork (without its wheel) as a share of ``m``, in (0, 0.2).
    contact_timeconst : float
        Time constant of the soft contact (MuJoCo ``solref``) [s], > 0; MuJoCo wants
        it at least twice the step.  Smaller is stiffer (less creep below the
        friction cone, less sinking).
    contact_dampratio : float
        Damping ratio of the soft contact, > 0 (1: critical).
    drive_no_load_speed : float or None
        The drive motor's no-load speed as a tread speed ``omega r`` [m/s], > 0; the
        torque it can deliver falls linearly from its stall torque (the actuator
        limit) at rest to zero there, as a DC motor's does (braking keeps the full
        torque).  Without it an ideal torque source spins a slipping wheel of 1 %
        of the robot's mass to thousands of rad/s.  ``None``: an ideal torque
        source; default 10 m/s, twice the fastest speed reference of the study.
    integrator : Integrator
        MuJoCo's integrator.
    solver_iterations : int
        Iterations of MuJoCo's Newton constraint solver, >= 1.
    """

    mu: float = 1.0
    steer_limit: float | None = None
    timestep: float = 5e-4
    front_load: float = 0.5
    com_height: float | None = None
    track: float = 0.8
    wheel_mass_fraction: float = 0.01
    fork_mass_fraction: float = 0.01
    contact_timeconst: float = 0.005
    contact_dampratio: float = 1.0
    drive_no_load_speed: float | None = 10.0
    integrator: Integrator = Integrator.IMPLICITFAST
    solver_iterations: int = 50

    def __post_init__(self) -> None:
        problems = []

        def real(name, lo, hi, lo_open=True, hi_open=True):
            x = getattr(self, name)
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                problems.append(f"{name}={x!r}: must be a finite real number")
                return
            object.__setattr__(self, name, float(x))
            ok_lo = x > lo if lo_open else x >= lo
            ok_hi = x < hi if hi_open else x <= hi
            if not (ok_lo and ok_hi):
                problems.append(f"{name}={x!r}: must be in {'(' if lo_open else '['}{lo:g}, "
                                f"{hi:g}{')' if hi_open else ']'}")

        real("mu", 0.0, math.inf)
        real("timestep", 0.0, 1e-3, hi_open=False)
        real("front_load", 0.0, 1.0)
        real("track", 0.0, math.inf)
        real("wheel_mass_fraction", 0.0, 0.2)
        real("fork_mass_fraction", 0.0, 0.2)
        real("contact_timeconst", 0.0, math.inf)
        real("contact_dampratio", 0.0, math.inf)
        if self.steer_limit is not None:
            real("steer_limit", 0.0, math.pi / 2)
        if self.drive_no_load_speed is not None:
            real("drive_no_load_speed", 0.0, math.inf)
        if self.com_height is not None:
            real("com_height", 0.0, math.inf, lo_open=False)
        if not isinstance(self.integrator, Integrator):
            problems.append(f"integrator={self.integrator!r}: must be one of "
                            f"{[i.name for i in Integrator]}")
        it = self.solver_iterations
        if isinstance(it, bool) or not isinstance(it, int) or it < 1:
            problems.append(f"solver_iterations={it!r}: must be an integer >= 1")
        if (not problems and self.contact_timeconst < 2 * self.timestep):
            problems.append(f"contact_timeconst={self.contact_timeconst!r}: must be at least "
                            f"twice the timestep ({2 * self.timestep:g} s; MuJoCo's soft "
                            "contact is not resolved below that)")
        if problems:
            raise ValueError("; ".join(problems))

    def replace(self, **changes) -> CarOptions:
        """A copy with ``changes`` (validated again)."""
        return dataclasses.replace(self, **changes)
