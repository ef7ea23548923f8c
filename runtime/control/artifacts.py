"""The derivation's artifacts as ``runtime`` sees them: manifest, C source, CasADi functions.

Everything is read from the installed ``generated`` package through
:mod:`importlib.resources`, never through source-tree paths, so a plain
``pip install .`` works.  Sizes, entry names and orders come from
``manifest.json`` only: :class:`Layout` is the single place that turns the
manifest into offsets, and every other module of ``runtime`` asks it.
"""

from __future__ import annotations

import dataclasses
import functools
import json
from importlib import resources

import casadi as ca

PACKAGE = "generated"
MANIFEST = "manifest.json"
FUNCTIONS = "functions.casadi.json"

# Names of the input/output groups the runtime API is built on.  The manifest
# must provide them (checked by :func:`layout`); everything else it says is read.
CONTROLLER_INPUTS = ("q", "v", "est", "ref", "path", "p", "Ts")
CONTROLLER_OUTPUTS = ("tau", "est_dot", "est_next", "diag")
#: Parameters that may be +inf ("no limit"): the law handles them (min/max and
#: comparisons only), so the guard accepts +inf there and only there.
PARAMS_MAY_BE_INF = ("tau_max1", "tau_max2", "tau_plausible")


class ManifestError(RuntimeError):
    """``generated/manifest.json`` disagrees with what the runtime needs."""


@dataclasses.dataclass(frozen=True)
class Group:
    """One input or output of a generated function: a dense column vector."""

    name: str
    size: int
    entries: tuple[str, ...]
    offset: int  # position of the first entry in the concatenation of all groups

    @property
    def slice(self) -> slice:
        return slice(self.offset, self.offset + self.size)


@dataclasses.dataclass(frozen=True)
class Margin:
    """One domain condition: valid iff ``margin > 0`` (strict) or ``>= 0``."""

    name: str
    condition: str
    strict: bool


def _groups(specs: list[dict]) -> tuple[Group, ...]:
    groups, offset = [], 0
    for spec in specs:
        size = int(spec["size"])
        entries = tuple(spec.get("entries", ()))
        if entries and len(entries) != size:
            raise ManifestError(f"group {spec['name']!r}: {len(entries)} entries for size {size}")
        groups.append(Group(spec["name"], size, entries, offset))
        offset += size
    return tuple(groups)


@dataclasses.dataclass(frozen=True)
class Layout:
    """Inputs, outputs, parameters and domain margins of the controller functions.

    All controller functions (one per h choice) share this layout; :func:`layout`
    checks that they do.
    """

    controllers: dict[str, str]  # h choice ("tan", "identity") -> C / CasADi function name
    domain_function: str
    inputs: tuple[Group, ...]
    outputs: tuple[Group, ...]
    domain_inputs: tuple[Group, ...]
    params: tuple[str, ...]
    margins: tuple[Margin, ...]
    bound_param_defaults: dict[str, float]
    #: Named points of the law: variant name -> run-time parameter values by name.
    law_variants: dict[str, dict[str, float]]
    stamp: str

    def input(self, name: str) -> Group:
        return next(g for g in self.inputs if g.name == name)

    def output(self, name: str) -> Group:
        return next(g for g in self.outputs if g.name == name)

    @property
    def n_in(self) -> int:
        """Total number of input entries (all groups concatenated)."""
        return sum(g.size for g in self.inputs)

    @property
    def n_out(self) -> int:
        return sum(g.size for g in self.outputs)

    @property
    def output_entries(self) -> tuple[str, ...]:
        return tuple(e for g in self.outputs for e in g.entries)

    @property
    def inf_ok(self) -> tuple[bool, ...]:
        """Per input entry (all groups concatenated): may it be +inf (see
        :data:`PARAMS_MAY_BE_INF`)?  Every other entry must be finite."""
        return tuple(g.name == "p" and self.params[i] in PARAMS_MAY_BE_INF
                     for g in self.inputs for i in range(g.size))

    @property
    def domain_arg_map(self) -> tuple[int, ...]:
        """For each domain-function input, the index of the same controller input."""
        names = [g.name for g in self.inputs]
        return tuple(names.index(g.name) for g in self.domain_inputs)


