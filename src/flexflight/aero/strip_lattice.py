r"""The 3D correction of the strips: a vortex lattice on the deformed lifting surfaces.

Every strip of :class:`~flexflight.aero.strip.StripAero` becomes one spanwise column of a
:class:`~flexflight.aero.vlm.VortexLattice` on the wing's *current* shape: its leading and trailing edges at
the node's deformed position and frame, the column's sides midway to the neighbouring strips (the strips' own
dual cells), ``chord_panels`` panels from leading to trailing edge. The air's velocity relative to the
surface at each collocation point is the strip's — free stream plus gust less the node's velocity and its
rotation's, :math:`u = w_\infty + w_g - V - \Omega\times r` — so the lattice flies the wing exactly as the
strips do.

The lattice's column circulation :math:`\Gamma_k` is what a flat-plate section in 2D would carry under the
normal wash :math:`w_{3D,k} = \Gamma_k/(\pi c_k)` (thin-aerofoil theory: :math:`\Gamma = \pi c\,w`). The
difference from the strip's own geometric wash at its three-quarter chord, :math:`w_k = u_{3/4}\cdot n_k`, is the
induced velocity of the rest of the wing, its wake and its tips,

.. math:: w_{i,k} = \Gamma_k/(\pi c_k) - w_k ,

handed to strip k as an air velocity :math:`w_{i,k}\,n_k` (global axes) added to the free stream. The strips
then keep their own polar, stall, flaps and unsteady models on the effective angle of attack; a flat-plate
strip (:math:`c_{l\alpha} = 2\pi`, no flap) carries exactly the lattice's lift in the linear range. This is
the "α-correction" of strip loads by a lifting-surface method (as in Van Dam's decambering, or ASWING's
lifting line with its section polars); the flap's own 3D induced velocity is left out (the lattice sees the
surface's chord line only).
"""

from __future__ import annotations

import numpy as np

from flexflight.aero.vlm import VortexLattice, grid_from_edges
from flexflight.errors import InputError


def surface_chains(strip):
    """Each lifting surface's strips in order along its span: a list of index arrays into the strips, one
    per surface (a surface's strips must form one unbranched chain of beam elements)."""
    beam = strip.beam
    conn = np.asarray(beam.connectivity)
    chains = []
    strip_of = -np.ones(beam.n_nodes, dtype=int)
    strip_of[strip.nodes] = np.arange(strip.na)
    for si, name in enumerate(strip.surface_names):
        mine = np.nonzero(strip.strip_surface == si)[0]
        if len(mine) < 2:
            raise InputError(beam.model.source, f"aero.surfaces.{name}.members",
                             "at least one element for the vortex lattice (two strips)")
        owner = np.full(beam.n_nodes, -1)
        owner[strip.nodes[mine]] = 1
        links = {int(k): [] for k in mine}
        for a, b in conn[:, [0, -1]]:
            if owner[a] > 0 and owner[b] > 0:
                links[int(strip_of[a])].append(int(strip_of[b]))
                links[int(strip_of[b])].append(int(strip_of[a]))
        ends = [k for k, v in links.items() if len(v) == 1]
        if len(ends) != 2 or any(len(v) > 2 for v in links.values()):
            raise InputError(beam.model.source, f"aero.surfaces.{name}.members",
                             "members forming one unbranched chain of elements for the vortex lattice")
        order, prev = [min(ends)], -1
        while len(order) < len(mine):
            nxt = [k for k in links[order[-1]] if k != prev]
            prev = order[-1]
            order.append(nxt[0])
        chains.append(np.array(order))
    return chains


class StripLattice:
    """The vortex lattice of a strip set (``strip``) on its beam's deformed shape; ``chord_panels`` per strip,
    mirrored in the plane y = ``mirror_y`` (global axes) or not (None)."""

    def __init__(self, strip, *, chord_panels: int = 4, mirror_y: float | None = None):
        self.strip = strip
        self.chord_panels = int(chord_panels)
        self.mirror_y = mirror_y
        self.chains = surface_chains(strip)
        self.order = np.concatenate(self.chains)  # strips in lattice-column order
        self.r_te = strip.r_le + strip.chord[:, None] * strip.c

    def lattice(self, frames, positions, wake_direction):
        """The :class:`VortexLattice` of the strips' deformed shape: ``frames`` (na, 3, 3) and ``positions``
        (na, 3) of their nodes; the wake along ``wake_direction``."""
        le = positions + np.einsum("nij,nj->ni", frames, self.strip.r_le)
        te = positions + np.einsum("nij,nj->ni", frames, self.r_te)
        grids = []
        for chain in self.chains:
            a, b = le[chain], te[chain]
            ea = np.concatenate([a[:1], 0.5 * (a[1:] + a[:-1]), a[-1:]])
            eb = np.concatenate([b[:1], 0.5 * (b[1:] + b[:-1]), b[-1:]])
            grids.append(grid_from_edges(ea, eb, self.chord_panels))
        return VortexLattice(grids, wake_direction=wake_direction, mirror_y=self.mirror_y)

    def induced_velocity(self, frames, positions, velocities, wind, gust=None):
        r"""The induced air velocity at every strip (na, 3), global axes: :math:`w_{i,k}\,n_k` (module text).

        ``frames`` (na, 3, 3), ``positions`` (na, 3) of the strips' nodes, ``velocities`` (na, 6) their
        (V, Omega) in the node frames, ``wind`` (3,) the free stream, ``gust`` (na, 3) the gust at each strip
        (global) or None."""
        st = self.strip
        frames = np.asarray(frames, float)
        positions = np.asarray(positions, float)
        wind = np.asarray(wind, float)
        v = np.einsum("nij,nj->ni", frames, velocities[:, :3])
        om = np.einsum("nij,nj->ni", frames, velocities[:, 3:])
        air = np.broadcast_to(wind, (st.na, 3)) + (0.0 if gust is None else np.asarray(gust, float))
        speed = np.linalg.norm(wind)
        lat = self.lattice(frames, positions, wind / speed if speed > 0 else frames[0] @ st.c[0])
        k = self.order[lat.column]  # the strip of every panel
        onset = air[k] - v[k] - np.cross(om[k], lat.collocation - positions[k])
        gamma = lat.column_circulation(lat.solve(onset))  # column by column, in self.order
        n = np.einsum("nij,nj->ni", frames, st.n)[self.order]
        # the lattice's normal of each column against the strip's lift direction (a chain may run either way)
        sign = np.sign(np.einsum("ij,ij->i", lat.normal[lat.trailing], n))
        r34 = np.einsum("nij,nj->ni", frames, st.r_34)[self.order]
        u34 = air[self.order] - v[self.order] - np.cross(om[self.order], r34)
        w_geo = np.einsum("ij,ij->i", u34, n)
        w_ind = sign * gamma / (np.pi * st.chord[self.order]) - w_geo
        out = np.empty((st.na, 3))
        out[self.order] = w_ind[:, None] * n
        return out
