"""Where the numbers come from: the named sources a marker can read.

- ``results/NAME.json``: a committed reference result, named by its file's stem
  (``section_v`` is ``results/section_v.json``).  Any new file there is a source at
  once; ``results/README.md`` says which study writes it and how to refresh it.
- ``manifest``: ``generated/manifest.json`` (written by ``make derive``).
- ``derivation``, ``corrected``: the fenced ``json NAME`` blocks of the pages
  ``make derive`` and ``make corrected`` write whole (docs/derivation-report.md,
  docs/corrected-law.md), as ``{NAME: object}`` (:data:`FENCED_SOURCES`).
- ``defaults``: the defaults as the code has them, read when the docs are rendered
  (:func:`defaults`): a default changed in the code makes the docs check fail until
  ``make docs`` writes it.

:data:`LEGACY_BLOCKS` maps a study's own ``<!-- NAME:begin -->`` block to the source
and function that render it.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from pathlib import Path
from typing import Any

#: A study's own begin/end block: (source, expression, function, keyword arguments).
#: ``make compare --docs`` writes ``compare.report.markdown(compare.json)`` between
#: ``<!-- compare:begin -->`` and ``<!-- compare:end -->``; ``make docs`` writes the
#: same from ``results/compare.json``.
LEGACY_BLOCKS = {
    "compare": ("compare", None, "runtime.studies.compare.report:markdown", {}),
    # make physics --docs: runtime.studies.physics.report.markdown(summary.json).
    "physics": ("physics", None, "runtime.studies.physics.report:markdown", {}),
    "robustness": ("robustness", None, "runtime.studies.robustness.report:docs_markdown", {}),
}

#: Pages a study writes whole (with its results as fenced ``json NAME`` blocks): a source
#: named here is ``{NAME: object}`` of that page's blocks.
FENCED_SOURCES = {
    "derivation": "docs/derivation-report.md",   # make derive
    "corrected": "docs/corrected-law.md",        # make corrected
}

#: The documents ``make docs`` renders (relative to the repository root).
DOCUMENTS = ("README.md", "docs/*.md", "embedded/README.md.in")


def fenced_json(text: str) -> dict[str, Any]:
    """The ```` ```json NAME ```` blocks of a Markdown text, by name."""
    return {m[1]: json.loads(m[2])
            for m in re.finditer(r"```json (\w+)\n(.*?)\n```", text, re.S)}


class Sources:
    """The sources of one repository root, each loaded once."""

    def __init__(self, root: Path):
        self.root = Path(root)
        self._cache: dict[str, Any] = {}

    def names(self) -> list[str]:
        return sorted(["manifest", "defaults", *FENCED_SOURCES,
                       *(p.stem for p in (self.root / "results").glob("*.json"))])

    def __call__(self, name: str, where: str = "") -> Any:
        if name not in self._cache:
            self._cache[name] = self._load(name, where)
        return self._cache[name]

    def _load(self, name: str, where: str) -> Any:
        from docsgen.markers import MarkerError

        if name == "manifest":
            file = self.root / "generated" / "manifest.json"
        elif name in FENCED_SOURCES:
            return fenced_json((self.root / FENCED_SOURCES[name]).read_text())
        elif name == "defaults":
            return defaults()
        else:
            file = self.root / "results" / f"{name}.json"
        if not file.is_file():
            raise MarkerError(f"{where}: source {name!r}: no file {file.relative_to(self.root)}"
                              f" (sources: {', '.join(self.names())})")
        try:
            return json.loads(file.read_text())
        except json.JSONDecodeError as exc:
            raise MarkerError(f"{where}: {file.relative_to(self.root)}: not JSON ({exc})"
                              ) from None


def _limit(x: float | None) -> str:
    return "none" if x is None or x == math.inf else f"{x:g} N m"


def defaults() -> dict[str, Any]:
    """The defaults a user gets, read from the code (the README's "defaults at a glance").

    The controller's from :meth:`ControllerParams.paper` (the preset every scenario and
    example starts from) and the dataclass defaults; the integrator's from
    :class:`runtime.sim.scenario.Integration` and the engine's choice of solver.
    """
    from runtime._version import __version__
    from runtime.control.params import ControllerParams, LambdaForm, LawVariant
    from runtime.sim.paths import _fitcheck as fit
    from runtime.sim.scenario import _integration as integ

    p = ControllerParams.paper()
    variant = next((v.value for v in LawVariant
                    if all(getattr(p, k) == x for k, x in v.fields.items())), "custom")
    fields = {f.name: f.default for f in dataclasses.fields(ControllerParams)
              if f.default is not dataclasses.MISSING}
    rec = integ.Integration(t_final=1.0).record_interval
    return {
        "version": __version__,
        "variant": variant,
        "kappa_ts": p.kappa_ts, "k_b": p.k_b, "delta1": p.delta1, "delta2": p.delta2,
        "gamma1": p.gamma1, "gamma2": p.gamma2, "k2": p.k2, "k3": p.k3, "k4": p.k4,
        "kp11": p.Kp[0][0], "kp22": p.Kp[1][1], "b0": p.b0, "c0": p.c0,
        "l_min": p.l_min, "l_max": p.l_max, "r_min": p.r_min, "r_max": p.r_max,
        "eps_v": p.eps_v, "m_min": p.m_min, "Is_min": p.Is_min,
        "lambda_form": LambdaForm(fields["lambda_form"]).name.lower(),
        "tau_max": [_limit(x) for x in p.tau_max],
        "tau_plausible": p.tau_plausible,
        "solver": integ.Solver.CVODES.value, "solver_fallback": integ.Solver.RK4.value,
        "rtol": integ.DEFAULT_RTOL, "atol": integ.DEFAULT_ATOL,
        "auto_dt": integ.AUTO_DT, "auto_plant_dt": integ.AUTO_PLANT_DT,
        "record_interval": rec,
        "frame": integ.Integration(t_final=1.0).frame.value,
        "mode": integ.Integration(t_final=1.0).mode.value,
        "close_spacings": fit.CLOSE_SPACINGS, "close_angle_deg": math.degrees(fit.CLOSE_ANGLE),
        "deviation_fraction": fit.DEVIATION_FRACTION,
        "half_width_fraction": fit.HALF_WIDTH_FRACTION,
    }
