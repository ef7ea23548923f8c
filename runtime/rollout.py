"""The compiled closed-loop rollout: a whole fixed-step trajectory in one C call.

``generated/nhtrack_rollout.c`` (from ``derive/rollout.py``) holds one RK4 step
of the true robot in the path frame (``plant_path``) under the controller, in
two schemes:

* :attr:`Scheme.ZOH` (sampled data, a robot with a 1/dt control rate): the
  controller runs once per step with ``Ts = dt``, the torques are held over the
  step, the estimates advance by ``est_next`` (update law plus projection);
* :attr:`Scheme.CONTINUOUS`: the controller at every RK4 stage (``Ts = 0``), the
  estimates integrated in the RK4 state and clamped onto their sets after the
  step.  The robust term makes this loop stiff (gain ``chi^2 / delta2`` inside
  its boundary layer): on the paper's scenario RK4 diverges at dt = 1 ms and
  needs dt <= 1e-4 s (``docs/performance.md``).

A hand-written C loop (``runtime/csrc/nhtrack_rollout_driver.c``) calls the
step function with preallocated arrays: the step of state k writes state k+1
directly into the trajectory, and the loop stops at the first state outside the
controller's domain (reported by margin name and time) or at the first
non-finite result, never returning NaN silently.

The controller sees :class:`runtime.params.ControllerParams` only; the true robot
(:class:`runtime.plant.RobotParams`) enters the plant alone.  The path is the
closed-form curvature family of the generated step,
``curv(s) = k0 + a sin(2 pi s / wavelength)`` (:class:`CurvatureFamily`), which
covers :class:`~runtime.paths.Circle`, :class:`~runtime.paths.StraightLine`
and :class:`~runtime.paths.SinusoidalCurvature`.
"""

from __future__ import annotations

import ctypes
import dataclasses
import enum
import math
import os
import threading
import warnings
from collections.abc import Sequence
from importlib import resources

import numpy as np

from runtime import paths
from runtime.control import artifacts, build, errors
from runtime.control.controller import Backend
from runtime.control.params import ControllerParams
from runtime.plant import RobotParams

#: State of the rollout (``derive.rollout.STATE``; tests check they agree).
STATE = ("s", "d", "theta", "beta", "v1", "v2", "bhat", "chat")
ROLLOUT_SOURCE = "nhtrack_rollout.c"
DRIVER_SOURCE = "nhtrack_rollout_driver.c"
_N_X = len(STATE)


class Scheme(enum.Enum):
    """How the controller is applied within a step; values name the step function."""

    ZOH = "rollout_step_zoh"  #: sampled data: once per step, torques held
    CONTINUOUS = "rollout_step"  #: at every RK4 stage, estimates in the RK4 state

    @property
    def code(self) -> int:
        """The driver's scheme argument."""
        return 1 if self is Scheme.ZOH else 0


def _finite(name: str, value, positive: bool = False) -> float:
    if isinstance(value, bool):
        raise ValueError(f"{name}={value!r}: must be a real number")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}={value!r}: must be a real number") from None
    if not math.isfinite(x) or (positive and not x > 0):
        raise ValueError(f"{name}={value!r}: must be finite" + (" and > 0" if positive else ""))
    return x


def _vector(name: str, value, n: int) -> tuple[float, ...]:
    try:
        items = tuple(value)
    except TypeError:
        raise ValueError(f"{name}={value!r}: must be a sequence of {n} numbers") from None
    if len(items) != n:
        raise ValueError(f"{name}={value!r}: must have {n} entries")
    return tuple(_finite(f"{name}[{i}]", x) for i, x in enumerate(items))


