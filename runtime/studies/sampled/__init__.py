"""Sampled-data study (``make sampled``): the paper's law and the sampled variant at the
sample periods firmware runs at (``docs/sampled-data.md``).

``python -m runtime.studies.sampled table --out out/sampled`` writes ``sampled.json``
(``rows``: one per run, with ``variant``, ``Ts``, ``delay_samples``, ``robot``,
``completed``, ``d_max_late``, ``theta_max_late``, ``peak_tau``, ``tau2_tv_late``,
``t_ball`` and more; ``convergence``: the substep-halving check; ``targets``) and
``sampled.md`` (the tables).  ``... campaign --out out/sampled`` re-runs parts of the
robustness campaign with the variant (``campaign.json``, ``campaign.md``, figures).

Private modules: ``_run`` (one run and its metrics), ``_table`` (the side-by-side
table), ``_markdown`` (its Markdown), ``_campaign`` (the campaign parts), ``_cli``.
May import ``runtime.sim``, ``runtime.control`` and :mod:`runtime.studies.robustness`.
"""

from runtime.studies.sampled._run import SUBSTEP, T_LATE, run_metrics, scenario, substeps
from runtime.studies.sampled._table import TARGETS, build, robots, tasks

__all__ = ["SUBSTEP", "TARGETS", "T_LATE", "build", "robots", "run_metrics", "scenario",
           "substeps", "tasks"]
