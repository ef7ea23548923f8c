"""Checks shared by the scenario sections: each error names the key and the allowed range."""

from __future__ import annotations

import enum
import math
from typing import Any

import numpy as np


def _real(key: str, value: Any, *, lo: float | None = None, hi: float | None = None,
          lo_open: bool = False, hi_open: bool = False) -> float:
    """A finite real number in a range, or a ValueError naming ``key`` and the range."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{key} = {value!r}: must be a real number")
    x = float(value)
    rng = f"{'(' if lo_open else '['}{'-inf' if lo is None else f'{lo:g}'}, " \
          f"{'inf' if hi is None else f'{hi:g}'}{')' if hi_open else ']'}"
    if not math.isfinite(x):
        raise ValueError(f"{key} = {value!r}: must be finite, in {rng}")
    if lo is not None and (x <= lo if lo_open else x < lo):
        raise ValueError(f"{key} = {value!r}: must be in {rng}")
    if hi is not None and (x >= hi if hi_open else x > hi):
        raise ValueError(f"{key} = {value!r}: must be in {rng}")
    return x


def _pair(key: str, value: Any, n: int = 2) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise ValueError(f"{key} = {value!r}: must be a list of {n} real numbers")
    return tuple(_real(f"{key}[{i}]", v) for i, v in enumerate(value))


def _choice(key: str, value: Any, enum_cls: type[enum.Enum]) -> enum.Enum:
    """An enum member from its string value or (lower-case) name."""
    if isinstance(value, enum_cls):
        return value
    for m in enum_cls:
        if isinstance(value, str) and value.lower() in (str(m.value), m.name.lower()):
            return m
    allowed = [m.value if isinstance(m.value, str) else m.name.lower() for m in enum_cls]
    raise ValueError(f"{key} = {value!r}: must be one of {', '.join(map(repr, allowed))}")


def _frozen(value: Any) -> Any:
    """Lists (of lists) as tuples, so that options compare and hash by value."""
    if isinstance(value, (list, tuple, np.ndarray)):
        return tuple(_frozen(v) for v in value)
    return value


def _steps(key: str, interval: float, dt: float) -> int:
    """``interval / dt`` as an integer, or a ValueError naming ``key``."""
    n = round(interval / dt)
    if n < 1 or abs(n * dt - interval) > 1e-9 * interval:
        raise ValueError(f"{key} = {interval!r}: must be a positive integer multiple of "
                         f"integration.dt = {dt!r}")
    return n