@dataclasses.dataclass(frozen=True, kw_only=True)
class CurvatureFamily:
    """Path curvature ``curv(s) = k0 + a sin(2 pi s / wavelength)`` of the compiled step.

    Parameters
    ----------
    k0 : float
        Constant part [1/m] (``1/radius`` for a ccw circle, 0 for a line).
    a : float
        Amplitude of the sinusoidal part [1/m] (default 0).
    wavelength : float
        Period in s [m], > 0 (default 1; irrelevant when ``a = 0``).
    """

    k0: float
    a: float = 0.0
    wavelength: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "k0", _finite("k0", self.k0))
        object.__setattr__(self, "a", _finite("a", self.a))
        object.__setattr__(self, "wavelength",
                           _finite("wavelength", self.wavelength, positive=True))

    @classmethod
    def from_path(cls, path: paths.Path) -> CurvatureFamily:
        """The family member of a Circle, StraightLine or SinusoidalCurvature.

        Raises ``ValueError`` for other paths (their curvature has no closed form
        in this family: use the Python loop of ``runtime.simulate``).
        """
        if isinstance(path, paths.Circle):
            return cls(k0=(1.0 if path.ccw else -1.0) / path.radius)
        if isinstance(path, paths.StraightLine):
            return cls(k0=0.0)
        if isinstance(path, paths.SinusoidalCurvature):
            return cls(k0=0.0, a=path.amplitude, wavelength=path.wavelength)
        raise ValueError(f"path={path!r}: the compiled rollout takes a Circle, StraightLine "
                         "or SinusoidalCurvature (curv = k0 + a sin(2 pi s / wavelength))")

    def as_vector(self) -> np.ndarray:
        """The step's ``path_coef`` input ``(k0, a, lambda)``."""
        return np.array([self.k0, self.a, self.wavelength])

    @property
    def max_abs(self) -> float:
        """``max |curv|``."""
        return abs(self.k0) + abs(self.a)


@dataclasses.dataclass(frozen=True, kw_only=True)
class RolloutCase:
    """One closed-loop run: controller, true robot, path, initial state, horizon.

    Parameters
    ----------
    controller : ControllerParams
        What the controller knows (gains, bounds).
    robot : RobotParams
        The true robot (flat ground: ``slope = 0``, the path-frame model has no heading).
    path : CurvatureFamily
        The reference path's curvature.
    q0 : (s, d, theta, beta)
        Initial path coordinates and steering angle.
    v0 : (v1, v2)
        Initial velocities.
    est0 : (bhat, chat)
        Initial estimates of b = 1/l and c = 1/r.
    v1_ref : float
        Constant speed reference v1* [m/s] (its derivative is 0).
    dt : float
        Step [s], > 0 (the control period for ZOH).
    t_final : float
        Horizon [s], > 0, a whole number of steps (to 1e-9 relative).
    scheme : Scheme
        ``ZOH`` (default) or ``CONTINUOUS``.
    """

    controller: ControllerParams
    robot: RobotParams
    path: CurvatureFamily
    q0: tuple[float, float, float, float]
    v0: tuple[float, float]
    est0: tuple[float, float]
    v1_ref: float
    dt: float
    t_final: float
    scheme: Scheme = Scheme.ZOH

    def __post_init__(self) -> None:
        for name, cls in (("controller", ControllerParams), ("robot", RobotParams),
                          ("path", CurvatureFamily), ("scheme", Scheme)):
            if not isinstance(getattr(self, name), cls):
                raise ValueError(f"{name}={getattr(self, name)!r}: must be a {cls.__name__}")
        if self.robot.slope != 0.0:
            raise ValueError(f"robot.slope={self.robot.slope!r}: the path-frame rollout "
                             "supports flat ground only (slope = 0)")
        for name, n in (("q0", 4), ("v0", 2), ("est0", 2)):
            object.__setattr__(self, name, _vector(name, getattr(self, name), n))
        for name in ("v1_ref", "dt", "t_final"):
            object.__setattr__(self, name, _finite(name, getattr(self, name), positive=True))
        n = self.t_final / self.dt
        if abs(n - round(n)) > 1e-9 * max(1.0, n):
            raise ValueError(f"t_final={self.t_final!r}: must be a whole number of steps "
                             f"dt={self.dt!r} (t_final/dt = {n!r})")

    @property
    def n_steps(self) -> int:
        return int(round(self.t_final / self.dt))

    @property
    def x0(self) -> np.ndarray:
        """Initial rollout state ``(q0, v0, est0)``."""
        return np.array([*self.q0, *self.v0, *self.est0])

    @classmethod
    def from_scenario(cls, scenario) -> RolloutCase:
        """The case of a :class:`runtime.scenario.Scenario` the compiled loop can run.

        It must use h = tan, a constant speed, no disturbance or friction, a
        Circle/StraightLine/SinusoidalCurvature path, initial path coordinates
        ``q`` and, in sampled mode, ``Ts == dt``; the run is in the path frame
        (``runtime.simulate`` with ``frame = path`` is the same loop in Python).
        """
        from runtime.control.params import HFunction
        from runtime.scenario import Mode

        sc, integ = scenario, scenario.integration
        why = []
        if sc.h is not HFunction.TAN:
            why.append("h must be tan")
        if not sc.speed.is_constant:
            why.append("the speed must be constant")
        if sc.disturbance is not None or sc.friction is not None:
            why.append("no disturbance or friction")
        if sc.initial.q is None:
            why.append("the initial state must be given as q")
        if integ.mode is Mode.SAMPLED and abs(integ.Ts - integ.dt) > 1e-12 * integ.dt:
            why.append("Ts must equal dt")
        if why:
            raise ValueError(f"scenario {sc.name!r} is not a compiled-rollout case: "
                             + "; ".join(why))
        return cls(controller=sc.controller, robot=sc.robot,
                   path=CurvatureFamily.from_path(sc.path.path), q0=sc.initial.q,
                   v0=sc.initial.v, est0=(sc.bhat0, sc.chat0), v1_ref=sc.speed(0.0)[0],
                   dt=integ.dt, t_final=integ.dt * integ.steps,
                   scheme=Scheme.ZOH if integ.mode is Mode.SAMPLED else Scheme.CONTINUOUS)

    @classmethod
    def paper(cls, *, scheme: Scheme = Scheme.ZOH, dt: float = 1e-3,
              t_final: float = 20.0, robot: RobotParams | None = None) -> RolloutCase:
        """Section V: ccw circle R = 5 m, v1* = 3 m/s, q(0) = (0, 1, -0.7328, -0.041),
        v(0) = 0, bhat(0) = 0.91, chat(0) = 2, the paper's gains and true robot."""
        return cls(controller=ControllerParams.paper(),
                   robot=RobotParams.paper() if robot is None else robot,
                   path=CurvatureFamily(k0=1 / 5.0), q0=(0.0, 1.0, -0.7328, -0.041),
                   v0=(0.0, 0.0), est0=(0.91, 2.0), v1_ref=3.0, dt=dt, t_final=t_final,
                   scheme=scheme)


