"""Table (and paragraph) functions for ``<!--table SOURCE[:EXPR] NAME-->`` blocks.

Each takes the value the marker names (a results document or a part of it) and returns
Markdown.  A study may keep its own functions in its own module instead and name them
as ``module:function`` in the marker; these are the ones the README and the pages of
this repository use for results no study renders itself.
"""

from __future__ import annotations

import math

from docsgen.expr import format_value


def _g(x: float | None, spec: str = ".3g") -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) \
        else format_value(x, spec)


# --- Section V -------------------------------------------------------------------------


def printed(lines: list[str], first: int = 2) -> str:
    """The first lines a command printed (``results/section_v.json`` ->
    ``make_sim.stdout``), as a code block."""
    return "```\n" + "\n".join(lines[:first]) + "\n```"


# --- the CSV lap ----------------------------------------------------------------------


def follow_track_table(res: dict) -> str:
    """One lap of the CSV track on each integrator (``results/follow_track.json``)."""
    head = ("| integrator | steps | wall [s] | max / RMS \\|d\\| after the transient [mm] | "
            "max \\|tau1\\|, \\|tau2\\| after [N m] | peak \\|tau1\\|, \\|tau2\\| [N m] |")
    lines = [head, "|---|---|---|---|---|---|"]
    for r in res["rows"]:
        name = (f"CVODES rtol {r['rtol']:g}" if r["integrator"] == "cvodes"
                else f"compiled RK4 {r['dt_us']:g} us")
        lines.append(
            f"| {name} | {format_value(r['steps'], 'space')} | {r['wall_s']:.3g} | "
            f"{r['d_max_late_mm']:.6g} / {r['d_rms_late_mm']:.6g} | "
            f"{r['tau_max_late'][0]:.4g}, {r['tau_max_late'][1]:.4g} | "
            f"{r['peak_tau'][0]:.4g}, {r['peak_tau'][1]:.4g} |")
    return "\n".join(lines)


# --- the tolerance study and the RK4 steps ---------------------------------------------


def convergence_table(res: dict, default_rtol: float = 1e-10) -> str:
    """The tolerance study (``results/convergence.json``), the default row in bold."""
    head = ("| solver | rtol | atol | d [mm] | theta [rad] | v1 - v1* [mm/s] | chat(end) | "
            "bhat range | max\\|tau1\\| [N m] | max\\|tau2\\| [N m] | steps |")
    lines = [head, "|" + "---|" * 11]
    for r in res["rows"]:
        f = r["figures"]
        cells = [r["solver"], _g(r["rtol"], "g") if r["rtol"] else "",
                 _g(r["atol"], "g") if r["atol"] else "", f"{f['d']:.7f}",
                 f"{f['theta']:.3g}", f"{f['v1_error']:.7f}", f"{f['chat']:.8f}",
                 f"[{f['bhat_min']:.8f}, {f['bhat_max']:.8f}]",
                 f"{f['tau1_peak']:.8g}", f"{f['tau2_peak']:.8g}",
                 format_value(r["steps"], "space")]
        if r["solver"] == "cvodes" and r["rtol"] == default_rtol:
            cells = [f"**{c}**" if c else c for c in cells]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def rk4_step_table(res: dict) -> str:
    """Section V on the compiled RK4 rollout at fixed steps (``convergence.json`` ->
    ``rk4_steps``): the states converge, the torque peaks do not."""
    lines = ["| dt | d [mm] | v1 - v1* [mm/s] | bhat(end) | max\\|tau1\\|, max\\|tau2\\| [N m] | "
             "late \\|tau2\\| [N m] | lambda dt |", "|---|---|---|---|---|---|---|"]
    for r in res["rows"]:
        dt = r["dt"]
        name = f"{dt * 1e3:g} ms" if dt >= 1e-4 else f"{dt * 1e6:g} us"
        d = "-" if r["d_mm"] is None else f"{r['d_mm']:.7g}"
        lines.append(f"| {name} | {d} | {_g(r['v1_error_mm_s'], '.7g')} | "
                     f"{_g(r['bhat'], '.5f')} | {_g(r['tau_peak'][0])}, {_g(r['tau_peak'][1])} "
                     f"| {_g(r['tau2_late_max'], '.2g')} | {r['lambda_dt']:.3g} |")
    return "\n".join(lines)


# --- the embedded bundle ----------------------------------------------------------------


