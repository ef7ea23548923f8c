"""What the corrected law costs along Section V: the paper's law (k_b = 0) against the
R_b damping k_b = 1, on the reference integrator.

    python -m runtime.studies.corrected [--out out/corrected] [--docs docs/corrected-law.md]

The derivation (``derive/step4.py``, ``damping_R_b``) and the adversarial audit
(``make audit``) show that k_b > 0 closes the counterexample to (15); this study
asks what it changes on the paper's own scenario.  Both laws run Section V (20 s,
continuous time, ``Scenario.paper()``) on CVODES at the default tolerances and again
at tolerances ten times tighter; every reported figure is given at both, so that a
figure which moves is visible.  At Ts = 0 the variant ``LawVariant.CORRECTED`` is the
same law (its ``kappa_ts`` acts only in sampled data).

Reported per law: the final errors and estimates, the RMS torques over t in [1, 20] s
(trapezoidal rule on a 0.2 ms output grid and on every 5th of its samples, a 1 ms
grid: the torques after the transient are smooth), the torque extrema refined below the grid
(``metadata["peaks"]``), and the largest |damping_b| over the run (the damping term
itself, a diagnostic of the generated law).  Written to ``out/corrected/corrected.json``
and, with ``--docs``, as a Markdown page with the JSON block the tests read.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np

from runtime.control.params import ControllerParams
from runtime.sim.loop import simulate
from runtime.sim.result import SimResult
from runtime.sim.scenario import Scenario

#: The two laws: the paper's, and the damping that dominates R_b.
LAWS = {"paper": 0.0, "k_b = 1": 1.0}
#: The reference's default tolerances, then ten times tighter (the convergence check).
TOLERANCES = ((1e-10, 1e-12), (1e-11, 1e-13))
T_FINAL = 20.0
T_LATE = 1.0  #: [s] the RMS torques are taken after this


#: The output grid [s], and every how many of its samples the 1 ms grid takes.
FINE_GRID, COARSE_EVERY = 2e-4, 5


def _run(k_b: float, rtol: float, atol: float, t_final: float = T_FINAL) -> SimResult:
    sc = Scenario.paper(t_final=t_final)
    ctrl = dataclasses.replace(ControllerParams.paper(), k_b=k_b)
    res = simulate(sc.replace(controller=ctrl, integration=dict(rtol=rtol, atol=atol,
                                                                record_interval=FINE_GRID)))
    if not res.ok:
        raise RuntimeError(f"Section V with k_b = {k_b}, rtol {rtol:g}: {res.reason}")
    return res


def _figures(res: SimResult) -> dict:
    f = res.final()
    peaks = res.metadata["peaks"]
    out = {"d_mm": 1e3 * f["d"], "theta": f["theta"], "beta": f["beta"],
           "v1_minus_ref_mm_s": 1e3 * f["v1_error"], "bhat": f["bhat"], "chat": f["chat"]}
    # One solution on the 0.2 ms grid; the 1 ms grid is every 5th of its samples.
    for every, grid in ((COARSE_EVERY, "1ms"), (1, "0.2ms")):
        t = res.t[::every]
        late = t >= T_LATE
        for name in ("tau1", "tau2"):
            # The trapezoidal rule: the mean of the samples would be a rectangle rule, whose
            # O(h) end term (tau ~ 0.07 N m at 1 s) moved the 1 ms figure by 0.3 %.
            ms = np.trapezoid(res[name][::every][late] ** 2, t[late]) / np.ptp(t[late])
            out[f"rms_{name}_after_1s_{grid}"] = float(np.sqrt(ms))
    for name in ("tau1", "tau2"):
        pk = peaks[name]
        big = "max" if abs(pk["max"]) >= abs(pk["min"]) else "min"
        out[f"peak_abs_{name}"] = abs(pk[big])
        out[f"t_peak_{name}"] = pk[f"t_{big}"]
    out["max_abs_damping_b"] = float(np.max(np.abs(res["damping_b"])))
    out["steps"] = res.metadata["integrator"]["steps"]
    return out


def run_study(t_final: float = T_FINAL) -> dict:
    """Both laws at both tolerances; ``{"laws": {law: {"rtol=...": figures}}}``."""
    laws: dict = {}
    for label, k_b in LAWS.items():
        laws[label] = {"k_b": k_b}
        for rtol, atol in TOLERANCES:
            laws[label][f"rtol={rtol:g}"] = _figures(_run(k_b, rtol, atol, t_final))
    return {"scenario": "Scenario.paper()", "t_final": t_final, "t_late": T_LATE,
            "integrator": "cvodes (runtime.sim.engine)",
            "tolerances": [list(t) for t in TOLERANCES], "laws": laws}


_ROWS = (("d_mm", "final d [mm]"), ("theta", "final theta [rad]"),
         ("beta", "final beta [rad]"), ("v1_minus_ref_mm_s", "final v1 - v1* [mm/s]"),
         ("bhat", "final bhat"), ("chat", "final chat"),
         ("rms_tau1_after_1s_1ms", "RMS tau1 over 1-20 s, 1 ms grid [N m]"),
         ("rms_tau1_after_1s_0.2ms", "RMS tau1 over 1-20 s, 0.2 ms grid [N m]"),
         ("rms_tau2_after_1s_1ms", "RMS tau2 over 1-20 s, 1 ms grid [N m]"),
         ("rms_tau2_after_1s_0.2ms", "RMS tau2 over 1-20 s, 0.2 ms grid [N m]"),
         ("peak_abs_tau1", "peak abs tau1 [N m]"), ("t_peak_tau1", "  at t [s]"),
         ("peak_abs_tau2", "peak abs tau2 [N m]"), ("t_peak_tau2", "  at t [s]"),
         ("max_abs_damping_b", "max abs damping_b over the run"),
         ("steps", "CVODES steps"))


def markdown(study: dict) -> str:
    (r0, _), (r1, _) = study["tolerances"]
    cols = [(law, f"rtol={r:g}") for law in study["laws"] for r in (r0, r1)]
    head = " | ".join(f"{law}, rtol {key[5:]}" for law, key in cols)
    lines = [f"| quantity | {head} |", "|---|" + "---|" * len(cols)]
    for key, label in _ROWS:
        vals = [study["laws"][law][tol][key] for law, tol in cols]
        lines.append(f"| {label} | " + " | ".join(f"{v:.7g}" for v in vals) + " |")
    p, c = (study["laws"][k][f"rtol={r0:g}"] for k in LAWS)
    return f"""# The corrected law on Section V

