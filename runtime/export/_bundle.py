"""``python -m runtime.export --dest DIR``: write the embedded C bundle (``make c-export``).

The bundle is self-contained and needs no Python to build: the generated controller
C (double and float), the plant C of the example closed loop, the hand-written API
and example from ``embedded/``, a Makefile for the host and two Cortex-M targets,
and a README for firmware engineers.

Two files are written here rather than copied:

- ``nhtrack_layout.h``: index constants of every input, output, parameter, diagnostic
  and domain margin, taken from ``generated/manifest.json``. The API code indexes the
  generated vectors only through them, so a change in the derivation that reorders
  or renames an entry is a compile error in the bundle, not a silent mix-up.
- ``README.md`` from ``embedded/README.md.in``; its figures section is filled by
  ``make -C DIR figures`` (run here when a host C compiler is found; the ARM rows
  need ``arm-none-eabi-gcc``), and refreshed by ``make -C DIR check``.

Reads only files: no SymPy, no derivation.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

import generated

GENERATED_DIR = Path(generated.__file__).resolve().parent
EMBEDDED_DIR = Path(__file__).resolve().parents[2] / "embedded"

#: Files copied from embedded/ (relative paths are kept).
EMBEDDED_FILES = (
    "nhtrack.h", "nhtrack.c", "main.c", "Makefile",
    "arm/startup.c", "arm/mps2.ld", "arm/probe.c",
    "tools/compare.awk", "tools/stack.awk", "tools/sizes.awk", "tools/figure_row.awk",
    "tools/fill_readme.awk",
    "fuzz/fuzz_nhtrack.c", "fuzz/fuzz_nhtrack.h", "fuzz/standalone.c",
)
#: Controller functions the API needs, and the plant function of the example.
CONTROLLER, CONTROLLER_LIN, DOMAIN, PLANT = (
    "nhtrack_controller", "nhtrack_controller_lin", "nhtrack_controller_domain", "plant_path")


class ExportError(RuntimeError):
    """The generated artifacts do not have the layout the bundle's C API expects."""


def c_ident(name: str) -> str:
    """``I_max`` -> ``I_MAX``: a manifest entry name as a C macro suffix."""
    ident = re.sub(r"[^0-9A-Za-z]+", "_", name).upper()
    if not re.fullmatch(r"[A-Z_][A-Z0-9_]*", ident):
        raise ExportError(f"manifest name {name!r} is not usable as a C identifier")
    return ident


def _c_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _md_cell(text: str) -> str:
    """Text for a Markdown table cell: |d| would end the cell."""
    return text.replace("|", "\\|")


def _block_defines(prefix: str, entries: Sequence[dict], kind: str) -> list[str]:
    """Index and size macros of the inputs (or outputs) of one generated function."""
    lines = [f"#define {prefix}N_{kind} {len(entries)}"]
    for i, e in enumerate(entries):
        lines.append(f"#define {prefix}{kind}_{c_ident(e['name'])} {i}")
    return lines


def layout_header(man: dict) -> str:
    """Text of ``nhtrack_layout.h`` for the manifest ``man``."""
    fns = man["functions"]
    for name in (CONTROLLER, CONTROLLER_LIN, DOMAIN, PLANT):
        if name not in fns:
            raise ExportError(f"generated/manifest.json has no function {name!r}; "
                              "run `make derive`")
    law = fns[CONTROLLER]
    for key in ("inputs", "outputs"):
        if fns[CONTROLLER_LIN][key] != law[key]:
            raise ExportError(f"{CONTROLLER} and {CONTROLLER_LIN} differ in their {key}: "
                              "the API serves both with one layout")
    lines = [
        f"/* {man['_stamp']} */",
        "/* nhtrack_layout.h: written by `python -m runtime.export` from",
        " * generated/manifest.json. DO NOT EDIT: run `make c-export` to regenerate. */",
        "#ifndef NHTRACK_LAYOUT_H",
        "#define NHTRACK_LAYOUT_H",
        "",
        f"/* Inputs and outputs of {CONTROLLER} (and {CONTROLLER_LIN}). */",
        *_block_defines("NHTRACK_", law["inputs"], "IN"),
        *_block_defines("NHTRACK_", law["outputs"], "OUT"),
        "",
        "/* Size of each block and index of each entry within it. */",
    ]
    seen: set[str] = set()
    for block in law["inputs"] + law["outputs"]:
        bname = c_ident(block["name"])
        entries = block.get("entries")
        if entries is None or len(entries) != block["size"]:
            raise ExportError(f"{CONTROLLER} block {block['name']!r} lacks entry names")
        lines.append(f"#define NHTRACK_SIZE_{bname} {block['size']}")
        for i, entry in enumerate(entries):
            macro = f"NHTRACK_{bname}_{c_ident(entry)}"
            if macro in seen:
                raise ExportError(f"two manifest entries map to the macro {macro}")
            seen.add(macro)
            lines.append(f"#define {macro} {i}")
    by_name = {b["name"]: b for b in law["inputs"]}
    if by_name.get("p", {}).get("entries") != man["params"]:
        raise ExportError("the p input of the controller does not follow manifest 'params'")
    dom = fns[DOMAIN]
    for block in dom["inputs"]:
        if block != by_name.get(block["name"]):
            raise ExportError(f"{DOMAIN} input {block['name']!r} differs from the controller's")
    margins = man["domain_margins"]
    if [m["name"] for m in margins] != dom["outputs"][0]["entries"]:
        raise ExportError("manifest 'domain_margins' and the domain function's output differ")
    lines += [
        "",
        f"/* Inputs of {DOMAIN}; its one output is the margin vector. */",
        *_block_defines("NHTRACK_DOMAIN_", dom["inputs"], "IN"),
        "",
        "/* Domain margins: condition i holds iff margin[i] > 0 (strict) or >= 0. */",
        f"#define NHTRACK_N_MARGINS {len(margins)}",
    ]
    for i, m in enumerate(margins):
        lines.append(f"#define NHTRACK_MARGIN_{c_ident(m['name'])} {i} /* {m['condition']} */")
    strict = ", ".join("1" if m["strict"] else "0" for m in margins)
    lines.append(f"#define NHTRACK_MARGIN_STRICT_INIT {{{strict}}}")
    violated = ", ".join(_c_string(m["condition"] + " violated") for m in margins)
    lines.append(f"#define NHTRACK_MARGIN_VIOLATED_INIT {{{violated}}}")
    lines += ["", "#endif /* NHTRACK_LAYOUT_H */", ""]
    return "\n".join(lines)


