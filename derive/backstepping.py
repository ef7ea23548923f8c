"""Steps 1-3 of the adaptive backstepping design (Section III), derived.

Each stabilizing function is obtained the same way: differentiate the newest
error along (3) with u1 = v1* (the reference progress speed), put the next
(virtual) input in place of the highest Lie derivative, form the Lyapunov
derivative, and solve the linear equation "dV/dt = target" for that input.
Nothing here is typed in from the paper's expanded formulas; those live in
``derive.paper`` and are used only by the cross-check tests and the report.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from derive.config import HFunction, b0, delta1, delta2, gamma1, k2, k3, k4
from derive.model import KinematicFields, kinematic_fields, lie_derivative

#: The estimate bhat of b = 1/l, the true b (only for identities), and v1*.
bhat = sp.Symbol("bhat", real=True)
b_true = sp.Symbol("b", positive=True)
v1r = sp.Symbol("v1r", positive=True)  # v1*, the reference of u1
#: A free symbol standing for d(bhat)/dt while the update law is being designed.
bhat_dot = sp.Symbol("bhat_dot", real=True)
#: bhat - b, collected to obtain the tuning functions zeta1, zeta2.
b_tilde = sp.Symbol("b_tilde", real=True)

_X = sp.Symbol("X_virtual", real=True)  # the next virtual input during a solve


def solve_linear(equation: sp.Expr, unknown: sp.Symbol) -> sp.Expr:
    """Solve ``equation = 0`` for an unknown that enters it affinely.

    Cheaper and more predictable than ``sympy.solve`` on large expressions: the
    equation is a*x + c with a = d eq/dx and c = eq(x=0).
    """
    a = sp.diff(equation, unknown)
    if unknown in a.free_symbols:
        raise ValueError(f"{unknown} does not enter the equation affinely")
    c = equation.subs(unknown, 0)
    return -c / a


def lie_table(z2: sp.Expr, f: KinematicFields) -> dict[str, sp.Expr]:
    """The repeated Lie derivatives of z2 the design uses (Section III notation)."""
    L1 = lie_derivative(z2, f.g1)
    L11 = lie_derivative(L1, f.g1)
    L31 = lie_derivative(L1, f.g3)
    return {
        "Lg1z2": L1,
        "Lg1^2z2": L11,
        "Lg1^3z2": lie_derivative(L11, f.g1),
        "Lg3Lg1z2": L31,
        "Lg1Lg3Lg1z2": lie_derivative(L31, f.g1),
        "Lg3^2Lg1z2": lie_derivative(L31, f.g3),
        "Lg3Lg1^2z2": lie_derivative(L11, f.g3),
        "Lg2Lg3Lg1z2": lie_derivative(L31, f.g2),
        "Lg2z2": lie_derivative(z2, f.g2),
        "Lg3z2": lie_derivative(z2, f.g3),
        "Lg2Lg1z2": lie_derivative(L1, f.g2),
        "Lg2Lg1^2z2": lie_derivative(L11, f.g2),
    }


def solve_step(dV_minus_target: sp.Expr, Z: sp.Symbol, unknown: sp.Symbol) -> sp.Expr:
    """Solve a backstepping step ``dV/dt - target = 0`` for the next (virtual) input.

    After the previous steps are closed, every surviving term carries the newest
    error ``Z`` as a factor: dV/dt - target = Z * E(unknown). The terms without Z
    must cancel exactly (a term left over means an earlier step is wrong), and
    the bracket E, affine in the unknown, is solved.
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


