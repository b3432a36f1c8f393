"""Aerofoil section polars from table files (flexflight.polar_io, flexflight.aero.polar): the format's errors,
the lookup, and the HALE wing with tables in place of its flat-plate polar."""

import math
import tomllib

import numpy as np
import pytest

from flexflight.aero.polar import table_lookup, table_row
from flexflight.aero.system import AeroelasticSystem
from flexflight.analysis.aeroelastic import equilibrium
from flexflight.errors import InputError
from flexflight.model import Polar
from flexflight.model_io import load_model
from flexflight.paths import aircraft_dir
from flexflight.polar_io import polar_from_dict, read_polar, write_polar

WING = aircraft_dir() / "patil_hale" / "wing.toml"
NACA0012 = aircraft_dir() / "polars" / "naca0012_re1e6.toml"


def _hale_with(tmp_path, polar_file=None, **surface):
    """The shipped HALE wing file with its surface's linear polar replaced (by a table, or other keys)."""
    text = WING.read_text()
    doc = tomllib.loads(text)
    (name, surf), = doc["aero"]["surfaces"].items()
    lines = []
    for line in text.splitlines():
        key = line.split("=")[0].strip()
        if polar_file is not None and key in ("cl0", "cl_alpha", "cd0", "cd2", "cm0", "alpha_stall_deg"):
            continue
        if surface and key in surface:
            continue
        lines.append(line)
        if line.strip() == f"[aero.surfaces.{name}]":
            if polar_file is not None:
                lines.append(f'polar = "{polar_file}"')
            lines.extend(f"{k} = {v}" for k, v in surface.items())
    out = tmp_path / "wing.toml"
    out.write_text("\n".join(lines) + "\n")
    return load_model(out), surf


def _tip(model, angle_deg=2.0):
    s = AeroelasticSystem(model, speed=25.0, root_angle=math.radians(angle_deg), gust=None)
    eq = equilibrium(s)
    return s.point_positions(eq.y)["tip"], s.root_load(eq.y)


def _linear_table(path, cl_alpha, cd0, cm0, reynolds=None):
    a = np.radians(np.arange(-30.0, 30.01, 1.0))
    n = 1 if reynolds is None else len(reynolds)
    polar = Polar(alpha=a, reynolds=np.zeros(0) if reynolds is None else np.asarray(reynolds, float),
                  cl=np.tile(cl_alpha * a, (1, n, 1)), cd=np.full((1, n, len(a)), cd0), cm=np.full((1, n, len(a)), cm0))
    write_polar(polar, path, title="linear", source="test")
    return path


def test_a_table_of_the_flat_plate_gives_the_flat_plate(tmp_path):
    """The HALE wing's own polar (cl = 2 pi alpha, cd0, cm0) as a table -- on a Reynolds axis whose values do
    not change with it -- gives the same static equilibrium: tip and root loads to round-off (the lookup is
    linear in alpha, exact on a linear polar)."""
    ref_model = load_model(WING)
    surf = ref_model.aero.surfaces[0]
    assert surf.cd2 == 0 and surf.alpha_stall is None  # the flat-plate polar the table reproduces
    _linear_table(tmp_path / "flat.toml", surf.cl_alpha, surf.cd0, surf.cm0, reynolds=[1e4, 1e5, 1e7])
    model, _ = _hale_with(tmp_path, "flat.toml")
    assert model.aero.surfaces[0].polar is not None
    tip, root = _tip(model)
    tip0, root0 = _tip(ref_model)
    assert np.abs(tip - tip0).max() < 1e-9
    assert np.abs(root - root0).max() < 1e-7 * np.abs(root0).max()


