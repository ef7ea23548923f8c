"""The closed loop of a scenario as CasADi functions: controller + plant + path + speed.

Everything comes from the generated functions (``generated/functions.casadi.json``):
the controller for the scenario's ``h`` (``nhtrack_controller`` / ``_lin``), whose
``est_dot`` output is the update laws (10), (14) in the sliding (Filippov) form of
the projection, and ``plant_path`` / ``plant_world``.  Here they are composed with
the parts of the scenario that have a closed form in CasADi: the curvature of the
path and its three derivatives at ``s`` (circle, line, sinusoidal; a table path's
interval polynomials, :func:`table_jet`), the speed reference ``v1*(t)``, the
disturbance ``d(t)`` and the friction ``f(v)``.

**Structure and parameters.** The composition depends on the scenario only through
its :class:`Structure` (frame, law, the form of the path, the speed profile's kind,
whether there is a disturbance and a friction); every number (gains, bounds, robot,
path, speed and force parameters) enters through one parameter vector ``p``
(:func:`parameters`, laid out by :class:`ParameterLayout`), and a table path's
interval polynomial through two more inputs, the row ``c_0..c_7`` of the interval and
its abscissa ``sref``.  So one compiled library per structure
(:mod:`._compiled`) serves every scenario and Monte Carlo run of it; the SX virtual
machine (:mod:`._casadi`) folds the numbers in.

Path frame: the state is ``q, v, est`` of the generated controller's manifest
(``s, d, theta, beta, v1, v2, bhat, chat, what1, what2`` today), model (1)-(2).  World frame:
``x, y, psi``, then the rest of ``q``, ``v`` and ``est``, with ``(s, d, theta)`` the
*exact* projection of the pose on the path in closed form (circle: polar angle and
radius; line: dot products), so the controller sees what a perfect localisation
system would give; ``s`` is only needed through ``curv(s)``, constant on both, so
the branch cut of the polar angle never enters the dynamics.  The sinusoidal path
has no closed-form projection (its position is a quadrature): its world frame runs
in the RK4 loop, and the path frame is the reference (docs/simulation.md, "World
frame").

The estimates reach the law clamped onto their intervals: the sliding form keeps
the exact solution inside, but an integrator's iterate may overshoot a bound by
the tolerance, and the clamped value is what the guarded C law would require.
An estimate whose box is a single point (the offset estimates what_i of every law
but the offset-free one: w_max_i = 0) is constant and is not integrated: the law
gets that point. So the other laws integrate the state they did before the offset
estimates existed, and CVODES takes the same steps (its error norm averages over
the state's entries).
"""

from __future__ import annotations

import dataclasses
import functools
import threading

import casadi as ca
import numpy as np

from runtime.control import artifacts
from runtime.sim import paths
from runtime.sim.engine._geometry import (
    PATH_SIZE,
    TABLE_COLUMNS,
    PathForm,
    Unsupported,
    analytic_jet,
    path_values,
    polynomial_jet,
    project,
    table_row,
)
from runtime.sim.engine._terms import (
    DISTURBANCE_SIZE,
    FRICTION_SIZE,
    SPEED_SIZE,
    disturbance_values,
    friction_values,
    generalized_forces,
    speed_reference,
    speed_values,
)
from runtime.sim.scenario import Frame, Scenario, SpeedKind

_LAYOUT = artifacts.layout()
_Q, _V, _EST = (_LAYOUT.input(name) for name in ("q", "v", "est"))
#: State names per frame (the order of the integrated vector), from the manifest.
PATH_STATE = (*_Q.entries, *_V.entries, *_EST.entries)
WORLD_STATE = ("x", "y", "psi", *_Q.entries[3:], *_V.entries, *_EST.entries)


