"""Result of a closed-loop run: time series of every signal, status, metadata; npz/CSV I/O.

Channels (all of length ``len(t)``): the robot state ``x, y, psi, beta, v1, v2``;
the path coordinates ``s, d, theta`` (measured by projection in the world frame,
integrated in the path frame); the estimates ``bhat, chat, what1, what2`` (the offset
estimates are 0 unless the law's gamma_w, w_max are set); the torques
``tau1, tau2`` and ``tau1_avg, tau2_avg``, their mean over the steps since the
previous sample (where the robust term chatters faster than the samples, the
torque that acts on average); the update laws ``bhat_dot, ..., what2_dot``; the
reference ``v1_ref, v1_ref_dot``; the curvature ``curv`` at ``s``; the
non-parametric generalized forces ``tau_dist1, tau_dist2``; and every diagnostic
of the controller by its manifest name (``z2, z3, z4, alpha5, ..., chat_cut``).
In continuous mode the torques and diagnostics are those of the first RK4 stage
of the step that starts at ``t``; in sampled mode, those of the sample at ``t``.

``metadata`` carries the scenario, the parameters, the integration settings,
wall time, step rate and the extrema over *every* step (``extrema``; the
recorded samples may be sparser than the steps).
"""

from __future__ import annotations

import csv
import dataclasses
import enum
import io
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

STATE = ("x", "y", "psi", "beta", "v1", "v2")
PATH_COORDS = ("s", "d", "theta")
ESTIMATES = ("bhat", "chat", "what1", "what2")
INPUTS = ("tau1", "tau2", "tau1_avg", "tau2_avg", "bhat_dot", "chat_dot", "what1_dot",
          "what2_dot", "v1_ref", "v1_ref_dot", "curv", "tau_dist1", "tau_dist2")
#: Channels every result has, before the controller diagnostics.
BASE_CHANNELS = STATE + PATH_COORDS + ESTIMATES + INPUTS


class RunStatus(enum.Enum):
    """How a run ended."""

    COMPLETED = "completed"  #: reached t_final
    END_OF_PATH = "end_of_path"  #: reached the end of an open path
    DOMAIN_ERROR = "domain_error"  #: the controller refused the state (DomainError)
    PROJECTION_ERROR = "projection_error"  #: the pose has no path coordinates
    NONFINITE = "nonfinite"  #: the law overflowed (NonFiniteOutputError)
    #: the variable-step solver could not continue (step-size collapse, repeated Newton
    #: or error-test failures): no result beyond the last accepted sample
    SOLVER_FAILURE = "solver_failure"
    INTERRUPTED = "interrupted"  #: KeyboardInterrupt

    @property
    def ok(self) -> bool:
        return self in (RunStatus.COMPLETED, RunStatus.END_OF_PATH)


#: What each key of ``summary()["timing"]`` measures (wall-clock seconds).
TIMING_KEYS = {
    "solve_s": "the integration: closed loop built or taken from the cache, the solver "
               "(or the RK4 loop), the law on the output grid",
    "refine_peaks_s": "the reference integrator's location of the torque extrema between "
                      "the samples, and the channels",
    "simulate_s": "the whole simulate() call: the controller (and its build cache), every "
                  "attempt of an automatic step, solve_s and refine_peaks_s",
    "figures_s": "the command line only: writing result.npz and the figures",
    "command_s": "the command line only: from its start (imports, scenario) to "
                 "summary.json",
}


def timing(meta: dict) -> dict[str, Any]:
    """``summary()["timing"]`` from a result's metadata (:data:`TIMING_KEYS`)."""
    out: dict[str, Any] = {}
    if meta.get("integrator", {}).get("name", "rk4") == "rk4":
        out["solve_s"] = meta.get("wall_time_s")
    else:  # the engine: wall_time_s includes the peak refinement
        out["solve_s"] = meta.get("simulation_wall_time_s")
        if meta.get("wall_time_s") is not None and out["solve_s"] is not None:
            out["refine_peaks_s"] = meta["wall_time_s"] - out["solve_s"]
    if "simulate_wall_s" in meta:
        out["simulate_s"] = meta["simulate_wall_s"]
    out["steps_per_s"] = meta.get("steps_per_s")
    return out


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, enum.Enum):
        return obj.value
    if isinstance(obj, (np.floating, float)):
        x = float(obj)
        return x if math.isfinite(x) else str(x)
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


