"""The package behaves like one: one version, license, typed marker, hints for missing extras."""

from __future__ import annotations

import os
import subprocess
import sys
import tomllib
from pathlib import Path

import runtime
from runtime.sim import main

ROOT = Path(__file__).resolve().parents[1]


def _run(code: str):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, timeout=300, cwd=ROOT)


def test_one_version_source(capsys):
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "version" in meta["project"]["dynamic"]
    version = meta["tool"]["setuptools"]["dynamic"]["version"]
    assert version["attr"] == "runtime._version.__version__"
    try:
        main(["--version"])
    except SystemExit as exc:
        assert exc.code == 0
    assert capsys.readouterr().out.strip() == f"nhtrack {runtime.__version__}"
    assert f"## {runtime.__version__}" in (ROOT / "CHANGELOG.md").read_text()


def test_license_typed_marker_and_extras():
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert meta["license"] == "MIT" and (ROOT / "LICENSE").read_text().startswith("MIT License")
    assert (ROOT / "runtime" / "py.typed").exists()
    assert not any(d.startswith("dask") for d in meta["dependencies"])
    assert meta["optional-dependencies"]["dask"][0].startswith("dask[distributed]")
    assert "## Citing" in (ROOT / "README.md").read_text()


def test_derive_without_sympy_says_which_extra():
    res = _run("import sys, runpy; sys.modules['sympy'] = None; sys.argv = ['derive']; "
               "runpy.run_module('derive', run_name='__main__')")
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert "pip install 'nhtrack[derive]'" in res.stderr


def test_montecarlo_scheduler_without_dask_says_which_extra():
    res = _run("import sys; sys.modules['dask'] = None; sys.modules['dask.distributed'] = None; "
               "from runtime.studies.montecarlo import main; "
               "sys.exit(main(['--runs', '1', '--scheduler', 'tcp://127.0.0.1:1', "
               "'--no-progress', '--t-final', '0.01']))")
    assert res.returncode == 2 and "pip install 'nhtrack[dask]'" in res.stderr


def test_docs_stay_inside_the_repository():
    for doc in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        text = doc.read_text()
        assert "../shared" not in text and "](../" not in text, doc


def test_plain_help():
    res = _run("from runtime.sim import main; main(['--help'])")
    assert res.returncode == 0 and "``" not in res.stdout and ":mod:" not in res.stdout
