"""The vortex lattice (flexflight.aero.vlm) on rigid wings against an independent code and the elliptic limit.

Peer: AeroSandbox's ``VortexLatticeMethod`` (P. Sharpe, MIT; horseshoe vortices, its own Biot–Savart and
meshing) on the same planform and the same uniform panels; its trailing legs run along the geometry's x axis,
so ours are given the same wake direction. Tolerance: 2 % on the lift slope and on every column's lift (the
issue's), though the two lattices agree to about 0.05 % (the horseshoe and ring forms of one method differ only
in where the near-field load is taken)."""

import numpy as np
import pytest

from flexflight.aero.vlm import VortexLattice, grid_from_edges

asb = pytest.importorskip("aerosandbox")

RHO, SPEED = 1.225, 10.0


def _asb_wing(stations, nc, alpha_deg):
    """AeroSandbox on a symmetric wing of straight segments between ``stations`` (le x, y, z, chord), uniform
    panels: (CL, the right half's column lifts (force z, N), ordered root to tip)."""
    foil = asb.Airfoil("naca0012")  # symmetric: no camber in the thin-surface mesh
    xsecs = [asb.WingXSec(xyz_le=[x, y, z], chord=c, airfoil=foil) for x, y, z, c in stations]
    wing = asb.Wing(symmetric=True, xsecs=xsecs)
    area = wing.area()
    span = wing.span()
    plane = asb.Airplane(wings=[wing], s_ref=area, c_ref=area / span, b_ref=span)
    vlm = asb.VortexLatticeMethod(plane, asb.OperatingPoint(velocity=SPEED, alpha=alpha_deg, atmosphere=asb.Atmosphere(0)),
                                  spanwise_resolution=_asb_wing.per_segment, chordwise_resolution=nc,
                                  spanwise_spacing_function=np.linspace, chordwise_spacing_function=np.linspace)
    out = vlm.run()
    cp = vlm.collocation_points
    right = cp[:, 1] > 0
    ys = np.round(cp[right, 1], 9)
    cols = np.unique(ys)
    fz = np.array([vlm.forces_geometry[right][ys == y, 2].sum() for y in cols])
    return float(out["CL"]), fz, float(vlm.op_point.atmosphere.density()), area


def _ours(stations, nc, per_segment, alpha_deg, density):
    """Our lattice on the same half wing mirrored in y = 0: (CL, column lifts (force z), area)."""
    st = np.asarray(stations, float)
    le, ch = [], []
    for k in range(len(st) - 1):
        s = np.linspace(0.0, 1.0, per_segment + 1)[: -1 if k < len(st) - 2 else None]
        le.append(st[k, :3] + s[:, None] * (st[k + 1, :3] - st[k, :3]))
        ch.append(st[k, 3] + s * (st[k + 1, 3] - st[k, 3]))
    le, ch = np.concatenate(le), np.concatenate(ch)
    te = le + np.outer(ch, [1.0, 0.0, 0.0])
    lat = VortexLattice([grid_from_edges(le, te, nc)], wake_direction=[1.0, 0.0, 0.0], mirror_y=0.0)
    a = np.radians(alpha_deg)
    u = SPEED * np.array([np.cos(a), 0.0, np.sin(a)])
    f = lat.panel_forces(lat.solve(u), u, density)
    fz = np.bincount(lat.column, weights=f[:, 2])
    dy = np.diff(le[:, 1])
    area = 2 * np.sum(0.5 * (ch[1:] + ch[:-1]) * np.abs(dy) * np.hypot(1.0, np.diff(le[:, 2]) / dy))
    lift = 2 * (f[:, 2].sum() * np.cos(a) - f[:, 0].sum() * np.sin(a))
    return lift / (0.5 * density * SPEED ** 2 * area), fz


def _compare(stations, nc, per_segment):
    _asb_wing.per_segment = per_segment
    slopes, loads = [], []
    for alpha in (0.0, 4.0):
        cl_a, fz_a, rho, _ = _asb_wing(stations, nc, alpha)
        cl_o, fz_o = _ours(stations, nc, per_segment, alpha, rho)
        slopes.append((cl_a, cl_o))
        loads.append((fz_a, fz_o))
    da = np.radians(4.0)
    slope_a = (slopes[1][0] - slopes[0][0]) / da
    slope_o = (slopes[1][1] - slopes[0][1]) / da
    fz_a, fz_o = loads[1]
    return slope_a, slope_o, fz_a, fz_o