@dataclasses.dataclass(frozen=True)
class DomainExit:
    """Why a rollout stopped early."""

    reason: str  #: margin name (manifest ``domain_margins``) or ``"nonfinite"``
    condition: str  #: the failed condition, e.g. ``"|beta| < pi/2"``
    time: float  #: time of the offending state (or of the step that overflowed)
    step: int
    margin: float  #: value of the failed margin (NaN for ``"nonfinite"``)

    def __str__(self) -> str:
        if self.reason == "nonfinite":
            return f"non-finite state or torque in the step at t = {self.time:.6g} s"
        return (f"left the domain at t = {self.time:.6g} s: {self.condition} fails "
                f"(margin {self.reason} = {self.margin:.6g})")


@dataclasses.dataclass(frozen=True, eq=False)
class RolloutResult:
    """Trajectory of one rollout; arrays cover the states that were reached.

    ``state[k]`` is the state at ``t[k]``; ``tau[k]`` and ``diag`` rows are the
    torques and diagnostics of the step from ``t[k]`` (one row fewer);
    ``margins[k]`` the domain margins at ``state[k]``.
    """

    case: RolloutCase
    t: np.ndarray  #: (n+1,)
    state: np.ndarray  #: (n+1, 8), columns :data:`STATE`
    tau: np.ndarray  #: (n, 2)
    margins: np.ndarray  #: (n+1, n_margins), manifest order
    diag: np.ndarray | None  #: (n, n_diag), manifest order, if requested
    exit: DomainExit | None  #: None if the run reached t_final inside the domain

    @property
    def completed(self) -> bool:
        return self.exit is None

    def __getitem__(self, name: str) -> np.ndarray:
        """A state column (``"d"``, ``"bhat"``, ...), ``"tau1"``/``"tau2"`` or a diagnostic."""
        if name in STATE:
            return self.state[:, STATE.index(name)]
        if name in ("tau1", "tau2"):
            return self.tau[:, int(name[-1]) - 1]
        diag_names = artifacts.manifest()["diag"]
        if name in diag_names:
            if self.diag is None:
                raise KeyError(f"{name!r}: run with diag=True to record diagnostics")
            return self.diag[:, diag_names.index(name)]
        margins = [m.name for m in artifacts.layout().margins]
        if name in margins:
            return self.margins[:, margins.index(name)]
        raise KeyError(f"{name!r}: not a state, torque, diagnostic or margin name")


