"""The physics study's Markdown: the generated block of docs/physics.md.

:func:`markdown` renders the summary (:mod:`.summary`) and only that, a pure function of
the JSON whatever the order of its keys: ``make physics --docs`` writes it between
:data:`DOCS_BEGIN` and :data:`DOCS_END`, and ``make docs`` writes the same from
``results/physics.json`` (``docsgen.sources.LEGACY_BLOCKS``).
"""

from __future__ import annotations

from pathlib import Path

from runtime.studies._docs_block import replace_block
from runtime.studies.physics.summary import CONDITIONS

DOCS_BEGIN, DOCS_END = "<!-- physics:begin -->", "<!-- physics:end -->"
_CONDITION_TEXT = {"stop": "steering stop 0.6 rad, no noise",
                   "no_stop": "no steering stop, no noise",
                   "stop_noise": "steering stop 0.6 rad, the comparison's sensor noise"}


def _mm(x) -> str:
    if x is None:
        return "-"
    v = x * 1e3
    return f"{v:.3g}" if v < 1e4 else f"{v:.3e}"


def _num(x, digits: int = 3) -> str:
    if x is None:
        return "-"
    if x == 0:
        return "0"
    if abs(x) >= 10 ** (digits + 1) or abs(x) < 10 ** -(digits - 1):
        return f"{x:.{max(digits - 2, 1)}e}"
    return f"{x:.{digits}g}"


def _cell_text(b: dict | None) -> str:
    if b is None:
        return "-"
    if b["tracking"]:
        return _mm(b["d_rms_late"])
    if b["status"] != "completed":
        return f"**{b['status']}** ({b['cause']}, t = {_num(b['t_end'])} s)"
    return f"**{_mm(b['d_rms_late'])}** ({b['cause']})"


def agreement_md(a: dict) -> str:
    lines = [
        "| quantity | max \\|MuJoCo - plant\\| after the transient | over the transient | "
        "MuJoCo final | plant final |", "|---|---|---|---|---|"]
    for k, unit, scale in (("d", "mm", 1e3), ("theta", "mrad", 1e3), ("beta", "mrad", 1e3),
                           ("tau1", "N m", 1.0), ("tau2", "N m", 1.0)):
        fin = a[f"{k}_final"]
        lines.append(f"| {k} [{unit}] | {_num(a[f'{k}_max_diff_late'] * scale)} | "
                     f"{_num(a[f'{k}_max_diff_transient'] * scale)} | {_num(fin[0] * scale)} | "
                     f"{_num(fin[1] * scale)} |")
    pm, pp = a["peak_tau_mujoco"], a["peak_tau_plant"]
    lines += ["", f"Peak torques tau1 / tau2: MuJoCo {_num(pm[0], 4)} / {_num(pm[1], 4)} N m, "
              f"plant {_num(pp[0], 4)} / {_num(pp[1], 4)} N m.  After the transient the "
              f"MuJoCo car's rear axle creeps sideways at up to "
              f"{_num(a['slip_max_late'] * 1e3)} mm/s (the plant: 0 by construction) and "
              f"its chassis tilts at most {_num(a['tilt_max'])} rad.", ""]
    conv = a["convergence"]
    mh, pr = conv["mujoco_halved"], conv["plant_refined"]
    lines.append(f"Converged: halving MuJoCo's step ({_num(a['car']['timestep'] * 1e3)} -> "
                 f"{_num(a['car']['timestep'] * 500)} ms) moves d by at most "
                 f"{_num(mh['d_max_diff_late'] * 1e3)} mm after the transient and the peak "
                 f"torques by {_num(mh['peak_tau_diff'][0])} / "
                 f"{_num(mh['peak_tau_diff'][1])} N m; the "
                 f"plant's RK4 at a quarter of its step moves d by "
                 f"{_num(pr['d_max_diff_late'] * 1e3)} mm.")
    lines += ["", "What remains, one modelling difference removed at a time (max |MuJoCo - "
              "plant| after the transient; the torque column over the transient):", "",
              "| MuJoCo car | d [mm] | theta [mrad] | beta [mrad] | tau1 transient [N m] | "
              "lateral creep of P [mm/s] |", "|---|---|---|---|---|---|",
              f"| as above | {_num(a['d_max_diff_late'] * 1e3)} | "
              f"{_num(a['theta_max_diff_late'] * 1e3)} | {_num(a['beta_max_diff_late'] * 1e3)} | "
              f"{_num(a['tau1_max_diff_transient'])} | {_num(a['slip_max_late'] * 1e3)} |"]
    for v in a["variants"]:
        name = v["name"]
        ch = ", ".join(f"{k} = {_num(x)}" for k, x in sorted(v["changes"].items()))
        if "d_max_diff_late" not in v:
            lines.append(f"| {name} ({ch}) | {v['status']}: {v['reason']} | | | | |")
            continue
        lines.append(f"| {name} ({ch}) | {_num(v['d_max_diff_late'] * 1e3)} | "
                     f"{_num(v['theta_max_diff_late'] * 1e3)} | "
                     f"{_num(v['beta_max_diff_late'] * 1e3)} | "
                     f"{_num(v['tau1_max_diff_transient'])} | {_num(v['slip_max_late'] * 1e3)} |")
    return "\n".join(lines)


