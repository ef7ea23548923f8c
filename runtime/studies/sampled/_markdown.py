"""The Markdown form of ``sampled.json``: the paper's robot side by side, the corners, every row."""

from __future__ import annotations

from runtime.control.params import LawVariant
from runtime.sim.plant import RobotParams

_PAPER_ROBOT = {k: getattr(RobotParams.paper(), k) for k in ("l", "r", "m", "I", "I_s")}


def _num(x, fmt: str = ".3g", scale: float = 1.0) -> str:
    return "-" if x is None else format(x * scale, fmt)


def _row_cells(r: dict) -> list[str]:
    status = "yes" if r["completed"] else f"**no** ({r['status']} at {r['t_end']:.3g} s)"
    tau = ", ".join(_num(x, ".3g") for x in r["peak_tau"])
    return [status, _num(r["d_max_late"], ".3f", 1e3), _num(r["theta_max_late"], ".2g"),
            tau, _num(r["tau2_tv_late"], ".2g"), _num(r["t_ball"], ".2f")]


_HEAD = ("| completed | max\\|d\\| after 5 s [mm] | max\\|theta\\| after 5 s [rad] | "
         "peak \\|tau1\\|, \\|tau2\\| [N m] | tau2 TV after 5 s [N m/s] | t_ball [s] |")


def paper_robot_table(rows: list[dict]) -> str:
    """Section V's robot: for each Ts and delay the two laws on adjacent lines."""
    sel = [r for r in rows if r["robot"] == _PAPER_ROBOT]
    lines = ["| Ts | delay | law " + _HEAD,
             "|---|---|---" + "|---" * 6 + "|"]
    for r in sorted(sel, key=lambda r: (r["Ts"], r["delay_samples"], r["variant"] != "paper")):
        lines.append(f"| {r['Ts'] * 1e3:g} ms | {r['delay_samples']} | {r['variant']} | "
                     + " | ".join(_row_cells(r)) + " |")
    return "\n".join(lines)


def corner_table(rows: list[dict]) -> str:
    """The 16 corners: per law, Ts and delay, how many complete and the worst metrics."""
    corners = [r for r in rows if r["robot"] != _PAPER_ROBOT]
    if not corners:
        return "(no corner runs)"
    groups: dict[tuple, list[dict]] = {}
    for r in corners:
        groups.setdefault((r["Ts"], r["delay_samples"], r["variant"]), []).append(r)
    lines = ["| Ts | delay | law | completed | worst max\\|d\\| after 5 s [mm] | "
             "worst max\\|theta\\| [rad] | worst peak \\|tau2\\| [N m] | "
             "worst tau2 TV [N m/s] | worst t_ball [s] |",
             "|---|---|---" + "|---" * 6 + "|"]
    for key in sorted(groups, key=lambda k: (k[0], k[1], k[2] != "paper")):
        g = groups[key]
        ok = [r for r in g if r["completed"]]

        def worst(name, g=ok):
            vals = [r[name] for r in g if r[name] is not None]
            return max(vals) if vals else None

        peak2 = max((r["peak_tau"][1] for r in ok if r["peak_tau"][1] is not None),
                    default=None)
        lines.append(f"| {key[0] * 1e3:g} ms | {key[1]} | {key[2]} | {len(ok)}/{len(g)} | "
                     f"{_num(worst('d_max_late'), '.2f', 1e3)} | "
                     f"{_num(worst('theta_max_late'), '.2g')} | {_num(peak2, '.3g')} | "
                     f"{_num(worst('tau2_tv_late'), '.2g')} | {_num(worst('t_ball'), '.2f')} |")
    return "\n".join(lines)


def all_rows_table(rows: list[dict]) -> str:
    lines = ["| l | r | m | I | Ts | delay | law " + _HEAD,
             "|---|---|---|---|---|---|---" + "|---" * 6 + "|"]
    for r in rows:
        rb = r["robot"]
        lines.append(f"| {rb['l']:g} | {rb['r']:g} | {rb['m']:g} | {rb['I']:g} | "
                     f"{r['Ts'] * 1e3:g} ms | {r['delay_samples']} | {r['variant']} | "
                     + " | ".join(_row_cells(r)) + " |")
    return "\n".join(lines)


