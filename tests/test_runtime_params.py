"""ControllerParams: validation messages per field, the paper preset, the p vector."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from runtime import ControllerParams, LambdaForm
from runtime.control import artifacts

PAPER = ControllerParams.paper()

# (field, bad value, regex the message must match): every field at least once.
BAD_VALUES = [
    *[(f, v, rf"^{f}={v!r}: must be > 0$") for f in
      ("k2", "k3", "k4", "gamma1", "gamma2", "delta2", "R", "eps_v", "m_max",
       "m_min", "Is_min", "tau_plausible")
      for v in (0.0, -1.0)],
    *[(f, -0.5, rf"^{f}=-0.5: must be >= 0$") for f in ("delta1", "I_max", "Is_max",
                                                         "g_slope_max", "kappa_ts", "k_b")],
    ("m_min", 3.0, r"^m_min=3.0: must be <= m_max=2.0$"),
    ("Is_min", 0.2, r"^Is_min=0.2: must be <= Is_max=0.1$"),
    ("tau_max", (0.0, None),
     r"^tau_max\[0\]=0.0: must be None \(no limit\) or in \(0, 1e\+30\] N m$"),
    ("tau_max", (None, -math.inf), r"^tau_max\[1\]=-inf: must be finite$"),
    ("tau_max", (None, 2e30), r"^tau_max\[1\]=2e\+30: must be None"),
    ("tau_max", 100.0, r"^tau_max=100.0: must be two limits \(tau1, tau2\) in N m"),
    ("tau_max", (1.0, 2.0, 3.0), r"^tau_max=\(1.0, 2.0, 3.0\): must be two limits"),
    ("tau_max", ("x", None), r"^tau_max\[0\]='x': must be a real number$"),
    ("k2", math.nan, r"^k2=nan: must be finite$"),
    ("R", math.inf, r"^R=inf: must be finite$"),
    ("delta2", "abc", r"^delta2='abc': must be a real number$"),
    ("gamma1", True, r"^gamma1=True: must be a real number, not a bool$"),
    ("l_min", 0.0, r"^l_min=0.0: must be > 0$"),
    ("l_min", 1.5, r"^l_max=1.4: must be > l_min=1.5$"),
    ("l_max", 0.7, r"^l_max=0.7: must be > l_min=0.8$"),
    ("r_min", -0.2, r"^r_min=-0.2: must be > 0$"),
    ("r_max", 0.2, r"^r_max=0.2: must be > r_min=0.2$"),
    ("b0", 0.5, r"^b0=0.5: must be in \(1/l_max, 1/l_min\) = \(0.714286, 1.25\)$"),
    ("b0", 1 / 1.4, r"^b0=0.714\d*: must be in \(1/l_max, 1/l_min\)"),
    ("b0", 1.25, r"^b0=1.25: must be in \(1/l_max, 1/l_min\)"),
    ("c0", 1.0, r"^c0=1.0: must be in \(1/r_max, 1/r_min\) = \(1.66667, 5\)$"),
    ("c0", 5.0, r"^c0=5.0: must be in \(1/r_max, 1/r_min\)"),
    ("Kp", ((1.0, 2.0), (3.0, 1.0)), r"^Kp=.*: must be symmetric"),
    ("Kp", ((1.0, 0.0), (0.0, -1.0)), r"^Kp=.*: must be positive definite"),
    ("Kp", (1.0, 2.0, 1.0), r"^Kp=.*: must be positive definite .*det=-3"),
    ("Kp", (0.0, 0.0, 1.0), r"^Kp=.*: must be positive definite"),
    ("Kp", (1.0, 2.0), r"^Kp=.*: must be a 2x2 matrix or \(kp11, kp12, kp22\)$"),
    ("Kp", ((1.0, math.nan), (math.nan, 1.0)), r"^Kp=.*: entries must be finite$"),
    ("Kp", "diag", r"^Kp='diag': must be a 2x2 matrix"),
    ("lambda_form", "paper", r"^lambda_form='paper': must be one of"),
    ("k2", "1", r"^k2='1': must be a real number$"),
    # The Step 4 extensions (derive/step4.py).
    ("kappa_ts", -1.0, r"^kappa_ts=-1.0: must be >= 0$"),
    ("k_b", -0.1, r"^k_b=-0.1: must be >= 0$"),
    ("m_min", 0.0, r"^m_min=0.0: must be > 0$"),
    ("m_min", 3.0, r"^m_min=3.0: must be <= m_max=2.0$"),
    ("Is_min", -1.0, r"^Is_min=-1.0: must be > 0$"),
    ("Is_min", 0.2, r"^Is_min=0.2: must be <= Is_max=0.1$"),
    ("tau_max", (100.0, 0.0), r"^tau_max\[1\]=0.0: must be None \(no limit\) or in"),
    ("tau_max", (math.nan, 1.0), r"^tau_max\[0\]=nan: must be finite$"),
    ("tau_plausible", -math.inf, r"^tau_plausible=-inf: must be finite$"),
    # The offset-free law's offset estimates.
    ("gamma_w", (1.0, -2.0), r"^gamma_w\[1\]=-2.0: must be >= 0 \[gain\]$"),
    ("gamma_w", 5.0, r"^gamma_w=5.0: must be two numbers \(channel 1, channel 2\) >= 0"),
    ("w_max", (math.inf, 0.0), r"^w_max\[0\]=inf: must be finite$"),
    ("w_max", (1.0, 2.0, 3.0), r"^w_max=\(1.0, 2.0, 3.0\): must be two numbers"),
    ("w_max", ("1", 0.0), r"^w_max\[0\]='1': must be a real number$"),
]


@pytest.mark.parametrize(("field", "value", "message"), BAD_VALUES,
                         ids=[f"{f}={v!r}" for f, v, _ in BAD_VALUES])
def test_bad_value_names_field_value_and_range(field, value, message):
    with pytest.raises(ValueError, match=message):
        dataclasses.replace(PAPER, **{field: value})


def test_every_field_has_a_bad_value_case():
    assert {f.name for f in dataclasses.fields(ControllerParams)} == {f for f, _, _ in BAD_VALUES}


def test_required_fields_have_no_default():
    defaults = {f.name for f in dataclasses.fields(ControllerParams)
                if f.default is not dataclasses.MISSING}
    # The paper is silent on the Lambda variant and on the bound parameters; the Step 4
    # extensions beyond the paper default to the sampled-data law, no damping, no limit.
    assert defaults == {"lambda_form", *artifacts.layout().bound_param_defaults,
                        "kappa_ts", "m_min", "Is_min", "k_b", "tau_max", "tau_plausible",
                        "gamma_w", "w_max"}


def test_every_bad_field_is_reported_at_once():
    with pytest.raises(ValueError) as info:
        dataclasses.replace(PAPER, k2="1", k3=-1.0, delta2=math.nan, Kp=(1.0, 2.0))
    parts = str(info.value).split("; ")
    assert [p.split("=")[0] for p in parts] == ["k2", "k3", "delta2", "Kp"], parts


def test_paper_preset_is_section_v():
    p = PAPER
    assert (p.k2, p.k3, p.k4) == (1, 1, 1)
    assert p.Kp == ((1, 0), (0, 1))
    assert (p.delta1, p.delta2, p.gamma1, p.gamma2) == (0.1, 0.1, 1, 1)
    assert (p.b0, p.c0) == (0.91, 2)
    assert (p.l_min, p.l_max, p.r_min, p.r_max, p.R) == (0.8, 1.4, 0.2, 0.6, 5)
    assert p.eps_v == 0.1
    assert p.lambda_form is LambdaForm.DERIVED
    for name, value in artifacts.layout().bound_param_defaults.items():
        assert getattr(p, name) == value


def test_to_vector_follows_manifest_order():
    p = dataclasses.replace(PAPER, Kp=(2.0, 0.5, 3.0), lambda_form=LambdaForm.PAPER, k3=7.0)
    vec = p.to_vector()
    names = artifacts.layout().params
    assert vec.shape == (len(names),)
    by_name = dict(zip(names, vec.tolist(), strict=True))
    assert (by_name["kp11"], by_name["kp12"], by_name["kp22"]) == (2.0, 0.5, 3.0)
    assert by_name["lambda_paper"] == 1.0
    assert by_name["k3"] == 7.0 and by_name["R"] == 5.0


def test_kp_forms_are_equivalent_and_stored_as_matrix():
    a = dataclasses.replace(PAPER, Kp=(2.0, 0.5, 3.0))
    b = dataclasses.replace(PAPER, Kp=np.array([[2.0, 0.5], [0.5, 3.0]]))
    assert a == b and a.Kp == ((2.0, 0.5), (0.5, 3.0))


def test_params_are_frozen_and_keyword_only():
    with pytest.raises(dataclasses.FrozenInstanceError):
        PAPER.k2 = 2.0  # type: ignore[misc]
    with pytest.raises(TypeError):
        ControllerParams(1.0)  # type: ignore[misc]


def test_delta1_zero_is_admitted():
    # Adaptation by projection alone (the offset-free law); the paper asks delta1 > 0.
    assert dataclasses.replace(PAPER, delta1=0.0).delta1 == 0.0


def test_variants_set_their_fields_from_the_manifest():
    from runtime import LawVariant

    assert {v.value for v in LawVariant} == set(artifacts.layout().law_variants)
    free = PAPER.with_variant("offset_free")
    assert free == PAPER.with_variant(LawVariant.OFFSET_FREE)
    man = artifacts.layout().law_variants["offset_free"]
    assert free.delta1 == man["delta1"] == 0.0
    assert free.gamma_w == (man["gamma_w1"], man["gamma_w2"]) and min(free.gamma_w) > 0
    assert free.w_max == (man["w_max1"], man["w_max2"]) and min(free.w_max) > 0
    assert (free.k_b, free.kappa_ts) == (1.0, 2.0)
    # The other variants switch the compensation off and keep delta1.
    back = free.with_variant("corrected")
    assert back.gamma_w == back.w_max == (0.0, 0.0) and back.delta1 == 0.0
    assert PAPER.with_variant("corrected").delta1 == PAPER.delta1
    by_name = dict(zip(artifacts.layout().params, free.to_vector().tolist(), strict=True))
    assert (by_name["gamma_w1"], by_name["w_max2"]) == (free.gamma_w[0], free.w_max[1])


def test_initial_estimates_and_box():
    est = PAPER.initial_estimates()
    assert est.tolist() == [PAPER.b0, PAPER.c0, 0.0, 0.0]
    assert artifacts.layout().input("est").entries == ("bhat", "chat", "what1", "what2")
    lo, hi = PAPER.with_variant("offset_free").estimate_box
    w1, w2 = PAPER.with_variant("offset_free").w_max
    assert lo.tolist() == [1 / 1.4, 1 / 0.6, -w1, -w2]
    assert hi.tolist() == [1 / 0.8, 1 / 0.2, w1, w2]
    assert np.all((lo <= est) & (est <= hi))
