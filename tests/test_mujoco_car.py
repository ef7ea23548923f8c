"""The MuJoCo car (runtime.sim.mujoco_car): built from RobotParams, read back from MuJoCo,
placed on a path and read as sensors would, its actuators as the paper's tau.

Needs the optional extra (``pip install 'nhtrack[mujoco]'``; .ci/run installs it): the
tests skip with that message without it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from runtime.sim import paths
from runtime.sim.geometry import fast_geometry
from runtime.sim.loop import world_pose
from runtime.sim.mujoco_car import CarOptions, MujocoCar, car_mjcf, mass_layout
from runtime.sim.plant import RobotParams

pytest.importorskip("mujoco", reason="the MuJoCo car needs the optional extra: "
                                     "pip install 'nhtrack[mujoco]'")

ROBOTS = [RobotParams.paper(), RobotParams(m=2.0, I=2.0, l=0.8, r=0.2, I_s=0.025),
          RobotParams(m=0.5, I=0.9, l=1.4, r=0.6, I_s=0.1)]


@pytest.mark.parametrize("robot", ROBOTS, ids=lambda r: f"l{r.l:g}_r{r.r:g}_m{r.m:g}")
def test_the_built_model_has_the_robots_mass_inertias_wheelbase_and_radius(robot):
    car = MujocoCar(robot, CarOptions())
    back = car.readback()
    # Read from MuJoCo's joint-space inertia and its compiled geometry: the free joint's
    # translation (total mass) and its yaw about P (the whole car: I + I_s, the paper's
    # M_p), the steering hinge (I_s), P to the steering axis (l), the tyre (r).
    assert back["m"] == pytest.approx(robot.m, rel=1e-12)
    assert back["I_plus_Is"] == pytest.approx(robot.I + robot.I_s, rel=1e-12)
    assert back["I_s"] == pytest.approx(robot.I_s, rel=1e-12)
    assert back["l"] == pytest.approx(robot.l, rel=1e-12)
    assert back["r"] == pytest.approx(robot.r, rel=1e-12)
    lay = mass_layout(robot, CarOptions())
    assert back["spin_inertia"] == pytest.approx(lay.wheel_mass * robot.r ** 2 / 2, rel=1e-12)
    assert back["front_load"] == pytest.approx(CarOptions().front_load, rel=1e-12)


def test_the_mjcf_is_written_from_the_parameters():
    a = car_mjcf(RobotParams.paper(), CarOptions())
    b = car_mjcf(RobotParams(m=1.0, I=1.0, l=1.1, r=0.4), CarOptions(mu=0.3, steer_limit=0.6))
    assert a != b
    assert 'range="-0.6 0.6"' in b and 'limited="true"' in b
    assert 'friction="0.3 0.0 0.0"' in b and 'pos="1.1 0.0 0.0"' in b


@pytest.mark.parametrize("field, value, words", [
    ("mu", 0.0, "mu=0.0"), ("steer_limit", 2.0, "steer_limit=2.0"),
    ("timestep", 2e-3, "timestep"), ("front_load", 1.0, "front_load"),
    ("contact_timeconst", 1e-4, "twice the timestep"), ("solver_iterations", 0, "integer"),
    ("drive_no_load_speed", -1.0, "drive_no_load_speed"), ("integrator", "rk4", "integrator"),
])
def test_bad_options_name_the_field(field, value, words):
    with pytest.raises(ValueError, match=words):
        CarOptions(**{field: value})


def test_a_layout_that_leaves_no_chassis_inertia_is_refused():
    with pytest.raises(ValueError, match="I=0.2"):
        mass_layout(RobotParams(m=1.0, I=0.2, l=1.3, r=0.4), CarOptions())
    with pytest.raises(ValueError, match="slope"):
        car_mjcf(RobotParams(m=1.0, I=1.0, l=1.3, r=0.4, slope=0.1), CarOptions())


PATHS = {"circle": paths.Circle(5.0), "sinusoidal": paths.SinusoidalCurvature(0.15, 15.0),
         "track": paths.SplinePath(paths.sample_track(600, 20.0), closed=True)}


@pytest.mark.parametrize("name", list(PATHS))
def test_a_pose_placed_on_the_path_reads_back_as_its_q(name):
    path = PATHS[name]
    geo = fast_geometry(path)
    car = MujocoCar(RobotParams.paper(), CarOptions(steer_limit=0.6))
    rng = np.random.default_rng(3)
    R = min(path.R, 5.0)
    for _ in range(4):
        q = (rng.uniform(0.0, min(path.length, 40.0)), rng.uniform(-0.4, 0.4) * R,
             rng.uniform(-1.0, 1.0), rng.uniform(-0.55, 0.55))
        x, y, psi = (float(a) for a in world_pose(path, *q[:3]))
        car.place(x, y, psi, q[3])
        sx, sy, spsi, beta, v1, v2 = car.sensors()
        s, d, theta = geo.project(sx, sy, spsi, q[0])
        # The planar pose is set exactly after the car settles on its tyres; the yaw read
        # from the settled (slightly tilted, ~1e-5 rad) quaternion differs by O(tilt^2).
        assert (s, d, theta, beta) == pytest.approx(q, abs=1e-9)
        assert v1 == 0.0 and v2 == 0.0
        v_long, v_lat, tilt, slip = car.truth()
        assert tilt < 1e-4 and abs(v_lat) < 1e-12 and slip < 1e-12


def test_the_drive_torque_pushes_forward_and_the_steering_torque_turns_left():
    car = MujocoCar(RobotParams.paper(), CarOptions(mu=1.0))
    car.place(0.0, 0.0, 0.0, 0.0)
    for _ in range(200):  # 0.2 s
        car.step(0.5, 0.02, 2)
    x, y, psi, beta, v1, v2 = car.sensors()
    # Rolling without slip (drive far below the traction limit): m_eff v1' = tau1 / r
    # with m_eff = m + the three wheels' spins (1.5 % of m) plus the steering's share.
    assert v1 > 0 and x > 0 and beta > 0 and v2 > 0
    v_long, v_lat, tilt, slip = car.truth()
    assert v1 == pytest.approx(v_long, rel=1e-3)
    assert slip < 1e-2 and abs(v_lat) < 1e-2


def test_the_steering_stop_holds_and_is_reported():
    car = MujocoCar(RobotParams.paper(), CarOptions(steer_limit=0.6))
    car.place(0.0, 0.0, 0.0, 0.0)
    for _ in range(600):  # 0.6 s: 2 N m on I_s = 0.05 reach 0.6 rad in ~0.2 s
        car.step(0.0, 2.0, 2)
    beta = car.sensors()[3]
    # The stop is a soft constraint as stiff as the contact (5 ms): 2 N m press it
    # a few mrad deep.
    assert 0.6 <= beta < 0.61
    assert car.steer_limited() and car.steer_limit_active_in_solver()


def test_the_drive_motor_gives_no_torque_at_its_no_load_speed():
    car = MujocoCar(RobotParams.paper(), CarOptions(drive_no_load_speed=10.0))
    car.place(0.0, 0.0, 0.0, 0.0)
    assert car.drive_available(2.0, 2.0) == 2.0
    car.data.qvel[car._drive_v] = 5.0 / 0.4  # tread at 5 m/s: half the no-load speed
    assert car.drive_available(2.0, 2.0) == pytest.approx(1.0)
    assert car.drive_available(-2.0, 2.0) == -2.0  # braking keeps the stall torque
    car.data.qvel[car._drive_v] = 11.0 / 0.4
    assert car.drive_available(2.0, 2.0) == 0.0
    ideal = MujocoCar(RobotParams.paper(), CarOptions(drive_no_load_speed=None))
    ideal.data.qvel[ideal._drive_v] = 100.0
    assert ideal.drive_available(7.0, math.inf) == 7.0


def test_front_slip_in_the_ground_plane_matches_mujocos_jacobian():
    car = MujocoCar(RobotParams.paper(), CarOptions(mu=0.2))
    car.place(0.0, 0.0, 0.3, 0.2)
    for _ in range(100):
        car.step(2.0, 0.5, 2)  # beyond the traction limit: the front wheel spins
    slip = car.truth()[3]
    assert slip > 0.5
    assert slip == pytest.approx(car.front_slip_exact(), rel=1e-2)
