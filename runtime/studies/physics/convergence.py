"""The sweep's physics step, checked by halving on a sample of the sweep.

The sample: the derived law and pure pursuit on the circle and the track, mu in
{1, 0.3}, v1* in {3, 5} m/s, with the steering stop, without noise (16 runs), at the
sweep's step and at half of it.  Reported per measure: the largest change, absolute
and relative to the finer step's value, and whether any run's verdict (tracking or
not, its cause) changed.
"""

from __future__ import annotations

import itertools
import math

from runtime.studies.physics.controllers import LAW
from runtime.studies.physics.scenarios import BETA_LIMIT, TIMESTEP, Run

#: The measures compared (scalars of a row).
MEASURES = ("d_rms_late", "d_max_late", "theta_max_late", "slip_max", "slip_max_late",
            "beta_max", "limited_fraction", "front_slip_max")


def sample(controllers=(LAW, "pure_pursuit"), paths=("circle", "track"),
           mu=(1.0, 0.3), speeds=(3.0, 5.0)) -> list[Run]:
    return [Run("mujoco", c, p, v, noise=False, mu=m, beta_limit=BETA_LIMIT)
            for c, p, m, v in itertools.product(controllers, paths, mu, speeds)]


def jobs(runs: list[Run] | None = None, timestep: float = TIMESTEP
         ) -> tuple[list[Run], list[float]]:
    """The runs of the check, each at ``timestep`` and at half of it (pairs in a row)."""
    runs = sample() if runs is None else runs
    return ([r for r in runs for _ in (0, 1)], [s for _ in runs for s in (timestep,
                                                                          timestep / 2)])


def halving(runs: list[Run], rows: list[dict], timestep: float = TIMESTEP) -> dict:
    """The changes between the rows of :func:`jobs` (coarse, fine, coarse, fine, ...)."""
    pairs = [(runs[i], rows[i], rows[i + 1]) for i in range(0, len(runs), 2)]
    out = {"timestep": timestep, "timestep_half": timestep / 2, "runs": len(pairs),
           "measures": {}, "verdict_changes": []}
    for name in MEASURES:
        worst_abs, worst_rel, where = 0.0, 0.0, None
        for run, c, f in pairs:
            a, b = c[name], f[name]
            if a is None or b is None:
                continue
            diff = abs(a - b)
            rel = diff / abs(b) if b else (0.0 if diff == 0 else math.inf)
            if rel > worst_rel or (rel == worst_rel and diff > worst_abs):
                worst_abs, worst_rel, where = diff, rel, run.key
        out["measures"][name] = {"max_abs_change": worst_abs, "max_rel_change": worst_rel,
                                 "where": where}
    for run, c, f in pairs:
        if (c["tracking"], c["cause"]) != (f["tracking"], f["cause"]):
            out["verdict_changes"].append({"run": run.key, "coarse": [c["tracking"], c["cause"]],
                                           "fine": [f["tracking"], f["cause"]]})
    out["rows"] = [{"run": run.key, **{m: [c[m], f[m]] for m in MEASURES}}
                   for run, c, f in pairs]
    return out
