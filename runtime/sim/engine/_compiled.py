"""The compiled reference integrator: the closed loop generated to C, CVODES driven from C.

For each :class:`~runtime.sim.engine._model.Structure` the parametric closed loop
(``rhs``, its dense Jacobian in the state, ``measure``) is generated to C by CasADi
and compiled with the hand-written driver ``csrc/nht_engine_driver.c`` (SUNDIALS
CVODES: BDF, Newton, dense LU with the generated Jacobian, the torque quadrature)
into one shared library in the build cache of ``runtime/control/build.py``.  The
numbers of a scenario (and a table path's interval polynomials, looked up in C) are
arguments, so one build serves every scenario of the structure.

**The cache key** hashes what the library is made from, not file names: the
serialized generated functions the closed loop composes (the law of the
structure, the plant), the source of the composition (``_model.py``,
``_geometry.py``, ``_terms.py``), the structure, CasADi's version, the driver's source, the flags,
the compiler and SUNDIALS' configuration header.  A change of the generated law
(new inputs, outputs or estimates) therefore builds a new library by itself; a
cached one is found without generating any C.

**Why a C driver** and not CasADi's ``integrator`` on the generated code: CasADi's
``OracleFunction`` times every call of the right-hand side and the Jacobian with
``std::clock()`` (a system call in this VM; ``casadi::FStats::tic`` is
unconditional in 3.8.2, no option turns it off), and a CasADi ``external`` called by
the integrator is differentiated through its full ``jac_`` function (the parameter
blocks included: 4x the code, a 30 s build) instead of the 8 x 8 block the Newton
iteration needs.  ``docs/performance.md`` has the measurements.

Needs a C compiler and SUNDIALS >= 6 (headers and libraries: Debian
``libsundials-dev``; ``SUNDIALS_DIR`` for another prefix).  Without them
:func:`load` raises :class:`runtime.control.build.BuildError` and the engine runs in
CasADi's SX virtual machine after a warning (:mod:`._run`).
"""

from __future__ import annotations

import ctypes
import dataclasses
import functools
import hashlib
import json
import os
import shlex
import subprocess
import tempfile
import threading
from importlib import resources
from pathlib import Path

import casadi as ca
import numpy as np

from runtime.control import artifacts, build
from runtime.sim.engine._model import TABLE_COLUMNS, ClosedLoop, Core, Structure, cached_core
from runtime.sim.engine._solver import Integrators, SolverFailure, Tolerances

#: Bump when the recipe changes in a way the key would not see.
RECIPE_VERSION = 1
DRIVER_SOURCE = "nht_engine_driver.c"
MODEL_SOURCE = "nht_engine_model.c"
MODEL_HEADER = "nht_engine_model.h"
#: -O2: -O3 gains nothing on generated straight-line code (NOTES) and builds slower;
#: no fused multiply-add, so the kernels round like CasADi's virtual machine.
FLAGS = ("-O2", "-fPIC", "-shared", "-ffp-contract=off")
#: The composition's source files (their bytes are in the key).
COMPOSITION = ("_model.py", "_geometry.py", "_terms.py")
N_STATS = 8
STAT_NAMES = ("steps", "rhs_evaluations", "jacobian_evaluations", "linear_setups",
              "error_test_failures", "newton_failures", "newton_iterations",
              "quadrature_evaluations")
_MSG = 1024


@dataclasses.dataclass(frozen=True)
class Sundials:
    """Where SUNDIALS is and what it is: compiler flags, libraries, version."""

    cflags: tuple[str, ...]
    libs: tuple[str, ...]
    version: str
    config_digest: str


def find_sundials(compiler: build.Compiler) -> Sundials:
    """SUNDIALS' headers (``sundials/sundials_config.h``) for ``compiler``: the default
    search path, or ``$SUNDIALS_DIR/include`` and ``lib``.  Raises ``BuildError``."""
    return _find_sundials(compiler, os.environ.get("SUNDIALS_DIR", "").strip())