def convergence_text(conv: dict | None) -> str:
    if conv is None:
        return "(no convergence check)"

    def moves(w: dict) -> str:
        rel = w["peak_tau_rel"]
        return (f"max |d| after 5 s by {_num(w['d_max_late'], '.2g')} m, max |theta| by "
                f"{_num(w['theta_max_late'], '.2g')} rad, the tau2 TV by "
                f"{_num(w['tau2_tv_late'], '.2g')} N m/s, t_ball by {_num(w['t_ball'], '.2g')} s, "
                f"the peak torques by {_num(rel[0], '.2g')} and {_num(rel[1], '.2g')} (relative)")

    s, p = conv["sampled"], conv["paper"]
    return (f"Halving the plant substep ({len(conv['runs'])} runs: every paper-robot row, "
            f"and the sampled variant at every corner at the slowest rate with the delay): "
            f"{conv['status_changes']} completion changes. Sampled variant ({s['runs']} runs): "
            f"{moves(s)}. Paper's law ({p['runs']} runs that complete both times): {moves(p)}.\n")


def targets_text(tg: dict) -> str:
    t = tg["targets"]
    lines = [f"Targets for the sampled variant on the paper's robot (completes; max |d| after "
             f"5 s <= {t['d_max_late'] * 1e3:g} mm; tau2 TV after 5 s <= {t['tau2_tv_late']:g} "
             f"N m/s; peak |tau2| <= {t['peak_tau2']:g} N m): "
             + ("**all hold**." if tg["all_hold"] else "**not all hold**:")]
    for c in tg["rows"]:
        if not c["all"]:
            bad = [k for k in ("completed", "d_max_late", "tau2_tv_late", "peak_tau2")
                   if not c[k]]
            lines.append(f"- Ts = {c['Ts'] * 1e3:g} ms, delay {c['delay_samples']}: "
                         + ", ".join(bad))
    return "\n".join(lines)


def limits_table(lim: list[dict] | None) -> str:
    if not lim:
        return "(not run)"
    lines = ["| case | Ts | delay " + _HEAD, "|---|---|---" + "|---" * 6 + "|"]
    for r in lim:
        lines.append(f"| {r['case']} | {r['Ts'] * 1e3:g} ms | {r['delay_samples']} | "
                     + " | ".join(_row_cells(r)) + " |")
    return "\n".join(lines)


def markdown(rep: dict) -> str:
    s = rep["settings"]
    parts = [
        "# Sampled-data study (`make sampled`)",
        "",
        f"Section V (circle R = 5 m, v1* = 3 m/s, the paper's q(0) and gains), "
        f"{s['t_final']:g} s, world frame, ZOH at Ts with the plant in RK4 substeps of "
        f"<= {s['substep'] * 1e6:g} us, delay 1 = the torque computed from x_k applied over "
        f"[t_(k+1), t_(k+2)]. Laws: `{LawVariant.PAPER.value}` (kappa_ts = 0) and "
        f"`{LawVariant.SAMPLED.value}` (kappa_ts = 2). TV = total variation of the held "
        f"tau2 per second; t_ball = time after which (d, theta, u1 - v1*) stay in the "
        f"campaign's ball (5 cm, 0.05 rad, 5 cm/s). Wall time {rep['wall_s']:.0f} s.",
        "",
        "## The paper's robot (m = I = 1, l = 1.3, r = 0.4, I_s = 0.05)",
        "",
        paper_robot_table(rep["rows"]),
        "",
        targets_text(rep["targets"]),
        "",
        "## The corners of the box (l = 0.8, 1.4; r = 0.2, 0.6; m, I = 0.5, 2)",
        "",
        corner_table(rep["rows"]),
        "",
        "## Convergence in the plant substep",
        "",
        convergence_text(rep["convergence"]),
        "",
        "## Limits: the sampled variant with one assumption broken",
        "",
        limits_table(rep.get("limits")),
        "",
        "## Every run",
        "",
        all_rows_table(rep["rows"]),
    ]
    return "\n".join(parts) + "\n"