def test_a_linear_table_is_the_linear_polar_of_its_slope(tmp_path):
    """A table cl = 0.9 (2 pi) alpha, cm = -0.02 gives what the linear polar with those numbers gives (round-off),
    and less tip deflection than the flat plate (the lower slope, the nose-down moment)."""
    _linear_table(tmp_path / "lin.toml", 0.9 * 2 * math.pi, 0.0, -0.02)
    model, _ = _hale_with(tmp_path, "lin.toml")
    tip, _ = _tip(model)
    (tmp_path / "b").mkdir()
    lin, _ = _hale_with(tmp_path / "b", None, cl_alpha=0.9 * 2 * math.pi, cm0=-0.02)
    tip_lin, _ = _tip(lin)
    assert np.abs(tip - tip_lin).max() < 1e-9
    assert tip[2] < _tip(load_model(WING))[0][2] - 0.5


def test_naca0012_table_on_the_hale_wing(tmp_path):
    """The shipped NACA 0012 polar (NeuralFoil, Re = 1e6) on the HALE wing at 2 deg root angle (the strips see
    2-3.5 deg). Expected: what the linear polar of the table's own secant at 3 deg gives -- lift slope
    cl(3)/3 = 6.13 /rad (98 % of 2 pi) and its moment slope cm(3)/3 = +0.085 /rad about the quarter chord,
    which a linear polar carries as an aerodynamic centre 0.085/6.13 = 1.4 % of the chord ahead of the quarter
    chord -- within 1 %: the secants over 2-3.5 deg move that linear wing's tip by 0.55 %. Both deflect
    more than the flat plate (by 3 %): at two thirds of the divergence speed the longer torsional arm
    outweighs the lower slope."""
    model, _ = _hale_with(tmp_path, str(NACA0012))
    tip, _ = _tip(model)
    p = read_polar(NACA0012)
    k = int(np.argmin(np.abs(p.alpha - math.radians(3.0))))
    slope, cm_slope = p.cl[0, 0, k] / p.alpha[k], p.cm[0, 0, k] / p.alpha[k]
    (tmp_path / "lin").mkdir()
    lin, _ = _hale_with(tmp_path / "lin", None, cl_alpha=slope, aerodynamic_centre=0.25 - cm_slope / slope,
                        cd0=p.cd[0, 0, k])
    tip_lin, _ = _tip(lin)
    assert abs(tip[2] / tip_lin[2] - 1) < 0.01
    flat, _ = _tip(load_model(WING))
    assert tip[2] > flat[2] and tip_lin[2] > flat[2]


def test_lookup_is_multilinear_and_holds_at_the_ends():
    a = np.radians([0.0, 10.0, 20.0])
    p = Polar(alpha=a, reynolds=np.array([1e5, 1e6]), flap=np.radians([-10.0, 10.0]),
              cl=np.arange(12.0).reshape(2, 2, 3), cd=np.ones((2, 2, 3)), cm=np.zeros((2, 2, 3)))
    row = table_row(p, 1.0)
    # alpha 5 deg (halfway 0..10), Re = sqrt(1e5 1e6) (halfway in log), flap 0 (halfway): the mean of 8 corners
    cl, cd, cm = table_lookup(row, math.radians(5.0), math.sqrt(1e5 * 1e6), 1.0, 1.0, 0.0)
    assert cl == pytest.approx(np.mean([0, 1, 3, 4, 6, 7, 9, 10]))
    assert cd == pytest.approx(1.0) and cm == 0.0
    cl, _, _ = table_lookup(row, math.radians(40.0), 1e3, 1.0, 1.0, math.radians(-30.0))
    assert cl == 2.0  # every axis held at its first or last value
    h = 1e-30  # the complex step through the lookup is the cell's slope
    d = table_lookup(row, math.radians(5.0) + 1j * h, 1e6, 1.0, 1.0, math.radians(-10.0))[0].imag / h
    assert d == pytest.approx(1.0 / math.radians(10.0))


def test_a_polar_file_round_trips(tmp_path):
    p = read_polar(NACA0012)
    write_polar(p, tmp_path / "p.toml")
    q = read_polar(tmp_path / "p.toml")
    assert np.array_equal(p.alpha, q.alpha) and np.array_equal(p.cl, q.cl) and np.array_equal(p.cm, q.cm)


_GOOD = {"alpha_deg": [0.0, 10.0], "cl": [0.0, 1.0], "cd": [0.01, 0.02], "cm": [0.0, 0.0]}


