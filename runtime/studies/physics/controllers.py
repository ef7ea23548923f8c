"""The controllers of the physics study: one registry, one entry per controller.

Every entry builds a :class:`~runtime.studies.compare.tracker.Tracker` from a
:class:`~runtime.studies.compare.knowledge.Knowledge` (the paper's bounds, the path,
the speed reference, the period and the actuator limit; never the true robot), so
that the MuJoCo loop (:mod:`.loop`) and the project's own plant (the comparison's
loop) drive them alike.

* The derived law, through :class:`runtime.control.Controller` as firmware calls it
  (:class:`LawTracker`): every period the measured ``q, v``, the held estimates, the
  reference and the curvature jet at the measured ``s`` go in; the torques and the
  estimates advanced over ``Ts`` with their projection (``est_next``) come out.
  One entry per :class:`runtime.control.LawVariant` (:func:`law`).
* The comparison's peers, as the comparison builds them (:func:`peer`).

A new controller is one line in :data:`CONTROLLERS`: ``law(LawVariant.X)`` for a
variant of the derived law, ``peer(module.Class)`` for a Tracker of
:mod:`runtime.studies.compare`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

from runtime.control import Controller, LawVariant, artifacts
from runtime.studies.compare import nmpc, pure_pursuit, stanley
from runtime.studies.compare.knowledge import Knowledge, Measurement
from runtime.studies.compare.tracker import Tracker


@dataclasses.dataclass(frozen=True)
class Entry:
    """One controller of the study: how to build it and what it is."""

    make: Callable[[Knowledge], Tracker]
    description: str
    #: Whether the study counts its compute time toward the real-time factor target
    #: (the compiled law at 1 kHz; the peers are Python and the MPC solves IPOPT).
    compiled: bool = False


class LawTracker(Tracker):
    """A variant of the derived law, called every ``Ts`` through :class:`Controller`.

    The controller is built from ``know.params`` with the variant's fields and the
    actuator limit ``know.tau_max`` (the law saturates and holds its update laws
    while limited).  The estimates are the law's own state, as many as the kernel
    has: they start at :func:`initial_estimates` and advance by ``est_next``.
    :meth:`stats` gives the robust gain ``chi`` at every call and its largest value,
    and the share of calls that were torque-limited, from the law's diagnostics.
    """

    def __init__(self, know: Knowledge, variant: LawVariant):
        super().__init__(know)
        self.variant = LawVariant(variant)
        self.name = f"law_{self.variant.value}"
        limits = tuple(float(x) if math.isfinite(x) else None for x in know.tau_max)
        self.params = dataclasses.replace(know.params.with_variant(self.variant),
                                          tau_max=limits)
        self.controller = Controller(self.params)
        k = self.kernel = self.controller.kernel()
        k.Ts[0] = know.Ts
        self.est0 = initial_estimates(self.params, len(k.est))
        self.est = list(self.est0)
        self._mv = tuple(memoryview(a) for a in (k.q, k.v, k.est, k.ref, k.path, k.tau,
                                                  k.est_next, k.diag))
        diag = artifacts.layout().output("diag").entries
        self._chi_i = diag.index("chi")
        self._lim_i = (diag.index("limited1"), diag.index("limited2"))
        self._chi: list[float] = []
        self._limited = 0

    def reset(self, m: Measurement) -> None:
        self.est = list(self.est0)
        self._chi, self._limited = [], 0

    def step(self, m: Measurement) -> tuple[float, float]:
        q, v, est, ref, path, tau, est_next, diag = self._mv
        q[0], q[1], q[2], q[3] = m.s, m.d, m.theta, m.beta
        v[0], v[1] = m.v1, m.v2
        for i, e in enumerate(self.est):
            est[i] = e
        ref[0], ref[1] = m.v_ref, m.v_ref_dot
        path[0], path[1], path[2], path[3] = m.curv
        if self.kernel():
            raise self.kernel.error()
        self.est = list(est_next)
        self._chi.append(diag[self._chi_i])
        if diag[self._lim_i[0]] or diag[self._lim_i[1]]:
            self._limited += 1
        return tau[0], tau[1]

    def stats(self) -> dict:
        """``chi``: the robust gain at every call; ``chi_max`` its largest; the final
        estimates; the share of calls the law itself reported torque-limited."""
        n = len(self._chi)
        return {"chi": self._chi, "chi_max": max(self._chi, default=0.0),
                "est_final": list(self.est),
                "law_limited_fraction": self._limited / n if n else None}


def initial_estimates(params, n: int) -> tuple[float, ...]:
    """The law's estimates at the start: ``params.initial_estimates()`` where the law
    documents them (a variant with more estimate states than bhat, chat), else
    ``(b0, c0)``; states beyond those two start at 0."""
    given = getattr(params, "initial_estimates", None)
    est = list(given()) if callable(given) else [params.b0, params.c0]
    if len(est) > n:
        raise ValueError(f"initial estimates {est}: the law has only {n} estimate states")
    return tuple(float(x) for x in est + [0.0] * (n - len(est)))


def law(variant: LawVariant) -> Entry:
    """The registry entry of a variant of the derived law."""
    variant = LawVariant(variant)
    return Entry(lambda k: LawTracker(k, variant),
                 f"the derived law, LawVariant.{variant.name}, compiled C through "
                 "runtime.control.Controller at 1 kHz", compiled=True)


def peer(cls: Callable[[Knowledge], Tracker], description: str = "") -> Entry:
    """The registry entry of a Tracker of :mod:`runtime.studies.compare`."""
    return Entry(cls, description or (cls.__doc__ or cls.__name__).strip().splitlines()[0])


#: The controllers, in table order (docs/physics.md).
CONTROLLERS: dict[str, Entry] = {
    "law_sampled": law(LawVariant.SAMPLED),
    "pure_pursuit": peer(pure_pursuit.PurePursuit, "pure pursuit + low-level PI/PD, 1 kHz "
                         "(runtime.studies.compare)"),
    "stanley": peer(stanley.Stanley, "Stanley (front axle) + low-level PI/PD, 1 kHz "
                    "(runtime.studies.compare)"),
    "nmpc": peer(nmpc.NMPC, "nonlinear MPC (CasADi + IPOPT) at 20 Hz + low-level PI/PD "
                 "(runtime.studies.compare)"),
}


def make(name: str, know: Knowledge) -> Tracker:
    """The controller ``name`` of :data:`CONTROLLERS` built from ``know`` (named as there)."""
    try:
        entry = CONTROLLERS[name]
    except KeyError:
        raise ValueError(f"controller={name!r}: must be one of {list(CONTROLLERS)}") from None
    tracker = entry.make(know)
    tracker.name = name
    return tracker
