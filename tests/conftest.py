"""Shared fixtures: the derivation is run once per test session."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def bs_tan():
    from derive.backstepping import derive_backstepping
    from derive.config import HFunction

    return derive_backstepping(HFunction.TAN)


@pytest.fixture(scope="session")
def build_tan():
    from derive.config import DeriveConfig, HFunction
    from derive.controller import build_controller

    return build_controller(DeriveConfig(h=HFunction.TAN))
