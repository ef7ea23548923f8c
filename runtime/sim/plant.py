"""The true robot of the simulations: parameters and the compiled plant functions.

The plant is derived in ``derive/plant.py`` (see ``docs/plant.md``) and emitted
as ``generated/nhtrack_plant.c``; this module compiles that file into the same
build cache as the controller (:func:`runtime.control.build.ensure_library`) and calls
it through ``casadi.external`` + ``Function.buffer()`` on preallocated arrays.

:class:`RobotParams` is what the *simulator* knows about the robot.  The
controller never sees it: it only gets :class:`runtime.control.params.ControllerParams`
(the bounds ``l_min, l_max, r_min, r_max`` and the bound functions).
"""

from __future__ import annotations

import dataclasses
import math
import os
import threading
import warnings
from collections.abc import Sequence

import casadi as ca
import numpy as np

from runtime.control import artifacts, build
from runtime.control.controller import Backend

#: Order of the ``theta_plant`` input of the generated plant functions
#: (``derive.plant.THETA_PLANT_NAMES``; ``tests/test_sim_plant.py`` checks they agree).
THETA_PLANT = ("m", "I", "I_s", "l", "r", "slope")
PLANT_SOURCE = "nhtrack_plant.c"
WORLD, PATH, MATRICES = "plant_world", "plant_path", "plant_matrices"
#: Steering inertia [kg m^2] when none is given: a thin disc of 1.25 kg and radius
#: 0.4 m about its diameter (docs/plant.md); the paper gives no value.
DEFAULT_STEERING_INERTIA = 0.05


@dataclasses.dataclass(frozen=True, kw_only=True)
class RobotParams:
    """True physical parameters of the car-like robot (unknown to the controller).

    Parameters
    ----------
    m : float
        Body mass at P [kg], > 0.
    I : float
        Yaw inertia about P [kg m^2], > 0.
    l : float
        Wheelbase |PF| [m], > 0.
    r : float
        Radius of the driving (front) wheel [m], > 0.
    I_s : float
        Steering inertia about the vertical steering axis [kg m^2], > 0
        (default 0.05, see :data:`DEFAULT_STEERING_INERTIA`).
    slope : float
        Ground inclination along world x [rad], in (-pi/2, pi/2); default 0, the
        paper's horizontal plane.
    """

    m: float
    I: float
    l: float
    r: float
    I_s: float = DEFAULT_STEERING_INERTIA
    slope: float = 0.0

    def __post_init__(self) -> None:
        for name in THETA_PLANT:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"{name}={value!r}: must be a real number")
            object.__setattr__(self, name, float(value))
        for name in ("m", "I", "l", "r", "I_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name}={value!r}: must be finite and > 0")
        if not (math.isfinite(self.slope) and abs(self.slope) < math.pi / 2):
            raise ValueError(f"slope={self.slope!r}: must be in (-pi/2, pi/2) rad")

    @classmethod
    def paper(cls) -> RobotParams:
        """Section V: m = 1, I = 1, l = 1.3, r = 0.4 (and I_s = 0.05, flat ground)."""
        return cls(m=1.0, I=1.0, l=1.3, r=0.4)

    def as_vector(self) -> np.ndarray:
        """The ``theta_plant`` input, ordered as :data:`THETA_PLANT`."""
        return np.array([getattr(self, name) for name in THETA_PLANT], dtype=float)


def plant_sources() -> build.Sources:
    """The generated plant C file and its header, as a build unit."""
    header = PLANT_SOURCE.replace(".c", ".h")
    files = {name: artifacts.read_bytes(name) for name in (PLANT_SOURCE, header)}
    return build.Sources(files, (PLANT_SOURCE,))


_LIBS: dict[tuple[str, str], build.Library] = {}
_LOCK = threading.Lock()


def plant_library(cache_dir: str | os.PathLike | None = None) -> build.Library:
    """Build (or find) the compiled plant in the build cache.

    Raises
    ------
    runtime.control.build.BuildError
        No compiler or a failed compilation.
    """
    root = str(build.cache_root(cache_dir).resolve())
    memo = (root, os.environ.get("CC", ""))
    with _LOCK:
        if memo not in _LIBS:
            _LIBS[memo] = build.ensure_library(root, sources=plant_sources())
        return _LIBS[memo]


class FunctionKernel:
    """One generated function bound once to preallocated arrays.

    ``inputs[i]`` / ``outputs[j]`` are 1-D float arrays (also by name through
    :meth:`__getitem__`); write inputs in place, call :attr:`run`, read outputs
    in place.  ``memoryview(kernel["x"])`` gives element access as Python floats
    at ~25 ns, the fast path of the simulation loops.
    """

    __slots__ = ("name", "run", "inputs", "outputs", "_by_name", "_buf")

    def __init__(self, function: ca.Function, bind: dict[str, np.ndarray] | None = None):
        bind = {} if bind is None else bind
        self.name = function.name()
        self.inputs = [self._array(bind.get(function.name_in(i)), function.numel_in(i), 0.0)
                       for i in range(function.n_in())]
        self.outputs = [self._array(bind.get(function.name_out(i)), function.numel_out(i),
                                    np.nan) for i in range(function.n_out())]
        self._by_name = {function.name_in(i): a for i, a in enumerate(self.inputs)}
        self._by_name.update({function.name_out(i): a for i, a in enumerate(self.outputs)})
        self._buf, self.run = function.buffer()
        for i, a in enumerate(self.inputs):
            self._buf.set_arg(i, memoryview(a))
        for i, a in enumerate(self.outputs):
            self._buf.set_res(i, memoryview(a))

    @staticmethod
    def _array(given: np.ndarray | None, size: int, fill: float) -> np.ndarray:
        if given is None:
            return np.full(size, fill)
        if not (isinstance(given, np.ndarray) and given.dtype == np.float64
                and given.shape == (size,) and given.flags.c_contiguous):
            raise ValueError(f"bound array: must be a contiguous float64 array of shape ({size},)")
        return given

    def __getitem__(self, name: str) -> np.ndarray:
        return self._by_name[name]