@functools.cache
def manifest() -> dict:
    """The parsed ``generated/manifest.json``."""
    return json.loads(resources.files(PACKAGE).joinpath(MANIFEST).read_text(encoding="utf-8"))


@functools.cache
def layout() -> Layout:
    """The controller layout described by the manifest, checked for consistency."""
    m = manifest()
    try:
        controllers = dict(m["controllers"])
        funcs = m["functions"]
        first = funcs[next(iter(controllers.values()))]
        inputs, outputs = _groups(first["inputs"]), _groups(first["outputs"])
        for name in controllers.values():
            if (_groups(funcs[name]["inputs"]), _groups(funcs[name]["outputs"])) != (
                    inputs, outputs):
                raise ManifestError(f"{name}: inputs/outputs differ from the other controllers")
        domain = funcs[m["domain_function"]]
        domain_inputs = _groups(domain["inputs"])
        (margin_group,) = _groups(domain["outputs"])
        margins = tuple(Margin(d["name"], d["condition"], bool(d["strict"]))
                        for d in m["domain_margins"])
        lay = Layout(controllers=controllers, domain_function=m["domain_function"],
                     inputs=inputs, outputs=outputs, domain_inputs=domain_inputs,
                     params=tuple(m["params"]), margins=margins,
                     bound_param_defaults={k: float(v)
                                           for k, v in m["bound_param_defaults"].items()},
                     law_variants={k: {n: float(x) for n, x in v.items()}
                                   for k, v in m["law_variants"].items()},
                     stamp=m.get("_stamp", ""))
    except (KeyError, TypeError, ValueError, StopIteration) as exc:
        raise ManifestError(f"generated/{MANIFEST} is not usable ({exc!r}): "
                            "run `make derive`") from exc
    names = [g.name for g in lay.inputs]
    if tuple(names) != CONTROLLER_INPUTS or tuple(g.name for g in lay.outputs) != (
            CONTROLLER_OUTPUTS):
        raise ManifestError(f"controller inputs {names} / outputs "
                            f"{[g.name for g in lay.outputs]}: expected {CONTROLLER_INPUTS} -> "
                            f"{CONTROLLER_OUTPUTS}")
    if margin_group.entries != tuple(mg.name for mg in margins):
        raise ManifestError("domain function outputs and domain_margins disagree")
    if lay.input("p").entries != lay.params:
        raise ManifestError("input p entries and params disagree")
    for variant, values in lay.law_variants.items():
        unknown = sorted(set(values) - set(lay.params))
        if unknown:
            raise ManifestError(f"law variant {variant!r} sets {unknown}, which are not params")
    for g in lay.domain_inputs:
        if g.name not in names or lay.input(g.name).size != g.size:
            raise ManifestError(f"domain input {g.name!r} is not a controller input")
    return lay


def read_bytes(filename: str) -> bytes:
    """Bytes of one file of the ``generated`` package (C source, header)."""
    return resources.files(PACKAGE).joinpath(filename).read_bytes()


def c_source_name(function: str) -> str:
    """The generated C file that defines ``function`` (from the manifest)."""
    return manifest()["functions"][function]["c_file"]


@functools.cache
def _serialized_functions() -> dict[str, str]:
    text = resources.files(PACKAGE).joinpath(FUNCTIONS).read_text(encoding="utf-8")
    return json.loads(text)["functions"]


@functools.cache
def casadi_function(name: str) -> ca.Function:
    """A generated function deserialized from ``functions.casadi.json`` (an SX function)."""
    return ca.Function.deserialize(_serialized_functions()[name])


def serialized_function(name: str) -> str:
    """The serialized text of one generated function (what a build cache key hashes)."""
    return _serialized_functions()[name]
