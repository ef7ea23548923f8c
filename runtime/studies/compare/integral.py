"""The integral action the geometric peers and the LQR share, with its anti-windup.

``z = int e dt`` of a tracking error ``e`` (d for pure pursuit, the front-axle error
for Stanley), run every period.  Anti-windup, the same for every peer: it integrates
only inside the zone ``|e| < zone`` (far from the path the geometric law alone steers,
as practitioners run an integrator) and while the steering set point is not at the
stop (conditional integration); ``|k_i z|`` is capped at ``cap`` (a share of the
steering range).
"""

from __future__ import annotations

import math


class Integrator:
    """``z`` with the zone, the conditional integration and the cap of the docstring."""

    __slots__ = ("Ts", "k_i", "zone", "z_cap", "z")

    def __init__(self, Ts: float, k_i: float, zone: float, cap: float):
        if not (math.isfinite(k_i) and k_i >= 0):
            raise ValueError(f"k_i={k_i!r}: must be finite and >= 0 (0: no integral action)")
        self.Ts, self.k_i, self.zone = Ts, float(k_i), zone
        self.z_cap = cap / self.k_i if self.k_i > 0 else 0.0
        self.z = 0.0

    def reset(self) -> None:
        self.z = 0.0

    @property
    def term(self) -> float:
        """``k_i z``."""
        return self.k_i * self.z

    def update(self, e: float, at_stop: bool) -> None:
        if self.k_i > 0 and abs(e) < self.zone and not at_stop:
            self.z = min(max(self.z + self.Ts * e, -self.z_cap), self.z_cap)
