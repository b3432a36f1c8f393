"""Quasi-steady strip loads of undeformed lifting surfaces moving as one rigid body (tails, fins, a rigid wing).

:class:`RigidAero` is one set of quasi-steady strips (:class:`~flexflight.aero.strip.StripAero`), fixed to a
body at their undeformed frames and positions, with moments about the body's reference point. In the flight
plugin it is what JSBSim's aerodynamic tables are built from, the gust increment JSBSim's tables miss on the
rigid surfaces, and the tail a Craig–Bampton fuselage carries (then deformed: :meth:`RigidAero.strip_loads`).

Velocities in, loads out, all in the body's structural axes: the reference point's velocity ``v_ref``, the
angular velocity ``omega``, the uniform air velocity ``wind`` [m/s, rad/s]; forces [N] and moments about the
reference point [N m]. A gust is a field posed in these axes (:mod:`flexflight.aero.gusts`), sampled at the
strips' leading edges.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from flexflight.aero.gusts import NO_GUST, gust_extent_error, gust_velocity_kernel
from flexflight.aero.strip import (ALL_COLUMNS, StripAero, rigid_difference_kernel, rigid_jacobian_kernel,
                                   strip_global_kernel)
from flexflight.packed import Packed
from flexflight.rotations import SERIES, coefficients_at, cross

#: the gust switch of tail_correction's two batch columns: the actual motion with the gust, the tables' without
_GUST_ON_OFF = np.array([1.0, 0.0])


class RigidAero:
    """Quasi-steady strips at ``frames`` (na, 3, 3) and ``positions`` (na, 3) on a rigid body, moments about
    ``ref``. ``parts``: a list of (StripAero, frames, positions), concatenated into one strip set."""

    def __init__(self, ref, parts):
        self.ref = np.asarray(ref, float)
        if len(parts) > 1:
            parts = [(StripAero.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts]),
                      np.concatenate([p[2] for p in parts]))]
        self.strips, frames, pos = parts[0]
        self.frames = np.ascontiguousarray(frames, float)
        self.positions = np.ascontiguousarray(pos, float)
        st = self.strips
        #: leading edges and offsets from the reference point (undeformed)
        self.leading_edges = np.ascontiguousarray(pos + np.einsum("nij,nj->ni", frames, st.r_le))
        self.offsets = np.ascontiguousarray(pos - self.ref)

    @property
    def na(self) -> int:
        return self.strips.na

    def jacobian_constants(self) -> Packed:
        """The constants of :meth:`load_jacobian`'s compiled pass (frames, offsets, geometry, polar, width, density),
        packed for a compiled caller (:func:`~flexflight.structure.body.body_fixed_kernel`)."""
        packed = self.__dict__.get("_jacobian_constants")
        if packed is None:
            geometry, polar, width, _, _, _, rho = self.strips.kernel_data()
            packed = self._jacobian_constants = Packed((self.frames, self.offsets, geometry, polar, width, float(rho)))
        return packed

    def loads(self, v_ref, omega, wind, controls=None):
        """Total force and moment of the undeformed strips in the rigid motion (v_ref, omega), no gust.
        Complex-safe (derivatives by complex step)."""
        total = self.strips.rigid_motion_totals(self.frames, self.offsets, v_ref, np.zeros((1, 3)), omega, wind,
                                                None, controls)[0]
        return total[:3], total[3:]

    def tail_correction(self, v_ref, v_ref_tables, omega, wind, controls, gust, t):
        """What JSBSim's tables miss on these undeformed strips, (force, moment): their loads in the actual
        motion (v_ref, omega) with the ``gust`` (a posed field or None) at time ``t``, minus their loads at the
        tables' velocity ``v_ref_tables`` without it (JSBSim turns the aircraft about the undeformed CG). Zero
        when no strip is in the gust and the two velocities agree within 1e-9 m/s. One compiled pass."""
        st = self.strips
        g = NO_GUST if gust is None else gust.compiled()
        geometry, polar, width, _, _, _, rho = st.kernel_data()
        out = np.empty(6)
        status = tail_correction_kernel(np.asarray(v_ref, float), np.asarray(v_ref_tables, float), np.asarray(omega, float),
                               np.asarray(wind, float), g, float(t), self.leading_edges, self.offsets, self.frames,
                               st.deflections(controls), geometry, polar, width, rho, out)
        if status >= 0:
            raise gust_extent_error(g, status, t, self.leading_edges)
        return out[:3], out[3:]

    def deformed_correction(self, v_ref, v_ref_tables, omega, wind, controls, gust, t, deformation):
        """:meth:`tail_correction` of the strips displaced, turned and moving by ``deformation`` (batch, na, 12)
        (see :meth:`strip_loads`) in the actual motion: one batched evaluation, column 0 the deformed strips
        with the gust, column 1 the undeformed ones at the tables' velocity without it."""
        d = np.zeros((2,) + np.shape(deformation)[-2:])
        d[0] = deformation
        d[1, :, 6:9] = np.asarray(v_ref_tables, float) - np.asarray(v_ref, float)
        f, m, pos = self.strip_loads(v_ref, omega, wind, controls, gust=gust, t=t, deformation=d, gust_on=_GUST_ON_OFF)
        fm = f.sum(axis=1)
        mm = (cross(pos - self.ref, f) + m).sum(axis=1)
        return fm[0] - fm[1], mm[0] - mm[1]

    def load_jacobian(self, v_ref, omega, wind, controls=None, columns=ALL_COLUMNS):
        """d(force; moment)/d(v_ref, omega) (6, 6) of :meth:`loads` at a real motion: central differences per
        component in ``columns`` (the others' columns zero), one compiled pass
        (:func:`~flexflight.aero.strip.rigid_jacobian_kernel`)."""
        st = self.strips
        geometry, polar, width, _, _, _, rho = st.kernel_data()
        out = np.zeros((6, 6))
        rigid_jacobian_kernel(self.frames, self.offsets, np.asarray(v_ref, float), np.asarray(omega, float),
                              np.asarray(wind, float), st.deflections(controls), geometry, polar, width, rho, columns,
                              out)
        return out

    def strip_loads(self, v_ref, omega, wind, controls=None, *, gust=None, t=0.0, deformation=None, gust_on=None):
        """(forces (..., na, 3), moments about the strip points (..., na, 3), strip points (..., na, 3)).

        ``deformation`` (..., na, 12): the strips' small displacement, rotation, velocity and angular velocity
        relative to the body (a Craig–Bampton fuselage carrying the surfaces); a leading batch axis carries
        through, and ``gust_on`` (B,) of 0/1 switches the gust per batch column. One compiled pass
        (:func:`deformed_loads_kernel`)."""
        st = self.strips
        na = st.na
        d = np.zeros((1, na, 12)) if deformation is None else np.asarray(deformation, float)
        batch = d.shape[:-2]
        d = np.ascontiguousarray(d.reshape(-1, na, 12))
        nb = d.shape[0]
        on = np.ones(nb) if gust_on is None else np.ascontiguousarray(np.broadcast_to(gust_on, (nb,)), float)
        g = NO_GUST if gust is None else gust.compiled()
        geometry, polar, width, _, _, _, rho = st.kernel_data()
        loads, pos = np.empty((nb, na, 6)), np.empty((nb, na, 3))
        status = deformed_loads_kernel(self.frames, self.positions, st.r_le, self.ref, np.asarray(v_ref, float),
                                       np.asarray(omega, float), np.asarray(wind, float), g, float(t), on, d,
                                       st.deflections(controls), geometry, polar, width, rho, SERIES, loads, pos)
        if status >= 0:
            raise gust_extent_error(g, status, t, self.leading_edges)
        shape = batch if deformation is not None else ()
        loads, pos = loads.reshape(shape + (na, 6)), pos.reshape(shape + (na, 3))
        return loads[..., :3], loads[..., 3:], pos