Generated by `make corrected` (`python -m runtime.studies.corrected`); do not edit.

The R_b damping `-k_b (b_u - b_l)^2 (L_g3 V4)^2 u~1` in the first channel of (13)
closes the counterexample to (15) that the adversarial audit finds for the paper's law
(docs/derivation-report.md, "The corrected law"). This page asks what it changes on
the paper's own scenario: Section V ({study['t_final']:g} s, continuous time) with the
paper's law (k_b = 0) and with k_b = 1, both on the reference integrator (CVODES,
`runtime.sim.engine`) at the default tolerances (rtol 1e-10, atol 1e-12) and ten
times tighter. The RMS torques are over t in [{study['t_late']:g}, {study['t_final']:g}] s
(trapezoidal rule) on a 0.2 ms output grid and on every 5th of its samples (1 ms); the
peaks are the extrema refined between the samples.

{chr(10).join(lines)}

Every figure is the same at both tolerances to the digits shown (the steps differ),
except the final theta, a number of 6.6e-10 rad that moves by 3e-13 rad, at the
absolute tolerance, and the times of the peaks, which move by up to {_peak_shift(study):.1g} s:
the maxima are flat, and a time is fixed only to where the torque changes by less than
the solution's error (re-integrated windows differ by ~1e-8 N m); the RMS torques
(trapezoidal rule) agree between the two output grids to about 1e-5 relative.
Along Section V the damping term stays tiny (|damping_b| <= {c['max_abs_damping_b']:.3g}
at k_b = 1: L_g3 V4 and u~1 are not large together there), so the two laws end at
the same errors (final d {p['d_mm']:.7g} vs {c['d_mm']:.7g} mm) and their RMS torques
after the transient agree to about 1e-5 relative; the peak torques (drive
{p['peak_abs_tau1']:.4g} N m at {1e3 * p['t_peak_tau1']:.3g} ms, steering
{p['peak_abs_tau2']:.4g} N m at {1e3 * p['t_peak_tau2']:.3g} ms) are unchanged. The
earlier version of this table (the compiled RK4 at 20 and 10 us) reported a steering
peak of 668-682 N m that moved with the step: it was RK4's chatter in the transient
(docs/simulation.md), not the closed loop.

```json corrected_section_v
{json.dumps(study, indent=1, sort_keys=True)}
```
"""


def _peak_shift(study: dict) -> float:
    """The largest move of a peak's time between the two tolerances [s]."""
    return max(abs(by["rtol=1e-10"][k] - by["rtol=1e-11"][k])
               for by in study["laws"].values() for k in ("t_peak_tau1", "t_peak_tau2"))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m runtime.studies.corrected",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path("out/corrected"))
    ap.add_argument("--docs", type=Path, help="also write the Markdown page here")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    study = run_study()
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "corrected.json").write_text(json.dumps(study, indent=1, sort_keys=True) + "\n")
    text = markdown(study)
    if args.docs is not None:
        args.docs.write_text(text)
    print(text.split("\n\n")[4] if text.count("\n\n") > 4 else text)
    print(f"wrote {args.out / 'corrected.json'}"
          + (f" and {args.docs}" if args.docs else "")
          + f" in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