@pytest.mark.parametrize("aspect_ratio", [4, 8, 32])
def test_rectangular_wing_lift_slope_and_span_loading_match_aerosandbox(aspect_ratio):
    # a flat rectangular wing, chord 1 m: 2 spanwise panels per chord (per semi-span), 4 chordwise
    s = aspect_ratio / 2
    stations = [(0.0, 0.0, 0.0, 1.0), (0.0, s, 0.0, 1.0)]
    slope_a, slope_o, fz_a, fz_o = _compare(stations, 4, int(2 * s))
    assert slope_o == pytest.approx(slope_a, rel=0.02)
    assert np.abs(fz_o - fz_a).max() <= 0.02 * np.abs(fz_a).max()


def test_swept_tapered_dihedral_wing_matches_aerosandbox():
    # 30 deg leading-edge sweep, taper 0.5, 8 deg dihedral, semi-span 5 m, root chord 2 m
    s, cr, ct = 5.0, 2.0, 1.0
    sweep, dihedral = np.radians(30.0), np.radians(8.0)
    stations = [(0.0, 0.0, 0.0, cr), (s * np.tan(sweep), s, s * np.tan(dihedral), ct)]
    slope_a, slope_o, fz_a, fz_o = _compare(stations, 4, 12)
    assert slope_o == pytest.approx(slope_a, rel=0.02)
    assert np.abs(fz_o - fz_a).max() <= 0.02 * np.abs(fz_a).max()


def test_mirror_image_equals_the_whole_wing():
    # the image in y = 0 of a symmetric load is the whole wing's other half: to the far wake's closing segments
    # (the wake is 1000 lattice extents long, the whole wing's twice the half's: 1e-4 covers their ~2e-5)
    y = np.linspace(0.0, 3.0, 7)
    le = np.stack([0.2 * y, y, 0.1 * y], axis=1)
    te = le + [1.0, 0.0, 0.0]
    half = VortexLattice([grid_from_edges(le, te, 3)], wake_direction=[1, 0, 0], mirror_y=0.0)
    full_le = np.concatenate([le[::-1] * [1, -1, 1], le[1:]])
    full = VortexLattice([grid_from_edges(full_le, full_le + [1.0, 0, 0], 3)], wake_direction=[1, 0, 0])
    u = np.array([10.0, 0.0, 0.7])
    g_half, g_full = half.solve(u), full.solve(u)
    np.testing.assert_allclose(g_full[len(g_half):], g_half, rtol=1e-4)
    np.testing.assert_allclose(half.induced_drag(g_half, 10.0, 1.0), full.induced_drag(g_full, 10.0, 1.0), rtol=1e-4)


def test_elliptic_wing_reaches_the_induced_drag_limit():
    # an elliptic planform (straight quarter-chord line), aspect ratio 8: CDi -> CL^2 / (pi AR) (span
    # efficiency 1, Prandtl's lifting-line optimum) as the cosine-spaced lattice is refined; at 80 spanwise
    # panels per semi-span it is within 1 % (measured 0.45 %, falling about as 1/n: 3.1 %, 1.3 %, 0.45 % at
    # 20, 40, 80)
    aspect_ratio, span = 8.0, 8.0
    c0 = 4 * span / (np.pi * aspect_ratio)
    th = np.linspace(0, np.pi / 2, 81)
    y = 0.5 * span * np.sin(th)
    c = np.maximum(c0 * np.sqrt(np.clip(1 - (2 * y / span) ** 2, 0, None)), 1e-3 * c0)
    le = np.stack([0.25 * (c0 - c), y, 0 * y], axis=1)
    lat = VortexLattice([grid_from_edges(le, le + np.outer(c, [1, 0, 0]), 4)], wake_direction=[1, 0, 0],
                        mirror_y=0.0)
    a = np.radians(4.0)
    u = np.array([np.cos(a), 0.0, np.sin(a)])
    g = lat.solve(u)
    f = lat.panel_forces(g, u, 1.0).sum(axis=0) * 2
    area = span ** 2 / aspect_ratio
    cl = (f[2] * np.cos(a) - f[0] * np.sin(a)) / (0.5 * area)
    cdi = lat.induced_drag(g, 1.0, 1.0) / (0.5 * area)
    assert cdi == pytest.approx(cl ** 2 / (np.pi * aspect_ratio), rel=0.01)