def rms_tables(s: dict, condition: str) -> str:
    mus = s["settings"]["mu"]
    out = []
    for sc in s["settings"]["scenarios"]:
        fn = s["friction_needed"][sc]
        head = ("| controller | v1* [m/s] | mu needed | plant | "
                + " | ".join(f"mu = {m:g}" for m in mus) + " |")
        lines = [f"*{sc}*, {_CONDITION_TEXT[condition]}: late RMS |d| [mm]", "", head,
                 "|" + "---|" * (4 + len(mus))]
        for cell in s["cells"]:
            if cell["scenario"] != sc or cell["condition"] != condition:
                continue
            v = cell["v1_ref"]
            row = [cell["controller"], f"{v:g}", _num(fn[f"{v:g}"]),
                   _cell_text(cell["plant"])]
            row += [_cell_text(cell["mujoco"].get(f"{m:g}")) for m in mus]
            lines.append("| " + " | ".join(row) + " |")
        out.append("\n".join(lines))
    return "\n\n".join(out)


def first_loss_md(s: dict) -> str:
    speeds = s["settings"]["speeds"]
    lines = ["| controller | path | condition | " + " | ".join(f"v1* = {v:g}" for v in speeds)
             + " | first loss (highest mu, then lowest v1*) |",
             "|" + "---|" * (4 + len(speeds))]
    for f in s["first_loss"]:
        per = []
        for v in speeds:
            x = f["per_speed"][f"{v:g}"]
            per.append("kept" if x is None else f"mu = {x['mu']:g} ({x['cause']})")
        top = f["first"]
        top_s = ("kept everywhere" if top is None else
                 f"mu = {top['mu']:g}, v1* = {top['v1_ref']:g} m/s: {top['cause']}")
        lines.append(f"| {f['controller']} | {f['scenario']} | {f['condition']} | "
                     + " | ".join(per) + f" | {top_s} |")
    return "\n".join(lines)


def findings_md(s: dict) -> str:
    """Findings in sentences, every number from the summary."""
    out = []
    early, physical = [], []
    for f in s["first_loss"]:
        if f["condition"] != "stop":
            continue
        for v, x in f["per_speed"].items():
            if x is None:
                continue
            need = s["friction_needed"][f["scenario"]][v]
            (physical if x["cause"] == "friction" else early).append(
                (f["controller"], f["scenario"], v, x["mu"], need, x["cause"]))
    out.append(f"- With the steering stop and without noise, {len(physical)} first losses (a "
               "controller, a path and a speed) come where the tyres cannot hold the path's "
               "sharpest corner at that speed (mu below v1*^2 max|curv| / g, cause "
               f"'friction'); {len(early)} come at a friction that would hold it:")
    for c, sc, v, mu, need, cause in sorted(early):
        out.append(f"  - {c} on the {sc} at {v} m/s loses tracking at mu = {mu:g} (needed: "
                   f"{_num(need)}), cause {cause}")
    wins, settings_n = {}, 0
    groups = {}
    for cell in s["cells"]:
        for mu, b in cell["mujoco"].items():
            key = (cell["scenario"], cell["v1_ref"], cell["condition"], mu)
            groups.setdefault(key, []).append((cell["controller"], b))
    for members in groups.values():
        kept = [(b["d_rms_late"], c) for c, b in members if b["tracking"]]
        if kept:
            settings_n += 1
            best = min(kept)[1]
            wins[best] = wins.get(best, 0) + 1
    if settings_n:
        ranking = ", ".join(f"{c} {n}" for c, n in sorted(wins.items(), key=lambda x: -x[1]))
        out.append(f"- The smallest late RMS |d| among the controllers that keep tracking, "
                   f"over the {settings_n} MuJoCo settings (path, speed, friction, stop, "
                   f"noise) where at least one does: {ranking}.")
    plant_only = []
    for cell in s["cells"]:
        p, mj = cell["plant"], cell["mujoco"].get("1")
        if cell["condition"] in ("stop", "stop_noise") and p and mj and (
                not p["tracking"]) and mj["tracking"]:
            plant_only.append(f"{cell['controller']} on the {cell['scenario']} at "
                              f"{cell['v1_ref']:g} m/s ({_CONDITION_TEXT[cell['condition']]}: "
                              f"late RMS |d| {_mm(p['d_rms_late'])} mm on the plant, "
                              f"{_mm(mj['d_rms_late'])} mm on MuJoCo at mu = 1)")
    if plant_only:
        out.append("- Lost on the project's plant but kept on the MuJoCo car: "
                   + "; ".join(plant_only) + ".")
    rt = s["realtime"]
    ded = rt["dedicated"]
    if ded:
        out.append(f"- Real-time factor of the MuJoCo loop with the compiled law at 1 kHz "
                   f"(CPU time of one process, Section V's car at the sweep's step): median "
                   f"{_num(ded.get('cpu_median'))}x over {ded.get('repeat')} runs "
                   f"(wall {_num(ded.get('wall_median'))}x; load average "
                   f"{_num(ded.get('loadavg', [None])[0])} on "
                   f"{ded.get('cores')} cores); over the sweep's {rt['law_runs']} runs of the law "
                   f"{_num(rt['law_min'])}-{_num(rt['law_max'])}x (median "
                   f"{_num(rt['law_median'])}x).")
    return "\n".join(out)


