"""The rooms of runtime/: one-way imports, module size, package docstrings, the old paths.

studies -> sim -> control -> generated, and export -> control -> generated: each
subpackage imports (every module of it) with the subpackages it must not use
blocked, and an AST scan of every import statement (function bodies included, which
an import does not run) checks the same rule and that nothing in the repository uses
an old module path.  The old paths themselves still import, with a
DeprecationWarning naming the new module.
"""

from __future__ import annotations

import ast
import importlib.metadata
import os
import re
import subprocess
import sys
import textwrap
import tomllib
from pathlib import Path

import pytest

import runtime
from runtime._moved import MOVED

ROOT = Path(__file__).resolve().parents[1]
RUNTIME = Path(runtime.__file__).resolve().parent
#: Subpackage -> the subpackages (and itself) its modules may import.
ALLOWED = {
    "control": {"control"},
    "sim": {"control", "sim"},
    "studies": {"control", "sim", "studies"},
    "export": {"control", "export"},
}
SUBPACKAGES = tuple(ALLOWED)
#: Modules longer than this must say why in their docstring ("Why this module is long:").
MAX_LINES = 400
LONG_REASON = "Why this module is long:"


def _env() -> dict[str, str]:
    return dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))


def _modules(folder: Path):
    for path in sorted(folder.rglob("*.py")):
        rel = path.relative_to(RUNTIME.parent).with_suffix("")
        parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
        yield path, ".".join(parts)


# --- imports, for real ------------------------------------------------------------------

_CHILD = textwrap.dedent("""
    import importlib, pkgutil, sys, warnings

    package, blocked = sys.argv[1], sys.argv[2].split(",") if sys.argv[2] else []
    blocked += ["sympy", "derive"]

    class Blocker:
        def find_spec(self, name, path=None, target=None):
            if any(name == b or name.startswith(b + ".") for b in blocked):
                raise ImportError(f"{name} is blocked: {package} must not import it")
            return None

    sys.meta_path.insert(0, Blocker())
    warnings.filterwarnings("error", category=DeprecationWarning, module="runtime")
    pkg = importlib.import_module(package)
    names = [package] + [m.name for m in pkgutil.walk_packages(pkg.__path__, package + ".")]
    for name in names:
        importlib.import_module(name)
    from runtime._moved import MOVED
    old = sorted(m for m in MOVED if m in sys.modules)
    assert not old, f"{package} imports old module paths: {old}"
    print(len(names))
""")


