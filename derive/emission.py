"""How the derived functions are emitted: the same values, computed the way an MCU prefers.

Five passes, each optional (``Emission``), all on for the committed ``generated/``:

- ``share_trig`` (derive/trig.py): tan(x) as sin(x)/cos(x) where cos(x) is needed too;
- ``share_reciprocals`` (derive/reciprocals.py): each repeated divisor's reciprocal once;
- ``larger_operand_first`` (derive/c_order.py): the C statements of an SX function in
  Sethi-Ullman evaluation order (fewer temporaries live at once);
- ``hoist_pointer_tests`` (derive/c_postprocess.py): each argument and result pointer
  of the C tested for NULL once, not at every entry;
- ``explicit_spills`` (derive/c_spill.py): the double controller's SX function bodies
  allocated to ``SPILL_REGISTERS`` scalar variables, the rest spilled into a
  ``volatile`` array by the furthest-next-use rule (needs ``hoist_pointer_tests``). The
  float controller and the host-only files (plant, rollout) are left to the compiler:
  on the Cortex-M4F's 32 single registers the pass measured no gain.

The first two rewrite the SX graph before anything is made from it (C, serialized
functions, compiled rollout), in that order, so a new division by cos(x) joins the
shared reciprocal of cos(x). They change how the law rounds (an ulp or two where an
operation was rewritten), not what it computes. The last two change only the C text:
the same statements, in another order and with the pointer tests moved; the last
stores and reloads values it would otherwise have kept in variables (the same values).
What each costs or saves on a Cortex-M: docs/embedded-cost.md (``make mcu-levers``).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from derive.reciprocals import share_reciprocals
from derive.trig import share_trig


@dataclass(frozen=True)
class Emission:
    """Which emission passes run (all on: the committed generated/)."""

    share_trig: bool = True
    share_reciprocals: bool = True
    larger_operand_first: bool = True
    hoist_pointer_tests: bool = True
    explicit_spills: bool = True

    def __post_init__(self) -> None:
        for name in PASSES:
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"Emission.{name}={getattr(self, name)!r}: must be True or "
                                 "False")
        if self.explicit_spills and not self.hoist_pointer_tests:
            raise ValueError("Emission.explicit_spills=True needs hoist_pointer_tests=True "
                             "(derive/c_spill.py reads the hoisted bodies)")

    def graph_passes(self, f: ca.Function) -> ca.Function:
        """``f`` after the passes that rewrite its SX graph."""
        if self.share_trig:
            f = share_trig(f)
        if self.share_reciprocals:
            f = share_reciprocals(f)
        return f

    def c_text(self, spills: bool = False) -> dict[str, bool | int | None]:
        """The keyword arguments of ``c_postprocess.postprocess_c`` for the C passes;
        ``spills``: the file the explicit spills apply to (the double controller)."""
        return {"hoist": self.hoist_pointer_tests,
                "larger_operand_first": self.larger_operand_first,
                "spill_registers": SPILL_REGISTERS if spills and self.explicit_spills
                else None}

    def as_dict(self) -> dict[str, bool]:
        return {name: getattr(self, name) for name in PASSES}


#: The passes, in the order they run.
PASSES = ("share_trig", "share_reciprocals", "larger_operand_first", "hoist_pointer_tests",
          "explicit_spills")
#: Scalar variables of an explicitly spilled body (half of them across a libm call):
#: of 9 to 14 measured, 12 gave the fewest executed instructions on the Cortex-M7 (16
#: double registers: GCC keeps the constants and its own temporaries in the others).
SPILL_REGISTERS = 12
