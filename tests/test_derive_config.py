"""An inconsistent derivation configuration fails with a clear message, leaving
generated/ untouched."""

from __future__ import annotations

import pytest
import sympy as sp

from derive.config import BoundFunctions, DeriveConfig, car_bounds
from derive.emit import generate
from derive.model import beta


def test_bound_function_with_unknown_symbol():
    mass = sp.Symbol("mass_true")
    with pytest.raises(ValueError, match=r"f_M uses \['mass_true'\].*not inputs"):
        BoundFunctions(f_M=mass * sp.cos(beta), f_C=sp.Integer(0), f_G=sp.Integer(0),
                       params=(), defaults=())


def test_bound_defaults_must_match_params():
    m = sp.Symbol("m_max")
    with pytest.raises(ValueError, match="one default per parameter"):
        BoundFunctions(f_M=m, f_C=sp.Integer(0), f_G=sp.Integer(0), params=(m,), defaults=())


@pytest.mark.parametrize("R", [0.0, -1.0, float("nan")])
def test_R_must_be_positive(R):
    with pytest.raises(ValueError, match="R must be > 0"):
        DeriveConfig(R_default=R)


def test_unknown_h_option():
    with pytest.raises(ValueError, match=r"not a known h\(d\); allowed: \['tan', 'identity'\]"):
        DeriveConfig(h="cubic")


def test_name_must_be_c_identifier():
    with pytest.raises(ValueError, match="C identifier"):
        DeriveConfig(name="my controller")


def test_failed_derivation_leaves_output_untouched(tmp_path, monkeypatch):
    out = tmp_path / "generated"
    out.mkdir()
    (out / "sentinel.txt").write_text("old")
    import derive.emit as emit

    def boom(*a, **k):
        raise RuntimeError("codegen failed")

    monkeypatch.setattr(emit, "_write_c", boom)
    with pytest.raises(RuntimeError, match="codegen failed"):
        generate(out, DeriveConfig(bounds=car_bounds()))
    assert [p.name for p in out.iterdir()] == ["sentinel.txt"]
    assert not any(p.name.startswith(".derive-") for p in tmp_path.iterdir())
