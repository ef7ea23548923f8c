"""The compiled MuJoCo car: placing it, reading it as sensors would, stepping it.

:class:`MujocoCar` compiles :func:`~._mjcf.car_mjcf` (``mujoco`` is imported here,
on first use, so the rest of the runtime works without it) and exposes the few
things a closed loop needs, as plain Python floats:

* :meth:`MujocoCar.place` -- the car at rest at a world pose and steering angle,
  settled on its tyres;
* :meth:`MujocoCar.sensors` -- what a robot's sensors give: the pose of P
  ``(x, y, psi)`` (localisation), ``beta`` and ``v2`` (steering encoder), ``v1``
  (odometry of the passive rear wheels: the mean of their spin rates times their
  radius, the speed of P while they roll; the driven wheel is not used because it
  is the one that slips);
* :meth:`MujocoCar.truth` -- what no sensor gives: the velocity of P across the
  chassis (the lateral slip the paper's model forbids), the front tyre's slip, the
  tilt of the chassis, the active steering stop;
* :meth:`MujocoCar.step` -- hold ``(tau1, tau2)`` over ``n`` physics steps (one
  call of ``mj_step``).

:meth:`MujocoCar.readback` reads mass, inertias, wheelbase and radius back from the
compiled model (``tests/test_mujoco_car.py`` compares them with ``RobotParams``).
"""

from __future__ import annotations

import math

import numpy as np

from runtime.sim.mujoco_car import _mjcf
from runtime.sim.mujoco_car._options import CarOptions
from runtime.sim.plant import RobotParams

#: Settling time before a run [s]: the car is set down on its tyres and left at rest
#: with zero torques, then put back at the exact planar pose (the height, roll and
#: pitch it settled to are kept).
SETTLE_S = 0.2
#: A chassis tilted more than this from upright has rolled over [rad].
ROLLOVER_TILT = math.radians(45.0)


class MujocoUnavailable(ImportError):
    """``mujoco`` is not installed (``pip install 'nhtrack[mujoco]'``)."""


def import_mujoco():
    """The ``mujoco`` module, or :class:`MujocoUnavailable` saying how to install it."""
    try:
        import mujoco
    except ImportError as exc:
        raise MujocoUnavailable(
            f"the MuJoCo car needs the 'mujoco' package ({exc}); install it with "
            "pip install 'nhtrack[mujoco]' (or pip install mujoco)") from None
    return mujoco


