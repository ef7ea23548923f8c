"""Embedded C bundle (`make c-export`): layout, API contract, host build vs Python.

The bundle is exported once per session (without the ARM figures) and built with
its own Makefile. The closed loops of its example are compared with the Python
simulation itself, ``runtime.sim.loop.simulate(Scenario.paper(frame=PATH, ...))``, whose
path-frame schemes the example follows operation for operation: the sampled-data
loop at Ts = dt = 1 ms over the paper's 20 s (every step), and the continuous-time
loop at dt = 20 us over 2 s (every 1 ms). Both sides run the same generated C with
the same glibc libm and no fused multiply-add, so they agree to the last bit; the
tolerance is the issue's 1e-9. ARM cross-builds and QEMU runs are in
``test_embedded_arm.py``.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from runtime.export import c_ident, export
from runtime.sim.loop import simulate
from runtime.sim.scenario import Frame, Mode, Scenario

REPO = Path(__file__).resolve().parents[1]
GENERATED = REPO / "generated"
MANIFEST = json.loads((GENERATED / "manifest.json").read_text())

HAVE_CC = shutil.which("cc") is not None and shutil.which("make") is not None
needs_cc = pytest.mark.skipif(not HAVE_CC, reason="needs a host C compiler (cc) and make: "
                              "apt-get install build-essential")

# The example's closed loops (embedded/main.c; Section V of the paper, as
# Scenario.paper()): zoh, the firmware's sampled-data loop, over the 20 s; rk4, the
# continuous-time loop at a step that resolves the robust term, over 2 s.
ZOH_DT, ZOH_STEPS = 1e-3, 20000
CT_DT, CT_T, CT_EVERY = 2e-5, 2.0, 50
CT_STEPS = round(CT_T / CT_DT)
TOL = 1e-9
#: SimResult channels in the order of the example's columns after k.
COLUMNS = ("tau1", "tau2", "bhat", "chat", "s", "d", "theta", "beta", "v1", "v2")


@pytest.fixture(scope="session")
def bundle(tmp_path_factory) -> Path:
    return export(tmp_path_factory.mktemp("embedded") / "bundle", measure=False)


@pytest.fixture(scope="session")
def host_build(bundle) -> Path:
    if not HAVE_CC:
        pytest.skip("needs a host C compiler (cc) and make: apt-get install build-essential")
    subprocess.run(["make", "-s", "-C", str(bundle), "host"], check=True,
                   capture_output=True, text=True)
    return bundle / "build" / "host"


def run_example(host: Path, prec: str, *args: str, stdin: str | None = None) -> str:
    proc = subprocess.run([str(host / prec / "example"), *args], input=stdin,
                          capture_output=True, text=True)
    assert proc.returncode in (0, 3), proc.stdout + proc.stderr
    return proc.stdout


def parse_output(text: str) -> tuple[np.ndarray, int | None]:
    """Rows (k, tau1, tau2, bhat, chat, s, d, theta, beta, v1, v2) and the stop step."""
    rows, stop = [], None
    for line in text.splitlines():
        m = re.match(r"# stopped at step (\d+)", line)
        if m:
            stop = int(m.group(1))
        elif line and not line.startswith("#"):
            rows.append([float(v) for v in line.split()])
    return np.array(rows), stop


def group_errors(ref: np.ndarray, test: np.ndarray) -> dict[str, float]:
    """max |test - ref| per column group over its scale max |ref| (as tools/compare.awk)."""
    assert ref.shape == test.shape and np.array_equal(ref[:, 0], test[:, 0])
    out = {}
    for name, cols in (("tau", slice(1, 3)), ("est", slice(3, 5)), ("state", slice(5, 11))):
        scale = np.abs(ref[:, cols]).max()
        err = np.abs(test[:, cols] - ref[:, cols]).max()
        out[name] = float(err / scale) if scale > 0 else float(err)
    return out


def simulated(mode: Mode, dt: float, t_final: float):
    """runtime.sim.loop on the paper's scenario in the path frame (Ts = dt if sampled)."""
    integ = dict(mode=mode, Ts=dt if mode is Mode.SAMPLED else None, solver="rk4")
    sc = Scenario.paper(frame=Frame.PATH, dt=dt, t_final=t_final).replace(integration=integ)
    res = simulate(sc)
    assert res.ok, res.reason
    rows = np.column_stack([np.round(res.t / dt)] + [res[c] for c in COLUMNS])
    return rows, res


@pytest.fixture(scope="session")
def python_zoh():
    return simulated(Mode.SAMPLED, ZOH_DT, ZOH_STEPS * ZOH_DT)


@pytest.fixture(scope="session")
def python_rk4():
    return simulated(Mode.CONTINUOUS, CT_DT, CT_T)


# ---------------------------------------------------------------- bundle layout


def test_bundle_is_self_contained(bundle):
    for name in ("nhtrack.h", "nhtrack.c", "nhtrack_layout.h", "nhtrack_params.h", "main.c",
                 "Makefile", "arm/bench.c",
                 "README.md", "arm/startup.c", "arm/mps2.ld", "nhtrack_controller.c",
                 "nhtrack_controller_f32.c", "nhtrack_plant.c"):
        assert (bundle / name).is_file(), name
    # Everything the C includes with quotes is in the bundle.
    for c in list(bundle.glob("*.[ch]")) + list(bundle.glob("arm/*.[ch]")):
        for inc in re.findall(r'#include\s+"([^"]+)"', c.read_text()):
            if inc.startswith("build/") or inc == "NHTRACK_REPLAY_TABLE":
                continue
            assert (bundle / inc).is_file(), f"{c.name} includes missing {inc}"
    assert "Not measured at export" in (bundle / "README.md").read_text()


