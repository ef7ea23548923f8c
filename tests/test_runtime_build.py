"""Build cache: keyed rebuilds, corruption, load failure, concurrency, no compiler."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import textwrap
import time
import warnings

import pytest

from runtime import Backend, Controller, ControllerParams
from runtime.control import build, load_compiled
from runtime.control._loading import _open

POINT = {"q": (0.0, 1.0, -0.7328, -0.041), "v": (0.5, 0.1), "est": (0.91, 2.0, 0.0, 0.0),
         "ref": (3.0, 0.0), "path": (0.2, 0.0, 0.0, 0.0)}


def _env(**extra):
    """Environment for a child Python that imports runtime exactly as this one does."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p)
    env.update(extra)
    return env


def _with_source(sources: build.Sources, name: str, extra: bytes) -> build.Sources:
    files = dict(sources.files)
    files[name] = files[name] + extra
    return dataclasses.replace(sources, files=files)


def test_cached_library_is_reused(tmp_path):
    first = build.ensure_library(tmp_path)
    again = build.ensure_library(tmp_path)
    assert first.built and not again.built and again.path == first.path
    assert build.verify(first.path) is None
    meta = json.loads((first.path.parent / "build.json").read_text())
    assert meta["flags"] == list(build.FLAGS) and meta["key"] == first.key


@pytest.mark.parametrize("changed", ["nhtrack_controller.c", build.GUARD_SOURCE])
def test_changed_c_source_triggers_rebuild(tmp_path, changed):
    sources = build.controller_sources()
    original = build.ensure_library(tmp_path, sources=sources)
    edited = _with_source(sources, changed, b"\n/* edited */\n")
    rebuilt = build.ensure_library(tmp_path, sources=edited)
    assert rebuilt.built and rebuilt.key != original.key and rebuilt.path != original.path
    assert not build.ensure_library(tmp_path, sources=sources).built  # the old one is intact


def test_changed_flags_or_compiler_change_the_key():
    sources, cc = build.controller_sources(), build.find_compiler()
    key = build.library_key(sources, cc)
    assert build.library_key(sources, dataclasses.replace(cc, version=cc.version + "x")) != key
    assert build.library_key(sources, dataclasses.replace(cc, argv=(*cc.argv, "-g"))) != key


def test_corrupted_library_is_detected_and_rebuilt(tmp_path):
    lib = build.ensure_library(tmp_path)
    data = bytearray(lib.path.read_bytes())
    data[len(data) // 2: len(data) // 2 + 64] = b"\0" * 64
    lib.path.write_bytes(bytes(data))
    assert "checksum" in build.verify(lib.path)
    again = build.ensure_library(tmp_path)
    assert again.built and "checksum" in again.reason
    assert build.verify(again.path) is None
    _open(again)  # loads and has the manifest's interface


def test_library_that_fails_to_load_is_rebuilt(tmp_path):
    lib = build.ensure_library(tmp_path)
    lib.path.write_bytes(b"not a shared library")  # ...with a matching checksum file:
    build._checksum_path(lib.path).write_text(build._sha256_file(lib.path) + "\n")
    compiled = load_compiled(tmp_path)
    assert compiled.library.built and compiled.library.reason == "forced rebuild"
    ctrl = Controller(ControllerParams.paper(), backend=Backend.COMPILED, cache_dir=tmp_path)
    assert ctrl.library == lib.path
    ctrl.evaluate(**POINT)


def test_failed_compilation_is_a_build_error(tmp_path):
    broken = _with_source(build.controller_sources(), build.GUARD_SOURCE, b"\n#error broken\n")
    with pytest.raises(build.BuildError, match="(?s)compilation failed.*#error broken"):
        build.ensure_library(tmp_path, sources=broken)
    assert not any(tmp_path.rglob(build.LIBRARY_NAME))


_RACER = textwrap.dedent("""
    import json, os, sys, time
    from runtime.control import build
    from runtime.control._loading import _open
    cache, go, ready = sys.argv[1], sys.argv[2], sys.argv[3]
    open(ready, "w").close()
    while not os.path.exists(go):
        time.sleep(0.001)
    lib = build.ensure_library(cache)
    _open(lib)
    print(json.dumps({"built": lib.built, "path": str(lib.path)}))
""")


def test_two_processes_building_the_same_cache(tmp_path):
    cache, go = tmp_path / "cache", tmp_path / "go"
    ready = [tmp_path / f"ready{i}" for i in range(2)]
    procs = [subprocess.Popen([sys.executable, "-c", _RACER, str(cache), str(go), str(r)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                              env=_env()) for r in ready]
    deadline = time.monotonic() + 120
    while not all(r.exists() for r in ready):  # both imported and at the start line
        assert time.monotonic() < deadline and all(p.poll() is None for p in procs)
        time.sleep(0.01)
    go.touch()
    results = []
    for p in procs:
        out, err = p.communicate(timeout=120)
        assert p.returncode == 0, err
        results.append(json.loads(out))
    assert sorted(r["built"] for r in results) == [False, True]  # the lock: one build
    assert results[0]["path"] == results[1]["path"]
    libs = list(cache.rglob(build.LIBRARY_NAME))
    assert len(libs) == 1 and build.verify(libs[0]) is None
    assert not list(cache.rglob(".build-*"))  # no temporary left behind


def test_no_compiler_warns_and_falls_back(tmp_path, monkeypatch):
    monkeypatch.setenv("CC", "/nonexistent")
    with pytest.warns(RuntimeWarning, match=r"CC='/nonexistent'.*x slower") as record:
        ctrl = Controller(ControllerParams.paper(), cache_dir=tmp_path)
    assert "serialized CasADi" in str(record[0].message)
    assert ctrl.backend is Backend.CASADI and ctrl.library is None
    out = ctrl.evaluate(**POINT)
    with pytest.raises(build.CompilerUnavailable):
        Controller(ControllerParams.paper(), backend=Backend.COMPILED, cache_dir=tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the explicit choice does not warn
        explicit = Controller(ControllerParams.paper(), backend=Backend.CASADI)
    assert explicit.evaluate(**POINT) == out
    assert not any(tmp_path.rglob(build.LIBRARY_NAME))


def test_cache_dir_from_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("NHTRACK_CACHE_DIR", str(tmp_path / "env-cache"))
    assert build.cache_root() == tmp_path / "env-cache"
    assert build.cache_root(tmp_path / "arg") == tmp_path / "arg"