def _generated_files(man: dict) -> list[str]:
    files = {fns["c_file"] for name, fns in man["functions"].items()
             if name in (CONTROLLER, DOMAIN, PLANT)}
    sp = man.get("single_precision")
    if not sp:
        raise ExportError("generated/manifest.json has no 'single_precision' entry: "
                          "run `make derive`")
    files.add(sp["c_file"])
    out = []
    for c in sorted(files):
        out += [c, c[:-2] + ".h"]
    return out


def export(dest: Path, measure: bool = True, generated_dir: Path = GENERATED_DIR) -> Path:
    """Write the bundle into ``dest`` (created; files from a previous export replaced).

    ``generated_dir`` is the derivation output to bundle (default: the committed
    ``generated/``); ``measure`` runs ``make figures`` in the bundle.
    """
    generated_dir = Path(generated_dir)
    man = json.loads((generated_dir / "manifest.json").read_text())
    if not EMBEDDED_DIR.is_dir():
        raise ExportError(f"{EMBEDDED_DIR} not found: runtime.export needs a source checkout")
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    for rel in EMBEDDED_FILES:
        target = dest / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(EMBEDDED_DIR / rel, target)
    for name in _generated_files(man):
        shutil.copyfile(generated_dir / name, dest / name)
    (dest / "nhtrack_layout.h").write_text(layout_header(man))
    readme = (EMBEDDED_DIR / "README.md.in").read_text()
    readme = readme.replace("@STAMP@", man["_stamp"])
    readme = readme.replace("@PARAMS@", ", ".join(man["params"]))
    readme = readme.replace("@MARGINS@", "\n".join(
        f"| {i + 1} | `NHTRACK_ERR_{c_ident(m['name'])}` | {_md_cell(m['condition'])} "
        f"| {'> 0' if m['strict'] else '>= 0'} |"
        for i, m in enumerate(man["domain_margins"])))
    (dest / "README.md").write_text(readme)
    if measure:
        _measure(dest)
    return dest


def _measure(dest: Path) -> None:
    """Fill the README figures with ``make figures`` when the tools are there."""
    if shutil.which("make") is None or shutil.which("cc") is None:
        print("export: `make` or `cc` not found: the README has no figures; "
              f"run `make -C {dest} figures` where they are installed", file=sys.stderr)
        return
    if shutil.which("arm-none-eabi-gcc") is None:
        print("export: arm-none-eabi-gcc not found: no flash/RAM/stack figures "
              "(apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi)", file=sys.stderr)
    proc = subprocess.run(["make", "-s", "-C", str(dest), "figures"], text=True,
                          capture_output=True)
    sys.stdout.write(proc.stdout)
    if proc.returncode != 0:
        sys.stderr.write(proc.stderr)
        raise ExportError(f"`make -C {dest} figures` failed (exit {proc.returncode})")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m runtime.export", description=__doc__.split(
        "\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dest", type=Path, default=Path("out/embedded"),
                    help="bundle directory (default: out/embedded)")
    ap.add_argument("--generated", type=Path, default=GENERATED_DIR,
                    help="derivation output to bundle (default: the generated package)")
    ap.add_argument("--no-measure", action="store_true",
                    help="do not run `make figures` in the bundle")
    args = ap.parse_args(argv)
    try:
        dest = export(args.dest, measure=not args.no_measure, generated_dir=args.generated)
    except ExportError as exc:
        print(f"export: {exc}", file=sys.stderr)
        return 1
    print(f"export: wrote {dest}/")
    return 0