class Plant:
    """The true robot: world-frame and path-frame dynamics with given parameters.

    Parameters
    ----------
    robot : RobotParams
        The true parameters.
    backend : runtime.control.controller.Backend
        ``AUTO`` (default): the compiled plant, or the serialized CasADi
        functions after a ``RuntimeWarning`` if it cannot be built; ``COMPILED``
        raises instead; ``CASADI`` uses the serialized functions.
    cache_dir : path, optional
        Build cache (default that of :mod:`runtime.control.build`).
    """

    def __init__(self, robot: RobotParams, *, backend: Backend = Backend.AUTO,
                 cache_dir: str | os.PathLike | None = None):
        if not isinstance(robot, RobotParams):
            raise ValueError(f"robot={robot!r}: must be a RobotParams")
        if not isinstance(backend, Backend):
            raise ValueError(f"backend={backend!r}: must be one of {[str(b) for b in Backend]}")
        self.robot = robot
        self.theta = robot.as_vector()
        self.theta.flags.writeable = False
        self._library: build.Library | None = None
        if backend is not Backend.CASADI:
            try:
                self._library = plant_library(cache_dir)
            except build.BuildError as exc:
                if backend is Backend.COMPILED:
                    raise
                warnings.warn(f"nhtrack: cannot compile the plant ({exc}); using the "
                              "serialized CasADi functions, several times slower per call. "
                              "Install a C compiler (gcc) or set CC.",
                              RuntimeWarning, stacklevel=2)
        self._functions: dict[str, ca.Function] = {}
        self._world = self.kernel(WORLD)
        self._path = self.kernel(PATH)
        self._matrices = self.kernel(MATRICES)

    @property
    def backend(self) -> Backend:
        return Backend.CASADI if self._library is None else Backend.COMPILED

    def function(self, name: str) -> ca.Function:
        """The CasADi function ``name`` (external on the compiled library, or SX)."""
        if name not in self._functions:
            if self._library is None:
                self._functions[name] = artifacts.casadi_function(name)
            else:
                self._functions[name] = ca.external(name, str(self._library.path))
        return self._functions[name]

    def kernel(self, name: str, bind: dict[str, np.ndarray] | None = None) -> FunctionKernel:
        """A new :class:`FunctionKernel` of ``plant_world``, ``plant_path`` or
        ``plant_matrices`` with ``theta_plant`` filled in (read-only).

        ``bind`` maps input/output names to existing arrays to use instead of new
        ones, e.g. ``{"tau": controller_kernel.tau}``: the plant then reads the
        torques where the controller writes them.
        """
        k = FunctionKernel(self.function(name), bind)
        k["theta_plant"][:] = self.theta
        k["theta_plant"].flags.writeable = False
        return k

    def world(self, x: Sequence[float], tau: Sequence[float],
              tau_dist: Sequence[float] = (0.0, 0.0)) -> np.ndarray:
        """``xdot`` of the world-frame state ``x = (x, y, psi, beta, v1, v2)``."""
        k = self._world
        k["x"][:], k["tau"][:], k["tau_dist"][:] = x, tau, tau_dist
        k.run()
        return k["xdot"].copy()

    def path(self, q: Sequence[float], v: Sequence[float], tau: Sequence[float],
             curv: float, tau_dist: Sequence[float] = (0.0, 0.0)
             ) -> tuple[np.ndarray, np.ndarray]:
        """``(qdot, vdot)`` of model (1)-(2) in path coordinates (flat ground only)."""
        if self.robot.slope != 0.0:
            raise ValueError(f"slope={self.robot.slope!r}: the path-frame model has no world "
                             "heading and supports flat ground only (slope = 0)")
        k = self._path
        k["q"][:], k["v"][:], k["tau"][:], k["tau_dist"][:] = q, v, tau, tau_dist
        k["curv"][0] = curv
        k.run()
        return k["qdot"].copy(), k["vdot"].copy()

    def matrices(self, pose: Sequence[float], v: Sequence[float]
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``M, C`` (2x2), ``G`` (2,), ``B`` (2x2) of (2) at the world pose (x, y, psi, beta)."""
        k = self._matrices
        k["q_world"][:], k["v"][:] = pose, v
        k.run()
        # CasADi stores matrices column-major.
        return (k["M"].reshape(2, 2, order="F").copy(), k["C"].reshape(2, 2, order="F").copy(),
                k["G"].copy(), k["B"].reshape(2, 2, order="F").copy())

    def kinetic_energy(self, beta: float, v: Sequence[float]) -> float:
        """``1/2 v^T M(beta) v``."""
        M = self.matrices((0.0, 0.0, 0.0, beta), v)[0]
        v = np.asarray(v, dtype=float)
        return 0.5 * float(v @ M @ v)
