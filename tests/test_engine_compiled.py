"""The compiled reference integrator against the SX virtual machine, its cache key, its
fall-back, and the per-run work counters of both backends.

The two backends integrate the same closed loop (the compiled one from C code that
CasADi generates from the same SX graph, the scenario's numbers as arguments instead of
folded in) with two builds of CVODES (SUNDIALS 6 from C, CasADi's own copy), so their
solutions differ by the solvers' local errors, not by the model: the kernels agree to
rounding, the short runs to what the tolerances allow.  Runs are short (<= 1 s
simulated) to keep the suite fast; the full Section V and lap figures are in
tests/test_engine.py, tests/test_sim_paper.py and docs/simulation.md.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from runtime.control import artifacts, build
from runtime.sim import engine
from runtime.sim.engine import _backends, _compiled, _model, _run
from runtime.sim.plant import RobotParams
from runtime.sim.result import RunStatus
from runtime.sim.scenario import (
    Frame,
    Friction,
    Scenario,
    Solver,
    SpeedProfile,
    TorqueDisturbance,
    load_scenario,
)

ROOT = Path(__file__).resolve().parents[1]
COMPILED, SX = engine.EngineBackend.COMPILED, engine.EngineBackend.CASADI


def _compiled_available() -> str | None:
    try:
        _compiled.find_sundials(build.find_compiler())
    except build.BuildError as exc:
        return str(exc)
    return None


needs_compiled = pytest.mark.skipif(_compiled_available() is not None,
                                    reason=f"compiled engine unavailable: {_compiled_available()}")


def csv_track(t_final: float) -> Scenario:
    return load_scenario(ROOT / "scenarios" / "csv_track.toml").replace(
        integration=dict(t_final=t_final))


def mixed(t_final: float) -> Scenario:
    """The sinusoidal path with a speed ramp, friction and a disturbance."""
    return load_scenario(ROOT / "scenarios" / "sinusoidal.toml").replace(
        friction=Friction(coulomb=(0.2, 0.05), viscous=(0.1, 0.02), limit=(2.0, 1.0)),
        disturbance=TorqueDisturbance(amplitude=(0.3, 0.05), frequency=(0.5, 2.0)),
        speed=SpeedProfile(kind="ramp", v=2.0, v_end=1.5, t_start=0.1, duration=0.3),
        integration=dict(t_final=t_final))


CASES = {
    "section_v": lambda: Scenario.paper(t_final=0.5),
    "world_circle": lambda: Scenario.paper(t_final=0.2, frame=Frame.WORLD).replace(
        integration=dict(rtol=1e-12, atol=1e-12)),
    "csv_table": lambda: csv_track(1.0),
    "mixed": lambda: mixed(0.5),
}


@needs_compiled
@pytest.mark.parametrize("case", sorted(CASES))
def test_kernels_equal_the_sx_closed_loop(case):
    """The compiled right-hand side, torques and measured quantities at states along a
    run (a table path: across its interval joins and into the second lap) equal the SX
    closed loop with the numbers folded in, to rounding."""
    sc = CASES[case]()
    loop = engine.closed_loop(sc)
    lib = _compiled.load(loop.structure)
    comp = _compiled.CompiledIntegrators(loop, engine.Tolerances(1e-10, 1e-12), lib)
    sx = engine.CasadiIntegrators(loop, Solver.CVODES, engine.Tolerances(1e-10, 1e-12))
    rng = np.random.default_rng(3)
    x0 = _run._initial_state(sc)
    X = x0[:, None] * (1 + 0.05 * rng.standard_normal((len(x0), 50)))
    if loop.table is not None:  # s on both sides of joins, and a lap further
        h, L = loop.table.spacing, loop.table.length
        X[0] = np.r_[np.arange(25) * h + 1e-12, L + np.arange(25) * 7.3 * h - 1e-12]
    t = np.linspace(0.0, 0.5, X.shape[1])
    np.testing.assert_allclose(comp.torques(t, X), sx.torques(t, X), rtol=1e-12, atol=1e-12)
    for a, b in zip(comp.measure(t, X), sx.measure(t, X), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-13)


@needs_compiled
@pytest.mark.parametrize("case", sorted(CASES))
def test_compiled_run_agrees_with_the_sx_engine(case):
    """A short run on both backends: every state within 1e-7 over the run (the transient,
    where the robust term's boundary layer is ~1e-4 wide; measured up to 2e-8 in v2 on
    Section V) and 1e-8 at the end (measured up to 3.4e-9 in chat, still adapting at
    0.5 s), the refined torque peaks within 1e-4 N m (the torque is the states'
    difference times the robust term's gain chi^2 / delta2, 1e3-1e4 in the transient, so
    the states' 1e-7 allows 1e-3; measured 1.6e-7 on Section V and, since the law carries
    the offset estimates, 4.7e-5 N m on the CSV track's tau2 peak of 2.2 N m: the
    generated law's rounding differs between C and the SX machine), the same status."""
    sc = CASES[case]()
    a = engine.run(sc, backend=COMPILED)
    b = engine.run(sc, backend=SX)
    assert a.status is b.status is RunStatus.COMPLETED, (a.reason, b.reason)
    assert a.metadata["integrator"]["backend"] == "compiled"
    assert b.metadata["integrator"]["backend"] == "casadi_sx"
    np.testing.assert_array_equal(a.t, b.t)
    for name in _model.WORLD_STATE if sc.integration.frame is Frame.WORLD else _model.PATH_STATE:
        assert np.max(np.abs(a[name] - b[name])) < 1e-7, name
        assert abs(a[name][-1] - b[name][-1]) < 1e-8, name
    pa, pb = a.metadata["peaks"], b.metadata["peaks"]
    for ch in ("tau1", "tau2"):
        for key in ("min", "max"):
            assert abs(pa[ch][key] - pb[ch][key]) < 1e-4, (ch, key)


@needs_compiled
def test_one_library_per_structure_and_a_key_that_follows_the_generated_law(monkeypatch):
    """Scenarios that differ only in numbers (gains, robot, radius, speed) share one
    library; the key changes when the serialized generated law does (a law that gains
    inputs, outputs or estimates builds anew) and differs between structures."""
    a = Scenario.paper()
    b = a.replace(controller=dict(k2=2.0), robot=RobotParams(m=1.2, I=1.0, l=1.1, r=0.4),
                  speed=SpeedProfile(v=2.5))
    sa, sb = _model.Structure.of(a), _model.Structure.of(b)
    assert sa == sb
    assert _compiled.load(sa) is _compiled.load(sb)
    assert not np.array_equal(_model.parameters(a), _model.parameters(b))
    cc = build.find_compiler()
    sun = _compiled.find_sundials(cc)
    key = _compiled.library_key(sa, cc, sun)
    other = _model.Structure.of(csv_track(1.0))
    assert _compiled.library_key(other, cc, sun) != key
    real = artifacts.serialized_function
    monkeypatch.setattr(artifacts, "serialized_function",
                        lambda name: real(name) + (" " if name == sa.law else ""))
    assert _compiled.library_key(sa, cc, sun) != key


def test_no_compiler_falls_back_to_the_sx_engine_with_a_warning(monkeypatch, tmp_path):
    """Without a compiler the engine says so (a RuntimeWarning naming why and what to
    install) and runs in the SX virtual machine; backend=compiled raises instead."""
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    monkeypatch.setattr(_compiled, "_LIBRARIES", {})
    monkeypatch.setattr(_backends, "_WARNED", set())
    monkeypatch.setattr(_run._LOCAL, "cache", {}, raising=False)
    sc = Scenario.paper(t_final=0.05)
    with pytest.warns(RuntimeWarning, match="compiled reference integrator is not available"):
        res = engine.run(sc)
    assert res.ok and res.metadata["integrator"]["backend"] == "casadi_sx"
    with pytest.raises(build.BuildError, match="no-such-cc"):
        engine.run(sc, backend=COMPILED)


def test_missing_sundials_is_a_build_error_naming_the_package():
    with pytest.raises(build.BuildError, match="libsundials-dev"):
        _compiled.find_sundials(build.Compiler(("false",), "a compiler that fails"))


@pytest.mark.parametrize("backend", [SX, pytest.param(COMPILED, marks=needs_compiled)])
def test_work_counters_are_per_run(backend):
    """Steps, RHS and Jacobian evaluations of a run do not depend on what ran before on
    the same integrators (CasADi's Jacobian count was cumulative over calls: the first
    Section V run reported 2988 for 916, six warm runs later 32,408), and a Jacobian is
    evaluated at most once per linear setup."""
    sc = Scenario.paper(t_final=1.0)
    keys = ("steps", "rhs_evaluations", "jacobian_evaluations", "linear_setups")
    runs = [engine.run(sc, backend=backend).summary()["integrator"] for _ in range(3)]
    for r in runs[1:]:
        assert {k: r[k] for k in keys} == {k: runs[0][k] for k in keys}
    first = runs[0]
    assert 0 < first["jacobian_evaluations"] <= first["linear_setups"] < first["steps"]


def test_state_layout_comes_from_the_manifest():
    lay = artifacts.layout()
    entries = [lay.input(g).entries for g in ("q", "v", "est")]
    assert engine.PATH_STATE == tuple(e for group in entries for e in group)
    assert engine.WORLD_STATE[3:] == engine.PATH_STATE[3:]
