"""The reference integrator in ``make bench``: the compiled engine against the SX virtual
machine, measured in one run with interleaved repeats.

- ``sim_section_v_s`` / ``sim_section_v_sx_s``: Section V (20 s, path frame, CVODES
  1e-10 / 1e-12, output every 1 ms) end to end, warm (the closed loop and its
  integrators built, the compiled library loaded): the compiled engine through
  ``simulate`` (its default) and ``engine.run(..., backend=casadi_sx)``;
  ``sim_section_v_ratio`` their ratio.
- ``sim_lap_csv_s`` / ``sim_lap_csv_sx_s``: a full lap of ``examples/data/track.csv``
  (the ``follow_track`` example's scenario, 87.6 s simulated), the same way;
  ``sim_lap_csv_ratio``; ``sim_lap_csv_steps_per_km`` (CVODES steps per km driven,
  compiled engine) and the other work counters per km.
- ``sim_section_v_main_call_s`` / ``_sx_s``: Section V's one solver call over the 20,000
  outputs alone (no guard, peaks or channels).
- ``sim_engine_cold_build_s``: generating and compiling one structure's library into an
  empty cache (Section V's structure).
- ``sim_engine_agreement``: the figures of both engines side by side (Section V: final d
  and chat, refined peaks; the lap: ``examples/follow_track.py``'s figures), the lap's
  also at rtol 1e-11 (its convergence).

``python -m bench.engine --json FILE --docs DOC...`` runs only this part and renders its
marked blocks into the docs (:mod:`bench.engine_docs`).
"""

from __future__ import annotations

import os
import statistics
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

TARGETS = (
    # Both medians from one run, repeats interleaved (the same machine load).
    ("sim_section_v_s <= 0.4 x sim_section_v_sx_s (same run)",
     lambda r: r["sim_section_v_s"] / r["sim_section_v_sx_s"], "<=", 0.4),
    ("sim_lap_csv_s <= 0.3 x sim_lap_csv_sx_s (same run)",
     lambda r: r["sim_lap_csv_s"] / r["sim_lap_csv_sx_s"], "<=", 0.3),
)

ROWS = (
    ("sim_section_v_s", "s", "Section V 20 s, compiled reference engine, end to end"),
    ("sim_section_v_sx_s", "s", "  the same in CasADi's SX virtual machine"),
    ("sim_section_v_ratio", "x", "  ratio compiled / SX"),
    ("sim_lap_csv_s", "s", "CSV track lap (87.6 s simulated), compiled engine"),
    ("sim_lap_csv_sx_s", "s", "  the same in the SX virtual machine"),
    ("sim_lap_csv_ratio", "x", "  ratio compiled / SX"),
    ("sim_lap_csv_steps_per_km", "1/km", "  CVODES steps per km on the lap"),
    ("sim_engine_cold_build_s", "s", "one structure's library generated + compiled"),
)


def _lap():
    from runtime.sim import paths
    from runtime.sim.scenario import load_scenario

    track = paths.SplinePath.from_csv(ROOT / "examples" / "data" / "track.csv", closed=True,
                                      smoothing=1.0)
    sc = load_scenario(ROOT / "scenarios" / "csv_track.toml")
    return sc.replace(path=track, integration=dict(t_final=track.length / sc.speed.v + 1.0))


def _figures(res) -> dict:
    f, s = res.final(), res.summary()
    integ = res.metadata["integrator"]
    return {"d_final_m": f["d"], "chat_final": f["chat"], "tau_max_abs": s["tau_max_abs"],
            **{k: integ[k] for k in ("backend", "steps", "rhs_evaluations",
                                     "jacobian_evaluations", "error_test_failures")}}


