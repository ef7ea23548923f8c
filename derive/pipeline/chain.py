"""Steps 1..n of the adaptive backstepping design, for any chain length (Section III).

The same solve as ``derive.backstepping`` (the paper's Steps 1-3), in a loop:

* step k differentiates the newest error e_k = L_g1^{k-1} z2 - alpha_{k+1} along the
  fields with u1 = v1* (the reference progress speed) and the true drift parameters,
* the next virtual input X takes the place of the highest Lie derivative
  L_g1^k z2 (at the last step the steering input u2 appears instead),
* the drift parameters are split b = bhat - b_tilde; the b_tilde terms define the
  tuning functions zeta (cumulative over the steps, as zeta1, zeta2 of the paper),
* dV_k/dt = -sum_{i<=k} k_i z_i^2 v1* is solved for X (``solve_step``); at the last
  step the target carries z_n Pi, the robust term that dominates the estimate's
  rate z_n (d z_n / d bhat) bhat_dot (Polycarpou's inequality).

What the pipeline admits (it raises a ValueError naming the step otherwise): u2
absent from every error but the last (relative degree n); the estimates entering
only the last error, i.e. the drift parameters appearing in the steps n - 1 and n
only (the robust term Pi needs a bound of |bhat_dot| from the final tuning
function, which an earlier step does not have); any number of drift parameters,
each with its own tuning function and robust term.
"""

from __future__ import annotations

import random
from dataclasses import dataclass

import sympy as sp

from derive.config import HFunction
from derive.pipeline.symbols import chain_gain, delta1, delta2, v1r
from derive.pipeline.vehicle import DriftParameter, Vehicle

_X = sp.Symbol("X_virtual", real=True)  # the next virtual input during a solve
_U2 = sp.Symbol("U2", real=True)  # the steering input during the last solve
_PI = sp.Symbol("PI_sym", real=True)  # the robust term during the last solve


def lie_derivative(f: sp.Expr, field: sp.Matrix, coords) -> sp.Expr:
    """Lie derivative ``L_field f = (df/dq) field`` of a scalar function f."""
    if field.shape != (len(coords), 1):
        raise ValueError(f"field has shape {field.shape}; a column vector of length "
                         f"{len(coords)} is required")
    return sp.Add(*[sp.diff(f, x) * g for x, g in zip(coords, field, strict=True) if g != 0])


def solve_linear(equation: sp.Expr, unknown: sp.Symbol) -> sp.Expr:
    """Solve ``equation = 0`` for an unknown entering affinely: a x + c = 0."""
    a = sp.diff(equation, unknown)
    if unknown in a.free_symbols:
        raise ValueError(f"{unknown} does not enter the equation affinely")
    return -equation.xreplace({unknown: 0}) / a


def solve_step(dV_minus_target: sp.Expr, Z: sp.Symbol, unknown: sp.Symbol) -> sp.Expr:
    """Solve ``dV/dt - target = 0 = Z * E(unknown)`` for the next (virtual) input.

    The terms without the newest error Z must cancel exactly (a term left over
    means an earlier step is wrong); the bracket E, affine in the unknown, is solved.
    """
    terms = sp.Add.make_args(dV_minus_target)
    without = sp.Add(*[t for t in terms if Z not in t.free_symbols])
    if sp.expand(without) != 0:
        raise ValueError(f"terms without {Z} do not cancel: {sp.expand(without)}")
    bracket = sp.Add(*[t / Z for t in terms if Z in t.free_symbols])
    for t in sp.Add.make_args(bracket):
        if Z in sp.denom(t).free_symbols:
            raise ValueError(f"a term of dV/dt - target is not a multiple of {Z}: {t * Z}")
    return solve_linear(bracket, unknown)


