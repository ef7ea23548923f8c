"""``summary.md`` of the robustness campaign and the generated blocks of docs/robustness.md
and the README, all functions of the campaign's report (or its committed compact form,
``results/robustness.json``, rendered by ``make docs``)."""

from __future__ import annotations

import math
from pathlib import Path

from runtime.studies._docs_block import replace_block

#: Monte Carlo strata (the first is the paper's initial state).
GROUPS = ("paper_ic", "domain_circle", "domain_sine")


def _g(x, fmt=".3g") -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, fmt)


#: The generated block of docs/robustness.md.
DOCS_BEGIN, DOCS_END = "<!-- robustness:begin -->", "<!-- robustness:end -->"
#: chi(0) bins of the domain strata's table.
CHI_BINS = (0.0, 1e2, 1e3, 1e4, 1e5, math.inf)


def chi_table(runs: list[dict]) -> list[dict]:
    """Per chi(0) bin of the domain strata: runs, completed, in the ball, left the domain,
    solver failures."""
    dom = [r for r in runs if r["group"] != GROUPS[0]]
    out = []
    for lo, hi in zip(CHI_BINS[:-1], CHI_BINS[1:], strict=True):
        sel = [r for r in dom if r["chi0"] is not None and lo <= r["chi0"] < hi]
        out.append({"lo": lo, "hi": hi if math.isfinite(hi) else None, "runs": len(sel),
                    "completed": sum(r["stays_in_domain"] for r in sel),
                    "in_ball": sum(r["in_ball"] for r in sel),
                    "left_domain": sum(r.get("status") == "domain_error" for r in sel),
                    "solver_failure": sum(r.get("status") == "solver_failure" for r in sel)})
    return out


def compact(rep: dict) -> dict:
    """The committed subset of the report (results/robustness.json): everything but the
    per-run records, plus the chi(0) table."""
    mc = rep["monte_carlo"]
    return {"settings": rep["settings"], "wall_s": rep["wall_s"],
            "monte_carlo": {"aggregate": mc["aggregate"], "chi_table": chi_table(rep["runs"]),
                            "tolerance_check": mc["tolerance_check"],
                            "refinement": mc["refinement"]},
            "sweeps": rep["sweeps"], "design": rep["design"],
            "long_run": {k: v for k, v in rep["long_run"].items() if k != "chunks"}}


def docs_markdown(rep: dict) -> str:
    """The generated block of docs/robustness.md (from the report or its compact form)."""
    text = summary_markdown(rep)
    return text.split("\n", 2)[2]  # without the title


def update_docs(path: Path, md: str) -> None:
    """Replace the block between :data:`DOCS_BEGIN` and :data:`DOCS_END` of ``path``."""
    replace_block(path, DOCS_BEGIN, DOCS_END, md + "\n")


