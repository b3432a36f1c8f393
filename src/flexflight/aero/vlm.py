r"""A steady vortex lattice on lifting surfaces of any shape (the deformed wing's included).

Each surface is a grid of corner points ``(n_span + 1, n_chord + 1, 3)``: spanwise stations, each from its
leading edge (chordwise index 0) to its trailing edge. Every panel carries a vortex ring (Katz & Plotkin,
*Low-Speed Aerodynamics*, 2nd ed., 2001, §12.3): its front segment on the panel's quarter-chord line, its
rear on the next panel's, the collocation point at the panel's three-quarter chord, midway across the span.
The trailing-edge rings shed a steady wake, one ring of the same strength from the ring's rear corners
``far`` lengths along the wake direction, so that the trailing edge carries no load (Kutta's condition).
Flow tangency at every collocation point,

.. math:: \sum_j A_{ij}\,\Gamma_j = -\,u_i\cdot n_i,

with :math:`u_i` the air's velocity relative to the surface there, gives the ring strengths. The load of a
panel is Kutta–Joukowski's on its front segment, :math:`\rho\,u\times\Gamma_{net}\,l` with the net bound
circulation :math:`\Gamma_{net}` (the ring's less the one ahead of it) and the onset velocity :math:`u` at the
segment's midpoint (the induced velocity left out: the near-field lift; the induced drag is Trefftz's,
:meth:`VortexLattice.induced_drag`).

A lattice may be mirrored in a plane :math:`y = y_0` (``mirror_y``): the image of every ring, of the
same strength in the reflected flow (a symmetric load), joins the influence; a clamped half wing then flies
as the whole wing. Biot–Savart's law of a straight segment (Katz & Plotkin eq. 10.115) is evaluated for
every (point, segment) pair at once with numpy; a core radius of ``core`` times the segment length
removes the singularity on the segment's line.
"""

from __future__ import annotations

import numpy as np

#: length of the steady wake behind the trailing edge, in lengths of the lattice's extent
WAKE_LENGTH = 1.0e3
#: relative core radius of the vortex segments (of each segment's length)
CORE = 1.0e-6


def segment_velocity(points, a, b, *, core=CORE):
    """Velocity at ``points`` (np, 3) induced by unit-strength straight vortex segments from ``a`` to ``b``
    (ns, 3) each: (np, ns, 3). Katz & Plotkin (2001) eq. 10.115, the segment's core ``core`` × its length."""
    r1 = points[:, None, :] - a[None, :, :]
    r2 = points[:, None, :] - b[None, :, :]
    r0 = (b - a)[None, :, :]
    c = np.cross(r1, r2)
    c2 = np.einsum("...k,...k->...", c, c)
    n1 = np.sqrt(np.einsum("...k,...k->...", r1, r1))
    n2 = np.sqrt(np.einsum("...k,...k->...", r2, r2))
    l2 = np.einsum("...k,...k->...", r0, r0)
    dot = np.einsum("...k,...k->...", r0, r1 / np.maximum(n1, 1e-300)[..., None] - r2 / np.maximum(n2, 1e-300)[..., None])
    eps = (core * core) * l2 * l2  # |r1 x r2|^2 = (d |r0|)^2: a core of radius core |r0|
    k = dot / (4 * np.pi * np.maximum(c2 + eps, 1e-300))  # (a zero-length segment induces nothing)
    return c * k[..., None]


def ring_segments(corners):
    """The four segments (a, b) of rings with corners ``corners`` (n, 4, 3) in the order front-left,
    front-right, rear-right, rear-left: (4 n, 3) each, ring by ring (front, right, rear, left)."""
    a = corners
    b = np.roll(corners, -1, axis=1)
    return a.reshape(-1, 3), b.reshape(-1, 3)


