"""The scenario's time functions in CasADi: the speed reference and the generalized forces.

Each term is a function of a parameter segment (so the compiled closed loop takes the
numbers at run time) and comes with the function that fills that segment from the
scenario's section (:func:`speed_values`, :func:`disturbance_values`,
:func:`friction_values`).  They reproduce ``SpeedProfile.__call__`` and
``runtime.sim.loop``'s uncertainty (disturbance + friction) operation for operation.
"""

from __future__ import annotations

import math

import casadi as ca

from runtime.sim.scenario import Friction, SpeedKind, SpeedProfile, TorqueDisturbance

#: Parameters of each speed profile kind (the ``speed`` segment).
SPEED_SIZE = {SpeedKind.CONSTANT: 1, SpeedKind.RAMP: 4, SpeedKind.SINUSOID: 3}
DISTURBANCE_SIZE = 8  # bias, amplitude, frequency, phase; two channels each
FRICTION_SIZE = 7     # coulomb, viscous, limit (two channels each), v_eps


def speed_values(sp: SpeedProfile) -> list[float]:
    """``constant``: ``v``; ``ramp``: ``v, v_end, t_start, duration``; ``sinusoid``:
    ``v, amplitude, 2 pi / period``."""
    if sp.kind is SpeedKind.CONSTANT:
        return [sp.v]
    if sp.kind is SpeedKind.RAMP:
        return [sp.v, sp.v_end, sp.t_start, sp.duration]
    return [sp.v, sp.amplitude, 2 * math.pi / sp.period]


def speed_reference(kind: SpeedKind, seg: ca.SX, t: ca.SX) -> ca.SX:
    """``(v1*(t), dv1*/dt)`` of the profile (``SpeedProfile.__call__``)."""
    if kind is SpeedKind.CONSTANT:
        return ca.vertcat(seg[0], 0)
    if kind is SpeedKind.RAMP:
        v, v_end, t_start, duration = (seg[i] for i in range(4))
        u = (t - t_start) / duration
        dv = v_end - v
        inside = ca.logic_and(u > 0, u < 1)
        value = ca.if_else(u <= 0, v, ca.if_else(u >= 1, v_end,
                                                 v + dv * (1 - ca.cos(math.pi * u)) / 2))
        rate = ca.if_else(inside, dv * math.pi / (2 * duration) * ca.sin(math.pi * u), 0)
        return ca.vertcat(value, rate)
    v, amplitude, w = (seg[i] for i in range(3))
    return ca.vertcat(v + amplitude * ca.sin(w * t), amplitude * w * ca.cos(w * t))


def disturbance_values(dist: TorqueDisturbance) -> list[float]:
    return [*dist.bias, *dist.amplitude, *dist.frequency, *dist.phase]


def friction_values(fr: Friction) -> list[float]:
    return [*fr.coulomb, *fr.viscous, *fr.limit, fr.v_eps]


def generalized_forces(dist: ca.SX | None, fric: ca.SX | None, t: ca.SX, v: ca.SX) -> ca.SX:
    """Disturbance + friction ``(f1, f2)`` (``loop.uncertainty`` without a user callable);
    ``dist`` / ``fric`` are the segments, None where the scenario has no such section."""
    f = ca.SX.zeros(2)
    if dist is not None:
        b, a, fr, ph = dist[0:2], dist[2:4], dist[4:6], dist[6:8]
        f += ca.vertcat(*[b[i] + a[i] * ca.sin(2 * math.pi * fr[i] * t + ph[i])
                          for i in range(2)])
    if fric is not None:
        c, k, lim, e = fric[0:2], fric[2:4], fric[4:6], fric[6]
        raw = [c[i] * ca.tanh(v[i] / e) + k[i] * v[i] for i in range(2)]
        f += ca.vertcat(*[-ca.fmin(ca.fmax(raw[i], -lim[i]), lim[i]) for i in range(2)])
    return f