def summary_markdown(rep: dict) -> str:
    """``summary.md``: the tables the CLI prints."""
    mc, lines = rep["monte_carlo"], []
    lines += ["# Robustness campaign summary", "",
              f"Wall time {rep['wall_s']:.0f} s ({rep['settings'].get('cpus', '?')} processes); "
              f"ball |d| <= {rep['settings']['ball']['d']} m, "
              f"|theta| <= {rep['settings']['ball']['theta']} rad, |u1 - v1*| <= "
              f"{rep['settings']['ball']['u1']} m/s.", "", "## Monte Carlo", "",
              "Reference integrator (CVODES, default tolerances).", "",
              "| group | runs | completed | in ball | left the domain | solver failure (not "
              "established) | max final \\|d\\| | max final \\|theta\\| | max final "
              "\\|u1-v1*\\| | max final \\|v1-v1*\\| | max time to ball |",
              "|" + "---|" * 11]
    for name, a in mc["aggregate"].items():
        def mx(k, a=a):
            return _g(a[k]["max"]) if a.get(k) else "-"
        lines.append(f"| {name} | {a['runs']} | {a['stays_in_domain']} | {a['in_ball']} | "
                     f"{a['left_domain']} | {a['solver_failure']} | {mx('final_abs_d')} | "
                     f"{mx('final_abs_theta')} | {mx('final_abs_u1_error')} | "
                     f"{mx('final_abs_v1_error')} | {mx('time_to_ball')} |")
    ex = mc["aggregate"]["all"]["exits_by_reason"]
    lines += ["", "Runs not completed, by reason (a SUNDIALS flag: the integrator failed, the "
              "run's fate is not established; `domain_error`: a located exit): "
              + (", ".join(f"{k}: {v}" for k, v in ex.items()) or "none"), ""]
    chi = mc.get("chi_table") or chi_table(mc.get("runs", []))
    lines += ["| chi(0), domain strata | runs | completed | in the ball | left the domain | "
              "solver failure |", "|---|---|---|---|---|---|"]
    for b in chi:
        hi = "inf" if b["hi"] is None else f"{b['hi']:g}"
        lines.append(f"| {b['lo']:g} - {hi} | {b['runs']} | {b['completed']} | {b['in_ball']} "
                     f"| {b['left_domain']} | {b['solver_failure']} |")
    lines.append("")
    tc, rf = mc["tolerance_check"], mc["refinement"]
    tol = "/".join(f"{x:g}" for x in tc["tolerances"])
    lines += [f"Tolerance check ({len(tc['runs'])} completed runs at rtol/atol {tol}): "
              f"max change of final |d| {_g(tc['max_delta_final_abs_d'])} m, |theta| "
              f"{_g(tc['max_delta_final_abs_theta'])}, |u1-v1*| "
              f"{_g(tc['max_delta_final_abs_u1_error'])}; status changes "
              f"{tc['status_changes']}.", "",
              f"Solver failures re-run ({len(rf['runs'])}) at rtol/atol "
              f"{'/'.join(f'{x:g}' for x in rf['tolerances'])}: {rf['completed_tight']} "
              f"complete ({rf['in_ball_tight']} in the ball), {rf['domain_error_tight']} leave "
              f"the domain; sampled (law every {rep['settings']['sweep_Ts']:g} s) with "
              f"|tau_i| <= {rf['saturated_limit']:g} N m: {rf['survive_saturated']} stay in the "
              f"domain and {rf['in_ball_saturated']} end in the ball.", "",
              "## Non-parametric sweeps (paper scenario)", "",
              f"Path frame, {rep['settings']['sweep_t_final']:g} s runs "
              f"({rep['settings']['saturation_t_final']:g} s for saturation); 'late' = the "
              f"last {rep['settings']['sweep_window']:g} s; in the ball = the whole late "
              "window inside it.", "",
              "| effect | integration | last size in ball | first size out of ball | first "
              "size not completed (domain exit or solver failure: status below) | units |",
              "|---|---|---|---|---|---|"]
    for eff, sw in rep["sweeps"].items():
        lo = sw["lost"]
        lines.append(f"| {eff} | {sw['integration']} | {lo['last_size_in_ball']} | "
                     f"{lo['first_size_out_of_ball']} | {lo['first_size_leaving_domain']} | "
                     f"{sw['units']} |")
    for eff, sw in rep["sweeps"].items():
        lines += ["", f"### {eff}", "", "| size | status | late max \\|d\\| | late max "
                  "\\|theta\\| | late max \\|u1-v1*\\| | late max \\|v1-v1*\\| | late peak "
                  "\\|tau\\| | time to ball |", "|---|---|---|---|---|---|---|---|"]
        for p in sw["points"]:
            tau = p["late_peak_abs_tau"]
            lines.append(f"| {p['size']} | {p['status']} | {_g(p['late_max_abs_d'])} | "
                         f"{_g(p['late_max_abs_theta'])} | {_g(p['late_max_abs_u1_error'])} | "
                         f"{_g(p['late_max_abs_v1_error'])} | {_g(tau[0])}, {_g(tau[1])} | "
                         f"{_g(p['time_to_ball'])} |")
    lines += ["", "## Design sweeps (final errors at t_final)", ""]
    for name, sw in rep["design"].items():
        fit = sw.get("fit_final_abs_d")
        lines += [f"### {name} (x = {sw['x']})" + (
            f": final |d| ~ {fit['slope']:.3g} x + {fit['intercept']:.3g}" if fit else ""),
            "", "| value | x | final \\|d\\| | final \\|v1-v1*\\| | late \\|u1-v1*\\| | "
            "in ball |", "|---|---|---|---|---|---|"]
        key = {"b0": "abs_b_minus_b0", "l": "abs_b_minus_b0", "c0": "abs_c_minus_c0"}.get(
            name, "value")
        for p in sw["points"]:
            lines.append(f"| {p['value']} | {_g(p[key])} | {_g(p['final_abs_d'])} | "
                         f"{_g(p['final_abs_v1_error'])} | {_g(p['late_max_abs_u1_error'])} | "
                         f"{p['in_ball']} |")
        lines.append("")
    lr = rep["long_run"]
    f1, l1 = lr["first_minute_after_transient"], lr["last_minute"]
    lines += ["## Long run", "",
              f"{lr['t_final']:.0f} s on the reference integrator ({lr['steps']} steps, "
              f"{lr['wall_s']:.0f} s wall): {lr['status']}; all finite: {lr['all_finite']}; "
              f"estimates in their intervals: {lr['estimates_in_intervals']} (bhat "
              f"{_g(lr['bhat_range'][0], '.5f')}..{_g(lr['bhat_range'][1], '.5f')}, chat "
              f"{_g(lr['chat_range'][0], '.5f')}..{_g(lr['chat_range'][1], '.5f')}).", "",
              "| window | max \\|d\\| | max \\|theta\\| | max \\|u1-v1*\\| | max \\|v1-v1*\\| |",
              "|---|---|---|---|---|",
              f"| first minute from {f1['from']:.0f} s | {_g(f1['max_abs_d'], '.6g')} | "
              f"{_g(f1['max_abs_theta'])} | {_g(f1['max_abs_u1_error'])} | "
              f"{_g(f1['max_abs_v1_error'], '.6g')} |",
              f"| last minute from {l1['from']:.0f} s | {_g(l1['max_abs_d'], '.6g')} | "
              f"{_g(l1['max_abs_theta'])} | {_g(l1['max_abs_u1_error'])} | "
              f"{_g(l1['max_abs_v1_error'], '.6g')} |", ""]
    return "\n".join(lines)