def mcu_table(res: dict) -> str:
    """Flash, RAM, stack and instructions per step per target, precision and optimization
    (``results/mcu.json``)."""
    lines = ["| target | precision | opt | flash [B] | RAM [B] | stack, nhtrack_step_validated "
             "/ nhtrack_step [B] | instructions per nhtrack_step_validated / nhtrack_step "
             "(mean, paper trajectory) |",
             "|---|---|---|---|---|---|---|"]
    for r in res["targets"]:
        v = r.get("instructions_validated")
        lines.append(f"| {r['target']} | {r['precision']} | {r['opt']} | "
                     f"{format_value(r['flash'], 'space')} | {r['ram']} | "
                     f"{r['stack_step_validated']} / {r['stack_step']} | "
                     f"{'-' if v is None else format_value(v, 'space')} / "
                     f"{format_value(r['instructions'], 'space')} |")
    return "\n".join(lines)


def mcu_bench_table(res: dict) -> str:
    """Instructions per ``nhtrack_step_validated`` (the firmware call) and ``nhtrack_step``
    per target, and one traced ``nhtrack_step_validated`` (``results/mcu.json``)."""
    lines = ["| target | precision | opt | nhtrack_step_validated, paper trajectory: mean "
             "(min / max) | nhtrack_step, mean | one traced nhtrack_step_validated: vdiv, "
             "est. cycles |",
             "|---|---|---|---|---|---|"]
    for r in res["targets"]:
        b = r["bench"].get("step_validated_paper", r["bench"]["step_paper"])
        mix = r.get("mix", {})
        cyc = mix.get("cycles_estimate")
        lines.append(f"| {r['target']} | {r['precision']} | {r['opt']} | "
                     f"{format_value(b['mean'], 'space')} ({format_value(b['min'], 'space')} / "
                     f"{format_value(b['max'], 'space')}) | "
                     f"{format_value(r['instructions'], 'space')} | "
                     f"{mix.get('vdiv', '-')}, "
                     f"{'-' if cyc is None else format_value(round(cyc), 'space')} |")
    return "\n".join(lines)


def bench_targets(targets: list[dict]) -> str:
    """``make bench``'s targets with their value, pass or miss and margin."""
    lines = ["| target | value | |", "|---|---|---|"]
    for t in targets:
        if t.get("value") is None:
            lines.append(f"| `{t['target']}` | n/a | not measured |")
            continue
        ok = "pass" if t["pass"] else "**miss**"
        lines.append(f"| `{t['target']}` | {_g(t['value'])} | {ok} (value / bound "
                     f"{_g(t['margin'])}) |")
    return "\n".join(lines)



# --- the vehicles of derive/pipeline (docs/vehicles.md) -----------------------------------


def vehicles_derive_table(res: dict) -> str:
    """Per vehicle: chain length, unknowns, instructions, derive time, identity
    (``results/vehicles.json``, ``python -m derive.vehicles``)."""
    lines = ["| vehicle | chain length | unknowns (drift; input gains) | law instructions "
             "| derive [s] | nominal identity (max rel, 50 digits) |",
             "|---|---|---|---|---|---|"]
    for r in res["rows"]:
        lines.append(
            f"| `{r['vehicle']}` | {r['chain_length']} "
            f"| {', '.join(r['drift_parameters']) or '-'}; {', '.join(r['input_gains'])} "
            f"| {format_value(r['instructions'], 'space')} | {r['derive_s_fresh_median']:.2f} "
            f"| {_g(r['nominal_identity_max_rel'], '.1e')} |")
    return "\n".join(lines)


def vehicles_circle_table(res: dict, loop: str = "circle") -> str:
    """The kinematic (``loop="circle"``) or dynamic (``"dynamic"``) closed loop on the
    circle: final d, the steady state measured and by its formula at R and R - d."""
    lines = ["| vehicle | final d [mm] | late RMS d [mm] | figure | measured | formula at R "
             "| formula at R - d | formula |", "|---|---|---|---|---|---|---|---|"]
    for r in res["rows"]:
        c = r[loop]
        for k, v in c["measured"].items():
            lines.append(
                f"| `{r['vehicle']}` | {_g(1e3 * c['d_final'], '.4g')} "
                f"| {_g(1e3 * c['d_rms_late'], '.4g')} | {k} | {v:.7f} "
                f"| {c['predicted_R'][k]:.7f} | {c['predicted_R_minus_d'][k]:.7f} "
                f"| `{r['formulas'][k]}` |")
    return "\n".join(lines)
