"""The paper's robot as MJCF, written from :class:`~runtime.sim.plant.RobotParams`.

No XML file is maintained by hand: :func:`car_mjcf` writes the model from the true
parameters and the :class:`~._options.CarOptions`, and :func:`mass_layout` holds the
arithmetic that makes MuJoCo's bodies add up to the paper's robot.

The bodies (a tricycle: the paper's Figure 1 with its one front wheel, and two rear
wheels so that it stands):

* ``chassis`` -- a free body whose frame origin is P (the rear-axle midpoint) at
  axle height ``r``, x forward along PF, z up;
* ``rear_left``, ``rear_right`` -- passive wheels on hinges about the body's y axis
  at ``(0, +-track/2, 0)``;
* ``fork`` -- the steering body at F = ``(l, 0, 0)`` on the hinge ``steer`` about z
  (beta, positive to the left as in the paper), with its stop if any;
* ``front_wheel`` -- the driven wheel on the hinge ``drive`` about the fork's y axis.

Every wheel's collision shape is a sphere of radius ``r`` (the rear wheels'
too, so that the chassis stays level): a single contact point below the hub, so
steering about the vertical axis through it meets no scrub torque (the paper's
model has none) and rolling needs no special contact.  Wheels touch only the
ground.

Mass and inertia (:func:`mass_layout`): the total mass is ``m``; the yaw inertia of
everything about the vertical axis through P is ``I + I_s``, of which ``I_s`` is the
steered assembly's (fork and front wheel) own yaw inertia about the steering axis:
this is the paper's kinetic energy ``1/2 m |v_P|^2 + 1/2 I psi_dot^2 + 1/2 I_s
(psi_dot + beta_dot)^2`` with no lateral slip at P (docs/plant.md).  Two things are
not in the paper's model and cannot be left out of a physical one: the centre of
mass sits ``front_load * l`` ahead of P (so the driven wheel carries load), and the
wheels spin with inertia ``m_w r^2 / 2``.

Actuators (the paper's ``tau`` as its model defines it, ``B = diag[1/(r cos beta),
1]``): ``drive`` is a torque ``tau1`` on the front wheel's axle (its reaction on the
fork), so the tyre pushes with ``tau1 / r`` along the wheel when it neither slips
nor accelerates its own spin; ``steer`` is a torque ``tau2`` on the steering hinge,
``+tau2`` on the fork and ``-tau2`` on the chassis.  Both are unlimited in MuJoCo:
the loop applies the actuator limit, so that demand and applied torque are both known.
"""

from __future__ import annotations

import dataclasses
import math
import xml.etree.ElementTree as ET

from runtime.sim.mujoco_car._options import CarOptions
from runtime.sim.plant import RobotParams

#: Gravitational acceleration [m/s^2] (as the project's plant, derive/plant.py).
GRAVITY = 9.81
#: Roll and pitch inertia of the chassis about its centre of mass as shares of its yaw
#: inertia: a flat body longer than wide (a plate has roll + pitch = yaw; 5 % more keeps
#: MuJoCo's triangle inequality strict).
CHASSIS_ROLL, CHASSIS_PITCH = 0.3, 0.75
#: Names of the bodies, joints and actuators in the model.
BODIES = ("chassis", "rear_left", "rear_right", "fork", "front_wheel")
STEER, DRIVE, REAR_LEFT, REAR_RIGHT = "steer", "drive", "rear_left_spin", "rear_right_spin"
FRONT_GEOM = "front_tyre"


@dataclasses.dataclass(frozen=True)
class MassLayout:
    """Masses [kg], positions [m] and principal inertias [kg m^2] of the five bodies.

    ``chassis_com`` is the chassis' centre of mass in its frame (origin P at axle
    height); every wheel is a thin disc with its axle along y.
    """

    chassis_mass: float
    chassis_com: tuple[float, float, float]
    chassis_inertia: tuple[float, float, float]
    wheel_mass: float
    wheel_inertia: tuple[float, float, float]
    fork_mass: float
    fork_inertia: tuple[float, float, float]
    com_offset: float

    @property
    def spin_inertia(self) -> float:
        """Each wheel's inertia about its axle (not in the paper's model)."""
        return self.wheel_inertia[1]


