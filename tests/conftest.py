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


@pytest.fixture(scope="session")
def vehicle_chain():
    """``vehicle_chain(name)``: the pipeline's Steps 1..n of a vehicle, derived once."""
    from derive.pipeline.chain import derive_chain
    from derive.vehicles import vehicle

    cache = {}

    def get(name: str):
        if name not in cache:
            cache[name] = derive_chain(vehicle(name))
        return cache[name]

    return get


@pytest.fixture(scope="session")
def vehicle_law(vehicle_chain):
    """``vehicle_law(name)``: the pipeline's Step 4 of a vehicle, derived once."""
    from derive.pipeline.dynamic import derive_dynamic_law

    cache = {}

    def get(name: str):
        if name not in cache:
            cache[name] = derive_dynamic_law(vehicle_chain(name))
        return cache[name]

    return get


@pytest.fixture(scope="session")
def vehicle_build():
    """``vehicle_build(name)``: the pipeline's compiled law of a vehicle, built once."""
    from derive.pipeline.assemble import build_vehicle_controller
    from derive.vehicles import vehicle

    cache = {}

    def get(name: str):
        if name not in cache:
            cache[name] = build_vehicle_controller(vehicle(name))
        return cache[name]

    return get
