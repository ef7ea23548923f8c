"""Compile the generated controller C into a shared library, cached on disk.

The library holds the generated functions (``generated/*.c``) and the guard and
batch loop of ``runtime/control/csrc/nhtrack_guard.c``.  It is built on first use into
``$NHTRACK_CACHE_DIR`` (default ``$XDG_CACHE_HOME/nhtrack`` or ``~/.cache/nhtrack``)
under a key that hashes every source byte, the flags, the compiler command and
the compiler's ``--version``: any change gives a new key, so a stale library is
never loaded.

Concurrent first use is safe: the build runs under an ``fcntl`` lock on a file
named after the key, compiles into a private temporary directory and moves the
result into place with ``os.replace`` (atomic), the checksum file last.  A
cached library whose SHA-256 no longer matches its checksum file (truncated,
overwritten) is rebuilt.

Flags: ``-O3 -fPIC -shared`` as usual for a shared library, ``-pthread`` for the
batch loop, and ``-ffp-contract=off`` so that no multiply-add is fused: the
compiled law then rounds exactly like the CasADi SX function it falls back to,
on every target.  No ``-march=native``: a cache directory may be shared between
machines, and the law is not vectorizable anyway.  The compiler is ``$CC``
(split like a shell word list) or else the first of ``gcc``, ``cc`` on ``PATH``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import functools
import hashlib
import json
import os
import shlex
import shutil
import subprocess
import tempfile
from collections.abc import Callable
from importlib import resources
from pathlib import Path

from runtime.control import artifacts, errors

FLAGS: tuple[str, ...] = ("-O3", "-fPIC", "-shared", "-pthread", "-ffp-contract=off")
LIBS: tuple[str, ...] = ("-lm",)
#: Bump when the build recipe changes in a way the key would not see.
RECIPE_VERSION = 1
LIBRARY_NAME = "libnhtrack.so"
GUARD_SOURCE = "nhtrack_guard.c"
LAYOUT_HEADER = "nhtrack_layout.h"
#: Threads the batch loop may use, and the fewest points worth a thread.
MAX_THREADS = 64
MIN_POINTS_PER_THREAD = 2048


class BuildError(RuntimeError):
    """The compiled library could not be built or loaded."""


class CompilerUnavailable(BuildError):
    """No usable C compiler."""


@dataclasses.dataclass(frozen=True)
class Compiler:
    argv: tuple[str, ...]
    version: str


@dataclasses.dataclass(frozen=True)
class Sources:
    """Files to compile: name -> bytes, and which of them are translation units."""

    files: dict[str, bytes]
    units: tuple[str, ...]


@dataclasses.dataclass(frozen=True)
class Library:
    """A verified shared library in the cache."""

    path: Path
    key: str
    built: bool  # compiled by this call (False: found valid in the cache)
    reason: str  # why it was (re)built, or "cached"


def cache_root(cache_dir: str | os.PathLike | None = None) -> Path:
    """The cache directory: argument, else ``$NHTRACK_CACHE_DIR``, else the user cache."""
    if cache_dir is not None:
        return Path(cache_dir)
    env = os.environ.get("NHTRACK_CACHE_DIR")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "nhtrack"


@functools.cache
def _probe(argv: tuple[str, ...]) -> Compiler:
    try:
        proc = subprocess.run([*argv, "--version"], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.SubprocessError) as exc:
        raise CompilerUnavailable(f"C compiler {shlex.join(argv)!r} does not run: {exc}") from exc
    if proc.returncode != 0:
        raise CompilerUnavailable(f"`{shlex.join(argv)} --version` failed: {proc.stderr.strip()}")
    return Compiler(argv, proc.stdout.strip())


def find_compiler() -> Compiler:
    """``$CC`` if set, else ``gcc`` or ``cc`` from ``PATH``; raises CompilerUnavailable."""
    cc = os.environ.get("CC", "").strip()
    if cc:
        argv = tuple(shlex.split(cc))
        if shutil.which(argv[0]) is None:
            raise CompilerUnavailable(f"CC={cc!r}: {argv[0]!r} not found")
    else:
        found = next((c for c in ("gcc", "cc") if shutil.which(c)), None)
        if found is None:
            raise CompilerUnavailable("no C compiler: neither gcc nor cc is on PATH, CC unset")
        argv = (found,)
    return _probe(argv)


def layout_header(lay: artifacts.Layout, generated_headers: list[str]) -> str:
    """``nhtrack_layout.h``: the manifest's sizes and names as C macros for the guard."""

    def arr(values) -> str:
        return "{" + ", ".join(str(int(v)) for v in values) + "}"

    funcs = [*lay.controllers.values(), lay.domain_function]
    names = [g.name for g in lay.inputs]
    lines = [
        "/* Written by runtime/control/build.py from generated/manifest.json. Do not edit. */",
        "#ifndef NHTRACK_LAYOUT_H", "#define NHTRACK_LAYOUT_H",
        *[f'#include "{h}"' for h in generated_headers],
        "#ifndef NHT_EXPORT",
        '#define NHT_EXPORT __attribute__((visibility("default")))',
        "#endif",
        f"#define NHT_N_IN {len(lay.inputs)}",
        f"#define NHT_N_OUT {len(lay.outputs)}",
        f"#define NHT_N_OUT_TOTAL {lay.n_out}",
        f"#define NHT_N_DOM_IN {len(lay.domain_inputs)}",
        f"#define NHT_N_MARGIN {len(lay.margins)}",
        f"#define NHT_TS_INPUT {names.index('Ts')}",
        f"#define NHT_IN_SIZES {arr(g.size for g in lay.inputs)}",
        f"#define NHT_N_IN_TOTAL {lay.n_in}",
        f"#define NHT_IN_INF_OK {arr(lay.inf_ok)}",
        f"#define NHT_OUT_SIZES {arr(g.size for g in lay.outputs)}",
        f"#define NHT_DOM_ARG_MAP {arr(lay.domain_arg_map)}",
        f"#define NHT_MARGIN_STRICT {arr(m.strict for m in lay.margins)}",
        # Work sizes: the generated header's per-function macros, summed (an upper
        # bound of their maximum that stays a constant expression), + 1 for C.
        *[f"#define NHT_SZ_{kind} ({len(lay.inputs) + len(lay.outputs) + 1} + "
          + " + ".join(f"{f}_SZ_{kind}" for f in funcs) + ")"
          for kind in ("ARG", "RES", "IW", "W")],
        *[f"#define NHT_STATUS_{s.name} {int(s)}" for s in errors.Status],
        f"#define NHT_DOMAIN_STATUS_BASE {errors.DOMAIN_STATUS_BASE}",
        f"#define NHT_DOMAIN {lay.domain_function}",
        f"#define NHT_DOMAIN_NAME_OUT {lay.domain_function}_name_out",
        f"#define NHT_DOMAIN_SPARSITY_OUT {lay.domain_function}_sparsity_out",
        f"#define NHT_MAX_THREADS {MAX_THREADS}",
        f"#define NHT_MIN_POINTS_PER_THREAD {MIN_POINTS_PER_THREAD}",
        "#define NHT_FOR_EACH_CONTROLLER(X) "
        + " ".join(f"X({key}, {fn})" for key, fn in lay.controllers.items()),
        "#endif",
        "",
    ]
    return "\n".join(lines)