def test_layout_header_follows_manifest(bundle):
    text = (bundle / "nhtrack_layout.h").read_text()
    assert MANIFEST["_stamp"] in text and "DO NOT EDIT" in text
    macros = dict(re.findall(r"#define (NHTRACK_\w+) (\S+)", text))
    for i, name in enumerate(MANIFEST["params"]):
        assert macros[f"NHTRACK_P_{c_ident(name)}"] == str(i)
    for i, name in enumerate(MANIFEST["diag"]):
        assert macros[f"NHTRACK_DIAG_{c_ident(name)}"] == str(i)
    margins = MANIFEST["domain_margins"]
    for i, m in enumerate(margins):
        assert macros[f"NHTRACK_MARGIN_{c_ident(m['name'])}"] == str(i)
    strict = re.search(r"NHTRACK_MARGIN_STRICT_INIT \{([^}]*)\}", text).group(1)
    assert [s.strip() == "1" for s in strict.split(",")] == [m["strict"] for m in margins]
    # One status code per margin, in manifest order (static asserts in nhtrack.c).
    header = (bundle / "nhtrack.h").read_text()
    for i, m in enumerate(margins):
        assert re.search(rf"NHTRACK_ERR_{c_ident(m['name'])} = {i + 1},", header), m["name"]


def test_params_header_follows_manifest_and_spec(bundle):
    """nhtrack_params.h: every p entry a field, in order; the paper preset is Python's."""
    from runtime.control import ControllerParams
    from runtime.export import PARAMS_SPEC, read_params_spec

    text = (bundle / "nhtrack_params.h").read_text()
    struct = re.search(r"typedef struct nhtrack_params \{(.*?)\} nhtrack_params;", text, re.S)
    fields = re.findall(r"nhtrack_real (\w+);", struct.group(1))
    assert fields == MANIFEST["params"]
    listed = re.findall(r"^    X\((\w+), (\w+), (\w+)\)", text, re.M)
    assert [(f, i) for f, i, _ in listed] == [(f, c_ident(f)) for f in MANIFEST["params"]]
    spec = read_params_spec(PARAMS_SPEC.read_text())
    paper = ControllerParams.paper().to_vector()
    assert [spec[n]["paper"] for n in MANIFEST["params"]] == list(paper)


def test_export_names_a_parameter_without_a_spec_line(tmp_path):
    gen = tmp_path / "gen"
    shutil.copytree(GENERATED, gen, ignore=shutil.ignore_patterns("__pycache__"))
    man = json.loads((gen / "manifest.json").read_text())
    man["params"] = [*man["params"], "tau_max9"]
    for f in man["functions"].values():
        for block in f["inputs"]:
            if block["name"] == "p":
                block["entries"] = man["params"]
                block["size"] = len(man["params"])
    (gen / "manifest.json").write_text(json.dumps(man))
    proc = subprocess.run([sys.executable, "-m", "runtime.export", "--dest",
                           str(tmp_path / "b"), "--generated", str(gen), "--no-measure"],
                          cwd=REPO, capture_output=True, text=True)
    assert proc.returncode == 1 and "tau_max9" in proc.stderr and "params.def" in proc.stderr


def test_export_reads_files_only():
    code = textwrap.dedent("""
        import sys, tempfile, pathlib
        from runtime.export import export
        d = pathlib.Path(tempfile.mkdtemp()) / "b"
        export(d, measure=False)
        bad = sorted(m for m in sys.modules if m.split(".")[0] in ("sympy", "derive"))
        assert not bad, bad
        print("ok")
    """)
    proc = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True,
                          text=True)
    assert proc.returncode == 0 and "ok" in proc.stdout, proc.stderr


def test_export_cli_reports_missing_artifacts(tmp_path):
    gen = tmp_path / "gen"
    gen.mkdir()
    man = dict(MANIFEST)
    man.pop("single_precision")
    (gen / "manifest.json").write_text(json.dumps(man))
    proc = subprocess.run([sys.executable, "-m", "runtime.export", "--dest",
                           str(tmp_path / "b"), "--generated", str(gen), "--no-measure"],
                          cwd=REPO, capture_output=True, text=True)
    assert proc.returncode == 1 and "make derive" in proc.stderr


# ---------------------------------------------------------------- host build