def mass_layout(robot: RobotParams, opts: CarOptions) -> MassLayout:
    """Split the robot's ``m``, ``I`` and ``I_s`` over the five bodies (module docstring).

    Raises
    ------
    ValueError
        When the options leave no positive inertia for the chassis or the fork
        (the wheels and the offset of the centre of mass take more than ``I``, or
        the front wheel more than ``I_s``).
    """
    m, l, r = robot.m, robot.l, robot.r
    m_w = opts.wheel_mass_fraction * m
    m_f = opts.fork_mass_fraction * m
    m_c = m - 3 * m_w - m_f
    a = opts.front_load * l  # the whole robot's centre of mass, ahead of P
    x_c = (m * a - (m_f + m_w) * l) / m_c
    h = 0.5 * r if opts.com_height is None else opts.com_height
    disc = (m_w * r * r / 4, m_w * r * r / 2, m_w * r * r / 4)
    rear = 2 * (disc[2] + m_w * (opts.track / 2) ** 2)
    yaw = robot.I - m_c * x_c * x_c - rear - (m_f + m_w) * l * l
    if not yaw > 0:
        raise ValueError(
            f"I={robot.I!r}: too small for this layout: the offset of the centre of mass "
            f"(front_load={opts.front_load!r}), the rear wheels (track={opts.track!r}) and "
            f"the front assembly at F take {robot.I - yaw:.6g} kg m^2 of the yaw inertia "
            "about P; lower front_load, track or the mass fractions")
    fork_yaw = robot.I_s - disc[2]
    if not fork_yaw > 0:
        raise ValueError(
            f"I_s={robot.I_s!r}: smaller than the front wheel's own yaw inertia "
            f"{disc[2]:.6g} kg m^2; lower wheel_mass_fraction")
    return MassLayout(
        chassis_mass=m_c, chassis_com=(x_c, 0.0, h - r),
        chassis_inertia=(CHASSIS_ROLL * yaw, CHASSIS_PITCH * yaw, yaw),
        wheel_mass=m_w, wheel_inertia=disc, fork_mass=m_f,
        fork_inertia=(fork_yaw, fork_yaw, fork_yaw), com_offset=a)


def _num(*xs: float) -> str:
    return " ".join(repr(float(x)) for x in xs)


def _inertial(parent: ET.Element, mass: float, pos, inertia) -> None:
    ET.SubElement(parent, "inertial", pos=_num(*pos), mass=_num(mass), diaginertia=_num(*inertia))