def controller_sources() -> Sources:
    """The generated C files of the controller and domain functions, plus the guard."""
    lay = artifacts.layout()
    units = sorted({artifacts.c_source_name(f)
                    for f in [*lay.controllers.values(), lay.domain_function]})
    headers = [Path(u).with_suffix(".h").name for u in units]
    files = {name: artifacts.read_bytes(name) for name in [*units, *headers]}
    csrc = resources.files("runtime.control").joinpath("csrc")
    files[GUARD_SOURCE] = csrc.joinpath(GUARD_SOURCE).read_bytes()
    files[LAYOUT_HEADER] = layout_header(lay, headers).encode()
    return Sources(files, (*units, GUARD_SOURCE))


def library_key(sources: Sources, compiler: Compiler) -> str:
    """SHA-256 over the recipe, flags, compiler command and version, and every source."""
    h = hashlib.sha256()
    recipe = {"recipe": RECIPE_VERSION, "flags": FLAGS, "libs": LIBS,
              "cc": compiler.argv, "cc_version": compiler.version, "units": sources.units}
    h.update(json.dumps(recipe, sort_keys=True).encode())
    for name in sorted(sources.files):
        data = sources.files[name]
        h.update(f"\0{name}\0{len(data)}\0".encode())
        h.update(data)
    return h.hexdigest()


