"""Controller parameters: a frozen, validated dataclass and the paper's Section V preset.

The generated functions take the parameters as one vector ``p`` whose order is
the manifest's ``params`` list; :meth:`ControllerParams.to_vector` is the only
place that maps fields to it.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from collections.abc import Sequence

import numpy as np

from runtime.control import artifacts


class HFunction(enum.Enum):
    """Choice of ``z2 = h(d)`` (Step 1 and Section IV.B); values are manifest keys."""

    #: ``h(d) = (2R/pi) tan(pi d / 2R)``: maps the tube (-R, R) onto the reals.
    TAN = "tan"
    #: ``h(d) = d``: for straight paths (curv = 0).
    IDENTITY = "identity"


class LambdaForm(enum.Enum):
    """Which ``Lambda`` of (13) the torque law uses; values are the ``lambda_paper`` input."""

    #: ``Lambda`` derived so that the cross terms of ``dV5/dt`` cancel (default).
    DERIVED = 0
    #: The paper's printed ``Lambda_1 = k2 z2^2 + k3 z3^2 + k4 z4^2``.
    PAPER = 1


class LawVariant(enum.Enum):
    """Named points of the one generated Step 4 law (see ``derive/step4.py``).

    A variant sets ``kappa_ts``, ``k_b``, ``gamma_w`` and ``w_max`` (the offset-free law
    also ``delta1``); every other field is kept. The values come from the manifest
    (``derive.config.LAW_VARIANTS``), see :attr:`fields`.
    """

    #: The paper's law at every sample period: kappa_ts = 0, k_b = 0, no offset estimates.
    PAPER = "paper"
    #: Sampled-data robust term (kappa_ts = 2), the paper's law at Ts = 0: the default.
    SAMPLED = "sampled"
    #: Sampled-data robust term plus the damping k_b = 1 that dominates R_b.
    CORRECTED = "corrected"
    #: The corrected law with delta1 = 0 (adaptation by projection alone) and offset
    #: estimates what of the constant part of the unknown dynamics (gamma_w, w_max):
    #: exact at steady state (docs/offset-free-law.md).
    OFFSET_FREE = "offset_free"

    @property
    def fields(self) -> dict[str, float | tuple[float, float]]:
        """The ControllerParams fields this variant sets, e.g. ``{"kappa_ts": 2.0, ...}``."""
        values = dict(artifacts.layout().law_variants[self.value])
        out: dict[str, float | tuple[float, float]] = {}
        for name in ("gamma_w", "w_max"):
            pair = (values.pop(f"{name}1"), values.pop(f"{name}2"))
            out[name] = (float(pair[0]), float(pair[1]))
        out.update({k: float(v) for k, v in values.items()})
        return out


_BOUND_DEFAULTS = artifacts.layout().bound_param_defaults
#: Fields that are a pair (channel 1, channel 2) of numbers >= 0, with their units.
_PAIRS = {"gamma_w": "gain", "w_max": "N, N m (u-coordinates)"}


def _real(name: str, value) -> float:
    if isinstance(value, bool):
        raise ValueError(f"{name}={value!r}: must be a real number, not a bool")
    if isinstance(value, (str, bytes)):  # float('1') would accept a quoted number silently
        raise ValueError(f"{name}={value!r}: must be a real number")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}={value!r}: must be a real number") from None
    if not math.isfinite(x):
        raise ValueError(f"{name}={value!r}: must be finite")
    return x


def _nonnegative_pair(name: str, value, unit: str) -> tuple[float, float]:
    allowed = f"two numbers (channel 1, channel 2) >= 0 [{unit}]"
    try:
        items = tuple(value)
    except TypeError:
        raise ValueError(f"{name}={value!r}: must be {allowed}") from None
    if len(items) != 2:
        raise ValueError(f"{name}={value!r}: must be {allowed}")
    out = []
    for i, x in enumerate(items):
        x = _real(f"{name}[{i}]", x)
        if not x >= 0:
            raise ValueError(f"{name}[{i}]={x!r}: must be >= 0 [{unit}]")
        out.append(x)
    return (out[0], out[1])


def _torque_limits(value) -> tuple[float | None, float | None]:
    allowed = (f"two limits (tau1, tau2) in N m, each None or inf (no limit) or in "
               f"(0, {NO_LIMIT:g}]")
    try:
        items = tuple(value)
    except TypeError:
        raise ValueError(f"tau_max={value!r}: must be {allowed}") from None
    if len(items) != 2:
        raise ValueError(f"tau_max={value!r}: must be {allowed}")
    out = []
    for i, x in enumerate(items):
        if x is None or (isinstance(x, (int, float)) and not isinstance(x, bool)
                         and x in (math.inf, NO_LIMIT)):
            out.append(None)
            continue
        x = _real(f"tau_max[{i}]", x)
        if not 0 < x <= NO_LIMIT:
            raise ValueError(f"tau_max[{i}]={x!r}: must be None (no limit) or in "
                             f"(0, {NO_LIMIT:g}] N m")
        out.append(x)
    return (out[0], out[1])


#: The value a torque limit of ``None`` (no limit) takes in the generated law's ``p``:
#: every input of the law is finite (the guard rejects inf), and 1e30 N m is no limit
#: on any robot while it stays representable in single precision.
NO_LIMIT = 1e30


def _kp_matrix(value) -> tuple[tuple[float, float], tuple[float, float]]:
    """``Kp`` from ``((kp11, kp12), (kp21, kp22))`` or ``(kp11, kp12, kp22)``."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"Kp={value!r}: must be a 2x2 matrix or (kp11, kp12, kp22)") from None
    if arr.shape == (3,):
        arr = np.array([[arr[0], arr[1]], [arr[1], arr[2]]])
    if arr.shape != (2, 2):
        raise ValueError(f"Kp={value!r}: must be a 2x2 matrix or (kp11, kp12, kp22)")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"Kp={value!r}: entries must be finite")
    if abs(arr[0, 1] - arr[1, 0]) > 1e-12 * max(1.0, float(np.max(np.abs(arr)))):
        raise ValueError(f"Kp={value!r}: must be symmetric (kp12 == kp21)")
    kp11, kp12, kp22 = float(arr[0, 0]), float(arr[0, 1]), float(arr[1, 1])
    if not (kp11 > 0 and kp11 * kp22 - kp12 * kp12 > 0):
        raise ValueError(f"Kp={value!r}: must be positive definite "
                         f"(kp11 > 0 and kp11*kp22 - kp12^2 > 0; got kp11={kp11:g}, "
                         f"det={kp11 * kp22 - kp12 * kp12:g})")
    return ((kp11, kp12), (kp12, kp22))


