"""The other sections of a scenario: speed profile, initial state, uncertainty
(``[integration]`` is in ``_integration``)."""

from __future__ import annotations

import dataclasses
import enum
import math
from typing import Any

from runtime.sim.scenario._validate import _choice, _pair, _real

# --- speed profile -------------------------------------------------------------------


class SpeedKind(enum.Enum):
    """Shapes of the speed reference ``v1*(t)``."""

    CONSTANT = "constant"
    RAMP = "ramp"
    SINUSOID = "sinusoid"


@dataclasses.dataclass(frozen=True, kw_only=True)
class SpeedProfile:
    """Speed reference ``v1*(t)`` [m/s] and its derivative.

    ``constant``: ``v``.  ``ramp``: from ``v`` to ``v_end`` between ``t_start`` and
    ``t_start + duration`` along half a cosine (``dv1*/dt`` continuous).
    ``sinusoid``: ``v + amplitude sin(2 pi t / period)``.  Theorem 1 needs
    ``v1* >= eps_v > 0``: :attr:`minimum` is checked against the controller's
    ``eps_v`` by :class:`Scenario`.
    """

    kind: SpeedKind = SpeedKind.CONSTANT
    v: float
    v_end: float | None = None
    t_start: float = 0.0
    duration: float | None = None
    amplitude: float | None = None
    period: float | None = None

    _FIELDS = {SpeedKind.CONSTANT: (("v",), ()),
               SpeedKind.RAMP: (("v", "v_end", "duration"), ("t_start",)),
               SpeedKind.SINUSOID: (("v", "amplitude", "period"), ())}

    def __post_init__(self) -> None:
        object.__setattr__(self, "kind", _choice("speed.profile", self.kind, SpeedKind))
        required, optional = self._FIELDS[self.kind]
        for f in dataclasses.fields(self):
            if f.name == "kind":
                continue
            value = getattr(self, f.name)
            if f.name not in required + optional:
                if value != f.default:
                    raise ValueError(f"speed.{f.name}: not used by a {self.kind.value} profile; "
                                     f"allowed: {', '.join(('profile',) + required + optional)}")
                continue
            if value is None:
                raise ValueError(f"speed.{f.name}: required for a {self.kind.value} profile")
        object.__setattr__(self, "v", _real("speed.v", self.v, lo=0, lo_open=True))
        if self.kind is SpeedKind.RAMP:
            object.__setattr__(self, "v_end", _real("speed.v_end", self.v_end, lo=0, lo_open=True))
            object.__setattr__(self, "duration", _real("speed.duration", self.duration, lo=0,
                                                       lo_open=True))
            object.__setattr__(self, "t_start", _real("speed.t_start", self.t_start, lo=0))
        elif self.kind is SpeedKind.SINUSOID:
            object.__setattr__(self, "amplitude", _real("speed.amplitude", self.amplitude,
                                                        lo=0, hi=self.v, hi_open=True))
            object.__setattr__(self, "period", _real("speed.period", self.period, lo=0,
                                                     lo_open=True))

    @property
    def is_constant(self) -> bool:
        return self.kind is SpeedKind.CONSTANT

    @property
    def minimum(self) -> float:
        """Smallest value of ``v1*(t)`` over ``t >= 0``."""
        if self.kind is SpeedKind.RAMP:
            return min(self.v, self.v_end)
        if self.kind is SpeedKind.SINUSOID:
            return self.v - self.amplitude
        return self.v

    def __call__(self, t: float) -> tuple[float, float]:
        """``(v1*(t), dv1*/dt(t))``."""
        if self.kind is SpeedKind.CONSTANT:
            return self.v, 0.0
        if self.kind is SpeedKind.RAMP:
            u = (t - self.t_start) / self.duration
            if u <= 0.0:
                return self.v, 0.0
            if u >= 1.0:
                return self.v_end, 0.0
            dv = self.v_end - self.v
            return (self.v + dv * (1 - math.cos(math.pi * u)) / 2,
                    dv * math.pi / (2 * self.duration) * math.sin(math.pi * u))
        w = 2 * math.pi / self.period
        return self.v + self.amplitude * math.sin(w * t), self.amplitude * w * math.cos(w * t)

    def distance(self, t: float) -> float:
        """``int_0^t v1*(tau) dtau`` [m]: how far the reference has progressed at ``t``."""
        if self.kind is SpeedKind.CONSTANT:
            return self.v * t
        if self.kind is SpeedKind.RAMP:
            a, T, dv = self.t_start, self.duration, self.v_end - self.v
            before = self.v * min(t, a)
            u = min(max(t - a, 0.0), T)
            during = self.v * u + dv / 2 * (u - T / math.pi * math.sin(math.pi * u / T))
            return before + during + self.v_end * max(t - a - T, 0.0)
        w = 2 * math.pi / self.period
        return self.v * t + self.amplitude / w * (1 - math.cos(w * t))

    def time_to_travel(self, length: float) -> float:
        """The time at which :meth:`distance` reaches ``length`` (> 0)."""
        if self.kind is SpeedKind.CONSTANT:
            return length / self.v
        lo, hi = 0.0, length / self.minimum
        for _ in range(200):  # distance is strictly increasing (v1* >= minimum > 0)
            mid = 0.5 * (lo + hi)
            if self.distance(mid) < length:
                lo = mid
            else:
                hi = mid
            if hi - lo <= 1e-13 * hi:
                break
        return hi

    def to_dict(self) -> dict[str, Any]:
        required, optional = self._FIELDS[self.kind]
        return {"profile": self.kind.value, **{k: getattr(self, k) for k in required + optional}}


