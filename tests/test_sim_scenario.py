"""Scenario dataclasses and the TOML loader: every example loads, every bad key or
value is refused with a message naming the key and what is allowed."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import pytest

from runtime.control.params import ControllerParams, HFunction, LambdaForm
from runtime.sim.scenario import (
    Frame,
    Friction,
    Integration,
    Mode,
    PathKind,
    Scenario,
    SpeedKind,
    SpeedProfile,
    TorqueDisturbance,
    load_scenario,
    scenario_from_dict,
)

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"

BASE = {
    "name": "t",
    "path": {"type": "circle", "radius": 5.0},
    "speed": {"profile": "constant", "v": 3.0},
    "initial": {"q": [0.0, 1.0, -0.7328, -0.041]},
    "robot": {"preset": "paper"},
    "controller": {"preset": "paper"},
    "integration": {"t_final": 1.0, "dt": 1e-3},
}


def with_(changes: dict) -> dict:
    """BASE with ``{"section.key": value}`` applied (value None deletes the key)."""
    data = copy.deepcopy(BASE)
    for dotted, value in changes.items():
        *sections, key = dotted.split(".")
        table = data
        for s in sections:
            table = table.setdefault(s, {})
        if value is None:
            table.pop(key, None)
        else:
            table[key] = value
    return data


def test_examples_load():
    files = sorted(SCENARIOS.glob("*.toml"))
    assert {f.stem for f in files} >= {"paper_circle", "straight_line", "sinusoidal",
                                       "waypoints"}
    for f in files:
        sc = load_scenario(f)
        assert isinstance(sc, Scenario) and sc.name


def test_paper_file_is_the_paper_preset():
    assert load_scenario(SCENARIOS / "paper_circle.toml") == Scenario.paper()


def test_examples_cover_the_path_kinds_and_h():
    loaded = {f.stem: load_scenario(f) for f in SCENARIOS.glob("*.toml")}
    assert loaded["straight_line"].h is HFunction.IDENTITY
    assert loaded["straight_line"].path.kind is PathKind.LINE
    assert loaded["sinusoidal"].path.kind is PathKind.SINUSOIDAL
    assert loaded["sinusoidal"].speed.kind is SpeedKind.RAMP
    assert loaded["sinusoidal"].controller.R == pytest.approx(1 / 0.15)  # path R default
    assert loaded["waypoints"].path.kind is PathKind.WAYPOINTS
    assert loaded["circle_sampled_1khz"].integration.mode is Mode.SAMPLED
    assert loaded["circle_sampled_1khz"].friction is not None
    free = loaded["circle_offset_free"]
    assert free.controller == ControllerParams.paper().with_variant("offset_free")
    assert free.friction is not None and free.est0.tolist() == [0.91, 2.0, 0.0, 0.0]


def test_offset_free_variant_from_toml_and_its_own_values():
    data = {**BASE, "controller": {"preset": "paper", "variant": "offset_free",
                                   "gamma_w": [10.0, 20.0]}}
    c = scenario_from_dict(data).controller
    assert c.delta1 == 0.0 and c.k_b == 1.0 and c.gamma_w == (10.0, 20.0)  # given: kept
    assert c.w_max == ControllerParams.paper().with_variant("offset_free").w_max
    with pytest.raises(ValueError, match=r"controller.w_max\[1\] = -1.0: must be >= 0"):
        scenario_from_dict({**BASE, "controller": {"preset": "paper", "w_max": [1.0, -1.0]}})


def test_defaults_and_round_trip():
    sc = scenario_from_dict(BASE)
    assert sc.bhat0 == 0.91 and sc.chat0 == 2.0  # b0, c0
    assert sc.integration.frame is Frame.PATH and sc.integration.mode is Mode.CONTINUOUS
    assert sc.integration.solver is None  # cvodes where the engine applies, else rk4
    assert sc.integration.record_interval == pytest.approx(1e-3)
    d = sc.to_dict()
    again = scenario_from_dict({k: v for k, v in d.items()})
    assert again == sc


# Every invalid key or value: (changes to BASE, words the message must contain).
BAD = {
    "unknown section": ({"solver": {"x": 1}}, ["solver", "allowed", "integration"]),
    "missing section": ({"speed": None}, ["[speed]", "required"]),
    "name not a string": ({"name": 3}, ["name", "string"]),
    "path type missing": ({"path.type": None}, ["path.type", "circle", "waypoints"]),
    "path type unknown": ({"path.type": "spiral"}, ["path.type", "'circle'", "'line'",
                                                    "'sinusoidal'", "'waypoints'"]),
    "path key unknown": ({"path.radus": 5.0}, ["path.radus", "allowed", "radius"]),
    "path key of another kind": ({"path.amplitude": 0.1}, ["path.amplitude", "circle"]),
    "radius missing": ({"path.radius": None}, ["path.radius", "required"]),
    "radius negative": ({"path.radius": -1.0}, ["path.radius", "(0, inf]"]),
    "radius not a number": ({"path.radius": "5"}, ["path.radius", "real number"]),
    "ccw not bool": ({"path.ccw": 1}, ["path.ccw", "true or false"]),
    "center shape": ({"path.center": [0.0]}, ["path.center", "2 real numbers"]),
    "line R": ({"path": {"type": "line", "R": 0.0}, "controller.R": 1.0},
               ["path.R", "(0, inf]"]),
    "wavelength": ({"path": {"type": "sinusoidal", "amplitude": 0.1, "wavelength": 0.0}},
                   ["path.wavelength", "(0, inf]"]),
    "waypoints too few": ({"path": {"type": "waypoints", "points": [[0, 0], [1, 1]]}},
                          ["path.points", "at least 3"]),
    "waypoints coincide": ({"path": {"type": "waypoints", "points": [[0, 0], [0, 0], [1, 1]]}},
                           ["path.points", "coincide"]),
    "speed profile": ({"speed.profile": "step"}, ["speed.profile", "'constant'", "'ramp'",
                                                  "'sinusoid'"]),
    "speed unknown key": ({"speed.vmax": 1.0}, ["speed.vmax", "allowed"]),
    "speed v missing": ({"speed.v": None}, ["speed.v", "required"]),
    "speed v zero": ({"speed.v": 0.0}, ["speed.v", "(0, inf]"]),
    "speed below eps_v": ({"speed.v": 0.05}, ["speed", "eps_v"]),
    "ramp needs v_end": ({"speed.profile": "ramp", "speed.duration": 1.0},
                         ["speed.v_end", "required"]),
    "ramp key on constant": ({"speed.duration": 1.0}, ["speed.duration", "not used"]),
    "sinusoid amplitude too big": ({"speed": {"profile": "sinusoid", "v": 3.0,
                                              "amplitude": 3.0, "period": 2.0}},
                                   ["speed.amplitude", "[0, 3)"]),
    "initial neither": ({"initial.q": None}, ["initial", "exactly one of q"]),
    "initial both": ({"initial.pose": [4.0, 0.0, 0.8]}, ["initial", "exactly one of q"]),
    "initial q size": ({"initial.q": [0.0, 1.0, 0.0]}, ["initial.q", "4 real numbers"]),
    "initial theta": ({"initial.q": [0.0, 1.0, 1.6, 0.0]}, ["initial.q[2]", "theta",
                                                             "(-1.5708, 1.5708)"]),
    "initial beta": ({"initial.q": [0.0, 1.0, 0.0, -2.0]}, ["initial.q[3]", "beta"]),
    "initial pose without beta": ({"initial.q": None, "initial.pose": [4.0, 0.0, 0.8]},
                                  ["initial.beta", "required"]),
    "initial unknown": ({"initial.w": [0, 0]}, ["initial.w", "allowed", "q", "pose"]),
    "bhat outside": ({"initial.bhat": 2.0}, ["initial.bhat", "[0.714286, 1.25]"]),
    "chat outside": ({"initial.chat": 1.0}, ["initial.chat", "[1.66667, 5]"]),
    "robot preset": ({"robot.preset": "big"}, ["robot.preset", "'paper'"]),
    "robot unknown": ({"robot.mass": 1.0}, ["robot.mass", "allowed", "m", "I_s"]),
    "robot mass": ({"robot.m": -1.0}, ["robot.m = -1.0", "> 0"]),
    "robot l missing": ({"robot": {"m": 1.0, "I": 1.0, "r": 0.4}}, ["robot.l", "required"]),
    "robot slope": ({"robot.slope": 2.0}, ["robot", "slope", "(-pi/2, pi/2)"]),
    "controller preset": ({"controller.preset": "fast"}, ["controller.preset", "'paper'"]),
    "controller unknown": ({"controller.k1": 1.0}, ["controller.k1", "allowed", "k2",
                                                     "delta2"]),
    "controller gain": ({"controller.k2": 0.0}, ["controller", "k2", "> 0"]),
    "controller gain type": ({"controller.k3": "1"}, ["controller.k3", "real number"]),
    "controller b0": ({"controller.b0": 2.0}, ["controller", "b0", "(1/l_max, 1/l_min)"]),
    "controller Kp": ({"controller.Kp": [[1, 0], [0, -1]]}, ["controller", "Kp",
                                                             "positive definite"]),
    "controller h": ({"controller.h": "atan"}, ["controller.h", "'tan'", "'identity'"]),
    "controller lambda": ({"controller.lambda_form": "x"}, ["controller.lambda_form",
                                                            "'derived'", "'paper'"]),
    "controller R beyond path": ({"controller.R": 6.0}, ["controller.R", "path's R"]),
    "identity on a circle": ({"controller.h": "identity"}, ["controller.h", "straight"]),
    "controller required": ({"controller": {"k2": 1.0}}, ["controller.k3", "required"]),
    "t_final missing": ({"integration.t_final": None}, ["integration.t_final", "required"]),
    "t_final negative": ({"integration.t_final": -1.0}, ["integration.t_final", "(0, inf]"]),
    "dt zero": ({"integration.dt": 0.0}, ["integration.dt", "(0, 0.1]"]),
    "dt too big": ({"integration.dt": 0.5}, ["integration.dt", "(0, 0.1]"]),
    "dt above t_final": ({"integration.dt": 0.1, "integration.t_final": 0.05},
                         ["integration.t_final", "integration.dt"]),
    "mode": ({"integration.mode": "discrete"}, ["integration.mode", "'continuous'",
                                                "'sampled'"]),
    "frame": ({"integration.frame": "body"}, ["integration.frame", "'world'", "'path'"]),
    "Ts missing": ({"integration.mode": "sampled"}, ["integration.Ts", "required"]),
    "Ts not multiple": ({"integration.mode": "sampled", "integration.Ts": 1.5e-3},
                        ["integration.Ts", "multiple", "integration.dt"]),
    "Ts in continuous": ({"integration.Ts": 1e-3}, ["integration.Ts", "sampled"]),
    "record interval": ({"integration.record_interval": 1.5e-3},
                        ["integration.record_interval", "multiple"]),
    "integration unknown": ({"integration.method": "rk45"}, ["integration.method", "allowed",
                                                             "dt"]),
    "path frame with slope": ({"integration.frame": "path", "robot.slope": 0.1},
                              ["integration.frame", "slope"]),
    "disturbance unknown": ({"disturbance": {"amp": [1, 1]}}, ["disturbance.amp", "allowed",
                                                               "amplitude"]),
    "disturbance shape": ({"disturbance": {"bias": 1.0}}, ["disturbance.bias",
                                                           "2 real numbers"]),
    "disturbance frequency": ({"disturbance": {"frequency": [-1.0, 1.0]}},
                              ["disturbance.frequency[0]", "[0, inf]"]),
    "friction negative": ({"friction": {"coulomb": [-0.1, 0.0]}},
                          ["friction.coulomb[0]", "[0, inf]"]),
    "friction v_eps": ({"friction": {"v_eps": 0.0}}, ["friction.v_eps", "(0, inf]"]),
    "friction unknown": ({"friction": {"stiction": [1, 1]}}, ["friction.stiction", "allowed"]),
}


@pytest.mark.parametrize("case", BAD)
def test_bad_scenario_names_key_and_allowed_values(case):
    changes, words = BAD[case]
    with pytest.raises(ValueError) as info:
        scenario_from_dict(with_(changes))
    text = str(info.value)
    for w in words:
        assert w in text, f"{case}: {w!r} not in {text!r}"


def test_bad_file_names_the_file(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text('[path]\ntype = "circle"\nradius = 5\n[speed]\nv = 3\n[initial]\n'
                 'q = [0, 1, 0, 0]\n[integration]\nt_final = 1\ndt = -1\n')
    with pytest.raises(ValueError, match=r"bad\.toml: integration\.dt = -1"):
        load_scenario(f)
    f.write_text("[path\n")
    with pytest.raises(ValueError, match="not valid TOML"):
        load_scenario(f)


def test_speed_profiles():
    ramp = SpeedProfile(kind="ramp", v=1.0, v_end=3.0, t_start=1.0, duration=2.0)
    assert ramp(0.5) == (1.0, 0.0) and ramp(5.0) == (3.0, 0.0)
    v, vdot = ramp(2.0)
    assert v == pytest.approx(2.0) and vdot == pytest.approx(math.pi / 2)
    h = 1e-6
    for t in (1.3, 2.7):  # the derivative is the derivative
        assert ramp(t)[1] == pytest.approx((ramp(t + h)[0] - ramp(t - h)[0]) / (2 * h), rel=1e-6)
    sine = SpeedProfile(kind="sinusoid", v=3.0, amplitude=0.5, period=4.0)
    assert sine.minimum == 2.5
    assert sine(1.0) == pytest.approx((3.5, 0.0))


def test_uncertainty_is_bounded():
    fr = Friction(coulomb=(0.5, 0.1), viscous=(2.0, 1.0), limit=(1.0, 0.5))
    assert fr(100.0, -100.0) == (-1.0, 0.5)
    assert fr(0.0, 0.0) == (0.0, 0.0)
    dist = TorqueDisturbance(bias=(0.1, 0.0), amplitude=(0.2, 0.3), frequency=(1.0, 2.0))
    assert dist.bound == pytest.approx((0.3, 0.3))
    assert all(abs(dist(t)[i]) <= dist.bound[i] + 1e-15 for t in (0.1, 0.37, 2.2)
               for i in range(2))


def test_integration_steps():
    integ = Integration(t_final=1.0, dt=1e-4, mode="sampled", Ts=1e-3)
    assert (integ.steps, integ.substeps, integ.record_every) == (10_000, 10, 10)
    assert LambdaForm.PAPER is not LambdaForm.DERIVED  # both selectable in TOML


def test_run_time_law_parameters_noise_and_saturation_from_toml(tmp_path):
    from runtime.sim.loop._run import scenario_hooks

    text = (SCENARIOS / "paper_circle.toml").read_text().replace(
        'preset = "paper"       # k2',
        'variant = "corrected"\ntau_max = [50.0, inf]\ntau_plausible = 1e4\nIs_min = 0.03\n'
        'preset = "paper"       # k2')
    text += ("\n[noise]\nsigma = [0, 0.001, 0.001, 0, 0.01, 0]\nhold = 2\nseed = 5\n"
             "\n[saturation]\ntorque_limit = [100.0, 200.0]\n")
    f = tmp_path / "law.toml"
    f.write_text(text)
    sc = load_scenario(f)
    c = sc.controller
    assert (c.kappa_ts, c.k_b) == (2.0, 1.0)  # the corrected variant
    assert c.tau_max == (50.0, None) and c.tau_plausible == 1e4 and c.Is_min == 0.03
    hooks = scenario_hooks(sc)
    assert hooks.noise_sigma == (0, 0.001, 0.001, 0, 0.01, 0) and hooks.noise_hold == 2
    assert hooks.seed == 5 and hooks.torque_limit == (100.0, 200.0)
    assert scenario_from_dict(sc.to_dict()).noise == sc.noise  # round trip