def split_parameters(expr: sp.Expr, params: tuple[DriftParameter, ...]
                     ) -> tuple[sp.Expr, dict[DriftParameter, sp.Expr]]:
    """Write expr(b) with b = bhat - b_tilde as ``hat + sum b_tilde * coeff``."""
    # xreplace: a structural swap of plain symbols (subs costs seconds on these trees).
    e = expr.xreplace({p.symbol: p.estimate - p.tilde for p in params})
    coeffs = {}
    for p in params:
        coeffs[p] = sp.diff(e, p.tilde)
        if any(t.tilde in coeffs[p].free_symbols for t in params):
            raise ValueError(f"the design is not affine in the unknown {p.symbol}")
    return e.xreplace({p.tilde: 0 for p in params}), coeffs


def is_zero(expr: sp.Expr) -> bool:
    """Whether expr vanishes identically: a nonzero value at a seeded random point
    proves it does not (cheap on large expressions); only then is it simplified."""
    expr = sp.sympify(expr)
    if expr == 0:
        return True
    rng = random.Random(7)
    point = {}
    for x in expr.free_symbols:
        point[x] = rng.uniform(0.2, 0.9) if x.is_positive else rng.uniform(-0.6, 0.6)
    for f in expr.atoms(sp.Derivative, sp.core.function.AppliedUndef):
        point[f] = rng.uniform(-0.1, 0.1)
    value = sp.N(expr.xreplace(point), 30)
    if value.is_number and abs(value) > 1e-20:
        return False
    return sp.simplify(expr) == 0


def robust_Pi(z: sp.Expr, a: sp.Expr, zeta: sp.Expr, p: DriftParameter
              ) -> tuple[sp.Expr, sp.Expr]:
    """Robust term Pi of one estimate: dominates z * a * bhat_dot, a = d z / d bhat.

    Under (10), |bhat_dot| <= |zeta| + delta1 |bhat - b0| < omega with
    omega = sqrt(1 + zeta^2) + delta1 sqrt(1 + (bhat - b0)^2); with
    Pi = -omega a tanh(z omega a / delta2), z (a bhat_dot + Pi) <= 0.2785 delta2.
    """
    omega = sp.sqrt(1 + zeta**2) + delta1 * sp.sqrt(1 + (p.estimate - p.center) ** 2)
    return omega, -omega * a * sp.tanh(z * omega * a / delta2)


@dataclass(frozen=True)
class Chain:
    """The derived objects of Steps 1..n as SymPy expressions of q, estimates, v1*, gains."""

    vehicle: Vehicle
    h: HFunction
    gains: tuple[sp.Symbol, ...]
    #: The errors z2 .. z_{n+1}.
    z: tuple[sp.Expr, ...]
    #: The stabilizing functions alpha3 .. alpha_{n+2}; the last is the steering law.
    alpha: tuple[sp.Expr, ...]
    #: L_g1^k z2 for k = 0..n.
    lie: tuple[sp.Expr, ...]
    #: The tuning functions after each step, per drift parameter (cumulative).
    zeta: tuple[dict[DriftParameter, sp.Expr], ...]
    omega: dict[DriftParameter, sp.Expr]
    Pi: sp.Expr
    #: d z_{n+1} / d bhat_j: the coefficient of bhat_dot_j that Pi dominates.
    estimate_coeff: dict[DriftParameter, sp.Expr]
    #: L_g2 z_{n+1}: the coefficient of u2 in the last error's rate (nonzero in the domain).
    steer_coeff: sp.Expr
    #: dV_n/dt claimed after the last step with u2 = alpha_{n+2}, true b, bhat_dot free.
    dV_claimed: sp.Expr

    @property
    def n(self) -> int:
        return len(self.z)

    @property
    def steering_law(self) -> sp.Expr:
        return self.alpha[-1]

    @property
    def final_zeta(self) -> dict[DriftParameter, sp.Expr]:
        return self.zeta[-1] if self.zeta else {}

    @property
    def tuning_steps(self) -> int:
        """How many steps changed a tuning function (the paper's car: 2, zeta1 and zeta2)."""
        changed, prev = 0, {p: sp.Integer(0) for p in self.vehicle.drift_parameters}
        for z in self.zeta:
            changed += any(z[p] != prev[p] for p in z)
            prev = z
        return changed

    def V(self) -> sp.Expr:
        """V_n without the estimate terms: sum z_i^2 / 2."""
        return sp.Add(*[z**2 for z in self.z]) / 2


