"""The controllers of the physics study: rows of the comparison's one registry.

The study runs rows of :func:`runtime.studies.compare.registry.entries` by name (the
comparison's table names), each built from a
:class:`~runtime.studies.compare.knowledge.Knowledge` (the paper's bounds, the path,
the speed reference, the period and the actuator limit; never the true robot), so
that the MuJoCo loop (:mod:`.loop`) and the project's own plant (the comparison's
loop) drive them alike, with the settings the comparison's tuning committed
(``runtime/studies/compare/tuning.json``; a row without a pick is not there).

* A derived law (``family == "derived"``) runs as :class:`LawTracker`: the
  comparison's :class:`~runtime.studies.compare.paper_law.DerivedLaw` (the compiled C
  through :class:`runtime.control.Controller`, the same variant, gains and initial
  estimates) that also reads the law's diagnostics, the robust gain ``chi`` and the
  torque-limited flags, which the study uses to explain a loss of tracking.
* A peer runs as the registry builds it.

Which rows: :data:`NAMES` (table order).  A row is one name there; a name the
registry lacks (a derived law without a committed tuned pick, a variant this build
does not have) is an error naming the rows it has.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping

from runtime.control import LawVariant, artifacts
from runtime.studies.compare import registry
from runtime.studies.compare.knowledge import Knowledge, Measurement
from runtime.studies.compare.paper_law import DerivedLaw
from runtime.studies.compare.tracker import Tracker

#: The rows the study runs, in table order: the sampled law with the tuned gains of the
#: comparison (the fair fight's setting) and as printed (Section V's gains: the
#: agreement's, the real-time factor's and the lap's law), the offset-free law as
#: printed and tuned, and the comparison's peers with their tuned picks.
NAMES = ("sampled_printed", "sampled_tuned", "offset_free_printed", "offset_free_tuned",
         "lqr", "lqr_adaptive", "nmpc_offset_free", "pure_pursuit", "stanley")
#: The law of the agreement, the real-time factor, the lap and the halving check.
LAW = "sampled_printed"
#: Rows whose update solves an optimisation (IPOPT at 20 Hz): the sweep starts them first.
SLOW = ("nmpc_offset_free",)


@dataclasses.dataclass(frozen=True)
class Entry:
    """One controller of the study: how to build it and what it is."""

    make: Callable[[Knowledge], Tracker]
    description: str
    family: str
    tuned: bool
    #: The tuning's setting it runs with (None: a law as printed).
    setting: dict | None = None
    #: Whether the study counts its compute time toward the real-time factor target
    #: (the compiled law at 1 kHz; the peers are Python and the MPC solves IPOPT).
    compiled: bool = False


class LawTracker(DerivedLaw):
    """A derived law as the comparison runs it, plus its diagnostics at every call.

    :meth:`stats` adds the robust gain ``chi`` at every call and its largest value,
    and the share of calls that were torque-limited, from the law's ``diag`` output.
    """

    def __init__(self, know: Knowledge, variant: LawVariant,
                 gains: Mapping[str, float] | None = None, name: str | None = None):
        super().__init__(know, variant, gains=gains, name=name)
        self._diag = memoryview(self.kernel.diag)
        diag = artifacts.layout().output("diag").entries
        self._chi_i = diag.index("chi")
        self._lim_i = (diag.index("limited1"), diag.index("limited2"))
        self._chi: list[float] = []
        self._limited = 0

    def reset(self, m: Measurement) -> None:
        super().reset(m)
        self._chi, self._limited = [], 0

    def step(self, m: Measurement) -> tuple[float, float]:
        tau = super().step(m)
        diag = self._diag
        self._chi.append(diag[self._chi_i])
        if diag[self._lim_i[0]] or diag[self._lim_i[1]]:
            self._limited += 1
        return tau

    def stats(self) -> dict:
        """``chi``: the robust gain at every call; ``chi_max`` its largest; the final
        estimates; the share of calls the law itself reported torque-limited."""
        n = len(self._chi)
        return {**super().stats(), "chi": self._chi, "chi_max": max(self._chi, default=0.0),
                "law_limited_fraction": self._limited / n if n else None}


def _setting_text(e: registry.Entry) -> str:
    """``; tuned pick: k = 1, ...`` (the setting a row runs with), empty for a printed law."""
    if not e.setting:
        return ""
    label = "tuned pick" if e.tuned else "starting setting (no committed pick)"
    return f"; {label}: " + ", ".join(f"{k} = {v:g}" for k, v in e.setting.items())


def _entry(e: registry.Entry) -> Entry:
    if e.family == "derived":
        variant = LawVariant[e.variant]
        gains = None if e.setting is None else dict(e.setting)
        make = lambda k, v=variant, g=gains, n=e.name: LawTracker(k, v, g, n)  # noqa: E731
        return Entry(make, f"{e.description} (compiled C through runtime.control."
                     f"Controller){_setting_text(e)}", e.family, e.tuned, gains,
                     compiled=True)
    return Entry(e.make, f"{e.description}{_setting_text(e)}", e.family, e.tuned, e.setting)


def registry_entries(names=NAMES) -> dict[str, Entry]:
    """The rows ``names`` of the comparison's registry, as the study runs them."""
    rows = registry.entries()
    missing = [n for n in names if n not in rows]
    if missing:
        raise ValueError(f"controllers {missing}: not rows of the comparison's registry "
                         f"(it has {list(rows)}; a tuned row needs a committed pick)")
    return {n: _entry(rows[n]) for n in names}


#: The controllers, in table order (docs/physics.md).
CONTROLLERS: dict[str, Entry] = registry_entries()


def make(name: str, know: Knowledge) -> Tracker:
    """The controller ``name`` of :data:`CONTROLLERS` built from ``know`` (named as there)."""
    try:
        entry = CONTROLLERS[name]
    except KeyError:
        raise ValueError(f"controller={name!r}: must be one of {list(CONTROLLERS)}") from None
    tracker = entry.make(know)
    tracker.name = name
    return tracker
