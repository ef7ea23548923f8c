"""Embedded bundle on the emulated Cortex-M: `make c-export` + the bundle's `make check`.

Cross-compiles for Cortex-M7 (double FPU, QEMU mps2-an500) and Cortex-M4F (single
FPU, mps2-an386) at -O2 and -Os, runs the examples under QEMU with semihosting and
compares with the host builds (which test_embedded.py holds to runtime.sim.loop):
the double build to 1e-9, the float build to the deviation of the host float build
from the host double build (the law), or 4 times it (closed loops: two float libms
differ in the last bit too). Three runs per build: the sampled-data loop over the
paper's 20 s at 1 ms (ARM_STEPS, every 10th period printed; smooth with the
sampled-data boundary layer kappa_ts = 2), the continuous-time loop for 25 ms at
20 us (ARM_CT_STEPS: short because the transient's chattering robust term turns
last-bit differences into jumps: the float build's from t ~ 27 ms, where chat
leaves its lower bound,
see the bundle README), and the replay of the law at every state of the host's 20 s
sampled-data trajectory. Then `make bench`: instructions per step.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
TOOLS = ("arm-none-eabi-gcc", "arm-none-eabi-nm", "qemu-system-arm", "make", "cc")
MISSING = [t for t in TOOLS if shutil.which(t) is None]

pytestmark = [
    pytest.mark.arm,
    pytest.mark.skipif(bool(MISSING), reason=(
        f"needs {', '.join(MISSING)}: apt-get install gcc-arm-none-eabi "
        "libnewlib-arm-none-eabi qemu-system-arm build-essential (or run .ci/install-arm.sh)")),
]
CONFIGS = ("m7-O2", "m7-Os", "m4f-O2", "m4f-Os")


@pytest.fixture(scope="module")
def checked(tmp_path_factory) -> tuple[Path, str]:
    """`python -m runtime.export` (with figures) then `make check` in the bundle."""
    dest = tmp_path_factory.mktemp("embedded-arm") / "bundle"
    proc = subprocess.run([sys.executable, "-m", "runtime.export", "--dest", str(dest)],
                          cwd=REPO, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "Cortex-M7" in proc.stdout and "Cortex-M4F" in proc.stdout, proc.stdout
    proc = subprocess.run(["make", "-s", "-C", str(dest), "check"], capture_output=True,
                          text=True)
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-4000:]
    return dest, (dest / "build" / "check.md").read_text()


def _errors(line: str) -> dict[str, float]:
    return {g: float(v) for g, v in re.findall(r"\b(tau|est|state) ([0-9.e+-]+) \(scale", line)}


def test_qemu_double_matches_host(checked):
    _, report = checked
    lines = [s for s in report.splitlines() if s.startswith("- QEMU m7")]
    assert len(lines) == 6, report  # zoh, rk4, replay for -O2 and -Os
    for line in lines:
        assert line.endswith("(tol 1e-9)") and "-> pass" in line, line
        assert max(_errors(line).values()) <= 1e-9, line


def test_qemu_float_within_float_vs_double(checked):
    dest, report = checked
    lines = [s for s in report.splitlines() if s.startswith("- QEMU m4f")]
    assert len(lines) == 6, report
    for line in lines:
        assert "-> pass" in line, line
        tol = [float(v) for v in re.search(r"\(tol ([^)]*)\)", line).group(1).split()]
        assert len(tol) == 3 and max(tol) < 0.1, line  # the host float-vs-double deviation
        if "replay" in line:  # the law: the README's float figure, a few 1e-5
            assert max(tol) < 1e-3, line
        for (group, err), t in zip(_errors(line).items(), tol, strict=True):
            assert err <= t, (group, line)


def test_figures_in_readme(checked):
    dest, _ = checked
    readme = (dest / "README.md").read_text()
    assert "Not measured at export" not in readme and "Not run yet" not in readme
    rows = [s for s in readme.splitlines() if s.startswith("| Cortex-M") and "(mps2-" in s]
    assert len(rows) == 4, readme
    for row in rows:
        assert "(library objects: 0 B)" in row, row      # no .data/.bss of our own
        assert "0 (no malloc/free/_sbrk linked)" in row, row


def test_stack_static_bound_covers_measured(checked):
    dest, report = checked
    measured = {c: int(n) for c, n in re.findall(r"- (\S+): stack_measured_bytes (\d+)", report)}
    assert set(measured) == set(CONFIGS)
    for c in CONFIGS:
        fig = (dest / "build" / c / "figures.txt").read_text()
        m = re.search(r"^stack (\d+)(.*)$", fig, re.M)
        assert m and m.group(2).strip() == "", fig  # no recursion/indirect/unknown frames
        assert measured[c] <= int(m.group(1)) < 8192, (c, measured[c], m.group(1))


def test_float_objects_have_no_double_arithmetic(checked):
    dest, _ = checked
    objs = [dest / "build" / c / n for c in ("m4f-O2", "m4f-Os")
            for n in ("nhtrack.o", "nhtrack_controller_f32.o")]
    out = subprocess.run(["arm-none-eabi-nm", "-u", *map(str, objs)], capture_output=True,
                         text=True, check=True).stdout
    undefined = set(re.findall(r"\bU (\S+)", out))
    double = {s for s in undefined if s.startswith("__aeabi_d") or s in {
        "sin", "cos", "tan", "tanh", "sqrt", "fabs", "fmax", "fmin", "pow", "exp", "log"}}
    assert not double, sorted(double)
    # The law's trigonometry in float (tan is sin/cos since derive/trig.py).
    assert {"sinf", "cosf"} <= undefined


def test_bench_table_in_readme(checked):
    """`make check` ran `make bench`: instructions per step for the four builds."""
    dest, _ = checked
    readme = (dest / "README.md").read_text()
    assert "Not measured at export: run `make bench`" not in readme
    # The first table: min / mean / max of each call, one row per build.
    rows = [r for r in readme.splitlines() if r.startswith("| Cortex-M")
            and re.fullmatch(r" \d+ / \d+ / \d+ ", r.split("|")[3])]
    assert len(rows) == 4, readme
    for c in CONFIGS:
        text = (dest / "build" / "bench" / f"{c}.txt").read_text()
        # The calibration reads a 2001-instruction loop back to within one instruction.
        check = float(re.search(r"^# check: loop of 2001 instructions measures ([0-9.]+)",
                                text, re.M).group(1))
        assert abs(check - 2001) <= 1, text
        bench = {m[0]: [float(x) for x in m[1:]] for m in
                 re.findall(r"^bench (\S+) \d+ (\S+) (\S+) (\S+)$", text, re.M)}
        step, validated = bench["step_paper"], bench["step_validated_paper"]
        law = bench["law_paper"]
        assert 1000 < law[1] < validated[1] < step[1] < 10000, bench
        # The handle saves the validation: about what nhtrack_validate costs alone.
        saving = step[1] - validated[1]
        assert 0.5 * bench["validate_paper"][1] < saving < 2 * bench["validate_paper"][1]
        # The trace is one nhtrack_step_validated, the firmware call.
        mix = (dest / "build" / "bench" / f"{c}-mix.txt").read_text()
        total = int(re.search(r"^mix \S+ instructions (\d+) unknown 0$", mix, re.M).group(1))
        assert abs(total - validated[1]) < 0.05 * validated[1], (total, validated)
        groups = dict(re.findall(r"^group (\S+) (\d+)$", mix, re.M))
        assert set(groups) == {"api", "law", "domain", "libm"}, groups
        # Divisions and square roots counted per group from the trace.
        div = {(g, k): int(n) for g, k, n in re.findall(r"^divsqrt (\S+) (\S+) (\d+)$", mix,
                                                          re.M)}
        # (at -Os GCC calls libm's sqrt, where -O2 inlines vsqrt)
        assert sum(n for (_, k), n in div.items() if k == "vsqrt") >= 1, div
        assert div[("domain", "vdiv")] >= 1, div
        assert div.get(("api", "vdiv"), 0) == 0, div  # the handle: no division per step
