"""The continuous-time loop: the controller at every RK4 stage, the estimates in the state."""

from __future__ import annotations

import math

from runtime.sim import paths
from runtime.sim.geometry import NonFinitePose
from runtime.sim.loop._common import _Recorder, _Stop
from runtime.sim.result import RunStatus
from runtime.sim.scenario import Frame


class _Continuous:
    """Mixin of :class:`~runtime.sim.loop._run._Loop`: its kernels, geometry and
    settings are attributes of ``self`` (set in ``_Loop.__init__``)."""

    def _continuous(self, rec: _Recorder, bar):
        sc, k = self.sc, self.kernel
        integ = sc.integration
        dt, h2, h6 = integ.dt, integ.dt / 2, integ.dt / 6
        n_steps, every = integ.steps, integ.record_every
        world = integ.frame is Frame.WORLD
        bl, bu, cl, cu = self.bl, self.bu, self.cl, self.cu
        wl1, wu1, wl2, wu2 = self.wl1, self.wu1, self.wl2, self.wu2
        qm, vm, em, rm, pm = (memoryview(a) for a in (k.q, k.v, k.est, k.ref, k.path))
        taum, edm, diag = memoryview(k.tau), memoryview(k.est_dot), k.diag
        ctrl = k.__call__  # run + status
        pk = self.pk
        prun = pk.run
        dm = memoryview(pk["tau_dist"])
        speed, gen, project = sc.speed, self.gen, self.project
        const_curv = self.const_curv
        curvature = self.geometry.curvature
        if const_curv is not None:
            pm[0], pm[1], pm[2], pm[3] = const_curv
        if speed.is_constant:
            rm[0], rm[1] = speed(0.0)
        const_speed = speed.is_constant
        error = self._error
        if world:
            xm, xdm = memoryview(pk["x"]), memoryview(pk["xdot"])
        else:
            qpm, vpm, cpm = memoryview(pk["q"]), memoryview(pk["v"]), memoryview(pk["curv"])
            qdm, vdm = memoryview(pk["qdot"]), memoryview(pk["vdot"])
        X, s_guess = self._initial()
        ext = self.ext
        e_t1, e_t2, e_b, e_c = ext["tau1"], ext["tau2"], ext["bhat"], ext["chat"]
        e_b[:] = [X[6], X[6]]
        e_c[:] = [X[7], X[7]]
        s_end = self.s_end

        def f_world(t, x, y, psi, beta, v1, v2, bh, ch, w1, w2):
            s, d, th = project(x, y, psi, s_guess)
            qm[0] = s
            qm[1] = d
            qm[2] = th
            qm[3] = beta
            vm[0] = v1
            vm[1] = v2
            em[0] = bl if bh < bl else (bu if bh > bu else bh)
            em[1] = cl if ch < cl else (cu if ch > cu else ch)
            em[2] = wl1 if w1 < wl1 else (wu1 if w1 > wu1 else w1)
            em[3] = wl2 if w2 < wl2 else (wu2 if w2 > wu2 else w2)
            if const_curv is None:
                pm[0], pm[1], pm[2], pm[3] = curvature(s)
            if not const_speed:
                rm[0], rm[1] = speed(t)
            if ctrl():
                raise error()
            if gen is not None:
                dm[0], dm[1] = gen(t, beta, v1, v2)
            xm[0] = x
            xm[1] = y
            xm[2] = psi
            xm[3] = beta
            xm[4] = v1
            xm[5] = v2
            prun()
            a, b, c, d_, e, g = xdm
            return a, b, c, d_, e, g, edm[0], edm[1], edm[2], edm[3]

        def f_path(t, s, d, th, beta, v1, v2, bh, ch, w1, w2):
            qm[0] = qpm[0] = s
            qm[1] = qpm[1] = d
            qm[2] = qpm[2] = th
            qm[3] = qpm[3] = beta
            vm[0] = vpm[0] = v1
            vm[1] = vpm[1] = v2
            em[0] = bl if bh < bl else (bu if bh > bu else bh)
            em[1] = cl if ch < cl else (cu if ch > cu else ch)
            em[2] = wl1 if w1 < wl1 else (wu1 if w1 > wu1 else w1)
            em[3] = wl2 if w2 < wl2 else (wu2 if w2 > wu2 else w2)
            if const_curv is None:
                pm[0], pm[1], pm[2], pm[3] = curvature(s)
            cpm[0] = pm[0]
            if not const_speed:
                rm[0], rm[1] = speed(t)
            if ctrl():
                raise error()
            if gen is not None:
                dm[0], dm[1] = gen(t, beta, v1, v2)
            prun()
            a, b, c, d_ = qdm
            return a, b, c, d_, vdm[0], vdm[1], edm[0], edm[1], edm[2], edm[3]

        f = f_world if world else f_path
        x0, x1, x2, x3, x4, x5, x6, x7, x8, x9 = X
        self._done = 0
        sum1 = sum2 = 0.0
        n_sum = 0
        prev = None
        for n in range(n_steps + 1):
            t = n * dt
            try:
                a0, a1, a2, a3, a4, a5, a6, a7, a8, a9 = f(t, x0, x1, x2, x3, x4, x5, x6, x7,
                                                           x8, x9)
            except (_Stop, paths.PathProjectionError, NonFinitePose):
                if prev is not None:  # x_n is the first state outside: the run ends at x_{n-1}
                    self._done = n - 1
                    if (n - 1) % every:
                        self._record_state(rec, t - dt, prev, f, world)
                raise
            tau1, tau2 = taum[0], taum[1]
            sum1 += tau1
            sum2 += tau2
            n_sum += 1
            if tau1 < e_t1[0]:
                e_t1[0] = tau1
            if tau1 > e_t1[1]:
                e_t1[1] = tau1
            if tau2 < e_t2[0]:
                e_t2[0] = tau2
            if tau2 > e_t2[1]:
                e_t2[1] = tau2
            if n % every == 0 or n == n_steps:
                s, d, th = qm[0], qm[1], qm[2]
                if world:
                    pose = (x0, x1, x2)
                else:
                    pose = (math.nan, math.nan, math.nan)
                rec.add(t, (*pose, x3, x4, x5, s, d, th, x6, x7, x8, x9, tau1, tau2, sum1 / n_sum,
                            sum2 / n_sum, a6, a7, a8, a9, rm[0], rm[1], pm[0], dm[0], dm[1]),
                        diag)
                sum1 = sum2 = 0.0
                n_sum = 0
                bar.update(n - bar.n)
                yield n
            if n == n_steps:
                break
            try:
                b0, b1, b2, b3, b4, b5, b6, b7, b8, b9 = f(
                    t + h2, x0 + h2 * a0, x1 + h2 * a1, x2 + h2 * a2, x3 + h2 * a3, x4 + h2 * a4,
                    x5 + h2 * a5, x6 + h2 * a6, x7 + h2 * a7, x8 + h2 * a8, x9 + h2 * a9)
                c0, c1, c2, c3, c4, c5, c6, c7, c8, c9 = f(
                    t + h2, x0 + h2 * b0, x1 + h2 * b1, x2 + h2 * b2, x3 + h2 * b3, x4 + h2 * b4,
                    x5 + h2 * b5, x6 + h2 * b6, x7 + h2 * b7, x8 + h2 * b8, x9 + h2 * b9)
                d0, d1, d2, d3, d4, d5, d6, d7, d8, d9 = f(
                    t + dt, x0 + dt * c0, x1 + dt * c1, x2 + dt * c2, x3 + dt * c3, x4 + dt * c4,
                    x5 + dt * c5, x6 + dt * c6, x7 + dt * c7, x8 + dt * c8, x9 + dt * c9)
            except (_Stop, paths.PathProjectionError, NonFinitePose):
                if n % every:  # keep the last accepted state in the record
                    self._record_state(rec, t, (x0, x1, x2, x3, x4, x5, x6, x7, x8, x9), f,
                                       world)
                raise
            prev = (x0, x1, x2, x3, x4, x5, x6, x7, x8, x9)
            x0 += h6 * (a0 + 2 * (b0 + c0) + d0)
            x1 += h6 * (a1 + 2 * (b1 + c1) + d1)
            x2 += h6 * (a2 + 2 * (b2 + c2) + d2)
            x3 += h6 * (a3 + 2 * (b3 + c3) + d3)
            x4 += h6 * (a4 + 2 * (b4 + c4) + d4)
            x5 += h6 * (a5 + 2 * (b5 + c5) + d5)
            x6 += h6 * (a6 + 2 * (b6 + c6) + d6)
            x7 += h6 * (a7 + 2 * (b7 + c7) + d7)
            x8 += h6 * (a8 + 2 * (b8 + c8) + d8)
            x9 += h6 * (a9 + 2 * (b9 + c9) + d9)
            # Continuous projection of the update laws: clamp onto their box.
            x6 = bl if x6 < bl else (bu if x6 > bu else x6)
            x7 = cl if x7 < cl else (cu if x7 > cu else x7)
            x8 = wl1 if x8 < wl1 else (wu1 if x8 > wu1 else x8)
            x9 = wl2 if x9 < wl2 else (wu2 if x9 > wu2 else x9)
            if x6 < e_b[0]:
                e_b[0] = x6
            if x6 > e_b[1]:
                e_b[1] = x6
            if x7 < e_c[0]:
                e_c[0] = x7
            if x7 > e_c[1]:
                e_c[1] = x7
            s_guess = qm[0]
            self._done = n + 1
            if s_guess > s_end:
                self._record_state(rec, t + dt, (x0, x1, x2, x3, x4, x5, x6, x7, x8, x9), f,
                                   world)
                raise _Stop(RunStatus.END_OF_PATH, f"reached the end of the path "
                            f"(s = {s_guess:.6g} m of {self.path.length:.6g} m)")

    def _record_state(self, rec, t, X, f, world) -> None:
        """Record the state ``X`` at ``t`` outside the sampling grid (one more evaluation):
        the end of an open path, or the last accepted state before a stop."""
        k = self.kernel
        try:
            f(t, *X)
        except (_Stop, paths.PathProjectionError, NonFinitePose):
            return  # the end state has no path coordinates: keep the last sample
        pose = X[:3] if world else (math.nan,) * 3
        rec.add(t, (*pose, X[3], X[4], X[5], k.q[0], k.q[1], k.q[2], *X[6:10],
                    k.tau[0], k.tau[1], k.tau[0], k.tau[1], *k.est_dot,
                    k.ref[0], k.ref[1], k.path[0], *self.pk["tau_dist"]), k.diag)
