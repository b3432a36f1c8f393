r"""A rigid aerofoil section in a uniform stream: the two-dimensional checks of the strip model.

The strip of :mod:`flexflight.aero.strip` driven by a prescribed motion -- plunge ``h``
(positive down, Theodorsen's convention) and pitch ``alpha`` (nose up) about the elastic
axis -- or by a sharp-edged gust, outside any beam: the same ``evaluate`` and the same
apparent-mass matrix the aeroelastic system uses. Loads are per unit span: lift (along
the lift direction) and pitching moment about the elastic axis (nose up).
"""

from __future__ import annotations

import numpy as np

from flexflight.aero.strip import StripAero
from flexflight.model import AeroModel, AeroSurface, Member, Model, Section, Support


class RigidSection:
    """One strip of chord ``chord`` with its elastic axis at chord fraction ``elastic_axis``."""

    def __init__(self, *, chord=1.0, elastic_axis=0.5, speed=1.0, density=1.0, unsteady="wagner",
                 peters_states=6, stall="quasi_static", leishman_beddoes=None, **surface_kw):
        surf = AeroSurface(name="section", members=("s",), chord=chord, elastic_axis=elastic_axis, **surface_kw)
        extra = {} if leishman_beddoes is None else {"leishman_beddoes": leishman_beddoes}
        aero = AeroModel(surfaces=(surf,), density=density, unsteady=unsteady, peters_states=peters_states,
                         speed=speed, stall=stall, **extra)
        model = Model(points={"a": np.zeros(3), "b": np.array([0.0, 1.0, 0.0])},
                      sections={"rigid": Section(name="rigid", stiffness=np.eye(6) * 1e9, mass_per_length=1.0,
                                                 inertia=np.eye(3))},
                      members=(Member(name="s", start="a", end="b", section="rigid", elements=1,
                                      orientation=np.array([1.0, 0.0, 0.0])),),
                      supports=(Support(name="a", point="a", kind="clamped"),), aero=aero)
        from flexflight.beams.ibeam import IBeamSystem

        self.strip = StripAero(IBeamSystem(model), aero)
        self.k = 0  # the first strip
        self.speed = float(speed)
        self.b = 0.5 * chord
        self.a = 2.0 * elastic_axis - 1.0  # Theodorsen's a: elastic axis aft of mid-chord, semichords
        st = self.strip
        self.c, self.n, self.p = st.c[0], st.n[0], st.p[0]
        self.width = st.width[0]

    def _one(self, arr):
        return np.asarray(arr)[None]

    def rest_states(self, alpha=0.0):
        """The strip's states after an age at the effective angle ``alpha``: zero, but for the dynamic-stall
        states (:func:`flexflight.aero.dynamic_stall.rest_states`)."""
        return self.strip.rest_states(alpha)[0]

    def inputs(self, h_dot=0.0, alpha=0.0, alpha_dot=0.0, gust=0.0):
        """(V, Omega), free stream and gust in the section frame, linear in the motion."""
        v = np.concatenate([-h_dot * self.n, alpha_dot * self.p])
        a = self.speed * (self.c + alpha * self.n)
        g = gust * self.n
        return v, a, g

    def loads(self, v, a, g, z, vdot):
        """(lift, moment about the elastic axis) per unit span and the state equations' right side."""
        st = self.strip
        loads, zr = st.evaluate(self._one(v), self._one(a), self._one(g), self._one(z))
        total = loads[0] - st.added_mass[0] @ vdot
        if st.unsteady == "peters":
            zr = zr.copy()
            zr[0, : st.n_motion] -= st.peters[2] * (st.g34[0] @ vdot)
        return total[:3] @ self.n / self.width, total[3:] @ self.p / self.width, zr[0]

    def frequency_response(self, omega, motion: str):
        """Complex lift and moment amplitudes per unit span for unit harmonic ``motion``
        ('plunge': h = e^{i w t} m, 'pitch': alpha = e^{i w t} rad) about the steady state,
        from the strip's exact linearisation."""
        st = self.strip
        nz = st.n_z
        v0, a0, g0 = self.inputs()
        z0 = self.rest_states()
        dv, da, _, dz = (d[0] for d in st.local_jacobians(self._one(v0), self._one(a0), self._one(g0),
                                                           self._one(z0)))
        ez = np.eye(nz)
        ce = np.zeros((nz, 6))
        if st.unsteady == "peters":
            ez[: st.n_motion, : st.n_motion] = st.peters[0]
            ce[: st.n_motion] = np.outer(st.peters[2], st.g34[0])
        out_l, out_m = [], []
        for w in np.atleast_1d(omega):
            iw = 1j * w
            if motion == "plunge":
                vh, ah = np.concatenate([-iw * self.n, np.zeros(3)]), np.zeros(3)
            else:
                vh, ah = np.concatenate([np.zeros(3), iw * self.p]), self.speed * self.n
            forcing = dv[6:] @ vh + da[6:] @ ah - iw * ce @ vh
            zh = np.linalg.solve(iw * ez - dz[6:], forcing) if nz else np.zeros(0)
            ld = dv[:6] @ vh + da[:6] @ ah + (dz[:6] @ zh if nz else 0) - iw * st.added_mass[0] @ vh
            out_l.append(ld[:3] @ self.n / self.width)
            out_m.append(ld[3:] @ self.p / self.width)
        return np.array(out_l), np.array(out_m)

    def theodorsen_loads(self, omega, motion: str, C):
        """Theodorsen's lift and moment about the elastic axis for unit harmonic motion, given C(k)."""
        rho, U, b, a = self.strip.rho, self.speed, self.b, self.a
        w = np.atleast_1d(omega)
        iw = 1j * w
        if motion == "plunge":
            h, al = 1.0, 0.0
        else:
            h, al = 0.0, 1.0
        hd, hdd = iw * h, -(w ** 2) * h
        ad, add = iw * al, -(w ** 2) * al
        w34 = hd + U * al + b * (0.5 - a) * ad
        lift = np.pi * rho * b ** 2 * (hdd + U * ad - b * a * add) + 2 * np.pi * rho * U * b * C * w34
        mom = (np.pi * rho * b ** 2 * (b * a * hdd - U * b * (0.5 - a) * ad - b ** 2 * (1 / 8 + a ** 2) * add)
               + 2 * np.pi * rho * U * b ** 2 * (a + 0.5) * C * w34)
        return lift, mom

    def step_response(self, t, *, alpha=0.0, gust=0.0):
        """Lift per unit span after a step in angle of attack (``alpha``) or a sharp-edged gust
        (``gust`` m/s normal velocity at the leading edge) at t = 0, states from rest; the
        state equations integrated by the implicit mid-point rule on the grid ``t``."""
        st = self.strip
        z = self.rest_states()
        v, a, g = self.inputs(alpha=alpha, gust=gust)
        vdot = np.zeros(6)
        # the state equations are affine in z at fixed inputs: one Newton step per time step is exact
        dz = st.local_jacobians(self._one(v), self._one(a), self._one(g), self._one(z))[3][0][6:]
        ez = np.eye(st.n_z)
        if st.unsteady == "peters":
            ez[: st.n_motion, : st.n_motion] = st.peters[0]
        lifts = []
        for k, tk in enumerate(t):
            if k > 0:
                h = tk - t[k - 1]
                _, _, zr = self.loads(v, a, g, z, vdot)
                z = z + np.linalg.solve(ez / h - 0.5 * dz, zr)
            lift, _, _ = self.loads(v, a, g, z, vdot)
            lifts.append(lift)
        return np.array(lifts)

    def _pitched(self, alpha, alpha_dot=0.0, alpha_ddot=0.0):
        """(V, Omega), the free stream U (cos alpha c + sin alpha n) and the accelerations of the section
        pitched to ``alpha`` about its elastic axis, in its frame."""
        zero3 = np.zeros(3)
        air = self.speed * (np.cos(alpha) * self.c + np.sin(alpha) * self.n)
        return (np.concatenate([zero3, alpha_dot * self.p]), air,
                np.concatenate([zero3, alpha_ddot * self.p]))

    def _coefficients(self, alpha, z, v, air, vdot):
        """(cl, cd, cm) of the section at pitch ``alpha`` with states ``z``: lift and drag across and along
        the free stream over q chord, moment about the elastic axis over q chord^2 (per unit span)."""
        st = self.strip
        loads, _ = st.evaluate(self._one(v), self._one(air), self._one(np.zeros(3)), self._one(z))
        total = loads[0] - st.added_mass[0] @ vdot
        f = total[:3] / self.width
        q, chord = 0.5 * st.rho * self.speed ** 2, 2.0 * self.b
        lift = f @ (np.cos(alpha) * self.n - np.sin(alpha) * self.c)
        drag = f @ (np.cos(alpha) * self.c + np.sin(alpha) * self.n)
        return lift / (q * chord), drag / (q * chord), total[3:] @ self.p / self.width / (q * chord ** 2)

    def steady(self, alpha, *, tol=1e-12):
        """(cl, cd, cm) (as :meth:`pitch_history`) of the section held at pitch ``alpha`` for ever: the state
        equations' steady solution, by Newton from :meth:`rest_states` (to a relative step ``tol``)."""
        st = self.strip
        v, air, vd = self._pitched(alpha)
        z = self.rest_states(alpha)
        for _ in range(50):
            _, zr = st.evaluate(self._one(v), self._one(air), self._one(np.zeros(3)), self._one(z))
            dz = st.local_jacobians(self._one(v), self._one(air), self._one(np.zeros(3)), self._one(z))[3][0][6:]
            step = np.linalg.solve(dz, zr[0])
            z = z - step
            if np.all(np.abs(step) <= tol * (1.0 + np.abs(z))):
                break
        else:
            raise RuntimeError(f"steady: no convergence at alpha = {alpha}")
        return self._coefficients(alpha, z, v, air, vd)

    def pitch_history(self, t, alpha, alpha_dot, alpha_ddot, *, z0=None, tol=1e-11):
        """A prescribed pitching motion about the elastic axis, any amplitude: the angle ``alpha(t)``, its rate
        and acceleration (callables of t [s], rad) on the grid ``t``; the free stream at the exact angle,
        U (cos alpha c + sin alpha n). The state equations by the implicit mid-point rule with a Newton
        iteration per step (the state Jacobian by the strip's complex step), from ``z0`` (default: the
        states at rest at alpha(t[0]) -- zero, or the dynamic-stall states of that angle).

        Returns (cl, cd, cm) on ``t``: lift and drag along and across the free stream over q chord, and the
        moment about the elastic axis (nose up) over q chord^2, per unit span."""
        st = self.strip
        if st.unsteady == "peters":
            raise ValueError("pitch_history integrates strips whose state matrix is the identity (not Peters)")
        nz, zero3 = st.n_z, np.zeros(3)

        def inputs(tk):
            return self._pitched(alpha(tk), alpha_dot(tk), alpha_ddot(tk))

        def rates(z, tk):
            v, air, vd = inputs(tk)
            return self.loads(v, air, zero3, z, vd)[2]

        z = self.rest_states(alpha(t[0])) if z0 is None else np.array(z0, float)
        out = []
        for k, tk in enumerate(t):
            if k > 0:
                h, tm = tk - t[k - 1], 0.5 * (tk + t[k - 1])
                z1 = z + h * rates(z, tm)
                v, air, _ = inputs(tm)
                for _ in range(30):
                    zm = 0.5 * (z + z1)
                    res = z1 - z - h * rates(zm, tm)
                    if np.max(np.abs(res)) < tol:
                        break
                    dz = st.local_jacobians(self._one(v), self._one(air), self._one(zero3), self._one(zm))[3][0][6:]
                    z1 = z1 - np.linalg.solve(np.eye(nz) - 0.5 * h * dz, res)
                else:
                    raise RuntimeError(f"pitch_history: no convergence at t = {tm}")
                z = z1
            out.append(self._coefficients(alpha(tk), z, *inputs(tk)))
        return tuple(np.array(c) for c in zip(*out))
