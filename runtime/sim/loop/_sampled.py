"""The sampled-data loop: the controller every Ts (ZOH), the plant in finer RK4 steps.

With ``integration.delay_samples = n`` the torque computed from the state at t_k
is applied over [t_{k+n}, t_{k+n+1}] (a computation that takes up to n periods;
zero torque until the first one arrives); the estimates still advance by the
controller's ``est_next`` at every sample.  The recorded ``tau1``, ``tau2`` are
the applied torques; the diagnostics ``tau_raw1``, ``tau_raw2`` are the demand just
computed (before the torque limits).
"""

from __future__ import annotations

import collections
import math

from runtime.sim.loop._common import _Recorder, _Stop
from runtime.sim.result import RunStatus
from runtime.sim.scenario import Frame


class _Sampled:
    """Mixin of :class:`~runtime.sim.loop._run._Loop` (see :class:`._continuous._Continuous`)."""

    def _record_sample(self, rec: _Recorder, prev, world: bool) -> None:
        """Record an earlier sample off the recording grid (the last one inside the domain
        before a stop): the controller evaluated again at it for the diagnostics."""
        k, sc = self.kernel, self.sc
        t, X, est, (s, d, th), applied = prev
        k.q[:] = (s, d, th, X[3])
        k.v[:] = X[4:6]
        k.est[:] = est
        k.path[:] = self.geometry.curvature(s) if self.const_curv is None else self.const_curv
        k.ref[:] = sc.speed(t)
        if k():  # it was inside when it was computed; keep the last sample if not now
            return
        forces = self.gen(t, X[3], X[4], X[5]) if self.gen is not None else (0.0, 0.0)
        pose = X[:3] if world else (math.nan,) * 3
        rec.add(t, (*pose, X[3], X[4], X[5], s, d, th, *est, *applied, *applied,
                    *k.est_dot, k.ref[0], k.ref[1], k.path[0], *forces), k.diag)

    def _sampled(self, rec: _Recorder, bar):
        sc, k = self.sc, self.kernel
        integ = sc.integration
        dt, h2, h6, Ts = integ.dt, integ.dt / 2, integ.dt / 6, integ.Ts
        sub = integ.substeps
        n_samples = max(1, round(integ.t_final / Ts))
        every = round(integ.record_interval / Ts)
        world = integ.frame is Frame.WORLD
        qm, vm, em, rm, pm = (memoryview(a) for a in (k.q, k.v, k.est, k.ref, k.path))
        taum, edm, enm, diag = (memoryview(k.tau), memoryview(k.est_dot),
                                memoryview(k.est_next), k.diag)
        k.Ts[0] = Ts
        ctrl = k.__call__
        delay = integ.delay_samples
        applied = memoryview(self.tau_applied)
        pending = collections.deque([(0.0, 0.0)] * delay)
        pk = self.pk
        prun = pk.run
        dm = memoryview(pk["tau_dist"])
        speed, gen, project = sc.speed, self.gen, self.project
        const_curv = self.const_curv
        curvature = self.geometry.curvature
        if const_curv is not None:
            pm[0], pm[1], pm[2], pm[3] = const_curv
        error = self._error
        if world:
            xm, xdm = memoryview(pk["x"]), memoryview(pk["xdot"])
        else:
            qpm, vpm, cpm = memoryview(pk["q"]), memoryview(pk["v"]), memoryview(pk["curv"])
            qdm, vdm = memoryview(pk["qdot"]), memoryview(pk["vdot"])
        X, s_guess = self._initial()
        ext = self.ext
        s_end = self.s_end

        def plant_world(t, x, y, psi, beta, v1, v2):
            if gen is not None:
                dm[0], dm[1] = gen(t, beta, v1, v2)
            xm[0] = x
            xm[1] = y
            xm[2] = psi
            xm[3] = beta
            xm[4] = v1
            xm[5] = v2
            prun()
            return tuple(xdm)

        def plant_path(t, s, d, th, beta, v1, v2):
            if gen is not None:
                dm[0], dm[1] = gen(t, beta, v1, v2)
            qpm[0] = s
            qpm[1] = d
            qpm[2] = th
            qpm[3] = beta
            vpm[0] = v1
            vpm[1] = v2
            cpm[0] = curvature(s)[0] if const_curv is None else const_curv[0]
            prun()
            a, b, c, d_ = qdm
            return a, b, c, d_, vdm[0], vdm[1]

        g = plant_world if world else plant_path
        x0, x1, x2, x3, x4, x5, bh, ch, w1, w2 = X
        self._done = 0
        prev = None
        for j in range(n_samples + 1):
            t = j * Ts
            if world:
                s, d, th = project(x0, x1, x2, s_guess)
            else:
                s, d, th = x0, x1, x2
            qm[0], qm[1], qm[2], qm[3] = s, d, th, x3
            vm[0], vm[1] = x4, x5
            em[0], em[1], em[2], em[3] = bh, ch, w1, w2
            if const_curv is None:
                pm[0], pm[1], pm[2], pm[3] = curvature(s)
            rm[0], rm[1] = speed(t)
            if ctrl():
                stop = error()
                if prev is not None:  # t_j's state is the first outside: the end is t_{j-1}
                    self._done = (j - 1) * sub
                    if (j - 1) % every:
                        self._record_sample(rec, prev, world)
                raise stop
            if delay:
                pending.append((taum[0], taum[1]))
                applied[0], applied[1] = pending.popleft()
            s_guess = s
            for name, value in (("tau1", applied[0]), ("tau2", applied[1]), ("bhat", bh),
                                ("chat", ch), ("what1", w1), ("what2", w2)):
                e = ext[name]
                e[0], e[1] = min(e[0], value), max(e[1], value)
            if j % every == 0 or j == n_samples:
                if gen is not None:
                    dm[0], dm[1] = gen(t, x3, x4, x5)
                pose = (x0, x1, x2) if world else (math.nan,) * 3
                rec.add(t, (*pose, x3, x4, x5, s, d, th, bh, ch, w1, w2, applied[0], applied[1],
                            applied[0], applied[1], edm[0], edm[1], edm[2], edm[3], rm[0], rm[1],
                            pm[0], dm[0], dm[1]), diag)
                bar.update(j * sub - bar.n)
                yield j * sub
            if j == n_samples:
                break
            prev = (t, (x0, x1, x2, x3, x4, x5), (bh, ch, w1, w2), (s, d, th), tuple(applied))
            if s > s_end:
                raise _Stop(RunStatus.END_OF_PATH, f"reached the end of the path "
                            f"(s = {s:.6g} m of {self.path.length:.6g} m)")
            for m in range(sub):
                tm = t + m * dt
                a0, a1, a2, a3, a4, a5 = g(tm, x0, x1, x2, x3, x4, x5)
                b0, b1, b2, b3, b4, b5 = g(tm + h2, x0 + h2 * a0, x1 + h2 * a1, x2 + h2 * a2,
                                           x3 + h2 * a3, x4 + h2 * a4, x5 + h2 * a5)
                c0, c1, c2, c3, c4, c5 = g(tm + h2, x0 + h2 * b0, x1 + h2 * b1, x2 + h2 * b2,
                                           x3 + h2 * b3, x4 + h2 * b4, x5 + h2 * b5)
                d0, d1, d2, d3, d4, d5 = g(tm + dt, x0 + dt * c0, x1 + dt * c1, x2 + dt * c2,
                                           x3 + dt * c3, x4 + dt * c4, x5 + dt * c5)
                x0 += h6 * (a0 + 2 * (b0 + c0) + d0)
                x1 += h6 * (a1 + 2 * (b1 + c1) + d1)
                x2 += h6 * (a2 + 2 * (b2 + c2) + d2)
                x3 += h6 * (a3 + 2 * (b3 + c3) + d3)
                x4 += h6 * (a4 + 2 * (b4 + c4) + d4)
                x5 += h6 * (a5 + 2 * (b5 + c5) + d5)
            bh, ch, w1, w2 = enm[0], enm[1], enm[2], enm[3]
            self._done = (j + 1) * sub
