"""Errors of the runtime controller and the status codes shared with the C guard.

Every call is guarded: the inputs must be finite, ``Ts >= 0`` and each domain
margin of the manifest must hold; otherwise the law is not evaluated and a
specific :class:`DomainError` says which condition failed and by how much.
A non-finite output at valid inputs raises :class:`NonFiniteOutputError`.
The batch API returns the same information as an integer status per point
(:class:`Status`, ``DOMAIN_STATUS_BASE + k`` for domain margin ``k``).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping, Sequence

import numpy as np

from runtime.control import artifacts


class Status(enum.IntEnum):
    """Per-call status written by the guard (C and Python fall-back alike)."""

    OK = 0
    NONFINITE_INPUT = 1
    NEGATIVE_TS = 2
    NONFINITE_OUTPUT = 3


#: Status of a failed domain margin ``k`` (manifest order): ``DOMAIN_STATUS_BASE + k``.
DOMAIN_STATUS_BASE = 16


class ControllerError(Exception):
    """Base of every error raised by a guarded controller call."""


class DomainError(ControllerError, ValueError):
    """The inputs are outside the set where the controller is defined."""


class NonFiniteInputError(DomainError):
    """An input entry is NaN or infinite."""

    def __init__(self, message: str, input: str = "", entry: str = "",
                 value: float = math.nan):
        super().__init__(message)
        self.input, self.entry, self.value = input, entry, value


class SamplePeriodError(DomainError):
    """The sample period ``Ts`` of a step is negative."""


class MarginError(DomainError):
    """A domain margin of the manifest failed; ``margin`` is its value (<= 0 or < 0)."""

    hint = ""

    def __init__(self, message: str, name: str = "", condition: str = "",
                 margin: float = math.nan, strict: bool = True):
        super().__init__(message)
        self.name, self.condition, self.margin, self.strict = name, condition, margin, strict


class OutsideTubeError(MarginError):
    """``|d| >= R``: the robot is not in the tube around the path, h(d) is undefined."""

    hint = "the robot is not closer than R to the path (Section II)"


class HeadingError(MarginError):
    """``|theta| >= pi/2``: the robot does not head along the path."""

    hint = "the law is singular at |theta| = pi/2 (path coordinates, Section II)"


class SteeringError(MarginError):
    """``|beta| >= pi/2``: steering angle at or beyond a right angle."""

    hint = "the law is singular at |beta| = pi/2 (tan(beta) in the kinematics (1))"


class CurvatureError(MarginError):
    """``1 - curv*d <= 0``: the robot is at or beyond the path's centre of curvature."""

    hint = "the robot is at or past the centre of curvature (1 - curv*d must be > 0)"


class SpeedReferenceError(MarginError):
    """``v1* < eps_v``: Theorem 1 needs the speed reference bounded away from zero."""

    hint = "Theorem 1 needs v1* >= eps_v > 0"


class EstimateOutOfBoundsError(MarginError):
    """An estimate is outside its set ``[1/l_max, 1/l_min]`` or ``[1/r_max, 1/r_min]``."""

    hint = "estimates must lie in the projection sets of (10) and (14)"


class BhatBelowBoundError(EstimateOutOfBoundsError):
    """``bhat < 1/l_max``."""


class BhatAboveBoundError(EstimateOutOfBoundsError):
    """``bhat > 1/l_min``."""


class ChatBelowBoundError(EstimateOutOfBoundsError):
    """``chat < 1/r_max``."""


class ChatAboveBoundError(EstimateOutOfBoundsError):
    """``chat > 1/r_min``."""


class OffsetEstimateOutOfBoundsError(EstimateOutOfBoundsError):
    """An offset estimate is outside its box ``|what_i| <= w_max_i``."""

    hint = "the offset estimates must lie in their projection box |what_i| <= w_max_i"


class What1OutOfBoundsError(OffsetEstimateOutOfBoundsError):
    """``|what1| > w_max1``."""


class What2OutOfBoundsError(OffsetEstimateOutOfBoundsError):
    """``|what2| > w_max2``."""


class NonFiniteOutputError(ControllerError, FloatingPointError):
    """The law returned NaN or inf at finite, in-domain inputs (overflow)."""


#: The error class of each manifest domain margin; an unknown margin gets MarginError.
MARGIN_ERRORS: dict[str, type[MarginError]] = {
    "d_within_R": OutsideTubeError,
    "theta_within_half_pi": HeadingError,
    "beta_within_half_pi": SteeringError,
    "one_minus_curv_d_positive": CurvatureError,
    "v1_ref_at_least_eps_v": SpeedReferenceError,
    "bhat_above_b_l": BhatBelowBoundError,
    "bhat_below_b_u": BhatAboveBoundError,
    "chat_above_c_l": ChatBelowBoundError,
    "chat_below_c_u": ChatAboveBoundError,
    "what1_within_w_max1": What1OutOfBoundsError,
    "what2_within_w_max2": What2OutOfBoundsError,
}