def split_b(expr: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
    """Write expr(b) with b = bhat - b_tilde as ``hat + b_tilde * coeff``; return (hat, coeff)."""
    e = expr.subs(b_true, bhat - b_tilde)
    coeff = sp.diff(e, b_tilde)
    if b_tilde in coeff.free_symbols:
        raise ValueError("the expression is not affine in the unknown b")
    return e.subs(b_tilde, 0), coeff


@dataclass(frozen=True)
class Backstepping:
    """The derived objects of Steps 1-3 as SymPy expressions of q, bhat, v1*, gains."""

    h: HFunction
    fields: KinematicFields
    lie: dict[str, sp.Expr]
    z2: sp.Expr
    z3: sp.Expr
    z4: sp.Expr
    alpha3: sp.Expr
    alpha4: sp.Expr
    zeta1: sp.Expr
    zeta2: sp.Expr
    omega: sp.Expr
    Pi: sp.Expr
    alpha5: sp.Expr
    #: d z4 / d bhat: the coefficient of bhat_dot in dz4/dt that Pi dominates.
    z4_bhat_coeff: sp.Expr
    #: The paper's claimed form of dV4/dt after Step 3 with u2 = alpha5 (identity check),
    #: keeping bhat_dot and the true b free.
    dV4_claimed: sp.Expr


_Z2, _Z3, _Z4 = sp.symbols("Z2 Z3 Z4", real=True)


def stabilizing_alpha3(z2: sp.Expr, f: KinematicFields) -> sp.Expr:
    """Stabilizing function alpha_3, Step 1, eq. (6): make dV2/dt = -k2 z2^2 v1*.

    V2 = z2^2/2 and dz2/dt = v1* L_g1 z2 (5); L_g1 z2 is the virtual input.
    """
    for name, field in (("L_g2 z2", f.g2), ("L_g3 z2", f.g3)):
        if sp.simplify(lie_derivative(z2, field)) != 0:
            raise ValueError(f"{name} is not zero: the relative-degree structure of (5) fails")
    dV2 = _Z2 * v1r * _X
    return solve_step(dV2 - (-k2 * _Z2**2 * v1r), _Z2, _X).subs(_Z2, z2)


def stabilizing_alpha4(z2: sp.Expr, z3: sp.Expr, alpha3: sp.Expr, f: KinematicFields
                       ) -> tuple[sp.Expr, sp.Expr]:
    """Stabilizing function alpha_4 and tuning function zeta_1, Step 2, eq. (9).

    V3 = (z2^2 + z3^2)/2 + (bhat - b)^2/(2 gamma1); dz3/dt is taken along (3)
    with L_g1^2 z2 replaced by the virtual input; target -k2 z2^2 v1* - k3 z3^2 v1*.
    """
    if sp.simplify(lie_derivative(z3, f.g2)) != 0:
        raise ValueError("L_g2 z3 is not zero: u2 would appear one step early")
    dz3 = v1r * (_X - lie_derivative(alpha3, f.g1)) + b_true * v1r * lie_derivative(z3, f.g3)
    dz3_hat, dz3_b = split_b(dz3)
    # b_tilde * (bhat_dot/gamma1 + z3 dz3_b): the tuning function zeta1 zeroes it.
    zeta1 = solve_linear(bhat_dot / gamma1 + _Z3 * dz3_b, bhat_dot)
    dV3 = -k2 * _Z2**2 * v1r + _Z2 * _Z3 * v1r + _Z3 * dz3_hat  # (7) closed, b_tilde gone
    target = -k2 * _Z2**2 * v1r - k3 * _Z3**2 * v1r
    alpha4 = solve_step(dV3 - target, _Z3, _X)
    subs = {_Z2: z2, _Z3: z3}
    return alpha4.subs(subs), zeta1.subs(subs)


def tuning_zeta2(zeta1: sp.Expr, dz4_b: sp.Expr) -> sp.Expr:
    """Tuning function zeta_2, Step 3 (after (10)): zeroes every (bhat - b) term of dV4/dt."""
    return solve_linear((bhat_dot - zeta1) / gamma1 + _Z4 * dz4_b, bhat_dot)


def robust_Pi(z4: sp.Expr, a: sp.Expr, zeta2: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
    """Robust term Pi, Step 3: dominates z4 * a * bhat_dot, with a = d z4/d bhat.

    Under (10), |bhat_dot| <= |zeta2| + delta1 |bhat - b0| < omega with
    omega = sqrt(1 + zeta2^2) + delta1 sqrt(1 + (bhat - b0)^2); with
    Pi = -omega a tanh(z4 omega a / delta2), z4 (a bhat_dot + Pi) <= 0.2785 delta2
    (Polycarpou's inequality |x| - x tanh(x/e) <= 0.2785 e).
    """
    omega = sp.sqrt(1 + zeta2**2) + delta1 * sp.sqrt(1 + (bhat - b0) ** 2)
    return omega, -omega * a * sp.tanh(z4 * omega * a / delta2)


def derive_backstepping(h: HFunction = HFunction.TAN) -> Backstepping:
    """Run Steps 1-3 of Section III and return every derived object."""
    f = kinematic_fields()
    z2 = h.expr()
    lie = lie_table(z2, f)

    alpha3 = stabilizing_alpha3(z2, f)
    z3 = lie["Lg1z2"] - alpha3
    alpha4, zeta1 = stabilizing_alpha4(z2, z3, alpha3, f)
    z4 = lie["Lg1^2z2"] - alpha4

    # Step 3: dz4/dt along (3); the actual input u2 appears (L_g2 z4 != 0).
    U2 = sp.Symbol("U2", real=True)
    a = sp.diff(z4, bhat)
    dz4 = (v1r * (lie["Lg1^3z2"] - lie_derivative(alpha4, f.g1))
           + b_true * v1r * lie_derivative(z4, f.g3) + U2 * lie_derivative(z4, f.g2))
    dz4_hat, dz4_b = split_b(dz4)
    zeta2 = tuning_zeta2(zeta1, dz4_b).subs(_Z4, z4)
    omega, Pi = robust_Pi(z4, a, zeta2)
    PI = sp.Symbol("PI_sym", real=True)
    # dV4 = dV3(closed) + z4 (dz4_hat + a bhat_dot) + b_tilde (...) with the last
    # zeroed by zeta2 and z4 a bhat_dot left to Pi.
    dV4 = -k2 * _Z2**2 * v1r - k3 * _Z3**2 * v1r + _Z3 * _Z4 * v1r + _Z4 * dz4_hat
    target = -k2 * _Z2**2 * v1r - k3 * _Z3**2 * v1r - k4 * _Z4**2 * v1r + _Z4 * PI
    alpha5 = solve_step(dV4 - target, _Z4, U2).subs({_Z3: z3, _Z4: z4}).subs(PI, Pi)

    dV4_claimed = (-(k2 * z2**2 + k3 * z3**2 + k4 * z4**2) * v1r + z4 * Pi
                   + z4 * a * bhat_dot + (bhat - b_true) / gamma1 * (bhat_dot - zeta2))
    return Backstepping(
        h=h, fields=f, lie=lie, z2=z2, z3=z3, z4=z4, alpha3=alpha3, alpha4=alpha4,
        zeta1=zeta1, zeta2=zeta2, omega=omega, Pi=Pi, alpha5=alpha5,
        z4_bhat_coeff=a, dV4_claimed=dV4_claimed,
    )
