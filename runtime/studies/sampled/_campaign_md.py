"""The Markdown form of ``campaign.json`` (the robustness parts re-run with the variant)."""

from __future__ import annotations


def _g(x, fmt: str = ".3g") -> str:
    return "-" if x is None else format(x, fmt)


def _span(lo_hi) -> str:
    lo, hi = lo_hi
    return "-" if lo is None else f"{lo:.3g}-{hi:.3g}"


def _size(x, effect: str) -> str:
    return f"{x * 1e3:g} ms" if effect == "sampling" else f"{x:g}"


def sweep_tables(rep: dict) -> str:
    lines = []
    for eff, laws in rep["sweeps"].items():
        lines += [f"### {eff}", "",
                  "| law | ball kept up to | ball lost at | domain left at |",
                  "|---|---|---|---|"]
        for lab, sw in sorted(laws.items()):
            lo = sw["lost"]
            lines.append(f"| {lab} | " + " | ".join(
                "-" if lo[k] is None else _size(lo[k], eff)
                for k in ("last_size_in_ball", "first_size_out_of_ball",
                          "first_size_leaving_domain")) + " |")
        lines += ["", "| size | law | status | late max\\|d\\| [m] | late max\\|u1 - v1*\\| "
                  "[m/s] | late peak \\|tau1\\|, \\|tau2\\| [N m] | peak \\|tau2\\| [N m] |",
                  "|---|---|---|---|---|---|---|"]
        rows = [(p["size"], lab, p) for lab, sw in laws.items() for p in sw["points"]]
        for size, lab, p in sorted(rows, key=lambda r: (r[0], r[1])):
            tau = p["late_peak_abs_tau"]
            status = "ok" if p["stays_in_domain"] else f"{p['status']} at {_g(p['t_end'])} s"
            lines.append(f"| {_size(size, eff)} | {lab} | {status}"
                         f" | {_g(p['late_max_abs_d'])} | {_g(p['late_max_abs_u1_error'])} | "
                         f"{_g(tau[0])}, {_g(tau[1])} | {_g(p['peak_abs_tau'][1])} |")
        lines.append("")
    return "\n".join(lines)


def domain_tables(rep: dict) -> str:
    s = rep["settings"]
    lines = [f"Ts = {s['firmware_Ts'] * 1e3:g} ms, |tau_i| <= {s['torque_limit']:g} N m in the "
             f"law, {s['domain_t_final']:g} s.", "",
             "| law | stratum | runs | stay in the domain | end in the ball | exits | "
             "exit times [s] | max final \\|d\\| [m] | max t_ball [s] | median limited "
             "fraction |", "|---|---|---|---|---|---|---|---|---|---|"]
    summ = rep["domain"]["summary"]
    for lab in sorted(summ):
        for group in ("all", "domain_circle", "domain_sine"):
            a = summ[lab][group]
            ex = ", ".join(f"{k} {v}" for k, v in sorted(a["exits"].items())) or "-"
            lines.append(f"| {lab} | {group} | {a['runs']} | {a['completed']} | {a['in_ball']} "
                         f"| {ex} | {_span(a['exit_times'])} | "
                         f"{_g(a['max_final_abs_d_completed'])} | {_g(a['max_t_ball'])} | "
                         f"{_g(a['limited_fraction_median'])} |")
    lines += ["", "| law | chi(0) | runs | stay in the domain | end in the ball |",
              "|---|---|---|---|---|"]
    for lab in sorted(summ):
        for b in summ[lab]["by_chi0"]:
            lo, hi = b["chi0"]
            lines.append(f"| {lab} | {lo:g}-{_g(hi, 'g')} | {b['runs']} | {b['completed']} | "
                         f"{b['in_ball']} |")
    return "\n".join(lines)


def campaign_markdown(rep: dict) -> str:
    return "\n".join([
        "# Robustness parts with the sampled variant (`make sampled-campaign`)", "",
        f"Wall time {rep['wall_s']:.0f} s. Figures: " + ", ".join(rep["figures"]), "",
        "## Sweeps (paper scenario, Python loop, 10 s; late = last 5 s)", "",
        sweep_tables(rep),
        "## Initial states across the domain (the campaign's 400)", "",
        domain_tables(rep), ""])