class VortexLattice:
    """Vortex rings on the panels of ``grids`` (a list of (n_span + 1, n_chord + 1, 3) corner grids).

    ``wake_direction`` (3,): the direction the steady wake trails in (the free stream's); ``mirror_y``: the
    plane y = mirror_y of a symmetric load, or None. Panels are numbered surface by surface, spanwise
    column by column, chordwise within a column (leading edge first); ``columns`` (n_columns,) lists each
    column's panels' first index, ``n_chord`` per surface."""

    def __init__(self, grids, *, wake_direction, mirror_y=None, core=CORE):
        grids = [np.asarray(g, float) for g in grids]
        for g in grids:
            if g.ndim != 3 or g.shape[0] < 2 or g.shape[1] < 2 or g.shape[2] != 3:
                raise ValueError(f"a lattice grid is (n_span + 1 >= 2, n_chord + 1 >= 2, 3), not {g.shape}")
        self.grids = grids
        d = np.asarray(wake_direction, float)
        self.wake_direction = d / np.linalg.norm(d)
        self.mirror_y = mirror_y
        self.core = core
        panels, rings, te, col_of, nc_of = [], [], [], [], []
        column = 0
        for g in grids:
            ns, nc = g.shape[0] - 1, g.shape[1] - 1
            # quarter-chord lines of the panels: the rings' front segments; the last ring's rear at the TE
            q = g[:, :-1] + 0.25 * (g[:, 1:] - g[:, :-1])  # (ns + 1, nc, 3)
            q = np.concatenate([q, g[:, -1:] + 0.25 * (g[:, -1:] - g[:, -2:-1])], axis=1)  # wake start a 1/4 aft
            for i in range(ns):
                for k in range(nc):
                    panels.append([g[i, k], g[i + 1, k], g[i + 1, k + 1], g[i, k + 1]])
                    rings.append([q[i, k], q[i + 1, k], q[i + 1, k + 1], q[i, k + 1]])
                    te.append(k == nc - 1)
                    col_of.append(column)
                column += 1
                nc_of.append(nc)
        self.panel_corners = np.array(panels)  # (n, 4, 3): FL, FR, RR, RL
        self.ring_corners = np.array(rings)
        self.trailing = np.array(te)
        self.column = np.array(col_of)
        self.n_columns = column
        self.n = len(panels)
        p = self.panel_corners
        self.collocation = 0.5 * ((0.25 * p[:, 0] + 0.75 * p[:, 3]) + (0.25 * p[:, 1] + 0.75 * p[:, 2]))
        nrm = np.cross(p[:, 2] - p[:, 0], p[:, 1] - p[:, 3])
        self.area = 0.5 * np.linalg.norm(nrm, axis=1)
        self.normal = nrm / np.linalg.norm(nrm, axis=1)[:, None]
        r = self.ring_corners
        self.bound_mid = 0.5 * (r[:, 0] + r[:, 1])
        self.bound = r[:, 1] - r[:, 0]
        extent = np.ptp(np.concatenate([g.reshape(-1, 3) for g in grids]), axis=0).max()
        self.far = WAKE_LENGTH * max(extent, 1e-12)
        self.aic = self.normal_influence(self.collocation)

    def _wake_rings(self):
        r = self.ring_corners[self.trailing]
        tail = self.far * self.wake_direction
        return np.stack([r[:, 3], r[:, 2], r[:, 2] + tail, r[:, 3] + tail], axis=1)

    def velocity_influence(self, points):
        """Velocity at ``points`` (np, 3) per unit strength of every ring, with its wake if it sheds one and
        the mirror image if any: (np, n, 3)."""
        points = np.asarray(points, float)
        out = self._rings_velocity(points, self.ring_corners, self._wake_rings())
        if self.mirror_y is not None:
            m = np.array([1.0, -1.0, 1.0])
            shift = np.array([0.0, 2 * self.mirror_y, 0.0])
            # the reflected ring, corners in the same order, turns the other way: its strength is -Gamma
            out -= self._rings_velocity(points, self.ring_corners * m + shift, self._wake_rings() * m + shift)
        return out

    def _rings_velocity(self, points, rings, wakes):
        a, b = ring_segments(rings)
        v = segment_velocity(points, a, b, core=self.core).reshape(len(points), self.n, 4, 3).sum(axis=2)
        if len(wakes):
            a, b = ring_segments(wakes)
            vw = segment_velocity(points, a, b, core=self.core).reshape(len(points), len(wakes), 4, 3).sum(axis=2)
            v[:, self.trailing] += vw
        return v

    def normal_influence(self, points, normals=None):
        """(np, n): the normal velocity at ``points`` along ``normals`` (default: the panels' own, for the
        collocation points) per unit ring strength."""
        normals = self.normal if normals is None else np.asarray(normals, float)
        return np.einsum("pjk,pk->pj", self.velocity_influence(points), normals)

    def solve(self, onset):
        """The ring strengths (n,) for the air's velocity relative to the surface at every collocation point,
        ``onset`` (n, 3) or (3,) (free stream less the surface's motion, plus any gust)."""
        onset = np.broadcast_to(np.asarray(onset, float), (self.n, 3))
        return np.linalg.solve(self.aic, -np.einsum("ik,ik->i", onset, self.normal))

    def net_circulation(self, gamma):
        """The net bound circulation of every panel's front segment (n,): its ring's less the one ahead."""
        net = np.array(gamma, float)
        ahead = np.ones(self.n, bool)
        ahead[0] = False
        ahead[1:] = self.column[1:] == self.column[:-1]
        net[ahead] -= gamma[np.nonzero(ahead)[0] - 1]
        return net

    def panel_forces(self, gamma, onset, density):
        """Kutta–Joukowski's force on every panel's front segment, rho u x Gamma_net l (n, 3), with the onset
        velocity ``onset`` (n, 3) or (3,) at the segment."""
        onset = np.broadcast_to(np.asarray(onset, float), (self.n, 3))
        return density * np.cross(onset, self.bound) * self.net_circulation(gamma)[:, None]

    def column_circulation(self, gamma):
        """Every spanwise column's total bound circulation (n_columns,): its trailing-edge ring's strength."""
        return np.asarray(gamma)[self.trailing]

    def induced_drag(self, gamma, speed, density):
        r"""Trefftz-plane induced drag (N) of the whole lattice (with its image if mirrored): the trailing legs
        in the plane normal to the wake, as 2D point vortices, :math:`D_i = \tfrac12\rho\sum_j \Gamma_j
        (w_j\cdot n_j)\,s_j` over the wake's spanwise segments (strength Γ_j, length s_j, unit normal n_j)."""
        d = self.wake_direction
        r = self.ring_corners[self.trailing]
        g = self.column_circulation(gamma)
        a, b = r[:, 3], r[:, 2]
        if self.mirror_y is not None:
            m = np.array([1.0, -1.0, 1.0])
            shift = np.array([0.0, 2 * self.mirror_y, 0.0])
            a, b, g = np.concatenate([a, b * m + shift]), np.concatenate([b, a * m + shift]), np.concatenate([g, g])
        # project on the Trefftz plane
        a = a - np.outer(a @ d, d)
        b = b - np.outer(b @ d, d)
        seg = b - a
        length = np.linalg.norm(seg, axis=1)
        normal = np.cross(d, seg) / length[:, None]  # in the plane, normal to the segment
        mid = 0.5 * (a + b)
        # 2D point vortices at the segments' ends: +Gamma at b, -Gamma at a (a horseshoe's legs)
        ends = np.concatenate([b, a])
        strength = np.concatenate([g, -g])
        rr = mid[:, None, :] - ends[None, :, :]
        rr = rr - np.einsum("pjk,k->pj", rr, d)[..., None] * d
        r2 = np.maximum(np.einsum("pjk,pjk->pj", rr, rr), 1e-300)
        w = np.cross(d, rr) * (strength / (2 * np.pi * r2))[..., None]  # Γ d x r / (2π r²)
        wn = np.einsum("pjk,pk->p", w.sum(axis=1)[:, None, :], normal)
        return -0.5 * density * np.sum(g * wn * length)


def grid_from_edges(leading, trailing, n_chord, spacing="uniform"):
    """Corner grid (n_span + 1, n_chord + 1, 3) between the spanwise stations' ``leading`` and ``trailing``
    edges (n_span + 1, 3) each, chordwise ``uniform`` or ``cosine`` spaced."""
    s = np.linspace(0.0, 1.0, n_chord + 1)
    if spacing == "cosine":
        s = 0.5 * (1 - np.cos(np.pi * s))
    elif spacing != "uniform":
        raise ValueError(f"chordwise spacing is 'uniform' or 'cosine', not {spacing!r}")
    le, te = np.asarray(leading, float), np.asarray(trailing, float)
    return le[:, None, :] + s[None, :, None] * (te - le)[:, None, :]