def car_mjcf(robot: RobotParams, opts: CarOptions) -> str:
    """The MJCF text of the car (module docstring); place it with :class:`.MujocoCar`."""
    if not isinstance(robot, RobotParams):
        raise ValueError(f"robot={robot!r}: must be a RobotParams")
    if not isinstance(opts, CarOptions):
        raise ValueError(f"opts={opts!r}: must be a CarOptions")
    if robot.slope != 0.0:
        raise ValueError(f"slope={robot.slope!r}: the MuJoCo car runs on flat ground only")
    lay = mass_layout(robot, opts)
    l, r, w = robot.l, robot.r, opts.track
    root = ET.Element("mujoco", model="nhtrack_car")
    ET.SubElement(root, "compiler", angle="radian", inertiafromgeom="false", autolimits="false")
    ET.SubElement(root, "option", timestep=_num(opts.timestep), gravity=_num(0, 0, -GRAVITY),
                  integrator=opts.integrator.value, cone="elliptic", solver="Newton",
                  iterations=str(opts.solver_iterations), tolerance="1e-10")
    default = ET.SubElement(root, "default")
    ET.SubElement(default, "geom", contype="0", conaffinity="0", condim="3",
                  friction=_num(opts.mu, 0.0, 0.0),
                  solref=_num(opts.contact_timeconst, opts.contact_dampratio))
    # The steering stop is as stiff as the tyres' contact (MuJoCo's default, 20 ms, lets
    # a 2 N m steering torque press ~0.05 rad into it).
    ET.SubElement(default, "joint",
                  solreflimit=_num(opts.contact_timeconst, opts.contact_dampratio))
    asset = ET.SubElement(root, "asset")
    ET.SubElement(asset, "texture", name="grid", type="2d", builtin="checker", width="512",
                  height="512", rgb1="0.82 0.84 0.86", rgb2="0.74 0.76 0.78")
    ET.SubElement(asset, "material", name="grid", texture="grid", texrepeat="1 1",
                  texuniform="true")
    world = ET.SubElement(root, "worldbody")
    ET.SubElement(world, "light", pos="0 0 30", dir="0 0 -1", directional="true")
    ET.SubElement(world, "geom", name="ground", type="plane", size="0 0 1", material="grid",
                  conaffinity="1")
    chassis = ET.SubElement(world, "body", name="chassis", pos=_num(0, 0, r))
    ET.SubElement(chassis, "freejoint", name="base")
    _inertial(chassis, lay.chassis_mass, lay.chassis_com, lay.chassis_inertia)
    ET.SubElement(chassis, "site", name="P", pos="0 0 0", size=_num(0.04))
    ET.SubElement(chassis, "geom", name="frame", type="capsule", size=_num(0.03),
                  fromto=_num(0, 0, 0, l, 0, 0), rgba="0.2 0.3 0.6 1")
    ET.SubElement(chassis, "geom", name="axle", type="capsule", size=_num(0.02),
                  fromto=_num(0, -w / 2, 0, 0, w / 2, 0), rgba="0.2 0.3 0.6 1")
    tyre = {"type": "sphere", "size": _num(r), "contype": "1", "rgba": "0.1 0.1 0.1 0.25"}
    look = {"type": "cylinder", "size": _num(r, 0.03), "quat": _num(math.sqrt(0.5),
            math.sqrt(0.5), 0, 0), "rgba": "0.15 0.15 0.15 1"}
    for side, joint, y in (("rear_left", REAR_LEFT, w / 2), ("rear_right", REAR_RIGHT, -w / 2)):
        wheel = ET.SubElement(chassis, "body", name=side, pos=_num(0, y, 0))
        ET.SubElement(wheel, "joint", name=joint, type="hinge", axis="0 1 0", limited="false")
        _inertial(wheel, lay.wheel_mass, (0, 0, 0), lay.wheel_inertia)
        ET.SubElement(wheel, "geom", name=f"{side}_tyre", **tyre)
        ET.SubElement(wheel, "geom", name=f"{side}_look", **look)
    fork = ET.SubElement(chassis, "body", name="fork", pos=_num(l, 0, 0))
    steer = {"name": STEER, "type": "hinge", "axis": "0 0 1", "armature": "0"}
    if opts.steer_limit is None:
        steer["limited"] = "false"
    else:
        steer.update(limited="true", range=_num(-opts.steer_limit, opts.steer_limit))
    ET.SubElement(fork, "joint", **steer)
    _inertial(fork, lay.fork_mass, (0, 0, 0), lay.fork_inertia)
    ET.SubElement(fork, "site", name="F", pos="0 0 0", size=_num(0.04))
    front = ET.SubElement(fork, "body", name="front_wheel", pos="0 0 0")
    ET.SubElement(front, "joint", name=DRIVE, type="hinge", axis="0 1 0", limited="false")
    _inertial(front, lay.wheel_mass, (0, 0, 0), lay.wheel_inertia)
    ET.SubElement(front, "geom", name=FRONT_GEOM, **tyre)
    ET.SubElement(front, "geom", name="front_look", **dict(look, rgba="0.7 0.2 0.1 1"))
    act = ET.SubElement(root, "actuator")
    ET.SubElement(act, "motor", name="drive", joint=DRIVE, gear="1", ctrllimited="false")
    ET.SubElement(act, "motor", name="steer", joint=STEER, gear="1", ctrllimited="false")
    ET.indent(root)
    return ET.tostring(root, encoding="unicode") + "\n"