def counts_md(s: dict) -> str:
    lines = ["| controller | project's plant | " + " | ".join(
        f"MuJoCo, {_CONDITION_TEXT[c]}" for c, _, _ in CONDITIONS) + " |",
        "|" + "---|" * (2 + len(CONDITIONS))]
    for c in s["settings"]["controllers"]:
        p = s["counts"][f"{c}/plant"]
        cells = [f"{p['tracking']} / {p['runs']}"]
        for cond, _, _ in CONDITIONS:
            x = s["counts"][f"{c}/{cond}"]
            cells.append(f"{x['tracking']} / {x['runs']} ({x['tracking_feasible']} / "
                         f"{x['feasible']} where the friction holds the path)")
        lines.append(f"| {c} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def controllers_md(s: dict) -> str:
    """The rows of the run: the comparison's table names and what each runs with."""
    st = s["settings"]
    lines = ["| controller | what it is, and the setting it runs with |", "|---|---|"]
    lines += [f"| {c} | {st['descriptions'][c]} |" for c in st["controllers"]]
    return "\n".join(lines)


def convergence_md(c: dict) -> str:
    lines = [f"The sweep's physics step {_num(c['timestep'] * 1e3)} ms against "
             f"{_num(c['timestep_half'] * 1e3)} ms on {c['runs']} runs (the sampled law as "
             "printed and pure pursuit, circle and track, mu 1 and 0.3, 3 and 5 m/s, with "
             "the stop):", "",
             "| measure | largest change | relative | run |", "|---|---|---|---|"]
    for m in c["measures"]:
        lines.append(f"| {m['name']} | {_num(m['max_abs_change'])} | {_num(m['max_rel_change'])} | "
                     f"{m['where']} |")
    n = len(c["verdict_changes"])
    lines += ["", f"Verdicts (tracking kept or lost, and why) that change with the step: {n}."]
    return "\n".join(lines)


def markdown(s: dict) -> str:
    """The generated block of docs/physics.md (module docstring)."""
    st = s["settings"]
    parts = [
        f"Generated by `make physics` (`python -m runtime.studies.physics`) from "
        f"results/physics.json; {len(s['cells'])} settings, MuJoCo {st['mujoco']}, "
        f"physics step {_num(st['timestep'] * 1e3)} ms, control period 1 ms, "
        f"actuator limit {st['tau_max'][0]:g} / {st['tau_max'][1]:g} N m, "
        f"tracking bound: late max |d| <= {st['d_tracking'] * 1e3:g} mm.",
        "", "### Controllers", "", controllers_md(s),
        "", "### Agreement: Section V on MuJoCo and on the project's plant", "",
        agreement_md(s["agreement"]), "", "### Convergence of the sweep's step", "",
        convergence_md(s["convergence"]), "", "### Findings", "", findings_md(s), "",
        "### Runs that keep tracking", "",
        "Runs (all paths, speeds and frictions) whose late max |d| stays within the "
        "tracking bound, of all; in brackets the same among the runs whose friction can "
        "hold the path's sharpest corner at their speed.", "", counts_md(s), "",
        "### Where each controller first loses tracking", "",
        "Per speed: the highest friction at which tracking is lost (scanning mu = "
        + ", ".join(f"{m:g}" for m in st["mu"]) + "), with its cause; 'kept': it tracks at "
        "every friction of the sweep.", "", first_loss_md(s), ""]
    for cond, _, _ in CONDITIONS:
        parts += [f"### Late RMS |d| per controller and friction ({_CONDITION_TEXT[cond]})", "",
                  rms_tables(s, cond), ""]
    return "\n".join(parts).rstrip() + "\n"


def update_docs(path: Path, block: str) -> None:
    """Replace the generated block of ``path`` (between the markers) with ``block``."""
    # As docsgen writes a study's block: the lines of ``block`` (its final newline an
    # empty last line) between the markers.
    replace_block(path, DOCS_BEGIN, DOCS_END, block + "\n")