def unsupported(sc: Scenario) -> str | None:
    """Why the engine cannot run ``sc`` (None if it can)."""
    path = sc.path.path
    if isinstance(path, paths.TabulatedPath):
        if sc.integration.frame is Frame.WORLD:
            return (f"a {type(path).__name__}'s projection (Newton on the table) has no "
                    "CasADi form: run it in the path frame, the reference")
    elif not isinstance(path, (paths.Circle, paths.StraightLine, paths.SinusoidalCurvature)):
        return (f"a {type(path).__name__} has no closed-form curvature in CasADi "
                "(circle, line, sinusoidal and table paths: CSV, SplinePath, TabulatedPath)")
    if sc.integration.frame is Frame.WORLD and isinstance(path, paths.SinusoidalCurvature):
        return ("the sinusoidal path has no closed-form projection (world frame): run it in "
                "the path frame, the reference (docs/simulation.md)")
    if sc.integration.frame is Frame.PATH and sc.robot.slope != 0.0:
        return "the path-frame model supports flat ground only"
    for name in ("noise", "saturation"):  # sections that act in the Python loop only
        if getattr(sc, name, None) is not None:
            return f"[{name}] acts on the law in the Python loop"
    return None


@dataclasses.dataclass(frozen=True)
class Structure:
    """What the composed closed loop's expression depends on (the numbers do not).

    Attributes
    ----------
    frame : Frame
    law : str
        The generated controller function (``nhtrack_controller`` / ``_lin``).
    path : PathForm
    speed : SpeedKind
    disturbance, friction : bool
        Whether the scenario has a ``[disturbance]`` / ``[friction]`` section.
    moving : tuple of bool
        Per estimate (manifest order), whether it is integrated: False where its
        projection box is a point (``ControllerParams.estimate_box``), so it is constant.
    """

    frame: Frame
    law: str
    path: PathForm
    speed: SpeedKind
    disturbance: bool
    friction: bool
    moving: tuple[bool, ...] = (True,) * _EST.size

    @classmethod
    def of(cls, sc: Scenario) -> Structure:
        why = unsupported(sc)
        if why is not None:
            raise Unsupported(why)
        path = sc.path.path
        if sc.integration.frame is Frame.WORLD:
            form = PathForm.WORLD_CIRCLE if isinstance(path, paths.Circle) else PathForm.WORLD_LINE
        else:
            form = PathForm.TABLE if isinstance(path, paths.TabulatedPath) else PathForm.ANALYTIC
        lo, hi = sc.controller.estimate_box
        return cls(sc.integration.frame, _LAYOUT.controllers[sc.h.value], form, sc.speed.kind,
                   sc.disturbance is not None, sc.friction is not None,
                   tuple(bool(a < b) for a, b in zip(lo, hi, strict=True)))

    @property
    def table(self) -> bool:
        return self.path is PathForm.TABLE

    @property
    def state(self) -> tuple[str, ...]:
        """The integrated state: the frame's, without the estimates that do not move."""
        full = PATH_STATE if self.frame is Frame.PATH else WORLD_STATE
        fixed = {e for e, m in zip(_EST.entries, self.moving, strict=True) if not m}
        return tuple(name for name in full if name not in fixed)

    @property
    def tag(self) -> str:
        """A short name of the structure (for file and function names)."""
        fixed = "".join(str(i) for i, m in enumerate(self.moving) if not m)
        return "_".join([self.frame.value, self.law, self.path.value, self.speed.value]
                        + (["dist"] if self.disturbance else [])
                        + (["fric"] if self.friction else [])
                        + ([f"fixed{fixed}"] if fixed else []))


@dataclasses.dataclass(frozen=True)
class ParameterLayout:
    """The segments of the parameter vector ``p`` of one structure, in order."""

    segments: tuple[tuple[str, int], ...]

    @classmethod
    def of(cls, st: Structure) -> ParameterLayout:
        seg = [("p", _LAYOUT.input("p").size), ("est_bounds", 2 * _EST.size),
               ("theta_plant", artifacts.casadi_function("plant_path").numel_in(5)),
               ("path", PATH_SIZE[st.path]), ("speed", SPEED_SIZE[st.speed])]
        if st.disturbance:
            seg.append(("disturbance", DISTURBANCE_SIZE))
        if st.friction:
            seg.append(("friction", FRICTION_SIZE))
        return cls(tuple(seg))

    @property
    def size(self) -> int:
        return sum(n for _, n in self.segments)

    def split(self, p):
        """``{segment: slice of p}`` (numpy arrays or CasADi symbols)."""
        out, k = {}, 0
        for name, n in self.segments:
            out[name] = p[k:k + n]
            k += n
        return out


