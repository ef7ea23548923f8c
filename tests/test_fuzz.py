"""The fuzz target of the C API and the sanitizer builds of the bundle, for a bounded time.

The bundle is exported with its ``fuzz/`` sources (``runtime.export`` ships them).
Then, with the bundle's own Makefile:

- ``make fuzz FUZZ_SECONDS=10``: libFuzzer with ASan and UBSan on the double, float
  and h = identity builds at once (``fuzz/fuzz_nhtrack.c`` aborts on any breach of
  the contract of ``nhtrack.h``); a finding fails the test with its report;
- ``make sanitize``: the example (rk4, zoh, replay) and the fuzz target on its seeds
  and on the corpus just grown, built with ASan + UBSan (by clang here; the
  bundle's target uses gcc as well).

Longer campaigns: ``make fuzz`` at the top level (60 s per build by default).
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

from runtime.export import export

REPO = Path(__file__).resolve().parents[1]
FUZZ_SECONDS = 10
N_STATUS = 17  # NHTRACK_OK .. NHTRACK_ERR_NULL_POINTER

pytestmark = pytest.mark.skipif(shutil.which("make") is None, reason="needs make")


def _links(cc: str, flags: str, src: str) -> bool:
    if shutil.which(cc) is None:
        return False
    proc = subprocess.run([cc, "-x", "c", *flags.split(), "-o", "/dev/null", "-"], input=src,
                          capture_output=True, text=True)
    return proc.returncode == 0


HAVE_LIBFUZZER = _links("clang", "-fsanitize=fuzzer,address,undefined",
                        "int LLVMFuzzerTestOneInput(const unsigned char *d, unsigned long n)"
                        " { (void)d; (void)n; return 0; }\n")
SANITIZERS = [cc for cc in ("cc", "clang")
              if _links(cc, "-fsanitize=address,undefined", "int main(void) { return 0; }\n")]


@pytest.fixture(scope="module")
def bundle(tmp_path_factory) -> Path:
    dest = export(tmp_path_factory.mktemp("fuzz") / "bundle", measure=False)
    return dest


def make(bundle: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["make", "--no-print-directory", "-s", "-C", str(bundle), *args],
                          capture_output=True, text=True)


@pytest.mark.skipif(not HAVE_LIBFUZZER, reason="needs clang with libFuzzer and its sanitizer "
                    "runtimes: apt-get install clang libclang-rt-14-dev (the libclang-rt-NN-dev "
                    "of your clang; .ci/install-arm.sh installs them)")
def test_fuzz_the_c_api(bundle):
    proc = make(bundle, "-j3", "fuzz", f"FUZZ_SECONDS={FUZZ_SECONDS}")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    runs = re.findall(r"^fuzz (\w+): no finding; (\d+) executions .* coverage (\d+) edges",
                      proc.stdout, re.M)
    assert sorted(b for b, _, _ in runs) == ["f32", "f64", "lin"], proc.stdout
    for build, executions, edges in runs:
        # Some 10^4/s per build even under ASan; a far lower count means it did not run.
        assert int(executions) > 1000, (build, executions)
        assert int(edges) > 100, (build, edges)
    print(proc.stdout)


@pytest.mark.skipif(not SANITIZERS, reason="no compiler links -fsanitize=address,undefined: "
                    "apt-get install gcc (libasan, libubsan) or clang libclang-rt-14-dev")
def test_sanitizer_builds_of_example_and_fuzz_target(bundle):
    # One compiler here (clang, whose objects the fuzz test built already); the
    # top-level `make fuzz` runs every compiler found.
    cc = "clang" if "clang" in SANITIZERS else SANITIZERS[0]
    proc = make(bundle, "-j2", "sanitize", f"SAN_CCS={cc}")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for build in ("f64", "f32", "lin"):
        assert re.search(rf"^sanitize {cc} {build}: fuzz target clean on \d+ inputs",
                         proc.stdout, re.M), proc.stdout
    for build in ("f64", "f32"):
        assert f"sanitize {cc} {build}: example clean" in proc.stdout, proc.stdout
    # The seeds alone drive step/evaluate into every status of nhtrack.h.
    san = bundle / "build" / "san" / cc / "f64"
    seeds = sorted((san / "seeds").iterdir())
    out = subprocess.run([str(san / "fuzz_standalone"), *map(str, seeds)], capture_output=True,
                         text=True, check=True).stdout
    counts = {int(k): int(n) for k, n in re.findall(r"^status +(\d+) .* (\d+) calls$", out, re.M)}
    assert sorted(counts) == list(range(N_STATUS)), out
    assert all(counts.values()), f"statuses the seeds do not reach: {out}"