# --- initial state ---------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, kw_only=True)
class InitialState:
    """Initial robot state and estimates.

    Give the configuration either in path coordinates, ``q = (s, d, theta, beta)``
    (as the paper does), or as a world pose ``pose = (x, y, psi)`` with ``beta``.
    ``bhat``/``chat`` default to the controller's ``b0``/``c0`` (the paper's choice).
    """

    q: tuple[float, float, float, float] | None = None
    pose: tuple[float, float, float] | None = None
    beta: float | None = None
    v: tuple[float, float] = (0.0, 0.0)
    bhat: float | None = None
    chat: float | None = None

    def __post_init__(self) -> None:
        if (self.q is None) == (self.pose is None):
            raise ValueError("initial: give exactly one of q = [s, d, theta, beta] or "
                             "pose = [x, y, psi] (with beta)")
        if self.q is not None:
            if self.beta is not None:
                raise ValueError("initial.beta: only with pose (q already holds beta)")
            q = _pair("initial.q", self.q, 4)
            for i, name in ((2, "theta"), (3, "beta")):
                _real(f"initial.q[{i}] ({name})", q[i], lo=-math.pi / 2, hi=math.pi / 2,
                      lo_open=True, hi_open=True)
            object.__setattr__(self, "q", q)
        else:
            object.__setattr__(self, "pose", _pair("initial.pose", self.pose, 3))
            if self.beta is None:
                raise ValueError("initial.beta: required with pose")
            object.__setattr__(self, "beta", _real("initial.beta", self.beta, lo=-math.pi / 2,
                                                   hi=math.pi / 2, lo_open=True, hi_open=True))
        object.__setattr__(self, "v", _pair("initial.v", self.v))
        for name in ("bhat", "chat"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, _real(f"initial.{name}", getattr(self, name)))

    def to_dict(self) -> dict[str, Any]:
        out = {k: (list(v) if isinstance(v, tuple) else v)
               for k, v in dataclasses.asdict(self).items() if v is not None}
        return out


# --- uncertainty -----------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, kw_only=True)
class TorqueDisturbance:
    """Bounded generalized disturbance ``bias + amplitude sin(2 pi frequency t + phase)``.

    Two components (wheel, steering) [N m], added to ``B tau`` in (2).  Bounded by
    ``|bias| + |amplitude|``.
    """

    bias: tuple[float, float] = (0.0, 0.0)
    amplitude: tuple[float, float] = (0.0, 0.0)
    frequency: tuple[float, float] = (1.0, 1.0)
    phase: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("bias", "amplitude", "frequency", "phase"):
            object.__setattr__(self, name, _pair(f"disturbance.{name}", getattr(self, name)))
        for i in range(2):
            _real(f"disturbance.frequency[{i}]", self.frequency[i], lo=0)

    def __call__(self, t: float) -> tuple[float, float]:
        b, a, f, p = self.bias, self.amplitude, self.frequency, self.phase
        return (b[0] + a[0] * math.sin(2 * math.pi * f[0] * t + p[0]),
                b[1] + a[1] * math.sin(2 * math.pi * f[1] * t + p[1]))

    @property
    def bound(self) -> tuple[float, float]:
        return tuple(abs(b) + abs(a) for b, a in zip(self.bias, self.amplitude, strict=True))

    def to_dict(self) -> dict[str, Any]:
        return {k: list(v) for k, v in dataclasses.asdict(self).items()}


@dataclasses.dataclass(frozen=True, kw_only=True)
class Friction:
    """Coulomb + viscous friction on (v1, v2), saturated at ``limit``.

    ``f_i = -clip(coulomb_i tanh(v_i / v_eps) + viscous_i v_i, -limit_i, limit_i)``
    (generalized forces [N, N m]).  ``tanh`` smooths the Coulomb sign over
    ``|v| < v_eps`` so that RK4 stays accurate; ``limit`` keeps it bounded.
    """

    coulomb: tuple[float, float] = (0.0, 0.0)
    viscous: tuple[float, float] = (0.0, 0.0)
    v_eps: float = 0.01
    limit: tuple[float, float] = (10.0, 10.0)

    def __post_init__(self) -> None:
        for name in ("coulomb", "viscous", "limit"):
            vals = _pair(f"friction.{name}", getattr(self, name))
            for i, x in enumerate(vals):
                _real(f"friction.{name}[{i}]", x, lo=0)
            object.__setattr__(self, name, vals)
        object.__setattr__(self, "v_eps", _real("friction.v_eps", self.v_eps, lo=0,
                                                lo_open=True))

    def __call__(self, v1: float, v2: float) -> tuple[float, float]:
        c, k, lim, e = self.coulomb, self.viscous, self.limit, self.v_eps
        f1 = c[0] * math.tanh(v1 / e) + k[0] * v1
        f2 = c[1] * math.tanh(v2 / e) + k[1] * v2
        return -min(max(f1, -lim[0]), lim[0]), -min(max(f2, -lim[1]), lim[1])

    def to_dict(self) -> dict[str, Any]:
        out = {k: list(v) if isinstance(v, tuple) else v
               for k, v in dataclasses.asdict(self).items()}
        return out