def derive_chain(vehicle: Vehicle, h: HFunction = HFunction.TAN) -> Chain:
    """Run Steps 1..n of Section III for ``vehicle`` and return every derived object."""
    q, n, params = vehicle.q, vehicle.chain_length, vehicle.drift_parameters
    gains = tuple(chain_gain(i) for i in range(2, n + 2))
    Zs = tuple(sp.Symbol(f"Z{i}", real=True) for i in range(2, n + 2))
    z2 = h.expr()
    lie, errors, alphas, zetas = [z2], [z2], [], []
    zeta = {p: sp.Integer(0) for p in params}
    back: dict[sp.Symbol, sp.Expr] = {}
    for k in range(1, n + 1):
        e, Z, last = errors[-1], Zs[k - 1], k == n
        back[Z] = e
        label = f"z{k + 1}"
        steer = lie_derivative(e, vehicle.steer, q)
        if not last and not is_zero(steer):
            raise ValueError(f"vehicle {vehicle.name}: u2 appears in d{label}/dt, so the "
                             f"chain length is {k}, not {n}")
        if last and is_zero(steer):
            raise ValueError(f"vehicle {vehicle.name}: u2 does not appear in d{label}/dt; "
                             f"the chain is longer than {n}")
        coeff_hat = {p: sp.diff(e, p.estimate) for p in params}
        if not last and any(c != 0 for c in coeff_hat.values()):
            raise ValueError(f"vehicle {vehicle.name}: an estimate enters {label}, an "
                             f"intermediate error; the pipeline's robust term takes the "
                             f"estimate's rate at the last step only (the drift parameters "
                             f"may appear in steps {n - 1} and {n} only)")
        lie.append(lie_derivative(lie[-1], vehicle.drift, q))
        Lg1_alpha = lie_derivative(alphas[-1], vehicle.drift, q) if alphas else 0
        de = v1r * ((lie[-1] if last else _X) - Lg1_alpha)
        for p in params:
            de = de + p.symbol * v1r * lie_derivative(e, p.field, q)
        if last:
            de = de + _U2 * steer
        de_hat, coeffs = split_parameters(de, params)
        for p in params:
            # b_tilde (bhat_dot - zeta_prev)/gamma + z_k * coeff: the new zeta zeroes it.
            if coeffs[p] != 0:
                zeta[p] = solve_linear((p.rate - zeta[p]) / p.gain + Z * coeffs[p],
                                       p.rate).xreplace(back)
        zetas.append(dict(zeta))
        closed = -sp.Add(*[gains[i] * Zs[i] ** 2 * v1r for i in range(k - 1)])
        if k > 1:
            closed = closed + Zs[k - 2] * Z * v1r
        dV = closed + Z * de_hat
        target = -sp.Add(*[gains[i] * Zs[i] ** 2 * v1r for i in range(k)])
        if last and params:
            target = target + Z * _PI
        alpha = solve_step(dV - target, Z, _U2 if last else _X).xreplace(back)
        if last:
            omega, Pi = {}, sp.Integer(0)
            for p in params:
                omega[p], Pi_p = robust_Pi(e, coeff_hat[p], zeta[p], p)
                Pi = Pi + Pi_p
            alphas.append(alpha.xreplace({_PI: Pi}))
        else:
            alphas.append(alpha)
            errors.append(lie[-1] - alpha)
    zn = errors[-1]
    dV_claimed = (-sp.Add(*[g * z**2 for g, z in zip(gains, errors, strict=True)]) * v1r
                  + zn * Pi)
    for p in params:
        dV_claimed += (zn * coeff_hat[p] * p.rate
                       + (p.estimate - p.symbol) / p.gain * (p.rate - zeta[p]))
    return Chain(vehicle=vehicle, h=h, gains=gains, z=tuple(errors), alpha=tuple(alphas),
                 lie=tuple(lie), zeta=tuple(zetas), omega=omega, Pi=Pi,
                 estimate_coeff=coeff_hat, steer_coeff=steer, dV_claimed=dV_claimed)