def parameters(sc: Scenario, st: Structure | None = None) -> np.ndarray:
    """The parameter vector ``p`` of ``sc`` for its structure (:class:`ParameterLayout`)."""
    st = Structure.of(sc) if st is None else st
    # (lo, hi) per estimate, in the order of est: the projection box of the whole vector.
    bounds = np.ravel(np.column_stack(sc.controller.estimate_box))
    if bounds.size != 2 * _EST.size:
        raise artifacts.ManifestError(
            f"the controller has {_EST.size} estimates ({', '.join(_EST.entries)}) but "
            f"ControllerParams.estimate_box gives {bounds.size // 2} intervals: runtime and "
            "generated/ are out of step")
    values = {"p": sc.controller.to_vector(), "est_bounds": bounds,
              "theta_plant": sc.robot.as_vector(), "path": path_values(st.path, sc.path.path),
              "speed": speed_values(sc.speed)}
    if st.disturbance:
        values["disturbance"] = disturbance_values(sc.disturbance)
    if st.friction:
        values["friction"] = friction_values(sc.friction)
    lay = ParameterLayout.of(st)
    out = np.concatenate([np.asarray(values[name], dtype=float).ravel()
                          for name, _ in lay.segments])
    if out.size != lay.size:
        raise AssertionError(f"parameter vector of {out.size} for a layout of {lay.size}")
    return out


def _clamp_estimates(est: ca.SX, bounds: ca.SX, moving: tuple[bool, ...]) -> ca.SX:
    """The law's ``est``: the integrated ones clamped onto their boxes, a fixed one its
    box's point (lo = hi)."""
    out, k = [], 0
    for i, m in enumerate(moving):
        if m:
            out.append(ca.fmin(ca.fmax(est[k], bounds[2 * i]), bounds[2 * i + 1]))
            k += 1
        else:
            out.append(bounds[2 * i + 1])  # lo = hi (hi: +0, not -w_max = -0, at w_max = 0)
    return ca.vertcat(*out)


@dataclasses.dataclass(frozen=True)
class Core:
    """The parametric closed loop of one structure (SX functions).

    ``rhs(t, x, p[, row, sref]) -> (xdot, tau)``, ``jac(...) -> d xdot / dx`` (dense,
    column-major), ``measure(...) -> (q, v, est, ref, path, forces)``: the controller's
    inputs (``est`` clamped) and the non-parametric generalized forces, for evaluating
    the guarded law on an output grid.  ``row, sref`` only for a table path.
    """

    structure: Structure
    rhs: ca.Function
    jac: ca.Function
    measure: ca.Function

    @property
    def n_state(self) -> int:
        return self.rhs.numel_in(1)