@njit(cache=True)
def deformed_loads_kernel(frames0, pos0, r_le, ref, v_ref, omega, wind, gust, t, gust_on, d, delta, geom, polar, width,
                          rho, series, out, pos):
    """:meth:`RigidAero.strip_loads`: per batch column b, the strips moved by ``d[b]`` (na, 12) — positions
    x = x₀ + u, frames exp(θ~) C₀, velocities v_ref + ω × (x − ref) + u̇ and angular velocities ω + θ̇ — and the
    gust (switched by ``gust_on[b]``) at their leading edges x + C r_le, then their quasi-steady loads in global
    axes (:func:`~flexflight.aero.strip.strip_global_kernel`) into ``out`` (nb, na, 6) and the positions into
    ``pos``. Returns the gust's status (-1: evaluated; else the component beyond its grid)."""
    nb, na = d.shape[0], d.shape[1]
    fr = np.empty((nb, na, 3, 3))
    v = np.empty((nb, na, 3))
    w = np.empty((nb, na, 3))
    g = np.zeros((nb, na, 3))
    x_le = np.empty((na, 3))
    coef = np.empty(9)
    q = np.empty((3, 3))
    status = -1
    for b in range(nb):
        for i in range(na):
            p0, p1, p2 = d[b, i, 3], d[b, i, 4], d[b, i, 5]
            coefficients_at(p0 * p0 + p1 * p1 + p2 * p2, series, coef)
            c1, c2 = coef[0], coef[3]
            # exp(θ~) = I + c1 θ~ + c2 θ~θ~, θ~θ~ = θθᵀ − |θ|² I
            s = p0 * p0 + p1 * p1 + p2 * p2
            q[0, 0] = 1.0 + c2 * (p0 * p0 - s)
            q[1, 1] = 1.0 + c2 * (p1 * p1 - s)
            q[2, 2] = 1.0 + c2 * (p2 * p2 - s)
            q[0, 1] = -c1 * p2 + c2 * p0 * p1
            q[1, 0] = c1 * p2 + c2 * p0 * p1
            q[0, 2] = c1 * p1 + c2 * p0 * p2
            q[2, 0] = -c1 * p1 + c2 * p0 * p2
            q[1, 2] = -c1 * p0 + c2 * p1 * p2
            q[2, 1] = c1 * p0 + c2 * p1 * p2
            for r in range(3):
                for c in range(3):
                    fr[b, i, r, c] = q[r, 0] * frames0[i, 0, c] + q[r, 1] * frames0[i, 1, c] + q[r, 2] * frames0[i, 2, c]
            x0, x1, x2 = pos0[i, 0] + d[b, i, 0], pos0[i, 1] + d[b, i, 1], pos0[i, 2] + d[b, i, 2]
            pos[b, i, 0], pos[b, i, 1], pos[b, i, 2] = x0, x1, x2
            r0, r1, r2 = x0 - ref[0], x1 - ref[1], x2 - ref[2]
            v[b, i, 0] = v_ref[0] + (omega[1] * r2 - omega[2] * r1) + d[b, i, 6]
            v[b, i, 1] = v_ref[1] + (omega[2] * r0 - omega[0] * r2) + d[b, i, 7]
            v[b, i, 2] = v_ref[2] + (omega[0] * r1 - omega[1] * r0) + d[b, i, 8]
            for k in range(3):
                w[b, i, k] = omega[k] + d[b, i, 9 + k]
                x_le[i, k] = pos[b, i, k] + (fr[b, i, k, 0] * r_le[i, 0] + fr[b, i, k, 1] * r_le[i, 1]
                                             + fr[b, i, k, 2] * r_le[i, 2])
        if gust_on[b] != 0.0:
            st = gust_velocity_kernel(x_le, t, gust, g[b])
            if st >= 0 and status < 0:
                status = st
            for i in range(na):
                for k in range(3):
                    g[b, i, k] *= gust_on[b]
    strip_global_kernel(fr, v, w, wind, g, delta, geom, polar, width, rho, out)
    return status


@njit(cache=True)
def tail_correction_kernel(v_ref, v_tab, omega, wind, gust, t, x_le, r, frames, delta, geom, polar, width, rho, out):
    """:meth:`RigidAero.tail_correction`: the gust at the leading edges ``x_le``, then zero if no strip is in it
    and the two velocities are within 1e-9, else :func:`~flexflight.aero.strip.rigid_difference_kernel` of the
    two columns; ``out`` (6,) force, moment. Returns the gust's status (-1: evaluated)."""
    na = x_le.shape[0]
    g = np.zeros((1, na, 3))
    status = gust_velocity_kernel(x_le, t, gust, g[0])
    differs = False
    for i in range(na):
        for k in range(3):
            differs = differs or g[0, i, k] != 0.0
    dv = np.empty((1, 3))
    for k in range(3):
        dv[0, k] = v_tab[k] - v_ref[k]
        differs = differs or not abs(v_ref[k] - v_tab[k]) <= 1e-9
    diff = np.zeros(6)
    if differs:
        rigid_difference_kernel(frames, r, v_ref, dv, omega, wind, g, delta, geom, polar, width, rho, diff)
    for k in range(6):
        out[k] = 0.0 + diff[k]
    return status
