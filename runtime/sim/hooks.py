"""Measurement noise and actuator saturation around the compiled law, for the Python loop.

:class:`HookedController` is a :class:`runtime.control.controller.Controller` whose kernels
add Gaussian noise to the measured ``(s, d, theta, beta, v1, v2)`` the law reads
and clip the torques the plant receives; pass it to
:func:`runtime.sim.loop.simulate` as ``controller=`` (the loop binds the plant to
the kernel's torque array, so the plant gets the clipped torques).  The law, its
parameters and its domain guard are unchanged, and the plant's state is never
touched: the loop records the true state.

>>> from runtime.sim.hooks import Hooks, HookedController
>>> ctrl = HookedController(sc.controller, hooks=Hooks(torque_limit=10.0))  # doctest: +SKIP
>>> simulate(sc, controller=ctrl)                                           # doctest: +SKIP
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from runtime.control.controller import Controller, Kernel
from runtime.control.params import ControllerParams, HFunction


@dataclasses.dataclass(frozen=True, kw_only=True)
class Hooks:
    """What :class:`HookedController` does around the law.

    Parameters
    ----------
    noise_sigma : 6 floats, optional
        Standard deviations of Gaussian noise on the measured ``(s, d, theta, beta,
        v1, v2)`` the law reads (the plant's state is untouched).
    noise_hold : int
        Controller calls between two noise draws (the noise is held in between): in
        sampled mode a call is a sample, so ``hold * Ts`` is the sensor period.
    torque_limit : float, optional
        Actuator saturation: ``|tau_i| <= torque_limit`` on the applied torques.
    seed : int
        Of the noise generator.
    """

    noise_sigma: tuple[float, ...] | None = None
    noise_hold: int = 1
    torque_limit: float | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        if self.noise_sigma is not None:
            sig = tuple(float(s) for s in self.noise_sigma)
            if len(sig) != 6 or not all(math.isfinite(s) and s >= 0 for s in sig):
                raise ValueError(f"noise_sigma={self.noise_sigma!r}: must be 6 finite "
                                 "values >= 0 for (s, d, theta, beta, v1, v2)")
            object.__setattr__(self, "noise_sigma", sig)
        if isinstance(self.noise_hold, bool) or not (isinstance(self.noise_hold, int)
                                                     and self.noise_hold >= 1):
            raise ValueError(f"noise_hold={self.noise_hold!r}: must be an integer >= 1")
        if self.torque_limit is not None and not (math.isfinite(self.torque_limit)
                                                  and self.torque_limit > 0):
            raise ValueError(f"torque_limit={self.torque_limit!r}: must be finite and > 0")


class _HookedKernel(Kernel):
    """A :class:`Kernel` whose call adds noise to (q, v) and saturates tau.

    Its inputs are its own; its outputs are the wrapped kernel's block, so every
    accessor (``status``, ``error``, ``tau``, ``diag``) reads the law's result.
    """

    __slots__ = ("inner", "_sigma", "_hold", "_rng", "_noise", "_limit", "calls",
                 "saturated_calls", "peak_demand")

    def __init__(self, inner: Kernel, hooks: Hooks):
        super().__init__(np.array(inner.p), inner.backend)
        self.inner = inner
        self._out = inner._out
        for name in ("tau", "est_dot", "est_next", "diag", "margins", "status"):
            self._views[name] = inner._views[name]
        self._sigma = None if hooks.noise_sigma is None else np.array(hooks.noise_sigma)
        self._hold = hooks.noise_hold
        self._rng = np.random.default_rng(hooks.seed)
        self._noise = np.zeros(6)
        self._limit = hooks.torque_limit
        self.calls = self.saturated_calls = 0
        self.peak_demand = [0.0, 0.0]
        self.run = self._run

    def _run(self) -> None:
        inner_in = self.inner._in
        inner_in[:] = self._in
        if self._sigma is not None:
            if self.calls % self._hold == 0:
                self._noise = self._rng.standard_normal(6) * self._sigma
            inner_in[:6] += self._noise  # q = (s, d, theta, beta), v = (v1, v2) lead the inputs
        self.calls += 1
        self.inner.run()
        if self._limit is not None:
            tau, lim, peak = self._views["tau"], self._limit, self.peak_demand
            t1, t2 = float(tau[0]), float(tau[1])
            peak[0], peak[1] = max(peak[0], abs(t1)), max(peak[1], abs(t2))
            if abs(t1) > lim or abs(t2) > lim:
                self.saturated_calls += 1
                tau[0], tau[1] = min(max(t1, -lim), lim), min(max(t2, -lim), lim)

    def error(self):
        return self.inner.error()  # reports the (noisy) inputs the law refused


class HookedController(Controller):
    """A :class:`Controller` whose kernels apply :class:`Hooks` (noise, saturation).

    Pass it to :func:`runtime.sim.loop.simulate` as ``controller=``; the law, its
    parameters and its guard are unchanged.  :attr:`kernels` holds every kernel
    made, the loop's last (with its call and saturation counts).
    """

    def __init__(self, params: ControllerParams, h: HFunction = HFunction.TAN, *,
                 hooks: Hooks, **kwargs):
        if not isinstance(hooks, Hooks):
            raise ValueError(f"hooks={hooks!r}: must be a Hooks")
        self.hooks = hooks
        self.kernels: list[_HookedKernel] = []
        super().__init__(params, h, **kwargs)

    def kernel(self) -> Kernel:
        k = _HookedKernel(super().kernel(), self.hooks)
        self.kernels.append(k)
        return k
