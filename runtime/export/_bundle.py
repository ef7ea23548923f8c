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
  need ``arm-none-eabi-gcc``), and refreshed by ``make -C DIR check``.  Without the ARM
  tools it keeps the committed reference figures (flash, RAM, stack, instructions per
  step, rendered into the template by ``make docs`` from ``results/mcu.json``),
  labelled as reference.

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
    "arm/startup.c", "arm/mps2.ld", "arm/probe.c", "arm/bench.c",
    "tools/compare.awk", "tools/stack.awk", "tools/sizes.awk", "tools/figure_row.awk",
    "tools/fill_readme.awk", "tools/trace_mix.awk", "tools/bench_table.awk",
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
        "/* What produced the generated C (reported by nhtrack_build_config()). */",
        f"#define NHTRACK_DERIVE_SHA256 {_c_string(man['derive_source_sha256'][:16])}",
        f"#define NHTRACK_CASADI_VERSION {_c_string(man['versions']['casadi'])}",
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
    lines += [
        "/* X(INDEX, STRICT) for every margin, in order (nhtrack.c checks them unrolled). */",
        "#define NHTRACK_MARGIN_LIST(X) \\",
        *[f"    X({c_ident(m['name'])}, {1 if m['strict'] else 0}) \\" for m in margins],
    ]
    lines[-1] = lines[-1][:-2]
    diag = next(b for b in law["outputs"] if b["name"] == "diag")["entries"]
    if any(not re.fullmatch(r"[A-Za-z_]\w*", e) for e in diag):
        raise ExportError(f"diag entries {diag} are not all C identifiers")
    lines += [
        "",
        "/* X(field, INDEX) for every diag entry, in order: nhtrack_diagnostics has one",
        " * field per entry at its index (nhtrack.c asserts it, field by field). */",
        "#define NHTRACK_DIAG_LIST(X) \\",
        *[f"    X({e}, {c_ident(e)}) \\" for e in diag],
    ]
    lines[-1] = lines[-1][:-2]
    lines += ["", "#endif /* NHTRACK_LAYOUT_H */", ""]
    return "\n".join(lines)


# ---------------------------------------------------------------- nhtrack_params.h

#: The C API's per-parameter rules and docs (one line per p entry).
PARAMS_SPEC = EMBEDDED_DIR / "params.def"
#: Rule of params.def -> (token of NHTRACK_PARAM_LIST, text in the struct's comments).
PARAM_RULES = {">0": ("POSITIVE", "> 0"), ">=0": ("NONNEGATIVE", ">= 0"),
               "real": ("REAL", "finite"), "[0,1]": ("UNIT", "in [0, 1]"),
               ">0|inf": ("POSITIVE_OR_INF", "> 0, +inf = off")}


def read_params_spec(text: str) -> dict[str, dict]:
    """``params.def`` as name -> {rule, paper, unit, description}, in file order."""
    spec = {}
    for no, line in enumerate(text.splitlines(), 1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        fields = line.split(None, 4)
        if len(fields) != 5 or fields[1] not in PARAM_RULES:
            raise ExportError(f"params.def line {no}: want 'name rule paper unit description' "
                              f"with a rule of {sorted(PARAM_RULES)}: {line!r}")
        name, rule, paper, unit, desc = fields
        try:
            value = float(paper)
        except ValueError:
            raise ExportError(f"params.def line {no}: paper value {paper!r} is not a number"
                              ) from None
        spec[name] = {"rule": rule, "paper": value, "unit": unit, "description": desc}
    return spec


def _c_real_literal(x: float) -> str:
    if x == float("inf"):
        return "(nhtrack_real)INFINITY"
    return f"(nhtrack_real){x!r}"


def params_header(man: dict, spec: dict[str, dict]) -> str:
    """Text of ``nhtrack_params.h``: the struct, its X-macro list and the paper preset."""
    names = list(man["params"])
    missing = [n for n in names if n not in spec]
    stale = [n for n in spec if n not in names]
    if missing or stale:
        raise ExportError(f"generated/manifest.json params without a line in {PARAMS_SPEC.name}: "
                          f"{missing}; lines without a p entry: {stale} (add or remove them "
                          "in embedded/params.def)")
    width = max(len(n) for n in names)
    lines = [
        f"/* {man['_stamp']} */",
        "/* nhtrack_params.h: written by `python -m runtime.export` from",
        " * generated/manifest.json and embedded/params.def. DO NOT EDIT: run `make c-export`.",
        " * Included by nhtrack.h (after nhtrack_real). */",
        "#ifndef NHTRACK_PARAMS_H",
        "#define NHTRACK_PARAMS_H",
        "",
        "#include <math.h> /* INFINITY: a limit that is off */",
        "",
        "/** Gains and known bounds (paper, Sections III-V), in the order of the generated",
        " *  p vector. Check with nhtrack_validate() or nhtrack_configure(). */",
        "typedef struct nhtrack_params {",
    ]
    for n in names:
        e = spec[n]
        unit = "" if e["unit"] == "-" else f" [{e['unit']}]"
        lines.append(f"    nhtrack_real {n};{' ' * (width - len(n))} /**< {e['description']}"
                     f"{unit}; {PARAM_RULES[e['rule']][1]} */")
    lines += [
        "} nhtrack_params;",
        "",
        "/* X(field, INDEX, RULE) for every field, in p order: p[NHTRACK_P_<INDEX>] = field;",
        " * RULE is the per-field rule of nhtrack_validate (NHTRACK_RULE_<RULE>). */",
        "#define NHTRACK_PARAM_LIST(X) \\",
    ]
    lines += [f"    X({n}, {c_ident(n)}, {PARAM_RULES[spec[n]['rule']][0]}) \\" for n in names]
    lines[-1] = lines[-1][:-2]
    lines += [
        "",
        "/* The paper's Section V parameters (runtime ControllerParams.paper()):",
        " *   nhtrack_params prm = NHTRACK_PARAMS_PAPER; */",
        "#define NHTRACK_PARAMS_PAPER { \\",
    ]
    lines += [f"    {_c_real_literal(spec[n]['paper'])}, /* {n} */ \\" for n in names]
    lines[-1] = lines[-1].replace(", /*", "  /*", 1)
    lines.append("}")
    lines += ["", "#endif /* NHTRACK_PARAMS_H */", ""]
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
    (dest / "nhtrack_params.h").write_text(
        params_header(man, read_params_spec(PARAMS_SPEC.read_text())))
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
    if shutil.which("arm-none-eabi-gcc") is not None:
        # This export's own flash/RAM/stack rows are in the figures block now.
        readme = dest / "README.md"
        readme.write_text(drop_block(readme.read_text(), REFERENCE_BLOCK))


#: The README's committed reference figures, kept when this export could not measure.
REFERENCE_BLOCK = "reference-figures"


def drop_block(text: str, tag: str) -> str:
    """``text`` without the lines from ``<!-- tag:begin -->`` to ``<!-- tag:end -->``."""
    begin, end = f"<!-- {tag}:begin -->", f"<!-- {tag}:end -->"
    if begin not in text:
        return text
    a, b = text.index(begin), text.index(end) + len(end)
    return text[:a].rstrip("\n") + "\n\n" + text[b:].lstrip("\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m runtime.export", description=__doc__.split(
        "\n\n")[0].replace("``", ""), formatter_class=argparse.RawDescriptionHelpFormatter)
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

