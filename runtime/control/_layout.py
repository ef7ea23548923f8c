"""The manifest's controller layout as the constants of the Python call paths.

Sizes, offsets and ``struct`` formats shared by :mod:`._kernel`, :mod:`._batch`
and :mod:`.controller`; computed once from :func:`runtime.control.artifacts.layout`.
"""

from __future__ import annotations

import struct

import numpy as np

from runtime.control import artifacts

_LAYOUT = artifacts.layout()
_N_OUT = _LAYOUT.n_out
_N_MARGIN = len(_LAYOUT.margins)
_P = _LAYOUT.input("p")
_TS = _LAYOUT.input("Ts")
#: Inputs given per call (all but p and Ts); artifacts checks they come first.
_CALL_INPUTS = tuple(g for g in _LAYOUT.inputs if g.name not in ("p", "Ts"))
_N_CALL = sum(g.size for g in _CALL_INPUTS)
_CALL_SIZES = tuple(g.size for g in _CALL_INPUTS)
_PACK_CALL = struct.Struct(f"={_N_CALL}d")
_PACK_TS = struct.Struct("=d")
_TS_BYTE_OFFSET = 8 * _TS.offset
#: Input entries that may be +inf (the limit parameters), as a mask of the input array.
_INF_OK = np.array(_LAYOUT.inf_ok)
_UNPACK_OUT = struct.Struct(f"={_N_OUT + _N_MARGIN + 1}d")
