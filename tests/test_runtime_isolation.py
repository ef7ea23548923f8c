"""``runtime`` works with SymPy (and ``derive``) unavailable: data flows one way."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

_CHILD = textwrap.dedent("""
    import sys

    class Blocker:
        # Any import of sympy or derive fails, as on a machine without them.
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in ("sympy", "derive"):
                raise ImportError(f"{name} is blocked in this test")
            return None

    sys.meta_path.insert(0, Blocker())
    import numpy as np
    from runtime import Backend, Controller, ControllerParams, random_inputs

    ctrl = Controller(ControllerParams.paper(), backend=Backend[sys.argv[1]])
    out = ctrl.evaluate(q=(0, 1, -0.7328, -0.041), v=(0, 0), est=(0.91, 2, 0, 0), ref=(3, 0),
                        path=(0.2, 0, 0, 0))
    assert np.isfinite(out.tau).all()
    batch = ctrl.batch(**random_inputs(ctrl.params, 100, np.random.default_rng(0)))
    assert batch.ok.all()
    loaded = sorted(m for m in sys.modules if m.split(".")[0] in ("sympy", "derive"))
    assert not loaded, loaded
    print("ok", ctrl.backend.name)
""")


@pytest.mark.parametrize("backend", ["COMPILED", "CASADI"])
def test_runtime_works_with_sympy_blocked(tmp_path, backend):
    env = dict(os.environ, NHTRACK_CACHE_DIR=str(tmp_path),
               PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    proc = subprocess.run([sys.executable, "-c", _CHILD, backend], capture_output=True,
                          text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["ok", backend]