def _pair(sc, repeat: int) -> tuple[float, float, object, object]:
    """Median wall times of the compiled and the SX engine on ``sc``, interleaved."""
    from runtime import Controller
    from runtime.sim import engine
    from runtime.sim.loop import simulate

    ctrl = Controller(sc.controller)
    sx = engine.EngineBackend.CASADI
    fast, slow = simulate(sc, controller=ctrl), engine.run(sc, controller=ctrl, backend=sx)
    for res in (fast, slow):
        if not res.ok:
            raise RuntimeError(f"{sc.name} on the reference failed: {res.reason}")
    if fast.metadata["integrator"]["backend"] != "compiled":
        raise RuntimeError("the compiled reference engine is not available here")
    t_fast, t_slow = [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        simulate(sc, controller=ctrl)
        t_fast.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        engine.run(sc, controller=ctrl, backend=sx)
        t_slow.append(time.perf_counter() - t0)
    return statistics.median(t_fast), statistics.median(t_slow), fast, slow


def lap_figures(res) -> dict:
    """What ``examples/follow_track.py`` prints, unrounded: the end of the transient, max
    and RMS |d| and max |tau| after it, and the refined transient peaks."""
    import numpy as np

    from runtime.sim.loop._diagnostics import TRANSIENT_BALL

    t, d = res.t, res["d"]
    e = np.maximum(np.abs(d), np.abs(res["theta"]))
    t_tr = 1.5 * t[np.argmax(e <= TRANSIENT_BALL)] if np.any(e <= TRANSIENT_BALL) else t[-1]
    late = t >= t_tr
    peaks = res.metadata["peaks"]
    integ = res.metadata["integrator"]
    return {"t_transient_s": float(t_tr), "d_max_m": float(np.max(np.abs(d[late]))),
            "d_rms_m": float(np.sqrt(np.mean(d[late] ** 2))),
            "tau_late_max": [float(np.max(np.abs(res[n][late]))) for n in ("tau1", "tau2")],
            "tau1_peak": peaks["tau1"]["max"], "tau2_peak": peaks["tau2"]["min"],
            "rtol": integ["rtol"], "steps": integ["steps"], "backend": integ["backend"],
            "wall_s": res.metadata["wall_time_s"]}


def _main_call(sc, repeat: int) -> tuple[float, float]:
    """Section V's single solver call (20,000 outputs) on both backends, interleaved."""
    from runtime import Controller
    from runtime.sim import engine
    from runtime.sim.engine import _run
    from runtime.sim.engine._solver import Tolerances
    from runtime.sim.scenario import Solver

    ctrl = Controller(sc.controller)
    tol = Tolerances(sc.integration.rtol, sc.integration.atol)
    x0 = _run._initial_state(sc)
    h = sc.integration.record_interval
    m = round(sc.integration.t_final / h)
    ints = [_run._prepared(sc, Solver.CVODES, tol, ctrl, b)[1]
            for b in (engine.EngineBackend.COMPILED, engine.EngineBackend.CASADI)]
    times: list[list[float]] = [[], []]
    for _ in range(repeat):
        for k, it in enumerate(ints):
            t0 = time.perf_counter()
            it.call(x0, 0.0, h, m)
            times[k].append(time.perf_counter() - t0)
    return statistics.median(times[0]), statistics.median(times[1])


def _cold_build_s(sc) -> float:
    from runtime.sim.engine import _compiled, _model

    st = _model.Structure.of(sc)
    _model.cached_core(st)  # the SX composition is built once per process anyway
    with tempfile.TemporaryDirectory(prefix="nhtrack-bench-engine-") as tmp:
        t0 = time.perf_counter()
        _compiled.load(st, cache_dir=tmp)
        return time.perf_counter() - t0


def measure(repeat: int) -> dict:
    from runtime.sim.scenario import Scenario

    res: dict = {"sim_engine_loadavg_at_start": list(os.getloadavg())}
    paper = Scenario.paper()
    fast, slow, a, b = _pair(paper, max(repeat, 3))
    res.update(sim_section_v_s=fast, sim_section_v_sx_s=slow, sim_section_v_ratio=fast / slow)
    agreement = {"section_v": {"compiled": _figures(a), "sx": _figures(b)}}
    from runtime.sim import engine
    from runtime.sim.loop import simulate

    tight = paper.replace(integration=dict(rtol=1e-12, atol=1e-14))
    agreement["section_v_rtol_1e-12"] = {
        "compiled": _figures(simulate(tight)),
        "sx": _figures(engine.run(tight, backend=engine.EngineBackend.CASADI))}
    res["sim_section_v_integrator"] = {k: a.metadata["integrator"][k] for k in (
        "name", "backend", "rtol", "atol", "steps", "rhs_evaluations", "jacobian_evaluations")}
    lap = _lap()
    fast, slow, a, b = _pair(lap, repeat)
    km = (a["s"][-1] - a["s"][0]) / 1000.0
    integ = a.metadata["integrator"]
    res.update(sim_lap_csv_s=fast, sim_lap_csv_sx_s=slow, sim_lap_csv_ratio=fast / slow,
               sim_lap_csv_km=km, sim_lap_csv_steps_per_km=integ["steps"] / km,
               sim_lap_csv_work_per_km={k: integ[k] / km for k in (
                   "steps", "rhs_evaluations", "jacobian_evaluations", "error_test_failures")})
    agreement["lap_csv"] = {"compiled": {**_figures(a), **lap_figures(a), "wall_s": fast},
                            "sx": {**_figures(b), **lap_figures(b), "wall_s": slow}}
    tight = simulate(lap.replace(integration=dict(rtol=1e-11, atol=1e-13)))
    agreement["lap_csv_rtol_1e-11"] = {"compiled": {**_figures(tight), **lap_figures(tight)}}
    res["sim_engine_agreement"] = agreement
    res["sim_section_v_main_call_s"], res["sim_section_v_main_call_sx_s"] = _main_call(
        paper, max(repeat, 3))
    res["sim_engine_cold_build_s"] = _cold_build_s(paper)
    res["sim_engine_loadavg_at_end"] = list(os.getloadavg())
    return res


if __name__ == "__main__":
    from bench.engine_docs import main

    raise SystemExit(main())