@needs_cc
def test_warnings_gcc_and_clang(bundle):
    proc = subprocess.run(["make", "-s", "-C", str(bundle), "warnings"], capture_output=True,
                          text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "cc clean" in proc.stdout
    if shutil.which("clang") is None:
        pytest.skip("clang not found (apt-get install clang): gcc only")
    assert "clang clean" in proc.stdout


def _compare_with_simulate(c_text: str, py_rows: np.ndarray, label: str) -> dict:
    c_rows, c_stop = parse_output(c_text)
    assert c_stop is None, f"the C example stopped at step {c_stop}"
    errs = group_errors(py_rows, c_rows)
    identical = int(np.all(c_rows == py_rows, axis=1).sum())
    print(f"\n{label}: host double vs runtime.sim.loop over {len(c_rows)} rows: "
          f"max rel error {max(errs.values()):.3g} {errs}; {identical} rows bit-identical")
    assert max(errs.values()) <= TOL, errs
    return errs


@needs_cc
def test_host_zoh_matches_simulate(host_build, python_zoh):
    """The firmware loop (nhtrack_step once per 1 ms) over the paper's 20 s, every step."""
    py_rows, res = python_zoh
    assert len(py_rows) == ZOH_STEPS + 1
    # The default (sampled-data) law sizes its boundary layer for Ts = 1 ms, so the
    # stiffness estimate, which uses the width the law used, finds the run resolved
    # (with the paper's law it is not: tests/test_sampled.py).
    assert res.metadata["stiffness"]["resolved"]
    text = run_example(host_build, "f64", str(ZOH_STEPS), "1", "zoh", repr(ZOH_DT))
    _compare_with_simulate(text, py_rows, "zoh, Ts = 1 ms, 20 s")


@needs_cc
def test_host_rk4_matches_simulate(host_build, python_rk4):
    """The continuous-time loop (stage-clamped estimates) at dt = 20 us over 2 s."""
    py_rows, res = python_rk4
    assert len(py_rows) == CT_STEPS // CT_EVERY + 1
    assert res.metadata["stiffness"]["resolved"]  # lambda dt < 2.785 at 20 us
    text = run_example(host_build, "f64", str(CT_STEPS), str(CT_EVERY), "rk4", repr(CT_DT))
    _compare_with_simulate(text, py_rows, "rk4, dt = 20 us, 2 s")


@needs_cc
def test_float_law_close_to_double_law(host_build):
    """The float law along the double zoh trajectory (open loop): README's float figure."""
    traj = run_example(host_build, "f64", str(ZOH_STEPS), "1", "zoh", repr(ZOH_DT))
    t64, _ = parse_output(traj)
    r64, _ = parse_output(run_example(host_build, "f64", "0", "1", "replay-zoh", repr(ZOH_DT),
                                      stdin=traj))
    r32, _ = parse_output(run_example(host_build, "f32", "0", "1", "replay-zoh", repr(ZOH_DT),
                                      stdin=traj))
    # The replay evaluates the law where the loop did: the same torques, bit for bit.
    assert np.array_equal(r64[:, :3], t64[:, :3])
    errs = group_errors(r64, r32)
    late = r64[:, 0] >= 1000  # after the transient (t >= 1 s)
    tau_scale = np.abs(r64[:, 1:3]).max()
    late_tau = float(np.abs(r32[late, 1:3] - r64[late, 1:3]).max() / tau_scale)
    print(f"\nfloat vs double law along the zoh trajectory: {errs}; tau after 1 s {late_tau:.3g}")
    # Float carries ~6e-8 relative rounding; the law amplifies it (high-gain robust
    # term on a difference of nearly equal terms): measured 6.8e-5 of the torque
    # scale at worst, in the transient's chatter (t ~ 0.26 s), 1.5e-6 after 1 s.
    assert errs["tau"] < 2e-4 and errs["est"] < 1e-5 and errs["state"] == 0, errs
    assert late_tau < 1e-5


# ---------------------------------------------------------------- API contract

API_CHECK = r"""
#include "nhtrack.h"
#include <math.h>
#include <stdio.h>
#include <string.h>

static int failures = 0;
#define CHECK(cond) do { if (!(cond)) { printf("FAIL line %d: %s\n", __LINE__, #cond); \
    ++failures; } } while (0)

static void paper(nhtrack_params *p) {
    static const nhtrack_params paper_prm = NHTRACK_PARAMS_PAPER;
    *p = paper_prm;
}

static int finite_out(const nhtrack_output *o) {
    const nhtrack_real *d = &o->diag.z2;
    int i;
    if (!(isfinite(o->tau1) && isfinite(o->tau2) && isfinite(o->bhat_dot)
          && isfinite(o->chat_dot) && isfinite(o->bhat_next) && isfinite(o->chat_next)
          && isfinite(o->what1_dot) && isfinite(o->what2_dot) && isfinite(o->what1_next)
          && isfinite(o->what2_next)))
        return 0;
    for (i = 0; i < (int)(sizeof o->diag / sizeof *d); ++i) if (!isfinite(d[i])) return 0;
    return 1;
}

/* One step; checks the contract for the expected status. */
static void expect(nhtrack_status want, nhtrack_state *st, const nhtrack_params *p,
                   const nhtrack_measurement *m, const nhtrack_reference *r,
                   const nhtrack_path_sample *c, nhtrack_real Ts, int line) {
    nhtrack_state before = *st;
    nhtrack_output out;
    nhtrack_status got;
    memset(&out, 0x7f, sizeof out);
    got = nhtrack_step(st, p, m, r, c, Ts, &out);
    if (got != want) { printf("FAIL line %d: status %d (%s), want %d\n", line, (int)got,
                              nhtrack_status_string(got), (int)want); ++failures; }
    if (got == NHTRACK_OK) {
        CHECK(finite_out(&out));
        CHECK(st->bhat == out.bhat_next && st->chat == out.chat_next);
        CHECK(st->what1 == out.what1_next && st->what2 == out.what2_next);
    } else {
        CHECK(out.tau1 == 0 && out.tau2 == 0 && out.bhat_dot == 0 && out.chat_dot == 0);
        CHECK(out.what1_dot == 0 && out.what2_dot == 0);
        CHECK(out.diag.chi == 0 && out.diag.z2 == 0);
        /* bytewise: the state may hold a NaN on purpose */
        CHECK(memcmp(st, &before, sizeof before) == 0);
        CHECK(memcmp(&out.bhat_next, &before.bhat, sizeof before.bhat) == 0);
        CHECK(memcmp(&out.chat_next, &before.chat, sizeof before.chat) == 0);
        CHECK(memcmp(&out.what1_next, &before.what1, sizeof before.what1) == 0);
        CHECK(memcmp(&out.what2_next, &before.what2, sizeof before.what2) == 0);
    }
}

static unsigned long lcg = 12345u;
static double uniform(double lo, double hi) {
    lcg = (lcg * 1103515245u + 12345u) & 0x7fffffffu;
    return lo + (hi - lo) * (double)lcg / 2147483647.0;
}
static nhtrack_real wild(double lo, double hi) {
    double u = uniform(0, 1);
    if (u < 0.01) return (nhtrack_real)NAN;
    if (u < 0.02) return (nhtrack_real)INFINITY;
    if (u < 0.03) return (nhtrack_real)1e30;
    return (nhtrack_real)uniform(lo, hi);
}

int main(void) {
    nhtrack_params p, bad;
    nhtrack_state st;
    nhtrack_measurement m0 = {0, 1, (nhtrack_real)-0.7328, (nhtrack_real)-0.041, 0, 0}, m;
    nhtrack_reference r0 = {3, 0}, r;
    nhtrack_path_sample c0 = {(nhtrack_real)0.2, 0, 0, 0}, c;
    nhtrack_output out;
    const char *why = "unset";
    const nhtrack_real Ts = (nhtrack_real)1e-3;
    int i, n_ok = 0;

    paper(&p);
    CHECK(nhtrack_validate(&p, &why) == NHTRACK_OK && why == NULL);
    CHECK(nhtrack_init(&st, &p) == NHTRACK_OK && st.bhat == p.b0 && st.chat == p.c0
          && st.what1 == 0 && st.what2 == 0);
    expect(NHTRACK_OK, &st, &p, &m0, &r0, &c0, Ts, __LINE__);

    /* Non-finite inputs. */
#define EXPECT(want, mm, rr, cc, ts) expect(want, &st, &p, mm, rr, cc, ts, __LINE__)
    m = m0; m.d = (nhtrack_real)NAN;
    EXPECT(NHTRACK_ERR_NONFINITE_INPUT, &m, &r0, &c0, Ts);
    c = c0; c.curv = (nhtrack_real)INFINITY;
    EXPECT(NHTRACK_ERR_NONFINITE_INPUT, &m0, &r0, &c, Ts);
    r = r0; r.v1_dot = (nhtrack_real)NAN;
    EXPECT(NHTRACK_ERR_NONFINITE_INPUT, &m0, &r, &c0, Ts);
    /* Each domain condition. */
    m = m0; m.d = 5; c = c0; c.curv = 0;
    EXPECT(NHTRACK_ERR_D_WITHIN_R, &m, &r0, &c, Ts);
    m = m0; m.theta = (nhtrack_real)1.6;
    EXPECT(NHTRACK_ERR_THETA_WITHIN_HALF_PI, &m, &r0, &c0, Ts);
    m = m0; m.beta = -2;
    EXPECT(NHTRACK_ERR_BETA_WITHIN_HALF_PI, &m, &r0, &c0, Ts);
    m = m0; m.d = (nhtrack_real)4.5; c = c0; c.curv = (nhtrack_real)0.25;
    EXPECT(NHTRACK_ERR_ONE_MINUS_CURV_D_POSITIVE, &m, &r0, &c, Ts);
    r = r0; r.v1 = (nhtrack_real)0.05;
    EXPECT(NHTRACK_ERR_V1_REF_AT_LEAST_EPS_V, &m0, &r, &c0, Ts);
    r = r0; r.v1 = p.eps_v;
    EXPECT(NHTRACK_OK, &m0, &r, &c0, Ts); /* non-strict: v1* = eps_v is valid */
    nhtrack_init(&st, &p);
    st.bhat = 2; EXPECT(NHTRACK_ERR_BHAT_BELOW_B_U, &m0, &r0, &c0, Ts);
    st.bhat = (nhtrack_real)0.5; EXPECT(NHTRACK_ERR_BHAT_ABOVE_B_L, &m0, &r0, &c0, Ts);
    nhtrack_init(&st, &p);
    st.chat = 1; EXPECT(NHTRACK_ERR_CHAT_ABOVE_C_L, &m0, &r0, &c0, Ts);
    st.chat = 6; EXPECT(NHTRACK_ERR_CHAT_BELOW_C_U, &m0, &r0, &c0, Ts);
    st.chat = (nhtrack_real)NAN; EXPECT(NHTRACK_ERR_NONFINITE_INPUT, &m0, &r0, &c0, Ts);
    nhtrack_init(&st, &p);
    /* The offset estimates' box is w_max = 0 in the preset: |what_i| > 0 is outside. */
    st.what1 = (nhtrack_real)0.1; EXPECT(NHTRACK_ERR_WHAT1_WITHIN_W_MAX1, &m0, &r0, &c0, Ts);
    nhtrack_init(&st, &p);
    st.what2 = (nhtrack_real)-0.1; EXPECT(NHTRACK_ERR_WHAT2_WITHIN_W_MAX2, &m0, &r0, &c0, Ts);
    st.what2 = (nhtrack_real)NAN; EXPECT(NHTRACK_ERR_NONFINITE_INPUT, &m0, &r0, &c0, Ts);
    nhtrack_init(&st, &p);
    /* Domain errors report the margins. */
    m = m0; m.beta = -2;
    CHECK(nhtrack_step(&st, &p, &m, &r0, &c0, Ts, &out) == NHTRACK_ERR_BETA_WITHIN_HALF_PI);
    CHECK(out.margin[NHTRACK_MARGIN_BETA_WITHIN_HALF_PI] < 0);
    CHECK(out.margin[NHTRACK_MARGIN_D_WITHIN_R] > 0);
    /* Sample time. */
    EXPECT(NHTRACK_ERR_INVALID_SAMPLE_TIME, &m0, &r0, &c0, -Ts);
    EXPECT(NHTRACK_ERR_INVALID_SAMPLE_TIME, &m0, &r0, &c0, (nhtrack_real)NAN);
    /* A long period still leaves the estimates in their intervals (projection). */
    EXPECT(NHTRACK_OK, &m0, &r0, &c0, 1000);
    CHECK(st.bhat >= 1 / p.l_max && st.bhat <= 1 / p.l_min);
    CHECK(st.chat >= 1 / p.r_max && st.chat <= 1 / p.r_min);
    nhtrack_init(&st, &p);
    /* Parameters. */
    bad = p; bad.kp22 = 0; bad.kp12 = 1;
    CHECK(nhtrack_validate(&bad, &why) == NHTRACK_ERR_INVALID_PARAMS && why && strstr(why, "Kp"));
    expect(NHTRACK_ERR_INVALID_PARAMS, &st, &bad, &m0, &r0, &c0, Ts, __LINE__);
    bad = p; bad.l_min = 2; CHECK(nhtrack_validate(&bad, NULL) == NHTRACK_ERR_INVALID_PARAMS);
    bad = p; bad.b0 = 2; CHECK(nhtrack_validate(&bad, NULL) == NHTRACK_ERR_INVALID_PARAMS);
    bad = p; bad.delta2 = (nhtrack_real)NAN;
    CHECK(nhtrack_validate(&bad, NULL) == NHTRACK_ERR_INVALID_PARAMS);
    bad = p; bad.gamma1 = 0; CHECK(nhtrack_init(&st, &bad) == NHTRACK_ERR_INVALID_PARAMS);
    CHECK(st.bhat == p.b0);
    /* NULL pointers. */
    CHECK(nhtrack_step(&st, &p, NULL, &r0, &c0, Ts, &out) == NHTRACK_ERR_NULL_POINTER);
    CHECK(out.tau1 == 0);
    CHECK(nhtrack_step(&st, &p, &m0, &r0, &c0, Ts, NULL) == NHTRACK_ERR_NULL_POINTER);
    CHECK(nhtrack_step(NULL, &p, &m0, &r0, &c0, Ts, &out) == NHTRACK_ERR_NULL_POINTER);
    CHECK(nhtrack_init(NULL, &p) == NHTRACK_ERR_NULL_POINTER);
    CHECK(nhtrack_validate(NULL, NULL) == NHTRACK_ERR_NULL_POINTER);
    /* evaluate: estimate intervals reported, not enforced; nothing advanced. */
    st.bhat = (nhtrack_real)(1 / p.l_max - 1e-3);
    CHECK(nhtrack_evaluate(&st, &p, &m0, &r0, &c0, &out) == NHTRACK_OK && finite_out(&out));
    CHECK(out.margin[NHTRACK_MARGIN_BHAT_ABOVE_B_L] < 0);
    m = m0; m.theta = 2;
    CHECK(nhtrack_evaluate(&st, &p, &m, &r0, &c0, &out) == NHTRACK_ERR_THETA_WITHIN_HALF_PI);
    CHECK(out.tau2 == 0);
    CHECK(strcmp(nhtrack_status_string(NHTRACK_ERR_D_WITHIN_R), "|d| < R violated") == 0);
    CHECK(nhtrack_margin_is_strict(NHTRACK_MARGIN_D_WITHIN_R) == 1);
    CHECK(nhtrack_margin_is_strict(NHTRACK_MARGIN_V1_REF_AT_LEAST_EPS_V) == 0);
    CHECK(nhtrack_margin_is_strict(NHTRACK_N_MARGINS) == -1);
    CHECK(nhtrack_version() == NHTRACK_VERSION);
    CHECK(strstr(nhtrack_build_config(), sizeof(nhtrack_real) == 4 ? "real=float" : "real=double")
          != NULL);

    /* Torque limits and plausibility (the generated law's; nhtrack.c maps the flags).
     * At the paper's initial state and Ts = 1 ms the law demands tau1 ~ 2.2 N m,
     * tau2 ~ 5.3 N m. */
    {
        nhtrack_params lim = p;
        nhtrack_state s1, s0;
        nhtrack_output o0, o1;
        CHECK(nhtrack_init(&s0, &p) == NHTRACK_OK);
        CHECK(nhtrack_step(&s0, &p, &m0, &r0, &c0, Ts, &o0) == NHTRACK_OK && o0.flags == 0);
        CHECK(o0.tau1 == o0.diag.tau_raw1 && o0.tau2 == o0.diag.tau_raw2);
        CHECK(o0.tau1 > 1 && o0.tau2 > 3 && (o0.bhat_dot != 0 || o0.chat_dot != 0));
        lim.tau_max1 = 1; /* channel 1 limited, channel 2 free */
        CHECK(nhtrack_validate(&lim, NULL) == NHTRACK_OK);
        CHECK(nhtrack_init(&s1, &lim) == NHTRACK_OK);
        CHECK(nhtrack_step(&s1, &lim, &m0, &r0, &c0, Ts, &o1) == NHTRACK_OK);
        CHECK(o1.flags == NHTRACK_FLAG_TAU1_LIMITED);
        CHECK(o1.tau1 == 1 && o1.diag.tau_raw1 == o0.tau1 && o1.diag.limited1 == 1);
        CHECK(o1.tau2 == o0.tau2);
        /* While limited the update laws are held: the estimates stay. */
        CHECK(o1.bhat_dot == 0 && o1.chat_dot == 0 && s1.bhat == lim.b0 && s1.chat == lim.c0);
        lim.tau_max2 = 3;
        CHECK(nhtrack_step(&s1, &lim, &m0, &r0, &c0, Ts, &o1) == NHTRACK_OK);
        CHECK(o1.flags == (NHTRACK_FLAG_TAU1_LIMITED | NHTRACK_FLAG_TAU2_LIMITED));
        CHECK(o1.tau2 == 3);
        /* Plausibility: a demand beyond tau_plausible is flagged, not an error. */
        lim = p; lim.tau_plausible = 4; /* tau2 ~ 5.3 is beyond it, tau1 is not */
        CHECK(nhtrack_step(&s1, &lim, &m0, &r0, &c0, Ts, &o1) == NHTRACK_OK);
        CHECK(o1.flags == NHTRACK_FLAG_IMPLAUSIBLE && o1.tau1 == o0.tau1);
        /* Invalid limits. */
        lim = p; lim.tau_max1 = 0;
        CHECK(nhtrack_validate(&lim, &why) == NHTRACK_ERR_INVALID_PARAMS
              && strstr(why, "tau_max1"));
        lim = p; lim.tau_max2 = (nhtrack_real)NAN;
        CHECK(nhtrack_validate(&lim, &why) == NHTRACK_ERR_INVALID_PARAMS
              && strstr(why, "tau_max2"));
        lim = p; lim.tau_plausible = -(nhtrack_real)INFINITY;
        CHECK(nhtrack_validate(&lim, NULL) == NHTRACK_ERR_INVALID_PARAMS);
        lim = p; lim.m_min = 3; /* > m_max */
        CHECK(nhtrack_validate(&lim, &why) == NHTRACK_ERR_INVALID_PARAMS && strstr(why, "m_min"));
        /* A domain error clears the flags with the rest of the output. */
        lim = p; lim.tau_max1 = 1;
        m = m0; m.beta = -2;
        CHECK(nhtrack_step(&s1, &lim, &m, &r0, &c0, Ts, &o1) == NHTRACK_ERR_BETA_WITHIN_HALF_PI);
        CHECK(o1.flags == 0 && o1.tau1 == 0);
    }

    /* Validated handle: the same outputs as the checked call, bit for bit. */
    {
        nhtrack_config cfg, cfg0, zero_cfg;
        nhtrack_state s1, s2;
        nhtrack_output o1, o2;
        const nhtrack_real b_u_new = (nhtrack_real)1 / (nhtrack_real)1.2;
        memset(&zero_cfg, 0, sizeof zero_cfg);
        why = "unset";
        CHECK(nhtrack_configure(&cfg, &p, &why) == NHTRACK_OK && why == NULL);
        CHECK(nhtrack_init(&s1, &p) == NHTRACK_OK && nhtrack_reset(&s2, &cfg) == NHTRACK_OK);
        CHECK(memcmp(&s1, &s2, sizeof s1) == 0);
        for (i = 0; i < 200; ++i) {
            m = m0; m.d = (nhtrack_real)(1.0 - 0.004 * i); m.v1 = (nhtrack_real)(0.01 * i);
            memset(&o1, 0, sizeof o1); memset(&o2, 0, sizeof o2);
            CHECK(nhtrack_step(&s1, &p, &m, &r0, &c0, Ts, &o1)
                  == nhtrack_step_validated(&s2, &cfg, &m, &r0, &c0, Ts, &o2));
            CHECK(memcmp(&o1, &o2, sizeof o1) == 0 && memcmp(&s1, &s2, sizeof s1) == 0);
            CHECK(nhtrack_evaluate(&s1, &p, &m, &r0, &c0, &o1)
                  == nhtrack_evaluate_validated(&s2, &cfg, &m, &r0, &c0, &o2));
            CHECK(memcmp(&o1, &o2, sizeof o1) == 0);
        }
        /* A handle nhtrack_configure did not fill is rejected, with the safe output. */
        s2 = s1;
        CHECK(nhtrack_step_validated(&s2, &zero_cfg, &m0, &r0, &c0, Ts, &o2)
              == NHTRACK_ERR_INVALID_PARAMS);
        CHECK(o2.tau1 == 0 && memcmp(&s1, &s2, sizeof s1) == 0);
        CHECK(nhtrack_reset(&s2, &zero_cfg) == NHTRACK_ERR_INVALID_PARAMS);
        CHECK(nhtrack_step_validated(&s2, NULL, &m0, &r0, &c0, Ts, &o2)
              == NHTRACK_ERR_NULL_POINTER);
        /* Invalid parameters leave a configured handle as it was. */
        cfg0 = cfg;
        bad = p; bad.gamma1 = 0;
        CHECK(nhtrack_configure(&cfg, &bad, &why) == NHTRACK_ERR_INVALID_PARAMS
              && why != NULL && strstr(why, "gamma1") != NULL);
        CHECK(memcmp(&cfg, &cfg0, sizeof cfg) == 0);
        CHECK(nhtrack_configure(NULL, &p, NULL) == NHTRACK_ERR_NULL_POINTER);

        /* Re-tuning: l_min = 1.2 excludes bhat = 0.91 (b_u = 1/1.2 = 0.833). The
         * checked call with the new bounds latches into a domain error; retune
         * projects the estimate onto the new bound and the controller runs on. */
        CHECK(nhtrack_init(&s1, &p) == NHTRACK_OK && s1.bhat == p.b0);
        bad = p; bad.l_min = (nhtrack_real)1.2; bad.b0 = (nhtrack_real)0.8;
        s2 = s1;
        CHECK(nhtrack_step(&s2, &bad, &m0, &r0, &c0, Ts, &o1) == NHTRACK_ERR_BHAT_BELOW_B_U);
        why = "unset";
        CHECK(nhtrack_retune(&cfg, &s1, &bad, &why) == NHTRACK_OK && why == NULL);
        CHECK(s1.bhat == b_u_new && s1.chat == p.c0); /* chat inside: unchanged */
        CHECK(nhtrack_step_validated(&s1, &cfg, &m0, &r0, &c0, Ts, &o1) == NHTRACK_OK);
        CHECK(s1.bhat <= b_u_new && s1.bhat >= (nhtrack_real)1 / bad.l_max);
        for (i = 0; i < 100; ++i) {
            CHECK(nhtrack_step_validated(&s1, &cfg, &m0, &r0, &c0, Ts, &o1) == NHTRACK_OK);
        }
        /* Back to the old bounds: the estimate is inside them, nothing moves. */
        s2 = s1;
        CHECK(nhtrack_retune(&cfg, &s1, &p, NULL) == NHTRACK_OK
              && memcmp(&s1, &s2, sizeof s1) == 0);
        /* All or nothing: invalid parameters or a NaN estimate change neither. */
        cfg0 = cfg; s2 = s1;
        bad = p; bad.l_min = 2; /* > l_max */
        CHECK(nhtrack_retune(&cfg, &s1, &bad, &why) == NHTRACK_ERR_INVALID_PARAMS && why != NULL);
        CHECK(memcmp(&cfg, &cfg0, sizeof cfg) == 0 && memcmp(&s1, &s2, sizeof s1) == 0);
        bad = p; bad.r_min = (nhtrack_real)0.3; bad.c0 = 3;
        s1.chat = (nhtrack_real)NAN;
        s2 = s1;
        CHECK(nhtrack_retune(&cfg, &s1, &bad, &why) == NHTRACK_ERR_NONFINITE_INPUT);
        CHECK(memcmp(&cfg, &cfg0, sizeof cfg) == 0 && memcmp(&s1, &s2, sizeof s1) == 0);
        CHECK(nhtrack_retune(NULL, &s1, &p, NULL) == NHTRACK_ERR_NULL_POINTER);
        CHECK(nhtrack_retune(&cfg, NULL, &p, NULL) == NHTRACK_ERR_NULL_POINTER);
        /* chat above the new c_u = 1/0.3 is projected down. */
        s1.chat = 5;
        CHECK(nhtrack_retune(&cfg, &s1, &bad, NULL) == NHTRACK_OK);
        CHECK(s1.chat == (nhtrack_real)1 / (nhtrack_real)0.3);
        CHECK(nhtrack_step_validated(&s1, &cfg, &m0, &r0, &c0, Ts, &o1) == NHTRACK_OK);
    }

    /* Property: never a non-finite output with NHTRACK_OK; errors leave the state
     * unchanged with zero torques. Inputs over and beyond the domain. */
    for (i = 0; i < 20000; ++i) {
        nhtrack_status got;
        nhtrack_state s2;
        m.s = wild(-100, 100); m.d = wild(-6, 6); m.theta = wild(-1.7, 1.7);
        m.beta = wild(-1.7, 1.7); m.v1 = wild(-10, 10); m.v2 = wild(-10, 10);
        r.v1 = wild(-1, 5); r.v1_dot = wild(-5, 5);
        c.curv = wild(-0.3, 0.3); c.curv_1 = wild(-1, 1);
        c.curv_2 = wild(-1, 1); c.curv_3 = wild(-1, 1);
        st.bhat = wild(0.6, 1.3); st.chat = wild(1.5, 5.2);
        s2 = st;
        got = nhtrack_step(&s2, &p, &m, &r, &c, wild(0, 0.01), &out);
        if (got == NHTRACK_OK) {
            ++n_ok; CHECK(finite_out(&out)); CHECK(s2.bhat == out.bhat_next);
        } else {
            CHECK(out.tau1 == 0 && out.tau2 == 0); CHECK(memcmp(&s2, &st, sizeof st) == 0);
        }
    }
    printf("random steps ok: %d of 20000\n", n_ok);
    CHECK(n_ok > 1000);
    printf(failures ? "FAILURES %d\n" : "ALL PASS\n", failures);
    return failures != 0;
}
"""


@needs_cc
@pytest.mark.parametrize("prec", ["f64", "f32"])
def test_api_contract(host_build, tmp_path, prec):
    bundle = host_build.parents[1]
    src = tmp_path / "api_check.c"
    src.write_text(API_CHECK)
    ctrl = "nhtrack_controller" if prec == "f64" else "nhtrack_controller_f32"
    defs = [] if prec == "f64" else ["-DNHTRACK_SINGLE_PRECISION"]
    exe = tmp_path / "api_check"
    subprocess.run(["cc", "-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-O1",
                    *defs, f"-I{bundle}", str(src), str(host_build / prec / "nhtrack.o"),
                    str(host_build / prec / f"{ctrl}.o"), "-lm", "-o", str(exe)], check=True)
    proc = subprocess.run([str(exe)], capture_output=True, text=True)
    assert proc.returncode == 0 and "ALL PASS" in proc.stdout, proc.stdout


# ---------------------------------------------------------------- misuse is a build error

APP = r"""
#include "nhtrack.h"
int main(void) {
    nhtrack_params p = NHTRACK_PARAMS_PAPER;
    nhtrack_state st;
    return nhtrack_init(&st, &p) != NHTRACK_OK;
}
"""


def _cc(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["cc", "-std=c99", "-Wall", "-Wextra", "-Werror", *args],
                          capture_output=True, text=True)


@needs_cc
@pytest.mark.parametrize(("app", "lib"), [("f32", "f64"), ("f64", "f32")])
def test_precision_mismatch_does_not_link(host_build, tmp_path, app, lib):
    """An application compiled for one precision, linked with nhtrack.c of the other."""
    bundle = host_build.parents[1]
    src = tmp_path / "app.c"
    src.write_text(APP)
    defs = ["-DNHTRACK_SINGLE_PRECISION"] if app == "f32" else []
    ctrl = "nhtrack_controller_f32.o" if lib == "f32" else "nhtrack_controller.o"
    objs = [str(host_build / lib / "nhtrack.o"), str(host_build / lib / ctrl)]
    bad = _cc(*defs, f"-I{bundle}", str(src), *objs, "-lm", "-o", str(tmp_path / "app"))
    assert bad.returncode != 0
    assert re.search(rf"undefined reference to .nhtrack_init_{app}", bad.stderr), bad.stderr
    # The matching pair links and runs.
    good_defs = ["-DNHTRACK_SINGLE_PRECISION"] if lib == "f32" else []
    good = _cc(*good_defs, f"-I{bundle}", str(src), *objs, "-lm", "-o", str(tmp_path / "app"))
    assert good.returncode == 0, good.stderr
    assert subprocess.run([str(tmp_path / "app")]).returncode == 0


@needs_cc
@pytest.mark.parametrize("cc", ["cc", "clang"])
@pytest.mark.parametrize("flag", ["-ffast-math", "-ffinite-math-only"])
def test_fast_math_does_not_compile(bundle, tmp_path, cc, flag):
    if shutil.which(cc) is None:
        pytest.skip(f"{cc} not found")
    for defs in ([], ["-DNHTRACK_SINGLE_PRECISION"]):
        proc = subprocess.run([cc, "-std=c99", flag, *defs, f"-I{bundle}", "-c",
                               str(bundle / "nhtrack.c"), "-o", str(tmp_path / "x.o")],
                              capture_output=True, text=True)
        assert proc.returncode != 0 and "-ffast-math" in proc.stderr, proc.stderr
    # The generated controller files refuse it too, on their own (a project that
    # vendors them with its own flags).
    for ctrl in ("nhtrack_controller.c", "nhtrack_controller_f32.c"):
        proc = subprocess.run([cc, "-std=c99", flag, f"-I{bundle}", "-c", str(bundle / ctrl),
                               "-o", str(tmp_path / "x.o")], capture_output=True, text=True)
        assert proc.returncode != 0 and f"{ctrl} must not be compiled with -ffast-math" \
            in proc.stderr, proc.stderr
    for src in ("nhtrack.c", "nhtrack_controller.c", "nhtrack_controller_f32.c"):
        proc = subprocess.run([cc, "-std=c99", f"-I{bundle}", "-c", str(bundle / src),
                               "-o", str(tmp_path / "x.o")], capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr


@needs_cc
def test_build_config_and_no_status_strings(host_build, tmp_path):
    bundle = host_build.parents[1]
    src = tmp_path / "cfg.c"
    src.write_text(r"""
#include "nhtrack.h"
#include <stdio.h>
int main(void) {
    nhtrack_params p = NHTRACK_PARAMS_PAPER;
    const char *why = 0;
    int status;
    p.k2 = -1;
    status = (int)nhtrack_validate(&p, &why);
    printf("%ld\n%s\n%s\n%d\n[%s]\n", nhtrack_version(), nhtrack_build_config(),
           nhtrack_status_string(NHTRACK_ERR_D_WITHIN_R), status, why ? why : "NULL");
    return 0;
}
""")
    out = {}
    for opts in ([], ["-DNHTRACK_NO_STATUS_STRINGS", "-DNHTRACK_H_IDENTITY"]):
        exe = tmp_path / f"cfg{len(opts)}"
        proc = _cc(*opts, "-O1", f"-I{bundle}", str(src), str(bundle / "nhtrack.c"),
                   str(bundle / "nhtrack_controller.c"), "-lm", "-o", str(exe))
        assert proc.returncode == 0, proc.stderr
        out[len(opts)] = subprocess.run([str(exe)], capture_output=True, text=True,
                                        check=True).stdout.split("\n")[:5]
    version, config, text, status, why = out[0]
    header = (bundle / "nhtrack.h").read_text()
    major, minor, patch = (re.search(rf"#define NHTRACK_VERSION_{k} (\d+)", header).group(1)
                           for k in ("MAJOR", "MINOR", "PATCH"))
    assert int(version) == int(major) * 10000 + int(minor) * 100 + int(patch)
    assert config == (f"nhtrack {major}.{minor}.{patch} real=double h=tan status-strings=on "
                      f"derive={MANIFEST['derive_source_sha256'][:16]} "
                      f"casadi={MANIFEST['versions']['casadi']}")
    assert (text, status, why) == ("|d| < R violated", "13", "[k2 must be finite and > 0]")
    # Compiled out: empty strings; the status (and why != NULL when invalid) unchanged.
    assert "h=identity status-strings=off" in out[2][1]
    assert out[2][2:] == ["", "13", "[]"]


# ---------------------------------------------------------------- single precision


def _double_c(tmp_path: Path, spills: bool) -> list[str]:
    """The lines of the double controller file (after its stamp line) as the C passes
    write it from the serialized functions, with or without the explicit spills
    (derive/c_spill.py, which only the double file gets)."""
    from derive.c_postprocess import postprocess_c
    from derive.emission import Emission
    from derive.emit import C_OPTIONS

    committed = (GENERATED / "nhtrack_controller.c").read_text()
    functions = json.loads((GENERATED / "functions.casadi.json").read_text())["functions"]
    names = re.findall(r"^CASADI_SYMBOL_EXPORT int (nhtrack_controller\w*)\(const casadi_real",
                       committed, re.M)
    cg = ca.CodeGenerator("nhtrack_controller.c", C_OPTIONS)
    for name in names:
        cg.add(ca.Function.deserialize(functions[name]))
    cg.generate(str(tmp_path) + "/")
    return postprocess_c((tmp_path / "nhtrack_controller.c").read_text(), "nhtrack_controller.h",
                         **Emission().c_text(spills=spills)).splitlines()


def test_float_c_is_the_double_c_rewritten(tmp_path):
    """Same operations in the same order: undoing the rewrite gives the double file as it
    is before the explicit spills (which only the double file gets); that file with the
    spills is the committed one."""
    from derive.single_precision import MATH_FUNCTIONS, check_single_precision

    f32 = (GENERATED / "nhtrack_controller_f32.c").read_text()
    check_single_precision(f32)
    undone = f32.replace("#define casadi_real_f32 float\n",
                         "#ifndef casadi_real\n#define casadi_real double\n#endif\n")
    undone = re.sub(r"\bcasadi_real_f32\b", "casadi_real", undone)
    # The function names, the CASADI_PREFIX, the header name and its include guard.
    undone = undone.replace("_f32", "").replace("_F32", "")
    undone = re.sub(r"(?<![\w.])((?:\d+\.\d*|\.\d+)(?:[eE][+-]?\d+)?)f\b", r"\1", undone)
    undone = re.sub(r"(?<![\w.])(" + "|".join(MATH_FUNCTIONS) + r")f\(", r"\1(", undone)
    a = undone.splitlines()[1:]
    assert a == _double_c(tmp_path, spills=False)
    committed = (GENERATED / "nhtrack_controller.c").read_text().splitlines()[1:]
    assert committed == _double_c(tmp_path, spills=True)


def test_single_precision_rewrite_and_check(tmp_path):
    from derive.single_precision import check_single_precision, write_float_c

    x = ca.SX.sym("x", 2)
    f = ca.Function("toy", [x], [ca.vertcat(ca.sin(x[0]) * 0.5 + ca.fmax(x[1], 2.25),
                                            ca.sqrt(ca.fabs(x[0])) / 3.0)], ["x"], ["y"])
    names = write_float_c(tmp_path, "toy_f32", [f], "stamp")
    text = (tmp_path / names[0]).read_text()
    assert "sinf(" in text and "toy_f32(" in text and "casadi_real_f32" in text
    assert not re.search(r"\bdouble\b", text.split("*/", 1)[1])
    for bad in ("a0=(2.*a1);", "a0=sin(a1);", "double a0;", "a0=1.5e-3;"):
        with pytest.raises(ValueError):
            check_single_precision(bad)
    check_single_precision('a0=(2.f*a1); /* 2.5 in a comment */ s="1.5";')
    if HAVE_CC:
        subprocess.run(["cc", "-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror",
                        "-Wmissing-prototypes", "-Wdouble-promotion", "-c",
                        str(tmp_path / names[0]), "-o", str(tmp_path / "toy.o")], check=True)


def test_readme_carries_the_reference_figures_when_not_measured(bundle):
    """Exported without measuring (or without the ARM tools), the bundle's README has the
    committed reference figures, labelled as such, with the numbers of results/mcu.json;
    an export that measured drops them (its own rows are in the figures block)."""
    from runtime.export._bundle import REFERENCE_BLOCK, drop_block

    ref = json.loads((Path(__file__).resolve().parents[1] / "results" / "mcu.json").read_text())
    text = (bundle / "README.md").read_text()
    assert "**Reference figures**, measured by `make c-check` when this version" in text
    for row in ref["targets"]:
        flash = f"{row['flash']:,d}".replace(",", " ")
        assert f"| {row['target']} | {row['precision']} | {row['opt']} | {flash} |" in text
        assert f"{row['bench']['step_paper']['mean']:,d}".replace(",", " ") in text
    assert "cc -std=c99 -O2 -ffp-contract=off -I. main.c nhtrack.c" in text
    dropped = drop_block(text, REFERENCE_BLOCK)
    assert "reference-figures:begin" not in dropped and "## Cost per step" in dropped
