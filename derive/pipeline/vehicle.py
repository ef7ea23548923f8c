"""The vehicle description: a value the backstepping pipeline consumes (issue 24).

One module per vehicle in ``derive/vehicles/`` returns a :class:`Vehicle`; the
pipeline (``derive.pipeline.chain``, ``.dynamic``, ``.assemble``, ``.lagrange``)
derives its law and its plant from it, whatever the chain length. A new vehicle is
a new module, never an edit of the pipeline (STYLE.md, "A model is a value").

What a vehicle states
---------------------
Kinematics in path coordinates q = (s, d, ...), eq. (3) of the paper generalized::

    q_dot = g1(q) u1 + g2(q) u2 + sum_j b_j g3_j(q) u1

``u1 = ds/dt`` is the progress speed, ``u2`` the steering-type input, the ``b_j``
are unknown constants within known bounds (:class:`DriftParameter`), curv(s) is
an undefined function. The measured quasi-velocities are ``v = diag(Psi) u``.
The output is z2 = h(d); ``chain_length`` is n, the number of errors z2..z_{n+1}
(u2 appears in dz_{n+1}/dt).

Dynamics (:class:`Dynamics`): a kinetic energy T(p, p_dot), a potential U(p), the
nonholonomic map p_dot = S(p) v in world coordinates p and the actuators' virtual
power; ``derive.pipeline.lagrange`` reduces them to M v_dot + C v + G = B tau. The
input matrix must be B = diag(c) B0(q) with B0 known and each c_i either 1 or an
unknown :class:`InputGain`. The unknown inertia enters only through known bounds
f_M, f_C, f_G (:class:`Bounds`, assumption 2 of the paper).

The controller never sees the true parameters: each unknown carries its
``plant_value`` (e.g. b = 1/l) only for the plant and the identities, and the law
uses its estimate and the known bounds ``lower``/``upper``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import sympy as sp

from derive.pipeline.symbols import R, curv, d, s, v1, v2


@dataclass(frozen=True)
class Coordinate:
    """A path coordinate, with its domain bound |q_i| < bound (None: unbounded)."""

    symbol: sp.Symbol
    meaning: str
    bound: sp.Expr | None = None
    #: Name of the domain margin ``bound - |q_i|`` (the runtime's error name).
    condition: str | None = None

    def __post_init__(self) -> None:
        if (self.bound is None) != (self.condition is None):
            raise ValueError(f"coordinate {self.symbol}: bound and condition go together")


@dataclass(frozen=True)
class KnownBound:
    """Two run-time parameters the controller knows: lower <= (true value) <= upper.

    ``sample`` is the range the seeded random test points draw both from.
    """

    lower: sp.Symbol
    upper: sp.Symbol
    meaning: str
    sample: tuple[float, float]

    def __post_init__(self) -> None:
        if not 0 < self.sample[0] < self.sample[1]:
            raise ValueError(f"KnownBound {self.lower}/{self.upper}: sample must be 0 < a < b")


@dataclass(frozen=True)
class KnownConstant:
    """A geometric constant the controller knows (a run-time input, e.g. a trailer length)."""

    symbol: sp.Symbol
    meaning: str
    sample: tuple[float, float]


@dataclass(frozen=True)
class SteadyState:
    """What the geometry predicts on a circle, and how to read it off the vehicle.

    ``predict(radius, geometry)`` gives each figure for the reference point on a
    circle of ``radius`` with the true lengths ``geometry`` (by parameter name);
    ``measure(values)`` reads the same figures off a state: ``values`` holds the
    coordinates, v1, v2 and the geometry by name. The formulas are in
    docs/vehicles.md.
    """

    names: tuple[str, ...]
    predict: Callable[[float, Mapping[str, float]], dict[str, float]]
    measure: Callable[[Mapping[str, float]], dict[str, float]]
    #: (name, formula) pairs, as docs/vehicles.md writes them.
    formulas: tuple[tuple[str, str], ...]


@dataclass(frozen=True)
class DriftParameter:
    """An unknown constant b scaling a drift field: q_dot contains b * field(q) * u1.

    ``estimate`` (bhat) moves by the update law (10) with adaptation gain ``gain``
    and leakage centre ``center``, projected onto [lower, upper] (expressions in
    the vehicle's known bounds). ``plant_value`` (e.g. 1/l) is b in plant symbols.
    """

    symbol: sp.Symbol
    field: sp.Matrix
    estimate: sp.Symbol
    gain: sp.Symbol
    center: sp.Symbol
    lower: sp.Expr
    upper: sp.Expr
    plant_value: sp.Expr
    meaning: str

    def __post_init__(self) -> None:
        # Immutable, so that the parameter can key the tuning-function dicts.
        object.__setattr__(self, "field", sp.ImmutableMatrix(self.field))

    @property
    def rate(self) -> sp.Symbol:
        """Free symbol for d(estimate)/dt while the update law is designed."""
        return sp.Symbol(f"{self.estimate}_dot", real=True)

    @property
    def tilde(self) -> sp.Symbol:
        """estimate - true value, collected to obtain the tuning functions."""
        return sp.Symbol(f"{self.symbol}_tilde", real=True)


@dataclass(frozen=True)
class InputGain:
    """An unknown constant gain c of torque channel ``channel``: row i of B is c * B0_i.

    Its estimate moves by the update law (14) with gain ``gain`` and centre
    ``center``, projected onto [lower, upper]; ``plant_value`` is c in plant symbols.
    """

    symbol: sp.Symbol
    channel: int
    estimate: sp.Symbol
    gain: sp.Symbol
    center: sp.Symbol
    lower: sp.Expr
    upper: sp.Expr
    plant_value: sp.Expr
    meaning: str

    def __post_init__(self) -> None:
        if self.channel not in (0, 1):
            raise ValueError(f"input gain {self.symbol}: channel={self.channel!r}; "
                             "allowed: 0 (progress) or 1 (steering)")

    @property
    def rate_full(self) -> sp.Symbol:
        """Placeholder of the unprojected rate of (14) (see derive/step4.py)."""
        return sp.Symbol(f"{self.estimate}_rate_full", real=True)


@dataclass(frozen=True)
class DomainCondition:
    """A domain margin: the state is valid while ``margin`` > 0 (strict) or >= 0."""

    name: str
    margin: sp.Expr
    strict: bool
    text: str


@dataclass(frozen=True)
class Bounds:
    """Known bounds of assumption 2: ||M|| <= f_M, ||C|| <= f_C, ||G|| <= f_G.

    The expressions may use q, v = (v1, v2), the vehicle's known bounds and
    constants, and the named bound parameters ``params`` (run-time inputs).
    """

    f_M: sp.Expr
    f_C: sp.Expr
    f_G: sp.Expr
    params: tuple[sp.Symbol, ...]
    defaults: tuple[float, ...]
    description: str
    #: The box of plant parameters the bounds claim to hold on: (parameter, lower,
    #: upper) in the bound parameters and known bounds; the tests search it.
    holds_on: tuple[tuple[sp.Symbol, sp.Expr, sp.Expr], ...] = ()

    def __post_init__(self) -> None:
        if len(self.params) != len(self.defaults):
            raise ValueError(f"Bounds.defaults has {len(self.defaults)} values for "
                             f"{len(self.params)} params; one default per parameter")


@dataclass(frozen=True)
class Dynamics:
    """The mechanics the plant and Step 4 are derived from (Lagrange-d'Alembert).

    ``world`` are the world coordinates p, ``world_rates`` the symbols of p_dot that
    ``kinetic_energy`` and ``actuator_power`` use, ``kinematic_map`` is S(p) with
    p_dot = S v. ``frame`` names the coordinates (x, y, heading) of the reference
    point the path coordinates describe. The shape coordinates (those of q other
    than s, d and the heading error) are the same symbols in p and q.
    ``parameters`` are the true physical parameters, in the plant's input order.
    ``inertia_lower_bounds`` are run-time parameters bounding each channel's
    inertia in v-coordinates from below (the Schur complement of M; the
    sampled-data layer of Step 4 needs them; the vehicle's docstring says why
    its choice holds).
    """

    world: tuple[sp.Symbol, ...]
    world_rates: tuple[sp.Symbol, ...]
    kinematic_map: sp.Matrix
    kinetic_energy: sp.Expr
    potential: sp.Expr
    actuator_power: sp.Expr
    torques: tuple[sp.Symbol, sp.Symbol]
    parameters: tuple[sp.Symbol, ...]
    frame: tuple[sp.Symbol, sp.Symbol, sp.Symbol]
    bounds: Bounds
    inertia_lower_bounds: tuple[sp.Symbol, sp.Symbol]
    description: str

    #: The ground inclination parameter: the potential vanishes at slope = 0, and the
    #: path-frame plant (which has no world heading) is defined only there.
    slope: sp.Symbol | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "kinematic_map", sp.ImmutableMatrix(self.kinematic_map))
        n = len(self.world)
        if len(self.world_rates) != n:
            raise ValueError("Dynamics: one rate symbol per world coordinate is required")
        if self.kinematic_map.shape != (n, 2):
            raise ValueError(f"Dynamics.kinematic_map has shape {self.kinematic_map.shape}; "
                             f"({n}, 2) is required (p_dot = S(p) v, v = (v1, v2))")
        if not set(self.frame) <= set(self.world):
            raise ValueError("Dynamics.frame must name three of the world coordinates")


@dataclass(frozen=True)
class Vehicle:
    """Everything the pipeline needs to derive a vehicle's law and plant."""

    name: str
    description: str
    coordinates: tuple[Coordinate, ...]
    drift: sp.Matrix
    steer: sp.Matrix
    drift_parameters: tuple[DriftParameter, ...]
    input_gains: tuple[InputGain, ...]
    #: v = diag(psi) u: the measured quasi-velocities in terms of u = (u1, u2).
    psi: tuple[sp.Expr, sp.Expr]
    chain_length: int
    known_bounds: tuple[KnownBound, ...]
    dynamics: Dynamics
    steady_state: SteadyState
    #: Known geometric constants the law uses (run-time inputs, e.g. a trailer length).
    known_constants: tuple[KnownConstant, ...] = ()
    #: Domain margins beyond the coordinates' bounds (e.g. 1 - curv d > 0).
    extra_conditions: tuple[DomainCondition, ...] = ()
    velocity_names: tuple[str, str] = ("v1", "v2")
    torque_names: tuple[str, str] = ("tau1", "tau2")

    def __post_init__(self) -> None:
        object.__setattr__(self, "drift", sp.ImmutableMatrix(self.drift))
        object.__setattr__(self, "steer", sp.ImmutableMatrix(self.steer))
        if not self.name.isidentifier():
            raise ValueError(f"vehicle name {self.name!r} must be an identifier")
        q = self.q
        if len(q) < 3 or q[0] != s or q[1] != d:
            raise ValueError(f"vehicle {self.name}: q must start with (s, d); got {q}")
        if len(set(q)) != len(q):
            raise ValueError(f"vehicle {self.name}: repeated coordinates in {q}")
        for label, g in (("drift", self.drift), ("steer", self.steer),
                         *((f"field of {p.symbol}", p.field) for p in self.drift_parameters)):
            if g.shape != (len(q), 1):
                raise ValueError(f"vehicle {self.name}: {label} has shape {g.shape}; a column "
                                 f"of length {len(q)} (one entry per coordinate) is required")
        if sp.simplify(self.drift[0] - 1) != 0 or self.steer[0] != 0 or any(
                p.field[0] != 0 for p in self.drift_parameters):
            raise ValueError(f"vehicle {self.name}: u1 must be the progress speed ds/dt "
                             "(drift[0] = 1, steer[0] = 0, every parameter field[0] = 0)")
        if not 1 <= self.chain_length <= len(q) - 1:
            raise ValueError(f"vehicle {self.name}: chain_length={self.chain_length}; allowed "
                             f"1..{len(q) - 1} for {len(q)} coordinates")
        channels = [c.channel for c in self.input_gains]
        if len(set(channels)) != len(channels):
            raise ValueError(f"vehicle {self.name}: at most one unknown gain per channel")
        names = [str(x) for x in (*q, *self._unknown_symbols)]
        if len(set(names)) != len(names):
            raise ValueError(f"vehicle {self.name}: names clash in {names}")

    @property
    def q(self) -> tuple[sp.Symbol, ...]:
        """The path coordinates (s, d, ...)."""
        return tuple(c.symbol for c in self.coordinates)

    @property
    def state_names(self) -> tuple[str, ...]:
        return tuple(str(x) for x in self.q)

    @property
    def v(self) -> tuple[sp.Symbol, sp.Symbol]:
        return (v1, v2)

    @property
    def _unknown_symbols(self) -> tuple[sp.Symbol, ...]:
        return tuple(x for p in (*self.drift_parameters, *self.input_gains)
                     for x in (p.symbol, p.estimate))

    @property
    def estimates(self) -> tuple[sp.Symbol, ...]:
        """The estimates in the order of the generated ``est`` input."""
        return tuple(p.estimate for p in (*self.drift_parameters, *self.input_gains))

    @property
    def curvature_order(self) -> int:
        """Highest curv derivative the law reads: n - 1 in the steering law, +1 in its rate."""
        return self.chain_length

    def domain_conditions(self) -> tuple[DomainCondition, ...]:
        """The state's margins: the coordinates' bounds, then the vehicle's extra ones."""
        own = tuple(DomainCondition(c.condition, c.bound - sp.Abs(c.symbol), True,
                                    f"|{c.symbol}| < {c.bound}")
                    for c in self.coordinates if c.bound is not None)
        return own + self.extra_conditions

    def true_fields(self) -> sp.Matrix:
        """q_dot per unit u1 with every drift parameter at its plant value."""
        g = self.drift
        for p in self.drift_parameters:
            g = g + p.plant_value * p.field
        return g


def one_minus_curv_d_positive() -> DomainCondition:
    """1 - curv d > 0: the path coordinates are defined (the paper's Remark 1)."""
    return DomainCondition("one_minus_curv_d_positive", 1 - curv * d, True, "1 - curv*d > 0")


def d_coordinate() -> Coordinate:
    """d, the signed distance of the reference point to the path, |d| < R."""
    return Coordinate(d, "signed distance of the reference point to the path (left > 0)",
                      R, "d_within_R")


def s_coordinate() -> Coordinate:
    return Coordinate(s, "curvilinear abscissa of the reference point's projection")