class _Driver:
    """The loaded rollout library (ctypes; the call releases the GIL)."""

    def __init__(self, lib: build.Library):
        self.library = lib
        cdll = ctypes.CDLL(str(lib.path))
        vp, c_long = ctypes.c_void_p, ctypes.c_long
        self.run = cdll.nht_rollout_run
        self.run.argtypes = [ctypes.c_int, c_long, vp, vp, vp, vp, vp, ctypes.c_double,
                             vp, vp, vp, vp, vp, vp]
        self.run.restype = ctypes.c_int
        sizes = (c_long * 10)()
        funcs = artifacts.manifest()["functions"]
        for scheme in Scheme:
            cdll.nht_rollout_sizes(scheme.code, sizes)
            spec = funcs[scheme.value]
            want = [e["size"] for e in spec["inputs"]] + [e["size"] for e in spec["outputs"]]
            if list(sizes) != want:
                raise build.BuildError(f"{lib.path}: {scheme.value} has sizes {list(sizes)}, "
                                       f"the manifest says {want}: run `make derive`")


def rollout_sources() -> build.Sources:
    """The generated rollout step and the hand-written driver loop, as a build unit."""
    header = ROLLOUT_SOURCE.replace(".c", ".h")
    files = {name: artifacts.read_bytes(name) for name in (ROLLOUT_SOURCE, header)}
    files[DRIVER_SOURCE] = resources.files("runtime").joinpath("csrc", DRIVER_SOURCE).read_bytes()
    return build.Sources(files, (ROLLOUT_SOURCE, DRIVER_SOURCE))


_DRIVERS: dict[tuple[str, str], _Driver] = {}
_LOCK = threading.Lock()


def load_driver(cache_dir: str | os.PathLike | None = None) -> _Driver:
    """Build (or find) and load the compiled rollout; raises ``build.BuildError``."""
    root = str(build.cache_root(cache_dir).resolve())
    memo = (root, os.environ.get("CC", ""))
    with _LOCK:
        if memo not in _DRIVERS:
            lib = build.ensure_library(root, sources=rollout_sources())
            try:
                _DRIVERS[memo] = _Driver(lib)
            except OSError:
                _DRIVERS[memo] = _Driver(build.ensure_library(root, force=True,
                                                              sources=rollout_sources()))
        return _DRIVERS[memo]


_STRICT = np.array([m.strict for m in artifacts.layout().margins], dtype=np.intc)
_N_MARGIN = len(_STRICT)
_N_DIAG = len(artifacts.manifest()["diag"])


def _exit_for(status: int, step: int, case: RolloutCase, margins: np.ndarray
              ) -> DomainExit | None:
    if status == errors.Status.OK:
        return None
    t = step * case.dt
    if status == errors.Status.NONFINITE_OUTPUT:
        return DomainExit("nonfinite", "finite state and torques", t, step, math.nan)
    k = status - errors.DOMAIN_STATUS_BASE
    lay = artifacts.layout()
    if not 0 <= k < len(lay.margins):
        raise build.BuildError(f"rollout driver returned unknown status {status}")
    mg = lay.margins[k]
    return DomainExit(mg.name, mg.condition, t, step, float(margins[step, k]))


class Workspace:
    """Trajectory arrays reused across runs (grown on demand, never shrunk).

    Fresh multi-megabyte arrays cost page faults on first touch, and threads
    that fault concurrently serialize on the process's memory map: reusing one
    workspace per thread keeps a batch of runs on both cores.
    """

    def __init__(self) -> None:
        self._n = -1
        self._diag = False
        self._arrays: tuple[np.ndarray, ...] = ()

    def arrays(self, n: int, diag: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                   np.ndarray | None]:
        """``(states, tau, margins, diag or None)`` with room for ``n`` steps."""
        if n > self._n or (diag and not self._diag):
            self._n, self._diag = max(n, self._n), diag or self._diag
            m = self._n
            self._arrays = (np.empty((m + 1, _N_X)), np.empty((m, 2)),
                            np.empty((m + 1, _N_MARGIN)),
                            np.empty((m, _N_DIAG)) if self._diag else None)
        xs, tau, margins, dg = self._arrays
        return xs[:n + 1], tau[:n], margins[:n + 1], (dg[:n] if diag else None)