@functools.cache
def _find_sundials(compiler: build.Compiler, prefix: str) -> Sundials:
    cflags: tuple[str, ...] = ()
    ldirs: tuple[str, ...] = ()
    if prefix:
        lib = next((d for d in ("lib", "lib64") if (Path(prefix) / d).is_dir()), "lib")
        cflags = ("-I", str(Path(prefix) / "include"))
        ldirs = (f"-L{Path(prefix) / lib}", f"-Wl,-rpath,{Path(prefix) / lib}")
    with tempfile.TemporaryDirectory(prefix="nhtrack-sundials-") as tmp:
        probe = Path(tmp) / "probe.c"
        probe.write_text("#include <sundials/sundials_config.h>\n")
        cmd = [*compiler.argv, "-E", "-dM", *cflags, str(probe)]
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
        except (OSError, subprocess.SubprocessError) as exc:
            raise build.BuildError(f"cannot probe SUNDIALS ({shlex.join(cmd)}): {exc}") from exc
    if proc.returncode != 0:
        raise build.BuildError(
            "SUNDIALS not found (no sundials/sundials_config.h"
            + (f" under SUNDIALS_DIR={prefix}" if prefix else "") + "): install its headers "
            "and libraries (Debian: apt-get install libsundials-dev) or set SUNDIALS_DIR")
    macros = {}
    for line in proc.stdout.splitlines():
        parts = line.split(None, 2)
        if len(parts) >= 2 and parts[0] == "#define":
            macros[parts[1]] = parts[2] if len(parts) == 3 else ""
    version = macros.get("SUNDIALS_VERSION", '"?"').strip('"')
    major = int(macros.get("SUNDIALS_VERSION_MAJOR", "0") or 0)
    if major < 6:
        raise build.BuildError(f"SUNDIALS {version} found: the engine's driver needs >= 6")
    libs = ("-lsundials_cvodes", "-lsundials_nvecserial", "-lsundials_sunmatrixdense",
            "-lsundials_sunlinsoldense") + (("-lsundials_core",) if major >= 7 else ())
    digest = hashlib.sha256(proc.stdout.encode()).hexdigest()
    return Sundials(cflags, (*ldirs, *libs, "-lm"), version, digest)


def _composition_bytes() -> dict[str, bytes]:
    pkg = resources.files("runtime.sim.engine")
    files = {name: pkg.joinpath(name).read_bytes() for name in COMPOSITION}
    files[DRIVER_SOURCE] = pkg.joinpath("csrc").joinpath(DRIVER_SOURCE).read_bytes()
    return files


def library_key(st: Structure, compiler: build.Compiler, sun: Sundials) -> str:
    """SHA-256 over everything the structure's library is made from (module docstring)."""
    plant = "plant_path" if st.frame.value == "path" else "plant_world"
    h = hashlib.sha256()
    recipe = {"recipe": RECIPE_VERSION, "structure": repr(st), "casadi": ca.__version__,
              "flags": FLAGS, "cflags": sun.cflags, "libs": sun.libs, "cc": compiler.argv,
              "cc_version": compiler.version, "sundials": sun.config_digest,
              "functions": {f: artifacts.manifest()["functions"][f] for f in (st.law, plant)}}
    h.update(json.dumps(recipe, sort_keys=True).encode())
    parts = {**_composition_bytes(), "law": artifacts.serialized_function(st.law).encode(),
             "plant": artifacts.serialized_function(plant).encode()}
    for name in sorted(parts):
        h.update(f"\0{name}\0{len(parts[name])}\0".encode())
        h.update(parts[name])
    return h.hexdigest()


def _header(c: Core) -> str:
    funcs = (c.rhs, c.jac, c.measure)
    sizes = [c.measure.numel_out(i) for i in range(c.measure.n_out())]
    offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(int)
    lines = [
        "/* Written by runtime/sim/engine/_compiled.py for one model structure. Do not edit. */",
        "#ifndef NHT_ENGINE_MODEL_H", "#define NHT_ENGINE_MODEL_H",
        "#ifndef casadi_real", "#define casadi_real double", "#endif",
        "#ifndef casadi_int", "#define casadi_int long long int", "#endif",
        *[f"int {f.name()}(const casadi_real** arg, casadi_real** res, casadi_int* iw, "
          "casadi_real* w, int mem);" for f in funcs],
        f"#define NHT_RHS {c.rhs.name()}", f"#define NHT_JAC {c.jac.name()}",
        f"#define NHT_MEAS {c.measure.name()}",
        f"#define NHT_NX {c.n_state}", f"#define NHT_NTAU {c.rhs.numel_out(1)}",
        f"#define NHT_TABLE {int(c.structure.table)}",
        f"#define NHT_TABLE_COLS {TABLE_COLUMNS}", "#define NHT_S_INDEX 0",
        f"#define NHT_NMEAS {sum(sizes)}", f"#define NHT_MEAS_N_OUT {len(sizes)}",
        "#define NHT_MEAS_OFFSETS {" + ", ".join(str(o) for o in offsets) + "}",
        f"#define NHT_SZ_ARG {max(f.sz_arg() for f in funcs)}",
        f"#define NHT_SZ_RES {max(f.sz_res() for f in funcs)}",
        f"#define NHT_SZ_IW {max(max(f.sz_iw() for f in funcs), 1)}",
        f"#define NHT_SZ_W {max(max(f.sz_w() for f in funcs), 1)}",
        "#endif", ""]
    return "\n".join(lines)


