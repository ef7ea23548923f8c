"""The bundle's measured figures, read from an exported bundle's build folder.

``make c-check`` (``make -C out/embedded check``) leaves, per target configuration
(``m7-O2``, ``m7-Os``, ``m4f-O2``, ``m4f-Os``): ``build/<cfg>/figures.txt`` (the probe's
sizes with and without the controller, the stack bounds: ``tools/sizes.awk``,
``tools/stack.awk``), ``build/bench/<cfg>.txt`` (``arm/bench.c`` under QEMU
``-icount``: ``bench NAME count min mean max``) and ``build/bench/<cfg>-mix.txt`` (the
traced instruction mix, ``tools/trace_mix.awk``), and ``build/figures.md`` with the
float-vs-double deviation of the host builds.  :func:`read_bundle` gathers them.
"""

from __future__ import annotations

import re
from pathlib import Path

CONFIGS = (("m7-O2", "Cortex-M7", "double", "-O2"), ("m7-Os", "Cortex-M7", "double", "-Os"),
           ("m4f-O2", "Cortex-M4F", "float", "-O2"), ("m4f-Os", "Cortex-M4F", "float", "-Os"))


def _fields(file: Path) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for line in file.read_text().splitlines():
        parts = line.split()
        if parts:
            out.setdefault(parts[0], parts[1:])
    return out


def _bench(file: Path) -> dict:
    """``bench NAME count min mean max`` lines (arm/bench.c), means rounded as the
    README's table rounds them."""
    out = {}
    for line in file.read_text().splitlines():
        p = line.split()
        if len(p) == 6 and p[0] == "bench":
            out[p[1]] = {"count": int(p[2]), "min": int(float(p[3]) + 0.5),
                         "mean": int(float(p[4]) + 0.5), "max": int(float(p[5]) + 0.5)}
    return out


def _mix(file: Path) -> dict:
    out = {"classes": {}}
    for line in file.read_text().splitlines():
        p = line.split()
        if not p:
            continue
        if p[0] == "mix":
            out["instructions"] = int(p[3])
        elif p[0] == "group":
            out.setdefault("groups", {})[p[1]] = int(p[2])
        elif p[0] == "cycles_estimate":
            out["cycles_estimate"] = float(p[2])
        elif p[0] == "class":
            name, count = line[len("class "):].split("|")[:2]
            out["classes"][name.strip()] = int(count)
    out["vdiv"] = sum(v for k, v in out["classes"].items() if k.startswith("vdiv"))
    out["vsqrt"] = sum(v for k, v in out["classes"].items() if k.startswith("vsqrt"))
    return out


def _float_deviation(figures_md: Path) -> dict:
    """The float law against the double one along the double build's zoh trajectory (the
    replay: the precision of the law itself), relative to the torque scale."""
    text = figures_md.read_text()
    m = re.search(r"law along the double zoh trajectory[^\n]*?tau ([0-9.eE+-]+) \(scale "
                  r"([0-9.eE+-]+)[^\n]*?est ([0-9.eE+-]+)", text)
    if m is None:
        raise ValueError(f"{figures_md}: no float-vs-double replay line (make figures)")
    return {"tau_relative": float(m[1]), "tau_scale": float(m[2]),
            "est_rate_relative": float(m[3])}


def read_bundle(bundle: Path) -> dict:
    """Flash, RAM, stack, instructions per step (and the mix) per configuration, and the
    float-vs-double deviation, from ``bundle/build`` after ``make check``."""
    build = Path(bundle) / "build"
    if not (build / "figures.md").is_file():
        raise SystemExit(f"refresh mcu: {build}/figures.md not found: run `make c-check`")
    targets = []
    for cfg, target, precision, opt in CONFIGS:
        fig = build / cfg / "figures.txt"
        bench = build / "bench" / f"{cfg}.txt"
        if not fig.is_file() or not bench.is_file():
            raise SystemExit(f"refresh mcu: {fig} or {bench} missing: run `make c-check` "
                             "with the ARM toolchain and QEMU")
        f = _fields(fig)
        b = _bench(bench)
        row = {"config": cfg, "target": target, "precision": precision, "opt": opt,
               "flash": int(f["with"][0]) - int(f["without"][0]),
               "ram": int(f["with"][1]) - int(f["without"][1]),
               "stack_step_validated": int(f["stack_validated"][0]),
               "stack_step": int(f["stack"][0]),
               "instructions": b["step_paper"]["mean"],
               "instructions_validated": b.get("step_validated_paper", {}).get("mean"),
               "bench": b}
        mix = build / "bench" / f"{cfg}-mix.txt"
        if mix.is_file():
            row["mix"] = _mix(mix)
        targets.append(row)
    return {"targets": targets, "float_vs_double": _float_deviation(build / "figures.md")}
