"""The paper's robust adaptive law (the compiled Step 4 law) as a :class:`~.tracker.Tracker`.

It is given the same :class:`~.knowledge.Knowledge` as the peers and uses what the
paper assumes known: the intervals of l and r, the bound functions, the gains of
Section V (not retuned here: its tuning is the paper's).  Called every ``Ts`` with
``Ts`` as input (zero-order hold): the torques of (13) and the estimates bhat,
chat advanced over ``Ts`` with the projection (``est_next``).  Two variants of the
one generated law (:class:`runtime.control.LawVariant`): ``PAPER`` (the printed
robust term at any Ts) and ``SAMPLED`` (the boundary layer widened with Ts).  Under
a torque limit the law is told the limit (``tau_max``: it saturates and holds its
update laws while limited, its anti-windup).
"""

from __future__ import annotations

import dataclasses
import math

from runtime.control import Controller, LawVariant
from runtime.control import errors as control_errors
from runtime.studies.compare.knowledge import Knowledge, Measurement
from runtime.studies.compare.tracker import Tracker


class PaperLaw(Tracker):
    """The paper's controller, sampled every ``Ts``."""

    def __init__(self, know: Knowledge, variant: LawVariant = LawVariant.SAMPLED):
        super().__init__(know)
        self.variant = LawVariant(variant)
        self.name = {LawVariant.PAPER: "paper_zoh", LawVariant.SAMPLED: "paper_sampled",
                     LawVariant.CORRECTED: "paper_corrected"}[self.variant]
        limits = tuple(float(x) if math.isfinite(x) else None for x in know.tau_max)
        self.params = dataclasses.replace(know.params.with_variant(self.variant),
                                          tau_max=limits)
        self.controller = Controller(self.params)
        k = self.kernel = self.controller.kernel()
        k.Ts[0] = know.Ts
        self._mv = tuple(memoryview(a) for a in (k.q, k.v, k.est, k.ref, k.path, k.tau,
                                                  k.est_next))
        self.est = [self.params.b0, self.params.c0]
        self._bhat: list[float] = []

    def reset(self, m: Measurement) -> None:
        self.est = [self.params.b0, self.params.c0]
        self._bhat = []

    def step(self, m: Measurement) -> tuple[float, float]:
        q, v, est, ref, path, tau, est_next = self._mv
        q[0], q[1], q[2], q[3] = m.s, m.d, m.theta, m.beta
        v[0], v[1] = m.v1, m.v2
        est[0], est[1] = self.est
        ref[0], ref[1] = m.v_ref, m.v_ref_dot
        path[0], path[1], path[2], path[3] = m.curv
        if self.kernel():
            raise self.kernel.error()
        self.est = [est_next[0], est_next[1]]
        self._bhat.append(est_next[0])
        return tau[0], tau[1]

    def stats(self) -> dict:
        return {"bhat_final": self.est[0], "chat_final": self.est[1]}


#: The errors a run of the paper's law can stop with (its guard refusing a sample).
REFUSALS = (control_errors.ControllerError,)