def core(st: Structure) -> Core:
    """Compose the generated controller and plant with the path, speed and forces."""
    law = artifacts.casadi_function(st.law)
    n = len(st.state)
    t = ca.SX.sym("t")
    x = ca.SX.sym("x", n)
    p = ca.SX.sym("p", ParameterLayout.of(st).size)
    seg = ParameterLayout.of(st).split(p)
    extra = []
    nq, nv = _Q.size, _V.size
    if st.frame is Frame.PATH:
        q = x[:nq]
        if st.table:
            row, sref = ca.SX.sym("row", TABLE_COLUMNS), ca.SX.sym("sref")
            extra = [row, sref]
            jet = polynomial_jet(row, x[0] - sref)
        else:
            jet = analytic_jet(seg["path"], x[0])
        k = nq
    else:
        s, d, theta, jet = project(st.path, seg["path"], x[0], x[1], x[2])
        q = ca.vertcat(s, d, theta, x[3:nq])
        k = nq
    v = x[k:k + nv]
    est = _clamp_estimates(x[k + nv:], seg["est_bounds"], st.moving)
    ref = speed_reference(st.speed, seg["speed"], t)
    out = law(q=q, v=v, est=est, ref=ref, path=jet, p=seg["p"], Ts=0.0)
    tau, est_dot = out["tau"], out["est_dot"]
    forces = generalized_forces(seg.get("disturbance"), seg.get("friction"), t, v)
    theta_plant = seg["theta_plant"]
    if st.frame is Frame.PATH:
        qdot, vdot = artifacts.casadi_function("plant_path")(q, v, tau, forces, jet[0],
                                                             theta_plant)
        xdot = ca.vertcat(qdot, vdot, est_dot[[i for i, m in enumerate(st.moving) if m]])
    else:
        pose_dot = artifacts.casadi_function("plant_world")(x[:k + nv], tau, forces, theta_plant)
        xdot = ca.vertcat(pose_dot, est_dot[[i for i, m in enumerate(st.moving) if m]])
    inputs, names = [t, x, p, *extra], ["t", "x", "p", "row", "sref"][:3 + len(extra)]
    tag = st.tag
    rhs = ca.Function(f"eng_rhs_{tag}", inputs, [xdot, tau], names, ["xdot", "tau"])
    jac = ca.Function(f"eng_jac_{tag}", inputs, [ca.densify(ca.jacobian(xdot, x))], names,
                      ["jac_xdot_x"])
    measure = ca.Function(f"eng_measure_{tag}", inputs, [q, v, est, ref, jet, forces], names,
                          ["q", "v", "est", "ref", "path", "forces"])
    return Core(st, rhs, jac, measure)


@dataclasses.dataclass(frozen=True)
class ClosedLoop:
    """The closed loop of one scenario: its structure, parametric core and numbers, and the
    same as CasADi functions of ``(t, x)`` with the numbers folded in (the SX virtual
    machine's form, also the tests' reference; built on first use).

    Attributes
    ----------
    core : Core
        The parametric functions of the scenario's structure.
    params : numpy.ndarray
        The scenario's parameter vector :func:`parameters`.
    table : TabulatedPath or None
        The table path whose interval polynomials the core takes (row, sref).
    """

    core: Core
    params: np.ndarray
    table: paths.TabulatedPath | None

    @property
    def structure(self) -> Structure:
        return self.core.structure

    @property
    def frame(self) -> Frame:
        return self.structure.frame

    @property
    def state(self) -> tuple[str, ...]:
        return self.structure.state

    @property
    def controller(self) -> str:
        """Name of the generated law in use."""
        return self.structure.law

    @functools.cached_property
    def _folded(self) -> tuple[ca.Function, ca.Function]:
        c = self.core
        t = ca.SX.sym("t")
        x = ca.SX.sym("x", c.n_state)
        extra = list(table_row(self.table, x[0])) if self.table is not None else []
        args = [t, x, ca.DM(self.params), *extra]  # numbers folded into the SX graph
        xdot, tau = c.rhs(*args)
        rhs = ca.Function("closed_loop", [t, x], [xdot, tau], ["t", "x"], ["xdot", "tau"])
        measure = ca.Function("measure", [t, x], c.measure(*args), ["t", "x"],
                              ["q", "v", "est", "ref", "path", "forces"])
        return rhs, measure

    @property
    def rhs(self) -> ca.Function:
        """``(t, x) -> (xdot, tau)``: the closed-loop vector field and the torques."""
        return self._folded[0]

    @property
    def measure(self) -> ca.Function:
        """``(t, x) -> (q, v, est, ref, path, forces)``."""
        return self._folded[1]


_CORES: dict[Structure, Core] = {}
_CORES_LOCK = threading.Lock()


def cached_core(st: Structure) -> Core:
    """:func:`core`, built once per structure and process (~0.1 s)."""
    with _CORES_LOCK:
        c = _CORES.get(st)
        if c is None:
            c = _CORES[st] = core(st)
        return c


def closed_loop(sc: Scenario) -> ClosedLoop:
    """Compose the generated controller and plant with the scenario's path, speed and forces.

    Raises
    ------
    Unsupported
        See :func:`unsupported`.
    """
    st = Structure.of(sc)
    return ClosedLoop(core=cached_core(st), params=parameters(sc, st),
                      table=sc.path.path if st.table else None)