def _sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _checksum_path(lib: Path) -> Path:
    return lib.with_name(lib.name + ".sha256")


def verify(lib: Path) -> str | None:
    """None if ``lib`` matches its checksum file, else why not."""
    try:
        expected = _checksum_path(lib).read_text().strip()
    except OSError:
        return "missing" if not lib.exists() else "no checksum file"
    try:
        actual = _sha256_file(lib)
    except OSError:
        return "missing"
    return None if actual == expected else "checksum mismatch (corrupted library)"


@contextlib.contextmanager
def _locked(path: Path):
    with open(path, "a+b") as f:
        fcntl.flock(f.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f.fileno(), fcntl.LOCK_UN)


def _compile(sources: Sources, compiler: Compiler, target: Path, meta: dict,
             flags: tuple[str, ...] = FLAGS, libs: tuple[str, ...] = LIBS) -> None:
    """Compile into a private temp dir next to ``target``, then move into place."""
    tmp = Path(tempfile.mkdtemp(prefix=".build-", dir=target.parent))
    try:
        for name, data in sources.files.items():
            (tmp / name).write_bytes(data)
        out = tmp / target.name
        cmd = [*compiler.argv, *flags, "-I", str(tmp), "-o", str(out),
               *[str(tmp / u) for u in sources.units], *libs]
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
        except (OSError, subprocess.SubprocessError) as exc:
            raise BuildError(f"compiler failed to run: {shlex.join(cmd)}: {exc}") from exc
        if proc.returncode != 0:
            raise BuildError(f"compilation failed ({shlex.join(cmd)}):\n{proc.stderr[-4000:]}")
        digest = _sha256_file(out)
        (tmp / "checksum").write_text(digest + "\n")
        (tmp / "build.json").write_text(json.dumps({**meta, "command": cmd, "sha256": digest},
                                                   indent=1, sort_keys=True) + "\n")
        os.replace(out, target)
        os.replace(tmp / "build.json", target.parent / "build.json")
        os.replace(tmp / "checksum", _checksum_path(target))  # last: marks the library valid
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def ensure_library(cache_dir: str | os.PathLike | None = None, *, force: bool = False,
                   sources: Sources | Callable[[], Sources] | None = None,
                   compiler: Compiler | None = None, key: str | None = None,
                   flags: tuple[str, ...] = FLAGS, libs: tuple[str, ...] = LIBS) -> Library:
    """Return the verified cached library, building it if missing, stale or corrupted.

    Parameters
    ----------
    cache_dir : path, optional
        Cache root (default :func:`cache_root`).
    force : bool
        Rebuild even if the cached library verifies (used after a load failure).
    sources, compiler : optional
        Override what is built and with what (tests); default the controller's
        sources and :func:`find_compiler`.  ``sources`` may be a function that makes
        them, called only when the library is built; ``key`` is then required.
    key : str, optional
        The cache key, when the caller hashes what the sources are made from (so a
        cached library is found without making them); it must cover the flags, the
        libraries and the compiler.  Default: :func:`library_key` of the sources.
    flags, libs : tuple of str
        Compiler flags and libraries (default :data:`FLAGS`, :data:`LIBS`).

    Raises
    ------
    CompilerUnavailable
        No C compiler.
    BuildError
        The compilation failed or the cache is not writable.
    """
    sources = controller_sources() if sources is None else sources
    compiler = find_compiler() if compiler is None else compiler
    if key is None:
        if callable(sources):
            raise ValueError("ensure_library: sources made on demand need a key")
        key = library_key(sources, compiler)
    root = cache_root(cache_dir)
    target = root / key[:24] / LIBRARY_NAME
    if not force and verify(target) is None:
        return Library(target, key, False, "cached")
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        with _locked(root / f"{key[:24]}.lock"):
            reason = "forced rebuild" if force else verify(target)
            if reason is None:  # another process built it while we waited
                return Library(target, key, False, "cached")
            if callable(sources):
                sources = sources()
            meta = {"key": key, "flags": flags, "libs": libs, "cc": compiler.argv,
                    "cc_version": compiler.version, "units": sources.units}
            _compile(sources, compiler, target, meta, flags, libs)
    except OSError as exc:
        raise BuildError(f"cannot write the build cache {root}: {exc}") from exc
    if verify(target) is not None:
        raise BuildError(f"{target}: fails its checksum right after the build")
    return Library(target, key, True, reason)