class CompiledRollout:
    """Runs :class:`RolloutCase` s through the compiled loop (one library per process).

    Parameters
    ----------
    backend : Backend
        ``AUTO`` (default): compiled, or the serialized CasADi step in a Python
        loop after a ``RuntimeWarning`` (about 100x slower) if no compiler works;
        ``COMPILED`` raises ``BuildError`` instead; ``CASADI`` uses the Python
        loop without a warning (a reference for tests).
    cache_dir : path, optional
        Build cache (default that of :mod:`runtime.build`).

    Thread-safe: concurrent :meth:`run` calls use separate arrays.
    """

    def __init__(self, *, backend: Backend = Backend.AUTO,
                 cache_dir: str | os.PathLike | None = None):
        if not isinstance(backend, Backend):
            raise ValueError(f"backend={backend!r}: must be one of {[str(b) for b in Backend]}")
        self._driver: _Driver | None = None
        if backend is not Backend.CASADI:
            try:
                self._driver = load_driver(cache_dir)
            except build.BuildError as exc:
                if backend is Backend.COMPILED:
                    raise
                warnings.warn(f"nhtrack: cannot compile the rollout ({exc}); running the "
                              "serialized CasADi step in a Python loop, about 100x slower. "
                              "Install a C compiler (gcc) or set CC.", RuntimeWarning,
                              stacklevel=2)

    @property
    def backend(self) -> Backend:
        return Backend.CASADI if self._driver is None else Backend.COMPILED

    def run(self, case: RolloutCase, *, diag: bool = False,
            workspace: Workspace | None = None) -> RolloutResult:
        """Integrate ``case`` to ``t_final`` or to its first domain exit.

        Parameters
        ----------
        case : RolloutCase
        diag : bool
            Also record the controller's diagnostics at each step (slightly slower).
        workspace : Workspace, optional
            Reuse these arrays instead of allocating new ones: the result's
            arrays are then views into it, overwritten by the next run that uses
            it (for loops that keep only summaries, see ``runtime.montecarlo``).
        """
        if not isinstance(case, RolloutCase):
            raise ValueError(f"case={case!r}: must be a RolloutCase")
        n = case.n_steps
        if workspace is None:
            workspace = Workspace()
        xs, tau, margins, dg = workspace.arrays(n, diag)
        inputs = [case.x0, case.controller.to_vector(), case.robot.as_vector(),
                  case.path.as_vector(), np.array([case.v1_ref, 0.0])]
        if self._driver is None:
            status, done = _run_casadi(case, inputs, xs, tau, margins, dg)
        else:
            done_c = ctypes.c_long(0)
            status = self._driver.run(
                case.scheme.code, n, *[a.ctypes.data for a in inputs], case.dt,
                _STRICT.ctypes.data, xs.ctypes.data, tau.ctypes.data, margins.ctypes.data,
                None if dg is None else dg.ctypes.data, ctypes.byref(done_c))
            done = done_c.value
            if status < 0:
                raise build.BuildError("rollout driver: the step needs more work space than "
                                       "the driver provides (NHT_MAX_WORK)")
        exit_ = _exit_for(status, done, case, margins)
        return RolloutResult(case=case, t=np.arange(done + 1) * case.dt, state=xs[:done + 1],
                             tau=tau[:done], margins=margins[:done + 1],
                             diag=None if dg is None else dg[:done], exit=exit_)


def _run_casadi(case: RolloutCase, inputs: Sequence[np.ndarray], xs: np.ndarray,
                tau: np.ndarray, margins: np.ndarray, dg: np.ndarray | None
                ) -> tuple[int, int]:
    """The driver's loop in Python around the serialized step (fall-back and reference)."""
    fn = artifacts.casadi_function(case.scheme.value)
    buf, trigger = fn.buffer()
    x = np.array(inputs[0])
    dt = np.array([case.dt])
    for i, a in enumerate([x, *inputs[1:], dt]):
        buf.set_arg(i, memoryview(a))
    outs = [np.empty(fn.numel_out(i)) for i in range(fn.n_out())]
    for i, a in enumerate(outs):
        buf.set_res(i, memoryview(a))
    xs[0] = x
    for k in range(case.n_steps + 1):
        x[:] = xs[k]
        trigger()
        margins[k] = outs[2]
        first = int(errors.first_failing_margin(outs[2][None, :])[0])
        if first >= 0:
            return errors.DOMAIN_STATUS_BASE + first, k
        if k == case.n_steps:
            break
        if not (np.isfinite(outs[0]).all() and np.isfinite(outs[1]).all()):
            return errors.Status.NONFINITE_OUTPUT, k
        xs[k + 1], tau[k] = outs[0], outs[1]
        if dg is not None:
            dg[k] = outs[3]
    return errors.Status.OK, case.n_steps


_DEFAULT: dict[Backend, CompiledRollout] = {}


def rollout(case: RolloutCase, *, diag: bool = False, backend: Backend = Backend.AUTO
            ) -> RolloutResult:
    """Run one case with a shared :class:`CompiledRollout` (see :meth:`CompiledRollout.run`)."""
    with _LOCK:
        if backend not in _DEFAULT:
            _DEFAULT[backend] = CompiledRollout(backend=backend)
        runner = _DEFAULT[backend]
    return runner.run(case, diag=diag)