def engine_sources(st: Structure) -> build.Sources:
    """The structure's generated kernels, their header and the driver (the build's units)."""
    c = cached_core(st)
    with tempfile.TemporaryDirectory(prefix="nhtrack-engine-gen-") as tmp:
        cg = ca.CodeGenerator(MODEL_SOURCE, {"with_header": False})
        for f in (c.rhs, c.jac, c.measure):
            cg.add(f)
        cg.generate(tmp + os.sep)
        model = (Path(tmp) / MODEL_SOURCE).read_bytes()
    files = {MODEL_SOURCE: model, MODEL_HEADER: _header(c).encode(),
             DRIVER_SOURCE: _composition_bytes()[DRIVER_SOURCE]}
    return build.Sources(files, (MODEL_SOURCE, DRIVER_SOURCE))


class _Library:
    """One loaded engine library (ctypes; every call releases the GIL)."""

    def __init__(self, lib: build.Library, sun: Sundials):
        self.library, self.sundials = lib, sun
        d = ctypes.CDLL(str(lib.path))
        vp, lng, dbl, cp = ctypes.c_void_p, ctypes.c_long, ctypes.c_double, ctypes.c_char_p
        d.nht_engine_new.restype = vp
        d.nht_engine_new.argtypes = []
        d.nht_engine_free.argtypes = [vp]
        d.nht_engine_free.restype = None
        table = [vp, lng, dbl, dbl]
        d.nht_engine_run.argtypes = [vp, vp, *table, dbl, dbl, lng, vp, dbl, dbl, lng, vp, vp,
                                     ctypes.POINTER(lng), vp, cp, cp, cp]
        d.nht_engine_run.restype = ctypes.c_int
        d.nht_engine_measure.argtypes = [vp, *table, lng, vp, vp, vp]
        d.nht_engine_measure.restype = lng
        d.nht_engine_rhs.argtypes = [vp, *table, lng, vp, vp, vp, vp]
        d.nht_engine_rhs.restype = lng
        d.nht_engine_sundials_version.restype = cp
        self.dll = d
        self.version = d.nht_engine_sundials_version().decode()


_LIBRARIES: dict[tuple, _Library] = {}
_LOCK = threading.Lock()


def load(st: Structure, cache_dir: str | os.PathLike | None = None) -> _Library:
    """Build (or find) and load the structure's library.

    Raises
    ------
    runtime.control.build.BuildError
        No compiler, no SUNDIALS, a failed compilation or a library that does not load.
    """
    root = str(build.cache_root(cache_dir).resolve())
    memo = (root, os.environ.get("CC", ""), os.environ.get("SUNDIALS_DIR", ""), st)
    with _LOCK:
        found = _LIBRARIES.get(memo)
        if found is not None:
            return found
        compiler = build.find_compiler()
        sun = find_sundials(compiler)
        key = library_key(st, compiler, sun)
        flags = (*FLAGS, *sun.cflags)
        kwargs = dict(sources=lambda: engine_sources(st), compiler=compiler, key=key,
                      flags=flags, libs=sun.libs)
        lib = build.ensure_library(root, **kwargs)
        try:
            loaded = _Library(lib, sun)
        except (OSError, AttributeError) as exc:
            lib = build.ensure_library(root, force=True, **kwargs)
            try:
                loaded = _Library(lib, sun)
            except (OSError, AttributeError) as exc2:
                raise build.BuildError(f"{lib.path} does not load even after a rebuild: "
                                       f"{exc2} (first failure: {exc})") from exc2
        _LIBRARIES[memo] = loaded
        return loaded


