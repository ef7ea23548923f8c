"""Robustness campaign (``make robustness``): where the paper's promise holds and where it ends.

``python -m runtime.studies.robustness --out out/robustness [--quick]`` runs four parts and
writes ``report.json`` (a ``runs`` list, one entry per Monte Carlo run, plus the
sweeps), ``summary.md`` and PNG figures (:mod:`runtime.studies.robustness.report`;
``docs/robustness.md`` explains them):

1. **Monte Carlo** over the unknown robot (l, r, m, I in the controller's bound
   ranges) and the initial state (|d(0)| <= 0.8 R, |theta(0)|, |beta(0)| <= 1.2
   rad), on the circle and on a varying-curvature path, on the reference integrator
   (CVODES, :mod:`._reference`; cases drawn with
   :func:`runtime.studies.montecarlo.sample_cases`); a subset re-run at tolerances ten
   times tighter, sampled solver failures at a hundred times tighter.
2. **Non-parametric sweeps** (:func:`runtime.sim.loop.simulate`): disturbance torques
   and friction in continuous time on the reference integrator; measurement noise,
   actuator saturation (both through :class:`runtime.sim.hooks.HookedController`,
   which wraps the compiled kernel) and the control period in the sampled-data mode
   (the law every Ts, the plant stepped between samples); Monte Carlo failures re-run
   sampled with a torque limit.
3. **Design sweeps** (reference integrator): the ball against delta2, |b - b0|,
   |c - c0|, delta1 and the true l.
4. **Long run**: 10 minutes on the circle, one reference run.

The ball is :class:`Ball` on (d, theta, u1 - v1*): the law regulates
``u1 = v1 cos(theta) / (1 - curv d)``, not v1, so ``v1 - v1*`` is reported beside
it but not used to decide membership.

Private modules, one part each: ``_ball`` (the ball and the error metrics),
``_settings`` (:class:`Campaign`, the paths, the effects), ``_monte_carlo`` (part 1),
``_sweeps`` (part 2), ``_design`` (part 3), ``_long_run`` (part 4), ``_campaign``
(:func:`run_campaign`, the process pool, the CLI); :mod:`.report` writes the
figures and ``summary.md``.  May import ``runtime.sim``, ``runtime.control`` and
:mod:`runtime.studies.montecarlo`.
"""

from runtime.studies.robustness._ball import Ball, error_metrics, time_to_ball, u1_error
from runtime.studies.robustness._campaign import main, run_campaign
from runtime.studies.robustness._design import design_cases, design_sweeps
from runtime.studies.robustness._long_run import long_run
from runtime.studies.robustness._monte_carlo import Group, mc_cases, monte_carlo
from runtime.studies.robustness._reference import run_reference, run_references, scenario_of
from runtime.studies.robustness._settings import CIRCLE, DESIGN_PARAMS, SINE, Campaign, Effect
from runtime.studies.robustness._sweeps import (
    DIST_FREQ,
    DIST_PHASE,
    NOISE_PERIOD,
    NOISE_UNIT,
    SATURATED_RERUN_LIMIT,
    SWEEP_INTEGRATION,
    SWEEP_UNITS,
    saturated_rerun,
    simulate_point,
    sweep_point,
    sweep_scenario,
)

__all__ = [
    "CIRCLE", "DESIGN_PARAMS", "DIST_FREQ", "DIST_PHASE", "NOISE_PERIOD", "NOISE_UNIT",
    "SATURATED_RERUN_LIMIT", "SINE", "SWEEP_INTEGRATION", "SWEEP_UNITS", "Ball", "Campaign",
    "Effect", "Group", "design_cases", "design_sweeps", "error_metrics", "long_run", "main",
    "mc_cases", "monte_carlo", "run_campaign", "run_reference", "run_references",
    "saturated_rerun", "scenario_of", "simulate_point", "sweep_point", "sweep_scenario",
    "time_to_ball", "u1_error",
]
