"""The batch call: N points per call, a status per point (compiled C loop or mapped CasADi)."""

from __future__ import annotations

import ctypes
import dataclasses
from collections.abc import Mapping

import numpy as np

from runtime.control import artifacts, errors
from runtime.control._layout import _CALL_INPUTS, _INF_OK, _LAYOUT, _N_MARGIN, _TS
from runtime.control.params import HFunction


@dataclasses.dataclass(frozen=True, eq=False)
class BatchOutput:
    """Outputs of :meth:`Controller.batch` for N points, with a status per point.

    ``status[i] == 0`` where point ``i`` was evaluated; elsewhere its outputs are
    NaN (or, for ``Status.NONFINITE_OUTPUT``, what the law produced) and
    :meth:`error` / :meth:`message` say why.
    """

    tau: np.ndarray  #: (N, 2)
    est_dot: np.ndarray  #: (N, 4)
    est_next: np.ndarray  #: (N, 4)
    diag: np.ndarray  #: (N, n_diag), columns in manifest order (see :meth:`column`)
    margins: np.ndarray  #: (N, n_margins)
    status: np.ndarray  #: (N,) int32
    inputs: Mapping[str, np.ndarray]  #: the inputs, broadcast to (N, k)

    @property
    def ok(self) -> np.ndarray:
        """Boolean mask of the points evaluated without error."""
        return self.status == errors.Status.OK

    def column(self, name: str) -> np.ndarray:
        """One output entry by name (``"tau1"``, ``"bhat_dot"``, ``"z2"``, ...) for all points."""
        for g in _LAYOUT.outputs:
            if name in g.entries:
                return getattr(self, g.name)[:, g.entries.index(name)]
        raise KeyError(f"{name!r} is not an output entry; known: {_LAYOUT.output_entries}")

    def error(self, i: int) -> errors.ControllerError | None:
        """The error of point ``i``, or None."""
        inputs = {name: arr[i].tolist() for name, arr in self.inputs.items()}
        outputs = np.concatenate([getattr(self, g.name)[i] for g in _LAYOUT.outputs])
        return errors.error_for_status(int(self.status[i]), inputs, self.margins[i].tolist(),
                                       outputs.tolist())

    def message(self, i: int) -> str:
        """Why point ``i`` failed ('' if it did not)."""
        err = self.error(i)
        return "" if err is None else f"{type(err).__name__}: {err}"

    def raise_for_status(self) -> None:
        """Raise the error of the first failed point (its index in the message)."""
        bad = np.flatnonzero(self.status != errors.Status.OK)
        if bad.size:
            i = int(bad[0])
            err = self.error(i)
            raise type(err)(f"point {i} (of {bad.size} failed): {err}") from err


def _batch_compiled(fn, arrays: dict[str, np.ndarray], n: int, threads: int) -> BatchOutput:
    """The compiled batch loop ``fn`` (``nht_batch_<h>``, ctypes) over the prepared inputs."""
    outs = {g.name: np.empty((n, g.size)) for g in _LAYOUT.outputs}
    outs["margins"] = np.empty((n, _N_MARGIN))
    status = np.empty(n, dtype=np.int32)
    in_ptrs = (ctypes.c_void_p * len(_LAYOUT.inputs))(
        *[arrays[g.name].ctypes.data for g in _LAYOUT.inputs])
    strides = (ctypes.c_long * len(_LAYOUT.inputs))(
        *[arrays[g.name].shape[1] if arrays[g.name].ndim == 2 else 0
          for g in _LAYOUT.inputs])
    out_names = [g.name for g in _LAYOUT.outputs] + ["margins"]
    out_ptrs = (ctypes.c_void_p * len(out_names))(*[outs[k].ctypes.data for k in out_names])
    if n:
        fn(n, in_ptrs, strides, out_ptrs, status.ctypes.data, max(1, threads))
    inputs = {g.name: np.broadcast_to(arrays[g.name].reshape(-1, g.size), (n, g.size))
              for g in _LAYOUT.inputs}
    return BatchOutput(**outs, status=status, inputs=inputs)


def _batch_inputs(values) -> tuple[dict[str, np.ndarray], int]:
    """C-contiguous float arrays, (N, k) or (k,) (broadcast), and N."""
    arrays, n = {}, None
    for g, x in zip([*_CALL_INPUTS, _TS], values, strict=True):
        try:
            if np.iscomplexobj(x):  # the cast would drop the imaginary part
                raise TypeError("complex values")
            a = np.ascontiguousarray(x, dtype=float)
        except (TypeError, ValueError, OverflowError) as exc:  # OverflowError: int > 1e308
            raise ValueError(f"{g.name}: must be real numbers ({exc})") from None
        if g.size == 1 and a.ndim == 0:
            a = a.reshape(1)
        elif g.size == 1 and a.ndim == 1 and a.shape[0] != 1:
            a = a.reshape(-1, 1)  # Ts given per point as shape (N,)
        if not (a.shape == (g.size,) or (a.ndim == 2 and a.shape[1] == g.size)):
            raise ValueError(f"{g.name}: shape {a.shape}, expected (N, {g.size}) or "
                             f"({g.size},) ({', '.join(g.entries)})")
        if a.ndim == 2:
            if n is not None and a.shape[0] != n:
                raise ValueError(f"{g.name}: {a.shape[0]} rows, other inputs have {n}")
            n = a.shape[0]
        arrays[g.name] = a
    return arrays, (1 if n is None else n)


def _batch_casadi(h: HFunction, arrays: dict[str, np.ndarray], n: int) -> BatchOutput:
    """The batch guard in numpy around mapped CasADi functions (fall-back backend)."""
    full = {g.name: np.broadcast_to(arrays[g.name].reshape(-1, g.size), (n, g.size))
            for g in _LAYOUT.inputs}
    status = np.zeros(n, dtype=np.int32)
    finite = np.ones(n, dtype=bool)
    for g in _LAYOUT.inputs:
        a, ok = full[g.name], _INF_OK[g.slice]
        finite &= (np.isfinite(a) | (ok & (a == np.inf))).all(axis=1)
    status[~finite] = errors.Status.NONFINITE_INPUT
    with np.errstate(invalid="ignore"):
        status[(status == 0) & ~(full["Ts"][:, 0] >= 0)] = errors.Status.NEGATIVE_TS
    margins = np.full((n, _N_MARGIN), np.nan)
    todo = np.flatnonzero(status == 0)
    if todo.size:
        dom = artifacts.casadi_function(_LAYOUT.domain_function).map(int(todo.size))
        margins[todo] = np.asarray(dom(*[full[g.name][todo].T for g in _LAYOUT.domain_inputs])).T
        first = errors.first_failing_margin(margins[todo])
        status[todo[first >= 0]] = errors.DOMAIN_STATUS_BASE + first[first >= 0]
    outs = {g.name: np.full((n, g.size), np.nan) for g in _LAYOUT.outputs}
    todo = np.flatnonzero(status == 0)
    if todo.size:
        law = artifacts.casadi_function(_LAYOUT.controllers[h.value]).map(int(todo.size))
        res = law(*[full[g.name][todo].T for g in _LAYOUT.inputs])
        for g, r in zip(_LAYOUT.outputs, res, strict=True):
            outs[g.name][todo] = np.asarray(r).T
        bad = np.zeros(todo.size, dtype=bool)
        for g in _LAYOUT.outputs:
            bad |= ~np.isfinite(outs[g.name][todo]).all(axis=1)
        status[todo[bad]] = errors.Status.NONFINITE_OUTPUT
    return BatchOutput(**outs, margins=margins, status=status, inputs=full)

