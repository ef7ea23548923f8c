"""The compiled law on the MuJoCo car in ``make bench`` (runtime.studies.physics).

- ``mujoco_law_realtime_factor``: simulated time over the CPU time of one process for
  the 1 kHz loop on MuJoCo (the law through ``runtime.control.Controller``, the
  sensors, the projection, two 0.5 ms physics steps per period), Section V's start
  on the sweep's car (mu = 1, the steering stop, the 2 N m actuator), 20 s; median
  of ``repeat`` runs.  ``..._wall``: the same against the wall clock (what other jobs on
  the machine take shows up here).
- ``mujoco_step_us``: one ``mj_step`` of the car (CPU, median of blocks of 2,000);
  ``mujoco_loop_overhead_us``: the rest of a control period (the law, the sensors, the
  projection, the recording), from the loop with the physics step taken out.

Skipped, with the reason, without the optional extra ``mujoco``.
"""

from __future__ import annotations

import statistics
import time


def measure(repeat: int) -> dict:
    try:
        import mujoco
    except ImportError as exc:
        return {"mujoco_law": f"skipped: mujoco not installed ({exc}); pip install "
                              "'nhtrack[mujoco]'"}
    from runtime.sim.mujoco_car import MujocoCar
    from runtime.studies.physics import controllers, runner, scenarios
    from runtime.studies.physics.loop import run_mujoco

    run = scenarios.Run("mujoco", controllers.LAW, "circle", 3.0, noise=False, mu=1.0,
                        beta_limit=scenarios.BETA_LIMIT)
    case = runner.physics_case(run)
    make = lambda k: controllers.make(run.controller, k)  # noqa: E731
    car = MujocoCar(case.scenario.robot, case.car)
    run_mujoco(case, make, car=car)  # warm up: the compiled law, the path
    cpu, wall = [], []
    for _ in range(repeat):
        res = run_mujoco(case, make, car=car)
        cpu.append(res.t_end / res.cpu_s)
        wall.append(res.t_end / res.wall_s)
    car.place(4.0, 0.0, 1.2, 0.1)
    car.data.ctrl[:] = (0.5, 0.1)
    steps = []
    for _ in range(max(repeat, 5)):
        c0 = time.process_time()
        mujoco.mj_step(car.model, car.data, nstep=2000)
        steps.append((time.process_time() - c0) / 2000 * 1e6)
    # The loop with the physics step taken out: what the control period costs besides it.
    plain = car.step
    car.step = lambda a, b, n: True
    try:
        res = run_mujoco(case, make, car=car)
    finally:
        car.step = plain
    return {"mujoco_law_realtime_factor": statistics.median(cpu),
            "mujoco_law_realtime_factor_all": cpu,
            "mujoco_law_realtime_factor_wall": statistics.median(wall),
            "mujoco_step_us": statistics.median(steps),
            "mujoco_loop_overhead_us": res.cpu_s / len(res.data["t"]) * 1e6,
            "mujoco_timestep_s": case.car.timestep, "mujoco_version": mujoco.__version__}