class CompiledIntegrators(Integrators):
    """CVODES in C on the compiled closed loop of one scenario (see the module docstring)."""

    name = "compiled"
    jacobian = "generated C of CasADi's AD of the composed right-hand side (dense, in x)"

    def __init__(self, loop: ClosedLoop, tol: Tolerances, library: _Library):
        super().__init__(loop, tol)
        self._lib = library
        self._dll = library.dll
        self._p = np.ascontiguousarray(loop.params, dtype=float)
        if loop.table is not None:
            coef = np.ascontiguousarray(loop.table.curvature_table(), dtype=float)
            self._table = (coef, len(coef), loop.table.spacing,
                           loop.table.length if loop.table.closed else 0.0)
        else:
            coef = np.zeros((1, TABLE_COLUMNS))
            self._table = (coef, 0, 1.0, 0.0)
        self._targs = (self._table[0].ctypes.data, self._table[1], self._table[2],
                       self._table[3])
        self._mem = self._dll.nht_engine_new()
        if not self._mem:
            raise build.BuildError("nht_engine_new: SUNDIALS could not allocate its memory")
        self._free = self._dll.nht_engine_free
        self._flag = ctypes.create_string_buffer(64)
        self._message = ctypes.create_string_buffer(_MSG)
        self._warn = ctypes.create_string_buffer(_MSG)
        self._stats = np.zeros(N_STATS)
        self._done = ctypes.c_long(0)

    def __del__(self):
        mem, self._mem = getattr(self, "_mem", None), None
        if mem:
            self._free(mem)

    @property
    def description(self) -> dict:
        return {"backend": self.name, "sundials": self._lib.version,
                "library": str(self._lib.library.path)}

    def call(self, x0: np.ndarray, t0: float, H: float, m: int) -> tuple[np.ndarray, np.ndarray]:
        n = self.n_state
        X = np.empty((m, n))
        Q = np.empty((m, 2))
        x_in = np.ascontiguousarray(x0, dtype=float)
        self.stats["calls"] += 1
        status = self._dll.nht_engine_run(
            self._mem, self._p.ctypes.data, *self._targs, self.tol.rtol, self.tol.atol,
            self.tol.max_steps, x_in.ctypes.data, t0, H, m, X.ctypes.data, Q.ctypes.data,
            ctypes.byref(self._done), self._stats.ctypes.data, self._flag, self._message,
            self._warn)
        for name, value in zip(STAT_NAMES, self._stats, strict=True):
            self.stats[name] = self.stats.get(name, 0) + int(value)
        warn = self._warn.value.decode(errors="replace").strip()
        if warn:
            for line in warn.split("; "):
                if line and len(self.warnings) < 10:
                    self.warnings.append(line)
        done = int(self._done.value)
        if status != 0:
            self.stats["failed_calls"] += 1
            flag = self._flag.value.decode(errors="replace") or "failure"
            message = self._message.value.decode(errors="replace").strip()
            Xd, Qd = X[:done].T.copy(), np.diff(Q[:done].T, axis=1, prepend=0.0)
            raise SolverFailure(flag, message, t0, t0 + m * H, done, partial=(Xd, Qd))
        X, Q = X.T, np.diff(Q.T, axis=1, prepend=0.0)
        if not np.isfinite(X).all():
            raise SolverFailure("nonfinite", "the solution is not finite", t0, t0 + m * H)
        return X, Q

    def measure(self, t: np.ndarray, X: np.ndarray):
        t = np.ascontiguousarray(t, dtype=float)
        n = len(t)
        Xr = np.ascontiguousarray(X.T, dtype=float)
        sizes = self._measure_sizes
        out = np.empty((n, sum(sizes)))
        bad = self._dll.nht_engine_measure(self._p.ctypes.data, *self._targs, n, t.ctypes.data,
                                           Xr.ctypes.data, out.ctypes.data)
        if bad:
            raise RuntimeError(f"the generated measure kernel failed at sample {bad - 1}")
        return tuple(np.split(out, np.cumsum(sizes)[:-1], axis=1))

    def torques(self, t: np.ndarray, X: np.ndarray) -> np.ndarray:
        t = np.ascontiguousarray(t, dtype=float)
        n = len(t)
        Xr = np.ascontiguousarray(X.T, dtype=float)
        xdot = np.empty((n, self.n_state))
        tau = np.empty((n, 2))
        bad = self._dll.nht_engine_rhs(self._p.ctypes.data, *self._targs, n, t.ctypes.data,
                                       Xr.ctypes.data, xdot.ctypes.data, tau.ctypes.data)
        if bad:
            raise RuntimeError(f"the generated right-hand side failed at sample {bad - 1}")
        return tau