@pytest.mark.parametrize("package", SUBPACKAGES)
def test_subpackage_imports_with_the_rooms_above_it_blocked(package):
    blocked = [f"runtime.{p}" for p in SUBPACKAGES if p not in ALLOWED[package]]
    proc = subprocess.run([sys.executable, "-c", _CHILD, f"runtime.{package}", ",".join(blocked)],
                          capture_output=True, text=True, env=_env(), timeout=300, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert int(proc.stdout.split()[-1]) >= 2  # the package and at least one module


def test_runtime_itself_imports_only_the_controller_runtime():
    code = ("import sys, runtime; "
            "print(sorted({m.split('.')[1] for m in sys.modules if m.startswith('runtime.')}))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=_env(), timeout=300, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "['_moved', '_version', 'control']"


# --- imports, statically (function bodies too) ---------------------------------------------


def _imported(tree: ast.AST, module: str, is_package: bool) -> list[tuple[int, str]]:
    """Every module an import statement names, relative imports resolved; for
    ``from X import y`` both X and X.y (y may be a submodule)."""
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = module.split(".")
                anchor = anchor if is_package else anchor[:-1]
                anchor = anchor[:len(anchor) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            out.append((node.lineno, base))
            out += [(node.lineno, f"{base}.{a.name}") for a in node.names]
    return out


def _runtime_room(name: str) -> str | None:
    """The subpackage an imported ``runtime...`` name belongs to (None: not runtime)."""
    parts = name.split(".")
    if parts[0] != "runtime":
        return None
    if len(parts) == 1 or parts[1] not in SUBPACKAGES:
        return "top"
    return parts[1]


def _python_files():
    for folder in ("runtime", "tests", "bench"):
        yield from sorted((ROOT / folder).rglob("*.py"))


def test_no_import_runs_back_up_or_uses_an_old_path():
    bad = []
    for path, module in _modules(RUNTIME):
        tree = ast.parse(path.read_text(), str(path))
        parts = module.split(".")
        room = parts[1] if len(parts) > 1 and parts[1] in SUBPACKAGES else "top"
        allowed = ALLOWED.get(room, {"control"}) | {"top"}
        for line, name in _imported(tree, module, path.name == "__init__.py"):
            target = _runtime_room(name)
            if target is not None and target not in allowed:
                bad.append(f"{path.relative_to(ROOT)}:{line}: {room} imports {name}")
            if name.split(".")[0] in ("sympy", "derive"):
                bad.append(f"{path.relative_to(ROOT)}:{line}: imports {name}")
    assert not bad, "\n".join(bad)


def test_derive_never_imports_the_runtime():
    """Data flows one way: derive/ writes generated/, and never runs the runtime (a
    simulation a report needs is a study in runtime/studies instead)."""
    bad = []
    for path in sorted((ROOT / "derive").rglob("*.py")):
        module = ".".join(path.relative_to(ROOT).with_suffix("").parts)
        tree = ast.parse(path.read_text(), str(path))
        bad += [f"{path.relative_to(ROOT)}:{line}: imports {name}"
                for line, name in _imported(tree, module, path.name == "__init__.py")
                if name.split(".")[0] == "runtime"]
    assert not bad, "\n".join(bad)


def test_nothing_in_the_repository_imports_an_old_module_path():
    bad = []
    for path in _python_files():
        if path == RUNTIME / "_moved.py":
            continue
        tree = ast.parse(path.read_text(), str(path))
        for line, name in _imported(tree, "x", False):
            if name in MOVED:
                bad.append(f"{path.relative_to(ROOT)}:{line}: {name} -> {MOVED[name]}")
    leaves = "|".join(old.split(".")[1] for old in MOVED)
    dotted = re.compile(rf"(?<![\w.])runtime\.({leaves})(?!\w)")
    slashed = re.compile(rf"(?<![\w/])runtime/({leaves})\.py")
    texts = [ROOT / "Makefile", ROOT / "README.md", ROOT / "pyproject.toml",
             *sorted((ROOT / "docs").glob("*.md")), *sorted((ROOT / "scenarios").glob("*.toml"))]
    for path in [*texts, *_python_files()]:
        if path == RUNTIME / "_moved.py" or path == Path(__file__).resolve():
            continue
        for n, line in enumerate(path.read_text().splitlines(), 1):
            for m in [*dotted.finditer(line), *slashed.finditer(line)]:
                bad.append(f"{path.relative_to(ROOT)}:{n}: {m.group(0)} (now "
                           f"{MOVED['runtime.' + m.group(1)]})")
    assert not bad, "\n".join(bad)


# --- size and docstrings ---------------------------------------------------------------------


def test_no_module_is_long_without_saying_why():
    long = []
    for path, _ in _modules(RUNTIME):
        text = path.read_text()
        n = text.count("\n")
        doc = ast.get_docstring(ast.parse(text)) or ""
        if n > MAX_LINES and LONG_REASON not in doc:
            long.append(f"{path.relative_to(ROOT)}: {n} lines")
    assert not long, f"over {MAX_LINES} lines without '{LONG_REASON}' in the docstring: {long}"


def test_every_subpackage_says_what_lives_there_and_what_it_may_import():
    missing = []
    for init in sorted(RUNTIME.glob("*/**/__init__.py")):
        doc = ast.get_docstring(ast.parse(init.read_text())) or ""
        if len(doc) < 100 or "may import" not in doc.lower():
            missing.append(str(init.relative_to(ROOT)))
    assert not missing, f"no docstring saying what lives there and what it may import: {missing}"
    assert all(f"runtime.{name}" in runtime.__doc__ for name in SUBPACKAGES)


def test_the_wheel_ships_every_subpackage_and_c_file():
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    include = cfg["packages"]["find"]["include"]
    assert "runtime" in include and "runtime.*" in include
    data = cfg["package-data"]
    for c_file in sorted(RUNTIME.rglob("*.c")):
        package = ".".join(c_file.parent.parent.relative_to(RUNTIME.parent).parts)
        rel = f"{c_file.parent.name}/*.c"
        assert rel in data.get(package, []), f"{c_file}: not in package-data of {package}"


# --- the old paths ----------------------------------------------------------------------------

_OLD = textwrap.dedent("""
    import importlib, sys, warnings
    warnings.simplefilter("always")
    from runtime._moved import MOVED
    out = []
    for old, new in sorted(MOVED.items()):
        with warnings.catch_warnings(record=True) as w:
            mod = importlib.import_module(old)
        msgs = [x for x in w if issubclass(x.category, DeprecationWarning)
                and "is deprecated: it moved to" in str(x.message)]
        assert len(msgs) == 1, (old, [str(x.message) for x in w])
        assert new in str(msgs[0].message) and old in str(msgs[0].message)
        assert msgs[0].filename == __file__, (old, msgs[0].filename)  # the caller's line
        assert mod is sys.modules[new] and mod.__spec__.name == new, old
    with warnings.catch_warnings(record=True) as w:
        from runtime import paths                       # the from-import form
        import runtime
        build = runtime.build                           # attribute of the package
        from runtime.params import ControllerParams     # a name from an old path
    import runtime.sim.paths, runtime.control.build, runtime.control.params
    assert paths is runtime.sim.paths and build is runtime.control.build
    assert ControllerParams is runtime.control.params.ControllerParams
    print("ok")
""")


def test_old_module_paths_import_the_new_modules_with_a_deprecation_warning(tmp_path):
    script = tmp_path / "old_paths.py"
    script.write_text(_OLD)
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          env=_env(), timeout=300, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.split() == ["ok"]


def test_old_module_path_with_python_m_runs_the_new_entry_point():
    proc = subprocess.run([sys.executable, "-m", "runtime.robustness", "--help"],
                          capture_output=True, text=True, env=_env(), timeout=300, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    assert "usage: python -m runtime.studies.robustness" in proc.stdout
    assert "FutureWarning" in proc.stderr and "python -m runtime.studies.robustness" in proc.stderr


def test_entry_points_keep_working():
    import runtime.sim
    import runtime.sim.cli

    assert runtime.sim.main is runtime.sim.cli.main
    scripts = importlib.metadata.entry_points(group="console_scripts")
    (sim,) = [e for e in scripts if e.name == "nhtrack-sim"]
    assert sim.load() is runtime.sim.cli.main
    for module in ("runtime.sim", "runtime.export", "runtime.studies.robustness",
                   "runtime.studies.montecarlo"):
        proc = subprocess.run([sys.executable, "-m", module, "--help"], capture_output=True,
                              text=True, env=_env(), timeout=300, cwd=ROOT)
        assert proc.returncode == 0 and "usage:" in proc.stdout, (module, proc.stderr)
        assert "Warning" not in proc.stderr, (module, proc.stderr)
