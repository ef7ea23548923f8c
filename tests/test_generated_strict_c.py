"""Every generated C file compiles clean under a firmware project's strict flags.

Vendored files are compiled with the project's own flags, never special-cased:
``-std=c99 -Wall -Wextra -Werror -pedantic -Wmissing-prototypes`` (plus C90-style
declarations first), with gcc and clang, no per-file options. The fixes are
made by ``derive/c_postprocess.py`` on CasADi's output, so this also checks
that ``make derive`` applied them.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

GENERATED = Path(__file__).resolve().parents[1] / "generated"
C_FILES = sorted(p.name for p in GENERATED.glob("*.c"))
STRICT = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wmissing-prototypes",
          "-Wstrict-prototypes", "-Wdeclaration-after-statement")
COMPILERS = ("gcc", "clang")


def test_every_c_file_is_covered():
    assert {"nhtrack_controller.c", "nhtrack_controller_f32.c", "nhtrack_plant.c",
            "nhtrack_rollout.c"} <= set(C_FILES)


@pytest.mark.parametrize("cc", COMPILERS)
@pytest.mark.parametrize("name", C_FILES)
def test_strict_flags(tmp_path, cc, name):
    if shutil.which(cc) is None:
        pytest.skip(f"{cc} not found (apt-get install {cc})")
    extra = ["-Wdouble-promotion"] if name.endswith("_f32.c") else []
    proc = subprocess.run([cc, *STRICT, *extra, "-O2", "-c", str(GENERATED / name), "-o",
                           str(tmp_path / "x.o")], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-3000:]


@pytest.mark.parametrize("name", C_FILES)
def test_helpers_static_headers_guarded(name):
    text = (GENERATED / name).read_text()
    # No exported casadi_* helper: only the functions the header declares are global.
    assert not re.search(r"^(?:casadi_real|casadi_real_f32|void|casadi_int) casadi_\w+\(",
                         text, re.M)
    assert f'#include "{name[:-2]}.h"' in text
    code = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    assert not re.search(r"(?<![\w])f(max|min)f?\(", code)  # comparisons, not libm calls
    header = (GENERATED / f"{name[:-2]}.h").read_text()
    guard = re.search(r"^#ifndef (\w+_H_INCLUDED)\n#define \1$", header, re.M)
    assert guard and header.rstrip().endswith(f"#endif /* {guard.group(1)} */")