@pytest.mark.parametrize("change, key", [
    ({"alpha_deg": [10.0, 0.0]}, "alpha_deg"),
    ({"alpha_deg": [0.0]}, "alpha_deg"),
    ({"cl": [0.0, 1.0, 2.0]}, "cl"),
    ({"cd": None}, "cd"),
    ({"reynolds": [1e5, 1e6]}, "cl"),  # a Reynolds axis needs [reynolds][alpha] values
    ({"reynolds": [-1.0]}, "reynolds"),
    ({"cm": [0.0, "x"]}, "cm"),
    ({"flap": [0.0]}, "flap"),
])
def test_bad_polar_files_name_the_file_and_key(change, key):
    doc = {**_GOOD, **change}
    doc = {k: v for k, v in doc.items() if v is not None}
    with pytest.raises(InputError) as e:
        polar_from_dict(doc, "naca.toml")
    msg = str(e.value)
    assert "naca.toml" in msg and key in msg


def test_bad_polar_keys_in_the_wing_file(tmp_path):
    (tmp_path / "p.toml").write_text("alpha_deg = [0.0, 10.0]\ncl = [0.0, 1.0]\ncd = [0.0, 0.0]\ncm = [0.0, 0.0]\n")
    with pytest.raises(InputError, match=r"aero\.surfaces\.\w+\.polar"):
        _hale_with(tmp_path, "missing.toml")
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "p.toml").write_text((tmp_path / "p.toml").read_text())
    with pytest.raises(InputError, match=r"aero\.surfaces\.\w+\.cl_alpha"):
        _hale_with(tmp_path / "b", "p.toml", cl_alpha=6.0)


def test_neuralfoil_remakes_the_shipped_table():
    """The shipped NACA 0012 table is what its header says made it: neuralfoil_polar('naca0012') at Re = 1e6
    on -25..25 deg (to the 10 digits the file keeps), and the symmetric section's polar is odd in cl and cm,
    even in cd (NeuralFoil's own symmetry, to 1e-6)."""
    pytest.importorskip("neuralfoil")
    from flexflight.aero.polar import neuralfoil_polar

    shipped = read_polar(NACA0012)
    made = neuralfoil_polar("naca0012", alpha_deg=np.degrees(shipped.alpha), reynolds=(1e6,))
    for k in ("cl", "cd", "cm"):
        assert np.allclose(getattr(made, k), getattr(shipped, k), rtol=1e-8, atol=1e-9), k
    cl, cd, cm = made.cl[0, 0], made.cd[0, 0], made.cm[0, 0]
    assert np.abs(cl + cl[::-1]).max() < 1e-6 and np.abs(cm + cm[::-1]).max() < 1e-6
    assert np.abs(cd - cd[::-1]).max() < 1e-6


def test_a_bad_polar_file_is_exit_2_naming_file_and_key(tmp_path, capsys):
    """`flexflight aerostatic` on a wing whose polar file has a bad table: exit 2, one error line naming the
    polar file and the key."""
    from flexflight.cli import main

    (tmp_path / "bad.toml").write_text("alpha_deg = [0.0, 10.0]\ncl = [0.0, 1.0]\ncd = [0.0]\ncm = [0.0, 0.0]\n")
    _hale_with(tmp_path, None)  # the wing file first, then the polar line
    text = (tmp_path / "wing.toml").read_text()
    (tmp_path / "wing.toml").write_text("\n".join(
        line for line in text.splitlines()
        if line.split("=")[0].strip() not in ("cl0", "cl_alpha", "cd0", "cd2", "cm0", "alpha_stall_deg"))
        .replace("[aero.surfaces.wing]", '[aero.surfaces.wing]\npolar = "bad.toml"') + "\n")
    status = main(["aerostatic", str(tmp_path / "wing.toml")])
    err = capsys.readouterr().err
    errors = [ln for ln in err.splitlines() if ln.startswith("flexflight: error: ")]
    assert status == 2 and len(errors) == 1, err
    assert "bad.toml" in errors[0] and "cd" in errors[0], errors[0]