def margin_fails(margin: float, strict: bool) -> bool:
    """True if a margin value violates its condition (NaN fails)."""
    return not (margin > 0 if strict else margin >= 0)


def _fmt(values: Sequence[float]) -> str:
    return "(" + ", ".join(repr(float(x)) for x in values) + ")"


def _inputs_text(inputs: Mapping[str, Sequence[float]]) -> str:
    return ", ".join(f"{name}={_fmt(vals)}" for name, vals in inputs.items() if name != "p")


def error_for_status(status: int, inputs: Mapping[str, Sequence[float]],
                     margins: Sequence[float], outputs: Sequence[float]) -> ControllerError | None:
    """The exception that describes one guarded call, or None if ``status`` is OK.

    Parameters
    ----------
    status : int
        Status written by the guard.
    inputs : mapping
        Input group name -> values of that call (all controller inputs).
    margins : sequence of float
        Domain margins in manifest order (NaN where not computed).
    outputs : sequence of float
        All controller outputs concatenated in manifest order.
    """
    lay = artifacts.layout()
    status = int(status)
    if status == Status.OK:
        return None
    if status == Status.NONFINITE_INPUT:
        inf_ok = lay.inf_ok
        bad = [(g.name, g.entries[i] if g.entries else str(i), float(x))
               for g in lay.inputs for i, x in enumerate(inputs[g.name])
               if not math.isfinite(x) and not (inf_ok[g.offset + i] and x == math.inf)]
        if not bad:
            return NonFiniteInputError("non-finite input reported, none found (inputs changed "
                                       "after the call?)")
        listing = ", ".join(f"{grp}.{entry} = {x!r}" for grp, entry, x in bad)
        grp, entry, x = bad[0]
        return NonFiniteInputError(f"non-finite input: {listing}; every input must be finite",
                                   input=grp, entry=entry, value=x)
    if status == Status.NEGATIVE_TS:
        ts = float(inputs["Ts"][0])
        return SamplePeriodError(f"Ts = {ts!r}: the sample period must be >= 0")
    if status == Status.NONFINITE_OUTPUT:
        names = lay.output_entries
        bad = [f"{names[i]} = {x!r}" for i, x in enumerate(outputs) if not math.isfinite(x)]
        return NonFiniteOutputError(
            f"non-finite output ({', '.join(bad)}) at finite, in-domain inputs "
            f"({_inputs_text(inputs)}): the law overflowed; the state is too far from the "
            "operating range for double precision")
    k = status - DOMAIN_STATUS_BASE
    if 0 <= k < len(lay.margins):
        mg = lay.margins[k]
        value = float(margins[k])
        others = [m.condition for j, m in enumerate(lay.margins)
                  if j != k and margin_fails(float(margins[j]), m.strict)]
        cls = MARGIN_ERRORS.get(mg.name, MarginError)
        need = "> 0" if mg.strict else ">= 0"
        text = (f"outside the controller's domain: {mg.condition} fails by {0.0 - value:.6g} "
                f"(margin {mg.name} = {value:.6g}, must be {need})")
        if cls.hint:
            text += f": {cls.hint}"
        if others:
            text += f"; also failing: {', '.join(others)}"
        text += f" [{_inputs_text({n: inputs[n] for n in ('q', 'est', 'ref', 'path')})}]"
        return cls(text, name=mg.name, condition=mg.condition, margin=value, strict=mg.strict)
    return ControllerError(f"unknown controller status {status}")


def status_names() -> dict[int, str]:
    """Status code -> short description, including one code per domain margin."""
    names = {int(s): s.name.lower() for s in Status}
    for k, mg in enumerate(artifacts.layout().margins):
        names[DOMAIN_STATUS_BASE + k] = mg.name
    return names


def first_failing_margin(margins: np.ndarray) -> np.ndarray:
    """Index of the first failing margin per row of ``margins`` (N, n_margins), or -1."""
    lay = artifacts.layout()
    strict = np.array([m.strict for m in lay.margins])
    with np.errstate(invalid="ignore"):
        fails = np.where(strict, ~(margins > 0), ~(margins >= 0))
    first = np.argmax(fails, axis=1)
    return np.where(fails.any(axis=1), first, -1)