class MujocoCar:
    """The paper's robot in MuJoCo (see :mod:`runtime.sim.mujoco_car._mjcf`).

    Parameters
    ----------
    robot : RobotParams
        The true robot (mass, yaw inertia about P, steering inertia, wheelbase,
        wheel radius); flat ground only.
    options : CarOptions
        Friction, steering stop, physics step and the build options.
    """

    def __init__(self, robot: RobotParams, options: CarOptions | None = None):
        opts = CarOptions() if options is None else options
        self.xml = _mjcf.car_mjcf(robot, opts)
        mj = self._mj = import_mujoco()
        self.robot, self.options = robot, opts
        self.layout = _mjcf.mass_layout(robot, opts)
        self.model = mj.MjModel.from_xml_string(self.xml)
        self.data = mj.MjData(self.model)
        m = self.model
        jid = lambda name: mj.mj_name2id(m, mj.mjtObj.mjOBJ_JOINT, name)  # noqa: E731
        self._steer_j = jid(_mjcf.STEER)
        self._steer_q = int(m.jnt_qposadr[self._steer_j])
        self._steer_v = int(m.jnt_dofadr[self._steer_j])
        self._drive_v = int(m.jnt_dofadr[jid(_mjcf.DRIVE)])
        self._rear_v = tuple(int(m.jnt_dofadr[jid(n)]) for n in (_mjcf.REAR_LEFT,
                                                                    _mjcf.REAR_RIGHT))
        self._chassis = mj.mj_name2id(m, mj.mjtObj.mjOBJ_BODY, "chassis")
        self._front_geom = mj.mj_name2id(m, mj.mjtObj.mjOBJ_GEOM, _mjcf.FRONT_GEOM)
        self._limit_type = int(mj.mjtConstraint.mjCNSTR_LIMIT_JOINT)
        self._step = mj.mj_step
        self._qpos, self._qvel, self._ctrl = self.data.qpos, self.data.qvel, self.data.ctrl
        # Element access through memoryviews returns Python floats at ~25 ns.
        self._qmv, self._vmv = memoryview(self._qpos), memoryview(self._qvel)
        self._rear_radius = robot.r
        self._l, self._r = robot.l, robot.r

    @property
    def timestep(self) -> float:
        return float(self.model.opt.timestep)

    @property
    def time(self) -> float:
        return float(self.data.time)

    # --- placing ---------------------------------------------------------------------

    def _set_planar(self, x: float, y: float, psi: float, beta: float,
                    z: float, roll_pitch_quat=None) -> None:
        q = self._qpos
        q[:] = 0.0
        q[0], q[1], q[2] = x, y, z
        yaw = np.array([math.cos(psi / 2), 0.0, 0.0, math.sin(psi / 2)])
        if roll_pitch_quat is not None:
            out = np.empty(4)
            self._mj.mju_mulQuat(out, yaw, roll_pitch_quat)
            yaw = out
        q[3:7] = yaw
        q[self._steer_q] = beta
        self._qvel[:] = 0.0
        self._ctrl[:] = 0.0

    def place(self, x: float, y: float, psi: float, beta: float,
              settle: float = SETTLE_S) -> None:
        """Put the car at rest with P at ``(x, y)``, heading ``psi``, steering ``beta``.

        The car is set down with its tyres touching the ground and left ``settle``
        seconds with zero torques to sink into its soft contacts; then the planar
        pose is reset exactly (height, roll and pitch as settled), the velocities to
        zero and the clock to 0.
        """
        for name, value in (("x", x), ("y", y), ("psi", psi), ("beta", beta)):
            if not math.isfinite(value):
                raise ValueError(f"{name}={value!r}: must be finite")
        lim = self.options.steer_limit
        if lim is not None and abs(beta) > lim:
            raise ValueError(f"beta={beta!r}: outside the steering stop +-{lim:g} rad")
        mj, d = self._mj, self.data
        mj.mj_resetData(self.model, d)
        self._set_planar(x, y, psi, beta, self.robot.r)
        mj.mj_forward(self.model, d)
        if settle > 0:
            mj.mj_step(self.model, d, nstep=max(1, round(settle / self.timestep)))
            z = float(self._qpos[2])
            # The settled tilt, without its yaw: conj(yaw) * quat.
            w, qx, qy, qz = (float(a) for a in self._qpos[3:7])
            yaw_now = math.atan2(2 * (w * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))
            inv = np.array([math.cos(yaw_now / 2), 0.0, 0.0, -math.sin(yaw_now / 2)])
            tilt = np.empty(4)
            mj.mju_mulQuat(tilt, inv, np.array([w, qx, qy, qz]))
            mj.mj_resetData(self.model, d)
            self._set_planar(x, y, psi, beta, z, tilt)
        d.time = 0.0
        mj.mj_forward(self.model, d)

    # --- reading ---------------------------------------------------------------------

    def sensors(self) -> tuple[float, float, float, float, float, float]:
        """``(x, y, psi, beta, v1, v2)`` as the robot's sensors give them (module doc)."""
        return self.read()[:6]

    def truth(self) -> tuple[float, float, float, float]:
        """``(v_long, v_lat, tilt, front_slip)`` of the true state.

        ``v_long``, ``v_lat``: the horizontal velocity of P along and across the
        chassis heading [m/s] (``v_lat`` is the lateral slip at the rear axle, zero
        in the paper's model); ``tilt``: the angle of the chassis' up axis from
        vertical [rad]; ``front_slip``: the speed over the ground of the front tyre's
        material point at the contact [m/s] (0 while it rolls without slipping),
        computed in the ground plane (the chassis' roll and pitch rates neglected:
        ``tilt`` says how small they are).
        """
        return self.read()[6:]

    def read(self) -> tuple[float, ...]:
        """:meth:`sensors` and :meth:`truth` in one call (the loop's fast path):
        ``(x, y, psi, beta, v1, v2, v_long, v_lat, tilt, front_slip)``."""
        q, v = self._qmv, self._vmv
        w, qx, qy, qz = q[3], q[4], q[5], q[6]
        cx = 1.0 - 2.0 * (qy * qy + qz * qz)  # body x axis, world x and y components
        cy = 2.0 * (qx * qy + w * qz)
        psi = math.atan2(cy, cx)
        norm = math.hypot(cx, cy)
        cx, cy = cx / norm, cy / norm
        vx, vy = v[0], v[1]  # free joint: linear velocity of P in the world frame
        # Yaw rate: the world z component of the body's angular velocity (local frame).
        yaw_rate = (2.0 * (qx * qz - w * qy) * v[3] + 2.0 * (qy * qz + w * qx) * v[4]
                    + (1.0 - 2.0 * (qx * qx + qy * qy)) * v[5])
        up_z = 1.0 - 2.0 * (qx * qx + qy * qy)
        l, r = self._l, self._r
        fx, fy = vx - yaw_rate * l * cy, vy + yaw_rate * l * cx  # velocity of the hub F
        beta = q[self._steer_q]
        cb, sb = math.cos(beta), math.sin(beta)
        ex, ey = cx * cb - cy * sb, cy * cb + cx * sb  # the wheel's heading psi + beta
        along = fx * ex + fy * ey - r * v[self._drive_v]
        across = -fx * ey + fy * ex
        left, right = self._rear_v
        v1 = 0.5 * (v[left] + v[right]) * self._rear_radius
        return (q[0], q[1], psi, beta, v1, v[self._steer_v], vx * cx + vy * cy,
                -vx * cy + vy * cx, math.acos(up_z if -1.0 < up_z < 1.0 else
                                              (1.0 if up_z >= 1.0 else -1.0)),
                math.hypot(along, across))

    def front_slip_exact(self) -> float:
        """The front tyre's slip speed from MuJoCo's Jacobian at the contact point
        (3-D, for checking :meth:`truth`'s ground-plane value; ~20 us a call)."""
        mj, m, d = self._mj, self.model, self.data
        g = self._front_geom
        point = d.geom_xpos[g].copy()
        point[2] -= self.robot.r
        jac = np.zeros((3, m.nv))
        mj.mj_jac(m, d, jac, None, point, m.geom_bodyid[g])
        vel = jac @ self._qvel
        return float(math.hypot(vel[0], vel[1]))

    def steer_limited(self) -> bool:
        """Whether the steering stop is engaged: MuJoCo adds the joint-limit constraint
        when the hinge reaches its range (margin 0), i.e. ``|beta| >= steer_limit``."""
        lim = self.options.steer_limit
        return lim is not None and abs(self._qmv[self._steer_q]) >= lim

    def steer_limit_active_in_solver(self) -> bool:
        """The same from MuJoCo's constraint list (for checking :meth:`steer_limited`)."""
        d = self.data
        n = d.nefc
        if n == 0:
            return False
        types, ids = d.efc_type[:n], d.efc_id[:n]
        return bool(np.any((types == self._limit_type) & (ids == self._steer_j)))

    # --- stepping --------------------------------------------------------------------

    def drive_available(self, tau1: float, stall: float) -> float:
        """The drive torque the motor delivers for a demand ``tau1`` [N m] at the front
        wheel's present spin, with stall torque ``stall`` (the actuator limit; inf for
        none): a DC motor's envelope, ``|tau1| <= stall (1 - omega r / v0)`` while it
        drives the wheel the way it spins, ``stall`` while it brakes
        (``CarOptions.drive_no_load_speed`` = v0; None: ``tau1`` as given)."""
        v0 = self.options.drive_no_load_speed
        if v0 is None:
            return tau1
        tread = self._vmv[self._drive_v] * self._r
        if tau1 * tread <= 0.0:
            return tau1
        frac = 1.0 - abs(tread) / v0
        if frac <= 0.0:
            return 0.0
        cap = stall * frac
        return tau1 if abs(tau1) <= cap else math.copysign(cap, tau1)

    def step(self, tau1: float, tau2: float, n: int) -> bool:
        """Apply ``tau1`` (drive), ``tau2`` (steering) [N m] over ``n`` physics steps.

        Returns False when the state is no longer finite: MuJoCo then resets the data
        (its clock restarts) after a bad acceleration, or a position is not finite.
        """
        c = self._ctrl
        c[0] = tau1
        c[1] = tau2
        d = self.data
        t = d.time
        self._step(self.model, d, nstep=n)
        q = self._qmv
        return d.time > t and math.isfinite(q[0] + q[1] + q[3])

    def finite(self) -> bool:
        """Whether the state is finite and MuJoCo has not reset it (slow; the loop
        uses :meth:`step`'s result)."""
        d = self.data
        bad = self._mj.mjtWarning.mjWARN_BADQACC
        return bool(np.isfinite(self._qpos).all() and np.isfinite(self._qvel).all()
                    and d.warning[bad].number == 0)

    # --- reading the model back ------------------------------------------------------

    def readback(self) -> dict[str, float]:
        """The robot's parameters as the compiled model has them, at rest with beta = 0.

        ``m``: the total mass; ``I_plus_Is``: the yaw entry of MuJoCo's joint-space
        inertia for the free joint (the whole car about the vertical axis through P);
        ``I_s``: the steering hinge's entry (the fork and front wheel about the
        steering axis); ``l``: the horizontal distance from P to the steering axis;
        ``r``: the front tyre's radius; ``spin_inertia``: the front wheel's inertia
        about its axle; ``front_load``: the front tyre's share of the weight at rest.
        """
        mj, m = self._mj, self.model
        d = mj.MjData(m)
        d.qpos[2] = self.robot.r
        d.qpos[3] = 1.0
        mj.mj_forward(m, d)
        full = np.zeros((m.nv, m.nv))
        mj.mj_fullM(m, d, full)
        anchor = d.xanchor[self._steer_j]
        p = d.xpos[self._chassis]
        com = d.subtree_com[self._chassis]
        return {
            "m": float(full[0, 0]),
            "I_plus_Is": float(full[5, 5]),
            "I_s": float(full[self._steer_v, self._steer_v]),
            "l": float(math.hypot(anchor[0] - p[0], anchor[1] - p[1])),
            "r": float(m.geom_size[self._front_geom][0]),
            "spin_inertia": float(full[self._drive_v, self._drive_v]),
            "front_load": float((com[0] - p[0]) / math.hypot(anchor[0] - p[0],
                                                            anchor[1] - p[1])),
        }