@dataclasses.dataclass(frozen=True, kw_only=True)
class ControllerParams:
    """Design parameters and known bounds of the controller (Sections III-V).

    Keyword-only.  Fields without a default are the paper's design parameters and
    known bounds; the defaults are for what the paper leaves open (``lambda_form``
    and the bound parameters of the robust term, whose defaults come from the
    manifest's ``bound_param_defaults``).  Invalid values raise ``ValueError``
    naming the field, the value and the allowed range.

    Parameters
    ----------
    k2, k3, k4 : float
        Backstepping gains of (6), (9) and alpha_5, > 0.
    Kp : 2x2 symmetric positive-definite matrix, or (kp11, kp12, kp22)
        Velocity-error gain of (13).  Stored as a tuple of tuples.
    gamma1, gamma2 : float
        Adaptation gains of (10) and (14), > 0.
    delta1 : float
        Leakage of the update laws (10) and (14), >= 0 (the paper asks > 0; 0 is
        adaptation by projection alone, as in the offset-free law).
    delta2 : float
        Width of the robust terms, > 0.
    b0 : float
        Leakage centre of (10), in (1/l_max, 1/l_min).
    c0 : float
        Leakage centre of (14), in (1/r_max, 1/r_min).
    l_min, l_max : float
        Known bounds of the wheelbase l, 0 < l_min < l_max.
    r_min, r_max : float
        Known bounds of the wheel radius r, 0 < r_min < r_max.
    R : float
        Tube half-width of Section II (|d| < R), > 0; for a circle its radius.
    eps_v : float
        Lower bound of the speed reference, v1* >= eps_v > 0 (Theorem 1 needs one).
    lambda_form : LambdaForm
        ``Lambda`` of (13): derived (default) or the paper's printed one.
    kappa_ts : float
        Sampled-data boundary layer of the robust term, >= 0: at a sample period
        Ts > 0 the width per channel is max(delta2, kappa_ts chi^2 Ts / J_lo), so the
        robust gain stays below J_lo / (kappa_ts Ts).  0 gives the paper's Delta at
        any Ts; at Ts = 0 (continuous time) it has no effect.  Default 2.
    m_min, Is_min : float
        Known lower bounds of the body mass and of the steering inertia, > 0 (J_lo of
        the drive channel is Psi11^2 m_min, of the steering channel Is_min).
    k_b : float
        Nonlinear damping that dominates the term (b - bhat) u~1 L_g3 V4 that (15)
        leaves uncovered, >= 0; 0 is the paper's law (default), > 0 the corrected law
        whose bound (15) gains 1/(4 k_b).
    tau_max : (float or None, float or None)
        Per-channel torque limits in N m, > 0; ``None`` for none (default; the law
        gets :data:`NO_LIMIT`).  While a channel is limited the update laws are held
        (conditional adaptation) and ``limited1``/``limited2`` are set in ``diag``.
    tau_plausible : float
        A demanded |tau_i| above it sets the ``implausible`` flag in ``diag``, > 0
        (+inf: none, stored as :data:`NO_LIMIT`).
    gamma_w : (float, float)
        Adaptation gains of the offset estimates what = (what1, what2), >= 0 (the
        integrator's time constant is about g/gamma_w with g the channel's gain on u~;
        at Ts > 0 the law caps it, docs/offset-free-law.md). (0, 0): none (default).
    w_max : (float, float)
        Known bounds |w0_i| <= w_max_i of the constant part of the unknown dynamics per
        velocity channel, >= 0, in u-coordinates (channel 1 a force [N] times
        (1 - curv d)/cos(theta), channel 2 a steering torque [N m]); the projection box
        of what, and chi grows by sqrt(w_max1^2 + w_max2^2). At a steady state what1
        settles at (chat/c) times the drive channel's constant force: w_max1 must hold
        that. (0, 0): no offset compensation (default).
    m_max, I_max, Is_max, g_slope_max : float
        Parameters of the known bound functions f_M, f_C, f_G (assumption 2):
        m_max > 0, the others >= 0.
    """

    k2: float
    k3: float
    k4: float
    Kp: tuple[tuple[float, float], tuple[float, float]]
    gamma1: float
    gamma2: float
    delta1: float
    delta2: float
    b0: float
    c0: float
    l_min: float
    l_max: float
    r_min: float
    r_max: float
    R: float
    eps_v: float
    lambda_form: LambdaForm = LambdaForm.DERIVED
    m_max: float = _BOUND_DEFAULTS["m_max"]
    I_max: float = _BOUND_DEFAULTS["I_max"]
    Is_max: float = _BOUND_DEFAULTS["Is_max"]
    g_slope_max: float = _BOUND_DEFAULTS["g_slope_max"]
    kappa_ts: float = 2.0
    m_min: float = 0.5
    Is_min: float = 0.025
    k_b: float = 0.0
    tau_max: tuple[float | None, float | None] = (None, None)
    tau_plausible: float = 1e6
    gamma_w: tuple[float, float] = (0.0, 0.0)
    w_max: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        # Every field is checked and every problem reported in one ValueError (joined
        # by "; "); the relations between fields only once the fields themselves are valid.
        problems: list[str] = []

        def check(fn, *args):
            try:
                return fn(*args)
            except ValueError as exc:
                problems.append(str(exc))
                return None

        positive = ("k2", "k3", "k4", "gamma1", "gamma2", "delta2", "l_min", "l_max",
                    "r_min", "r_max", "R", "eps_v", "m_max", "m_min", "Is_min", "tau_plausible")
        nonnegative = ("delta1", "I_max", "Is_max", "g_slope_max", "kappa_ts", "k_b")
        for f in dataclasses.fields(self):
            if f.name in ("Kp", "lambda_form", "tau_max", *_PAIRS):
                continue
            value = getattr(self, f.name)
            if f.name == "tau_plausible" and value == math.inf:
                value = NO_LIMIT  # +inf: no plausibility limit, as in the C API
            x = check(_real, f.name, value)
            if x is None:
                continue
            object.__setattr__(self, f.name, x)
            if f.name in positive and not x > 0:
                problems.append(f"{f.name}={x!r}: must be > 0")
            elif f.name in nonnegative and not x >= 0:
                problems.append(f"{f.name}={x!r}: must be >= 0")
        limits = check(_torque_limits, self.tau_max)
        if limits is not None:
            object.__setattr__(self, "tau_max", limits)
        for name, unit in _PAIRS.items():
            pair = check(_nonnegative_pair, name, getattr(self, name), unit)
            if pair is not None:
                object.__setattr__(self, name, pair)
        kp = check(_kp_matrix, self.Kp)
        if kp is not None:
            object.__setattr__(self, "Kp", kp)
        if not isinstance(self.lambda_form, LambdaForm):
            problems.append(f"lambda_form={self.lambda_form!r}: must be one of "
                            f"{[str(m) for m in LambdaForm]}")
        if not problems:
            self._check_relations(problems)
        if problems:
            raise ValueError("; ".join(problems))

    def _check_relations(self, problems: list[str]) -> None:
        """Checks between fields (each field is already a valid number)."""
        intervals_ok = True
        if not self.l_min < self.l_max:
            problems.append(f"l_max={self.l_max!r}: must be > l_min={self.l_min!r}")
            intervals_ok = False
        if not self.r_min < self.r_max:
            problems.append(f"r_max={self.r_max!r}: must be > r_min={self.r_min!r}")
            intervals_ok = False
        if not self.m_min <= self.m_max:
            problems.append(f"m_min={self.m_min!r}: must be <= m_max={self.m_max!r}")
        if self.Is_max > 0 and not self.Is_min <= self.Is_max:
            problems.append(f"Is_min={self.Is_min!r}: must be <= Is_max={self.Is_max!r}")
        if not intervals_ok:
            return
        b_l, b_u = 1 / self.l_max, 1 / self.l_min
        c_l, c_u = 1 / self.r_max, 1 / self.r_min
        for name, bound in (("l_min", b_u), ("r_min", c_u)):
            if not math.isfinite(bound):  # a subnormal passes > 0
                problems.append(f"{name}={getattr(self, name)!r}: too small, 1/{name} (the "
                                "upper bound of the estimate) must be finite")
                return
        if not b_l < self.b0 < b_u:
            problems.append(f"b0={self.b0!r}: must be in (1/l_max, 1/l_min) = "
                            f"({b_l:.6g}, {b_u:.6g})")
        if not c_l < self.c0 < c_u:
            problems.append(f"c0={self.c0!r}: must be in (1/r_max, 1/r_min) = "
                            f"({c_l:.6g}, {c_u:.6g})")

    @classmethod
    def paper(cls) -> ControllerParams:
        """Section V of the paper: circle of radius 5 m, the listed gains and bounds.

        ``eps_v = 0.1`` is our choice: the paper uses v1* = 3 m/s and Theorem 1
        only needs some eps_v > 0.  The bound parameters are the manifest's
        defaults (the paper gives none).  Change a field with
        ``dataclasses.replace(ControllerParams.paper(), k2=2.0)``.
        """
        return cls(k2=1.0, k3=1.0, k4=1.0, Kp=((1.0, 0.0), (0.0, 1.0)),
                   gamma1=1.0, gamma2=1.0, delta1=0.1, delta2=0.1, b0=0.91, c0=2.0,
                   l_min=0.8, l_max=1.4, r_min=0.2, r_max=0.6, R=5.0, eps_v=0.1)

    def with_variant(self, variant: LawVariant | str) -> ControllerParams:
        """The same parameters with the law variant's fields (:attr:`LawVariant.fields`)."""
        try:
            variant = LawVariant(variant)
        except ValueError:
            raise ValueError(f"variant={variant!r}: must be one of "
                             f"{[v.value for v in LawVariant]}") from None
        return dataclasses.replace(self, **variant.fields)

    @property
    def estimate_bounds(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """``((b_l, b_u), (c_l, c_u))``: the projection sets of (10) and (14)."""
        return ((1 / self.l_max, 1 / self.l_min), (1 / self.r_max, 1 / self.r_min))

    @property
    def estimate_box(self) -> tuple[np.ndarray, np.ndarray]:
        """``(lo, hi)``: the projection box of the whole estimate vector ``est`` =
        (bhat, chat, what1, what2), in the order of :meth:`initial_estimates`."""
        (b_l, b_u), (c_l, c_u) = self.estimate_bounds
        w1, w2 = self.w_max
        return (np.array([b_l, c_l, -w1, -w2]), np.array([b_u, c_u, w1, w2]))

    def initial_estimates(self) -> np.ndarray:
        """The estimates a run starts from: ``est(0) = (b0, c0, 0, 0)``.

        (bhat, chat) start at the leakage centres (Section V: bhat(0) = b0, chat(0) =
        c0) and the offset estimates at zero, inside their box for any ``w_max``. The
        order is the generated law's ``est`` input (the manifest's entries); call this
        instead of writing (b0, c0) out, the vector grows with the law.
        """
        est = np.zeros(len(artifacts.layout().input("est").entries))
        est[0], est[1] = self.b0, self.c0
        return est

    def to_vector(self) -> np.ndarray:
        """The generated functions' ``p`` input, in the manifest's ``params`` order."""
        values = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
                  if f.name not in ("Kp", "lambda_form", "tau_max", *_PAIRS)}
        values.update(kp11=self.Kp[0][0], kp12=self.Kp[0][1], kp22=self.Kp[1][1],
                      lambda_paper=float(self.lambda_form.value),
                      **{f"tau_max{i + 1}": NO_LIMIT if t is None else t
                         for i, t in enumerate(self.tau_max)},
                      **{f"{name}{i + 1}": x for name in _PAIRS
                         for i, x in enumerate(getattr(self, name))})
        order: Sequence[str] = artifacts.layout().params
        missing = [n for n in order if n not in values]
        unused = [n for n in values if n not in order]
        if missing or unused:
            raise artifacts.ManifestError(
                f"manifest params without a ControllerParams field: {missing}; fields the "
                f"generated functions do not take: {unused}: runtime and generated/ are out "
                "of step")
        return np.array([values[n] for n in order], dtype=float)
