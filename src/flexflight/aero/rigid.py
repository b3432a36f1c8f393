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
from flexflight.aero.strip import ALL_COLUMNS, StripAero, rigid_difference_kernel, rigid_jacobian_kernel
from flexflight.packed import Packed
from flexflight.rotations import cross, exp_so3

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
        through, and ``gust_on`` (B,) of 0/1 switches the gust per batch column."""
        st = self.strips
        frames, pos, x_le, r = self.frames, self.positions, self.leading_edges, self.offsets
        w, v_rel = np.asarray(omega), 0.0
        if deformation is not None:
            d = np.asarray(deformation)
            moved = False
            if d[..., 3:6].any():
                frames = np.einsum("...nij,njk->...nik", exp_so3(d[..., 3:6]), frames)
                moved = True
            if d[..., 0:3].any():
                pos = pos + d[..., 0:3]
                moved = True
            if d[..., 9:12].any():
                w = w + d[..., 9:12]
            v_rel = d[..., 6:9]
            if moved:
                r = pos - self.ref
                x_le = pos + np.einsum("...ij,...j->...i", frames, st.r_le)
        v = v_ref + cross(np.asarray(omega), r) + v_rel
        g_glob = None
        if gust is not None:
            g_glob = np.asarray(gust.velocity(t, np.asarray(x_le).reshape(-1, 3)), float).reshape(np.shape(x_le))
            if gust_on is not None:
                g_glob = g_glob * np.asarray(gust_on, float)[:, None, None]
        f, m = st.evaluate_global(frames, v, w, wind, g_glob, controls)
        return f, m, np.broadcast_to(pos, f.shape)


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
