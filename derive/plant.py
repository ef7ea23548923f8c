"""The true robot plant: car-like robot of Figure 1, derived symbolically.

This module is the *reference* model the simulations run against.  It derives
the reduced dynamics (2) of the paper from a kinetic energy, the nonholonomic
kinematics and the virtual power of the actuators, instead of typing them in.

Configuration and velocities
----------------------------
World configuration ``p = (x, y, psi, beta)``: ``(x, y)`` is the rear axle
midpoint P, ``psi`` the body heading (direction of PF), ``beta`` the steering
angle of the front wheel relative to the body.  Quasi-velocities ``v = (v1, v2)``:
``v1`` is the speed of P, ``v2 = beta_dot``.  Rolling without slip of both axles
gives ``p_dot = S(p) v`` with ``S = [[cos psi, 0], [sin psi, 0], [tan(beta)/l, 0],
[0, 1]]``; in the path frame this is the paper's eq. (1).

Modelling choices
-----------------
* The body mass ``m`` sits at P and ``I`` is the yaw inertia about P (Section V
  gives "the inertia moment around point P").  With the mass at P the Coriolis
  coupling of a mass offset disappears and ``M`` depends on ``beta`` only.
* The steered front wheel has inertia ``I_s`` about the vertical steering axis;
  its absolute angular velocity is ``psi_dot + beta_dot``.  ``I_s > 0`` is needed:
  it is the only inertia the steering torque ``tau2`` acts on, so ``M`` is
  singular without it.  Default ``I_s = 0.05 kg m^2``: a thin disc of mass
  1.25 kg and radius 0.4 m (the paper's ``r``) about its diameter, ``m r^2 / 4``.
* The spin inertia of the front wheel about its axle is neglected: it would add
  ``r``-dependent terms (``I_w / r^2 / cos^2 beta``) to ``M``; leaving it out keeps
  the unknown wheel radius ``r`` entering only through ``B``, as in the paper.
* No tyre slip (the constraints above are ideal); friction and disturbances enter
  as the generalized force ``tau_dist``.
* Gravity: optional ground slope along world ``x``, ``U = m g sin(slope) x`` with
  ``g = 9.81``; ``slope = 0`` (the paper's horizontal plane) gives ``G = 0``.

Reduction (Lagrange-d'Alembert with ``p_ddot = S v_dot + S_dot v``)::

    M(q) = S^T M_p S,   C(q, q_dot) = S^T M_p S_dot,   G = S^T dU/dp,

with the constant ``M_p = d^2 T / d p_dot^2``.  The input map ``B(q)`` is read off
the virtual power of the wheel thrust ``tau1 / r`` along the wheel direction at F
and of the steering torque ``tau2``; it equals the paper's
``B = diag[1/(r cos beta), 1]``.  Dynamics: ``M v_dot + C v + G = B tau + tau_dist``.

Section V's true parameters are ``m = 1, I = 1, l = 1.3, r = 0.4``
(:meth:`PlantParameters.paper_section_v`).  See ``docs/plant.md``.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import casadi
import sympy

#: Gravitational acceleration [m/s^2], a constant (not a plant parameter).
GRAVITY = sympy.Rational(981, 100)

#: Steering inertia [kg m^2]: thin disc, 1.25 kg, radius 0.4 m, about a diameter.
DEFAULT_STEERING_INERTIA = 0.05

#: Order of the entries of the ``theta_plant`` input vector.
THETA_PLANT_NAMES = ("m", "I", "I_s", "l", "r", "slope")


@dataclasses.dataclass(frozen=True)
class PlantParameters:
    """True physical parameters of the robot (the ``theta_plant`` vector).

    Parameters
    ----------
    m : float
        Body mass at P [kg], > 0.
    I : float
        Yaw inertia about P [kg m^2], > 0.
    l : float
        Wheelbase |PF| [m], > 0.
    r : float
        Front (driving) wheel radius [m], > 0.
    I_s : float
        Steering inertia about the vertical steering axis [kg m^2], > 0.
    slope : float
        Ground inclination along world x [rad], in (-pi/2, pi/2).
    """

    m: float
    I: float
    l: float
    r: float
    I_s: float = DEFAULT_STEERING_INERTIA
    slope: float = 0.0

    def __post_init__(self) -> None:
        for name in ("m", "I", "l", "r", "I_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name}={value!r}: must be finite and > 0")
        if not (math.isfinite(self.slope) and abs(self.slope) < math.pi / 2):
            raise ValueError(f"slope={self.slope!r}: must be in (-pi/2, pi/2) rad")

    @classmethod
    def paper_section_v(cls) -> PlantParameters:
        """The true parameters of Section V: m = 1, I = 1, l = 1.3, r = 0.4."""
        return cls(m=1.0, I=1.0, l=1.3, r=0.4)

    def as_vector(self) -> list[float]:
        """The ``theta_plant`` input, ordered as :data:`THETA_PLANT_NAMES`."""
        return [float(getattr(self, name)) for name in THETA_PLANT_NAMES]


@dataclasses.dataclass(frozen=True)
class PlantSymbols:
    """SymPy symbols of the plant, named as in the paper and Figure 1."""

    x: sympy.Symbol
    y: sympy.Symbol
    psi: sympy.Symbol
    beta: sympy.Symbol
    v1: sympy.Symbol
    v2: sympy.Symbol
    tau1: sympy.Symbol
    tau2: sympy.Symbol
    m: sympy.Symbol
    I: sympy.Symbol
    I_s: sympy.Symbol
    l: sympy.Symbol
    r: sympy.Symbol
    slope: sympy.Symbol

    @property
    def p(self) -> tuple[sympy.Symbol, ...]:
        """World configuration (x, y, psi, beta)."""
        return (self.x, self.y, self.psi, self.beta)

    @property
    def v(self) -> tuple[sympy.Symbol, sympy.Symbol]:
        """Quasi-velocities (v1, v2)."""
        return (self.v1, self.v2)

    @property
    def tau(self) -> tuple[sympy.Symbol, sympy.Symbol]:
        """Control inputs (tau1, tau2): wheel torque and steering torque."""
        return (self.tau1, self.tau2)

    @property
    def theta_plant(self) -> tuple[sympy.Symbol, ...]:
        """Physical parameters, ordered as :data:`THETA_PLANT_NAMES`."""
        return tuple(getattr(self, name) for name in THETA_PLANT_NAMES)


@dataclasses.dataclass(frozen=True)
class ReducedDynamics:
    """The reduced model (2), ``M v_dot + C v + G = B tau (+ tau_dist)``.

    Attributes
    ----------
    M, C : sympy.ImmutableMatrix
        2x2 inertia and Coriolis matrices; ``C`` depends on ``v2 = beta_dot``.
    G : sympy.ImmutableMatrix
        2x1 gravity vector.
    B : sympy.ImmutableMatrix
        2x2 input matrix.
    S : sympy.ImmutableMatrix
        4x2 kinematic map ``p_dot = S v``.
    symbols : PlantSymbols
        The symbols the matrices are written in.
    """

    M: sympy.ImmutableMatrix
    C: sympy.ImmutableMatrix
    G: sympy.ImmutableMatrix
    B: sympy.ImmutableMatrix
    S: sympy.ImmutableMatrix
    symbols: PlantSymbols

    def __post_init__(self) -> None:
        for name, shape in (("M", (2, 2)), ("C", (2, 2)), ("G", (2, 1)), ("B", (2, 2)),
                            ("S", (4, 2))):
            value = getattr(self, name)
            if value.shape != shape:
                raise ValueError(f"{name}: shape {value.shape}, expected {shape}")


def plant_symbols() -> PlantSymbols:
    """Real-valued symbols for configuration, velocities, inputs and parameters."""
    real = {"real": True}
    positive = {"positive": True}
    return PlantSymbols(
        x=sympy.Symbol("x", **real), y=sympy.Symbol("y", **real),
        psi=sympy.Symbol("psi", **real), beta=sympy.Symbol("beta", **real),
        v1=sympy.Symbol("v1", **real), v2=sympy.Symbol("v2", **real),
        tau1=sympy.Symbol("tau1", **real), tau2=sympy.Symbol("tau2", **real),
        m=sympy.Symbol("m", **positive), I=sympy.Symbol("I", **positive),
        I_s=sympy.Symbol("I_s", **positive), l=sympy.Symbol("l", **positive),
        r=sympy.Symbol("r", **positive), slope=sympy.Symbol("slope", **real),
    )


def kinematic_map(sym: PlantSymbols) -> sympy.ImmutableMatrix:
    """Nonholonomic kinematics ``p_dot = S(p) v`` (world-frame form of eq. (1))."""
    return sympy.ImmutableMatrix([
        [sympy.cos(sym.psi), 0],
        [sympy.sin(sym.psi), 0],
        [sympy.tan(sym.beta) / sym.l, 0],
        [0, 1],
    ])


def kinetic_energy(sym: PlantSymbols, p_dot: sympy.Matrix) -> sympy.Expr:
    """Kinetic energy T: mass m at P, inertia I about P, steering inertia I_s."""
    xd, yd, psid, betad = p_dot
    return (sym.m * (xd**2 + yd**2) / 2 + sym.I * psid**2 / 2
            + sym.I_s * (psid + betad) ** 2 / 2)


def potential_energy(sym: PlantSymbols) -> sympy.Expr:
    """Potential energy of the ground inclined by ``slope`` along world x."""
    return sym.m * GRAVITY * sympy.sin(sym.slope) * sym.x


def configuration_mass_matrix(sym: PlantSymbols) -> sympy.ImmutableMatrix:
    """Constant 4x4 mass matrix ``M_p = d^2 T / d p_dot^2`` of the unconstrained body."""
    p_dot = sympy.symbols("xd yd psid betad", real=True)
    return sympy.ImmutableMatrix(sympy.hessian(kinetic_energy(sym, p_dot), p_dot))


def front_point(sym: PlantSymbols) -> sympy.ImmutableMatrix:
    """Position of the front wheel contact point F = P + l (cos psi, sin psi)."""
    return sympy.ImmutableMatrix([sym.x + sym.l * sympy.cos(sym.psi),
                                  sym.y + sym.l * sympy.sin(sym.psi)])


def actuator_power(sym: PlantSymbols, p_dot: sympy.Matrix) -> sympy.Expr:
    """Virtual power of the actuators at configuration velocity ``p_dot``.

    The wheel torque ``tau1`` pushes the ground contact with the force ``tau1/r``
    along the wheel direction ``(cos(psi+beta), sin(psi+beta))`` at F; the steering
    torque ``tau2`` acts on the wheel (+) and on the body (-), so its power is
    ``tau2 * ((psi_dot + beta_dot) - psi_dot)``.
    """
    velocity_f = front_point(sym).jacobian(sym.p) * sympy.Matrix(p_dot)
    wheel_dir = sympy.Matrix([sympy.cos(sym.psi + sym.beta), sympy.sin(sym.psi + sym.beta)])
    psid, betad = p_dot[2], p_dot[3]
    return (sym.tau1 / sym.r * (velocity_f.T * wheel_dir)[0]
            + sym.tau2 * ((psid + betad) - psid))


def input_matrix(sym: PlantSymbols, S: sympy.Matrix) -> sympy.ImmutableMatrix:
    """Input matrix ``B(q)`` of (2), from the virtual power of the actuators.

    The generalized force on the quasi-velocities is ``d(power)/dv`` with
    ``p_dot = S v``; it is linear in ``tau``, and ``B`` is its Jacobian.
    """
    power = actuator_power(sym, S * sympy.Matrix(sym.v))
    generalized_force = sympy.Matrix([sympy.diff(power, vi) for vi in sym.v])
    B = generalized_force.jacobian(sym.tau)
    return sympy.ImmutableMatrix(B.applyfunc(sympy.simplify))


@functools.cache
def reduced_dynamics() -> ReducedDynamics:
    """Reduced dynamics (2): M, C, G, B derived from T, U, S and the actuator power.

    ``M = S^T M_p S``, ``C = S^T M_p S_dot`` with ``S_dot = sum_i dS/dp_i p_dot_i`` and
    ``p_dot = S v`` (``M_p`` is constant), ``G = S^T dU/dp``.  With this ``C``,
    ``M_dot - 2 C`` is skew-symmetric (Property 1).
    """
    sym = plant_symbols()
    S = kinematic_map(sym)
    M_p = configuration_mass_matrix(sym)
    p_dot = S * sympy.Matrix(sym.v)
    S_dot = sympy.zeros(4, 2)
    for pi, pi_dot in zip(sym.p, p_dot, strict=True):
        S_dot += sympy.diff(S, pi) * pi_dot
    M = (S.T * M_p * S).applyfunc(sympy.simplify)
    C = (S.T * M_p * S_dot).applyfunc(sympy.simplify)
    dU = sympy.Matrix([sympy.diff(potential_energy(sym), pi) for pi in sym.p])
    G = (S.T * dU).applyfunc(sympy.simplify)
    B = input_matrix(sym, S)
    return ReducedDynamics(M=sympy.ImmutableMatrix(M), C=sympy.ImmutableMatrix(C),
                           G=sympy.ImmutableMatrix(G), B=B, S=S, symbols=sym)


def acceleration(dyn: ReducedDynamics, tau_dist: sympy.Matrix, *,
                 with_gravity: bool = True) -> sympy.ImmutableMatrix:
    """``v_dot = M^-1 (B tau + tau_dist - C v - G)`` solved from (2)."""
    sym = dyn.symbols
    G = dyn.G if with_gravity else sympy.zeros(2, 1)
    rhs = dyn.B * sympy.Matrix(sym.tau) + tau_dist - dyn.C * sympy.Matrix(sym.v) - G
    # Adjugate over determinant: det M = I_s (m + I tan^2(beta) / l^2) > 0 is
    # small after simplification; simplifying the full quotient costs seconds
    # and gains nothing once lambdify applies cse.
    det = sympy.simplify(dyn.M.det())
    return sympy.ImmutableMatrix(dyn.M.adjugate() * rhs / det)


def path_kinematics(sym: PlantSymbols, q: tuple[sympy.Symbol, ...],
                    curv: sympy.Symbol) -> sympy.ImmutableMatrix:
    """Path-frame kinematics, eq. (1): ``q_dot`` for ``q = (s, d, theta, beta)``."""
    _, d, theta, beta = q
    s_dot = sym.v1 * sympy.cos(theta) / (1 - curv * d)
    return sympy.ImmutableMatrix([
        s_dot,
        sym.v1 * sympy.sin(theta),
        sym.v1 * sympy.tan(beta) / sym.l - curv * s_dot,
        sym.v2,
    ])


# SymPy function name -> CasADi implementation, for lambdify.  Anything else
# (Piecewise, Max, sign, ...) is rejected by _to_casadi before printing.
_CASADI_MAP = {
    "sin": casadi.sin, "cos": casadi.cos, "tan": casadi.tan,
    "sec": lambda a: 1 / casadi.cos(a), "csc": lambda a: 1 / casadi.sin(a),
    "cot": lambda a: 1 / casadi.tan(a), "sqrt": casadi.sqrt,
}
_ALLOWED_FUNCS = {sympy.sin, sympy.cos, sympy.tan, sympy.sec, sympy.csc, sympy.cot}


def _to_casadi(name: str, inputs: list[tuple[str, list[sympy.Symbol]]],
               outputs: list[tuple[str, sympy.Matrix]]) -> casadi.Function:
    """Convert SymPy matrices into a ``casadi.Function`` with named inputs/outputs."""
    declared = [s for _, syms in inputs for s in syms]
    for out_name, expr in outputs:
        extra = set(expr.free_symbols) - set(declared)
        if extra:
            raise ValueError(f"{name}.{out_name}: undeclared symbols {sorted(map(str, extra))}")
        for fn in expr.atoms(sympy.Function):
            if fn.func not in _ALLOWED_FUNCS:
                raise ValueError(f"{name}.{out_name}: no CasADi mapping for {fn.func}")
    flat = [e for _, expr in outputs for e in expr]
    lam = sympy.lambdify(declared, flat, modules=[_CASADI_MAP, casadi], cse=True)
    sx_in = [casadi.SX.sym(in_name, len(syms)) for in_name, syms in inputs]
    args = [sx[i] for sx in sx_in for i in range(sx.numel())]
    values = iter(lam(*args))
    sx_out = []
    for _, expr in outputs:
        rows, cols = expr.shape
        entries = [[casadi.SX(next(values)) for _ in range(cols)] for _ in range(rows)]
        sx_out.append(casadi.vertcat(*[casadi.horzcat(*row) for row in entries]))
    return casadi.Function(name, sx_in, sx_out, [n for n, _ in inputs], [n for n, _ in outputs])


def _tau_dist_symbols() -> list[sympy.Symbol]:
    return list(sympy.symbols("tau_dist1 tau_dist2", real=True))


def plant_world() -> casadi.Function:
    """World-frame plant ``xdot = f(x, tau, tau_dist, theta_plant)``.

    Inputs ``x[6] = (x, y, psi, beta, v1, v2)``, ``tau[2]``, ``tau_dist[2]``,
    ``theta_plant[6] = (m, I, I_s, l, r, slope)``; output ``xdot[6] =
    (S(p) v, v_dot)`` with ``v_dot`` from (2).  This is the reference model.
    """
    dyn = reduced_dynamics()
    sym = dyn.symbols
    tau_dist = _tau_dist_symbols()
    v_dot = acceleration(dyn, sympy.Matrix(tau_dist))
    xdot = sympy.Matrix.vstack(dyn.S * sympy.Matrix(sym.v), v_dot)
    return _to_casadi(
        "plant_world",
        [("x", [*sym.p, *sym.v]), ("tau", list(sym.tau)), ("tau_dist", tau_dist),
         ("theta_plant", list(sym.theta_plant))],
        [("xdot", xdot)],
    )


def plant_path() -> casadi.Function:
    """Path-frame plant, eqs. (1)-(2), for flat ground only.

    Inputs ``q[4] = (s, d, theta, beta)``, ``v[2]``, ``tau[2]``, ``tau_dist[2]``,
    ``curv[1]`` (curvature at ``s``), ``theta_plant[6]``; outputs ``qdot[4]``,
    ``vdot[2]``.  The slope term needs the world heading, which the path frame
    does not carry; ``vdot`` is NaN whenever ``theta_plant[5] = slope != 0`` so a
    sloped scenario fails loudly.  Use :func:`plant_world` for slopes.
    """
    dyn = reduced_dynamics()
    sym = dyn.symbols
    q = tuple(sympy.symbols("s d theta", real=True)) + (sym.beta,)
    curv = sympy.Symbol("curv", real=True)
    tau_dist = _tau_dist_symbols()
    v_dot = acceleration(dyn, sympy.Matrix(tau_dist), with_gravity=False)
    flat = _to_casadi(
        "plant_path_flat",
        [("q", list(q)), ("v", list(sym.v)), ("tau", list(sym.tau)), ("tau_dist", tau_dist),
         ("curv", [curv]), ("theta_plant", list(sym.theta_plant))],
        [("qdot", path_kinematics(sym, q, curv)), ("vdot", v_dot)],
    )
    args = [casadi.SX.sym(flat.name_in(i), flat.size_in(i)) for i in range(flat.n_in())]
    qdot, vdot = flat(*args)
    slope = args[-1][THETA_PLANT_NAMES.index("slope")]
    vdot = casadi.if_else(slope == 0, vdot, casadi.DM.nan(2, 1))
    return casadi.Function("plant_path", args, [qdot, vdot], flat.name_in(), flat.name_out())


def plant_matrices() -> casadi.Function:
    """``(q_world[4], v[2], theta_plant[6]) -> (M[2x2], C[2x2], G[2], B[2x2])`` of (2)."""
    dyn = reduced_dynamics()
    sym = dyn.symbols
    return _to_casadi(
        "plant_matrices",
        [("q_world", list(sym.p)), ("v", list(sym.v)), ("theta_plant", list(sym.theta_plant))],
        [("M", dyn.M), ("C", dyn.C), ("G", dyn.G), ("B", dyn.B)],
    )


def plant_functions() -> list[casadi.Function]:
    """All plant functions: ``[plant_world, plant_path, plant_matrices]``."""
    return [plant_world(), plant_path(), plant_matrices()]