@dataclasses.dataclass(eq=False)
class SimResult:
    """Recorded time series of one run.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Sample times [s].
    channels : dict[str, ndarray]
        Every signal by name, each of shape (N,) (see the module docstring).
    status : RunStatus
        How the run ended; ``reason`` says why when it stopped early.
    reason : str
        Empty for a completed run, else the error message (e.g. of the DomainError).
    metadata : dict
        JSON-able: scenario, parameters, dt, steps, wall time, extrema, ...
    """

    t: np.ndarray
    channels: dict[str, np.ndarray]
    status: RunStatus
    reason: str = ""
    metadata: dict[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=float)
        self.status = RunStatus(self.status)
        for name, values in self.channels.items():
            values = np.asarray(values, dtype=float)
            if values.shape != self.t.shape:
                raise ValueError(f"channel {name!r}: shape {values.shape}, t has {self.t.shape}")
            self.channels[name] = values

    def __getitem__(self, name: str) -> np.ndarray:
        if name == "t":
            return self.t
        try:
            return self.channels[name]
        except KeyError:
            raise KeyError(f"{name!r}: no such channel; known: t, "
                           f"{', '.join(self.channels)}") from None

    def __getattr__(self, name: str) -> np.ndarray:
        channels = self.__dict__.get("channels", {})
        if name in channels:
            return channels[name]
        raise AttributeError(name)

    def __len__(self) -> int:
        return len(self.t)

    @property
    def names(self) -> tuple[str, ...]:
        return ("t", *self.channels)

    @property
    def ok(self) -> bool:
        return self.status.ok

    @property
    def v1_error(self) -> np.ndarray:
        """``v1 - v1*`` (the paper's Fig. 4 text)."""
        return self.channels["v1"] - self.channels["v1_ref"]

    def final(self) -> dict[str, float]:
        """Values at the last recorded sample."""
        out = {name: float(v[-1]) for name, v in self.channels.items()} if len(self) else {}
        out["t"] = float(self.t[-1]) if len(self) else math.nan
        if len(self):
            out["v1_error"] = float(self.v1_error[-1])
        return out

    def extremum(self, name: str) -> tuple[float, float]:
        """``(min, max)`` of a channel over every step if tracked, else over the samples."""
        ext = self.metadata.get("extrema", {}).get(name)
        if ext is not None:
            return float(ext[0]), float(ext[1])
        v = self[name]
        if v.size == 0:  # a run that stopped before its first sample
            return math.nan, math.nan
        return float(np.min(v)), float(np.max(v))

    @property
    def resolved(self) -> bool | None:
        """Whether the step resolved the robust term (``metadata["stiffness"]``); None if
        the run could not be assessed (it never left its initial transient)."""
        return self.metadata.get("stiffness", {}).get("resolved")

    def summary(self) -> dict[str, Any]:
        """The figures' numbers: final errors, torque peaks, estimate ranges, timing.

        Works for every run, also one that stopped before its first sample
        (``samples`` = 0, the values NaN, ``status`` and ``reason`` say why).
        """
        f = self.final()
        meta = self.metadata
        rk4 = meta.get("integrator", {}).get("name", "rk4") == "rk4"
        out: dict[str, Any] = {
            "scenario": meta.get("scenario", {}).get("name", ""),
            "status": self.status.value,
            "reason": self.reason,
            "samples": len(self),
            "resolved": self.resolved,
            "t_final": f.get("t", math.nan),
            **({"dt": meta.get("dt")} if rk4 else {}),
            "steps": meta.get("steps"),
            "mode": meta.get("mode"),
            "frame": meta.get("frame"),
            "final": {k: f.get(k, math.nan) for k in ("d", "theta", "beta", "v1_error")},
            "bhat": dict(zip(("min", "max"), self.extremum("bhat"), strict=True)),
            "chat": dict(zip(("min", "max"), self.extremum("chat"), strict=True)),
            "tau_max_abs": [max(abs(x) for x in self.extremum(n)) for n in ("tau1", "tau2")],
            "tau_avg_max_abs": [float(np.max(np.abs(self[n]))) if len(self) else math.nan
                                for n in ("tau1_avg", "tau2_avg")],
            "timing": timing(meta),
            "stiffness": meta.get("stiffness", {}),
            "path": meta.get("path", {}),
            "integrator": meta.get("integrator", {}),
        }
        if "step_selection" in meta:
            out["step_selection"] = meta["step_selection"]
        if meta.get("peaks"):
            out["tau_peaks"] = meta["peaks"]
        bounds = meta.get("estimate_bounds")
        if bounds:
            out["bhat"]["interval"], out["chat"]["interval"] = bounds
        return _jsonable(out)

    # --- I/O ----------------------------------------------------------------------

    def save(self, file: str | Path) -> Path:
        """Write ``.npz`` (arrays + JSON metadata) or ``.csv`` (header lines + columns)."""
        file = Path(file)
        if file.suffix == ".npz":
            header = json.dumps({"status": self.status.value, "reason": self.reason,
                                 "metadata": _jsonable(self.metadata),
                                 "channels": list(self.channels)})
            np.savez_compressed(file, t=self.t, header=np.array(header),
                                **{f"ch_{k}": v for k, v in self.channels.items()})
        elif file.suffix == ".csv":
            with open(file, "w", newline="", encoding="utf-8") as f:
                f.write(f"# status: {self.status.value}\n")
                f.write(f"# reason: {json.dumps(self.reason)}\n")
                f.write(f"# metadata: {json.dumps(_jsonable(self.metadata))}\n")
                w = csv.writer(f)
                w.writerow(self.names)
                data = np.column_stack([self.t, *self.channels.values()])
                for row in data:
                    w.writerow([repr(float(x)) for x in row])
        else:
            raise ValueError(f"{file}: unknown format {file.suffix!r}; use .npz or .csv")
        return file

    @classmethod
    def load(cls, file: str | Path) -> SimResult:
        """Read what :meth:`save` wrote (by suffix)."""
        file = Path(file)
        if file.suffix == ".npz":
            with np.load(file, allow_pickle=False) as z:
                header = json.loads(str(z["header"]))
                channels = {k: z[f"ch_{k}"] for k in header["channels"]}
                t = z["t"]
            return cls(t, channels, RunStatus(header["status"]), header["reason"],
                       header["metadata"])
        if file.suffix == ".csv":
            text = file.read_text(encoding="utf-8")
            lines = text.splitlines()
            head = {}
            for line in lines[:3]:
                key, _, value = line[2:].partition(": ")
                head[key] = value
            rows = list(csv.reader(io.StringIO("\n".join(lines[3:]))))
            names, body = rows[0], np.array(rows[1:], dtype=float).reshape(-1, len(rows[0]))
            return cls(body[:, 0], {n: body[:, i] for i, n in enumerate(names) if i},
                       RunStatus(head["status"]), json.loads(head["reason"]),
                       json.loads(head["metadata"]))
        raise ValueError(f"{file}: unknown format {file.suffix!r}; use .npz or .csv")
