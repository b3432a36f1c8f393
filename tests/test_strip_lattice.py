"""Strips corrected by the vortex lattice on the deformed wing (flexflight.aero.strip_lattice, ``--aero vlm``).

The shipped Patil HALE semi-wing (aircraft/patil_hale/wing.toml: 16 m, chord 1 m, flat plate cl_alpha = 2 pi,
mirrored in its root plane: the whole wing's aspect ratio 32), made rigid (stiffness x 1e6), at 25 m/s and 2 deg
root angle. Peer: AeroSandbox's VortexLatticeMethod on the same stations (the strips' dual cells: the root, the
element midpoints, the tip) and 4 chordwise panels. Tolerance 2 % of each strip's lift per length (the issue's),
where the two agree to 0.03 % (the strips' arctan against the lattice's linear tangency, at 2 deg)."""

import dataclasses

import numpy as np
import pytest

from flexflight.aero.system import AeroelasticSystem
from flexflight.analysis.aeroelastic import LATTICE_TOL, equilibrium
from flexflight.errors import InputError
from flexflight.model_io import load_model
from flexflight.paths import aircraft_dir
from flexflight.structure.wing import scaled_stiffness

WING = aircraft_dir() / "patil_hale" / "wing.toml"
SPEED, ALPHA = 25.0, np.radians(2.0)


def _rigid_equilibrium(aero_model):
    model = scaled_stiffness(load_model(WING), 1e6)
    system = AeroelasticSystem(model, speed=SPEED, root_angle=ALPHA, gust=None, aero_model=aero_model)
    eq = equilibrium(system)
    out = system.strip_outputs(eq.y)
    order = np.argsort(out["positions"][:, 1])
    return system, eq, out["positions"][order, 1], out["lift_per_length"][order]


def test_rigid_hale_wing_span_loading_matches_aerosandbox():
    asb = pytest.importorskip("aerosandbox")
    system, eq, y, lift = _rigid_equilibrium("vlm")
    assert eq.lattice_passes >= 2
    edges = np.concatenate([[0.0], 0.5 * (y[1:] + y[:-1]), [y[-1]]])
    foil = asb.Airfoil("naca0012")
    wing = asb.Wing(symmetric=True, xsecs=[asb.WingXSec(xyz_le=[0.0, e, 0.0], chord=1.0, airfoil=foil) for e in edges])
    plane = asb.Airplane(wings=[wing], s_ref=32.0, c_ref=1.0, b_ref=32.0)
    rho = system.density
    atmo = asb.Atmosphere(altitude=0.0)
    vlm = asb.VortexLatticeMethod(plane, asb.OperatingPoint(atmosphere=atmo, velocity=SPEED, alpha=np.degrees(ALPHA)),
                                  spanwise_resolution=1, chordwise_resolution=4,
                                  spanwise_spacing_function=np.linspace, chordwise_spacing_function=np.linspace)
    vlm.run()
    cp, f = vlm.collocation_points, vlm.forces_geometry
    scale = rho / float(atmo.density())
    ref = []
    for a, b in zip(edges[:-1], edges[1:]):
        col = (cp[:, 1] > a) & (cp[:, 1] < b)
        fz, fx = f[col, 2].sum(), f[col, 0].sum()
        ref.append(scale * (fz * np.cos(ALPHA) - fx * np.sin(ALPHA)) / (b - a))
    ref = np.array(ref)
    np.testing.assert_allclose(lift, ref, rtol=0.0, atol=0.02 * ref.max())
    # the tip's strip carries little more than half of its 2D lift (measured 53 %), the root's 96 %: the tip loss
    # that strip theory has not
    _, _, _, lift_2d = _rigid_equilibrium("strip")
    assert lift[-1] < 0.6 * lift_2d[-1]
    assert lift[0] == pytest.approx(0.966 * lift_2d[0], rel=0.01)


def test_lattice_fixed_point_is_converged():
    # the equilibrium's induced velocity is the lattice's on that very shape (the fixed point's own tolerance)
    model = load_model(WING)
    system = AeroelasticSystem(model, speed=SPEED, root_angle=ALPHA, gust=None, aero_model="vlm")
    eq = equilibrium(system)
    again = system.induced_velocity(eq.y)
    assert np.abs(again - system.induced).max() <= 10 * LATTICE_TOL * SPEED


@pytest.mark.parametrize("edit, key", [
    (lambda t: t.replace('unsteady = "wagner"', 'unsteady = "wagner"\nmodel = "panel"'), "aero.model"),
    (lambda t: t.replace("chord_panels = 4", "chord_panels = 0"), "aero.vlm.chord_panels"),
    (lambda t: t.replace("chord_panels = 4", "chord_panel = 4"), "aero.vlm.chord_panel"),
])
def test_bad_lattice_input_names_file_and_key(tmp_path, edit, key):
    path = tmp_path / "wing.toml"
    path.write_text(edit(WING.read_text()))
    with pytest.raises(InputError) as info:
        load_model(path)
    assert key in str(info.value) and str(path) in str(info.value)


def test_flight_refuses_a_lattice_wing():
    from flexflight.structure.wing import strip_aero_only

    model = load_model(WING)
    strip_aero_only(model)  # the shipped wing flies strips
    with pytest.raises(InputError, match="aero.model"):
        strip_aero_only(dataclasses.replace(model, aero=dataclasses.replace(model.aero, model="vlm")))


def test_flexible_hale_wing_strip_against_lattice():
    # docs/validation/patil_hale_vlm.md at 2 deg: regression values (our own output, labelled as such, 1e-4), and
    # the page's explanation as checks: the tip loss lowers the rigid wing's root moment by 11.8 %, the flexible
    # wing's by more (its elastic twist, at 25 of 37 m/s divergence, amplifies the difference)
    model = load_model(WING)
    out = {}
    for aero_model in ("strip", "vlm"):
        system = AeroelasticSystem(model, speed=SPEED, root_angle=ALPHA, gust=None, aero_model=aero_model)
        eq = equilibrium(system)
        out[aero_model] = (system.point_positions(eq.y)["tip"][2], system.root_load(eq.y)[3])
    assert out["strip"] == pytest.approx((3.9748, 1220.22), rel=1e-4)
    assert out["vlm"] == pytest.approx((3.2912, 1035.39), rel=1e-4)
    assert out["vlm"][1] / out["strip"][1] < 1 - 0.118
