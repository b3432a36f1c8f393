"""A JSBSim aircraft flexflight did not generate, flown with flexible wings from an overlay (flexflight.flight.native,
docs/flight.md "Your own JSBSim aircraft"): the jsbsim package's c172x and its own script c172_elevator_doublet.xml."""

import hashlib
import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from flexflight.cli import main
from flexflight.errors import InputError
from flexflight.flight.native import NativeFlight, run_jsbsim_script
from flexflight.flight.native_xml import native_xml
from flexflight.flight.overlay import jsbsim_package_root, load_overlay
from flexflight.scratch import scratch_dir, scratch_root

ROOT = Path(__file__).resolve().parents[1]
OVERLAY = ROOT / "aircraft" / "overlays" / "c172x_flex.toml"
JROOT = jsbsim_package_root()
SCRIPT = JROOT / "scripts" / "c172_elevator_doublet.xml"


def _tree_hash(d):
    h = hashlib.sha256()
    for p in sorted(Path(d).rglob("*")):
        if p.is_file():
            h.update(str(p.relative_to(d)).encode())
            h.update(p.read_bytes())
    return h.hexdigest()


def _plain(script, until=None):
    import jsbsim

    f = jsbsim.FGFDMExec(str(JROOT))
    f.set_debug_level(0)
    f.load_script(str(script))
    f.disable_output()
    f.run_ic()
    rows = []
    while f.run():
        rows.append((f["simulation/sim-time-sec"], f["position/h-sl-ft"], f["attitude/theta-rad"],
                     f["attitude/phi-rad"], f["velocities/vt-fps"]))
        if until is not None and rows[-1][0] >= until:
            break
    return np.array(rows)


def test_rigid_run_is_plain_jsbsim_exactly():
    """--rigid: the generated copy (no point masses, external reactions at zero) runs the script's every step as plain
    JSBSim does: altitude, pitch, roll and speed equal to the last bit (reference: JSBSim itself; tolerance 0, the
    increments are exactly zero and JSBSim's arithmetic is the same)."""
    ref = _plain(SCRIPT)
    rows = []
    with scratch_dir("jsbsim") as d:
        flight = NativeFlight(load_overlay(OVERLAY), SCRIPT, scratch=d, flexible=False)
        flight.run(lambda r: rows.append((r["t"], r["altitude"], r["theta"], r["phi"], r["airspeed"])))
    got = np.array(rows)
    assert got.shape == ref.shape
    ft = 0.3048
    assert np.array_equal(got[:, 0], ref[:, 0])
    assert np.array_equal(got[:, 1], ref[:, 1] * ft)
    assert np.array_equal(got[:, 2:4], ref[:, 2:4])
    assert np.array_equal(got[:, 4], ref[:, 4] * ft)


def test_point_mass_pairs_leave_the_mass_unchanged():
    """The copy's pairs (+m deformed, -m undeformed), undeformed, give JSBSim's own mass, CG and inertia (reference:
    the unmodified c172x in JSBSim; tolerance 1e-12 relative: the pairs cancel but for round-off in JSBSim's sums)."""
    import jsbsim

    ov = load_overlay(OVERLAY)
    text = native_xml(ov)
    assert text.count("<pointmass") == 6 + 2 * len(ov.wing_point_masses())

    def props(aircraft_path):
        f = jsbsim.FGFDMExec(str(JROOT))
        f.set_debug_level(0)
        if aircraft_path is not None:
            f.set_aircraft_path(str(aircraft_path))
        assert f.load_model("c172x")
        f.run_ic()
        return np.array([f["inertia/mass-slugs"], f["inertia/cg-x-in"], f["inertia/cg-z-in"]]), \
            np.array(np.asarray(f.get_mass_balance().get_J()).tolist())

    from flexflight.flight.native_xml import write_native_aircraft

    with scratch_dir("test") as d:
        (m1, j1) = props(write_native_aircraft(ov, d / "aircraft"))
    m0, j0 = props(None)
    assert np.allclose(m1, m0, rtol=1e-12, atol=0)
    assert np.allclose(j1, j0, rtol=1e-12, atol=1e-9)


def test_user_files_untouched_and_no_scratch_left(tmp_path):
    """A run reads the user's aircraft and script, never writes them (their hashes before and after), and removes
    every file it generated (no folder left in flexflight's scratch root)."""
    before = (_tree_hash(JROOT / "aircraft" / "c172x"), hashlib.sha256(SCRIPT.read_bytes()).hexdigest(),
              _tree_hash(OVERLAY.parent))
    left0 = set(os.listdir(scratch_root()))
    out = tmp_path / "h.csv"
    code = main(["run", "--jsbsim-script", str(SCRIPT), "--overlay", str(OVERLAY), "--out", str(out), "--rigid",
                 "--json"])
    assert code == 0
    assert out.is_file() and len(out.read_text().splitlines()) == 4801 + 1
    after = (_tree_hash(JROOT / "aircraft" / "c172x"), hashlib.sha256(SCRIPT.read_bytes()).hexdigest(),
             _tree_hash(OVERLAY.parent))
    assert before == after
    assert set(os.listdir(scratch_root())) - left0 == set()


def _overlay_copy(tmp_path, **wing):
    text = OVERLAY.read_text()
    for key, value in wing.items():
        text = "\n".join(f"{key} = {value}" if line.startswith(f"{key} =") else line for line in text.splitlines())
    shutil.copy(OVERLAY.parent / "c172x_wing.toml", tmp_path / "c172x_wing.toml")
    p = tmp_path / "o.toml"
    p.write_text(text + "\n")
    return p


@pytest.mark.parametrize("change, key", [
    ({"root": "[30.0, 0.6, 1.5]"}, "wing.root"),
    ({"aileron": '"fcs/right-aileron-pos-radd"'}, "wing.flaps.aileron"),
    ({"aircraft": '"c172xx"'}, "jsbsim.aircraft"),
])
def test_bad_overlays_are_one_error_naming_file_and_key(tmp_path, capsys, change, key):
    p = _overlay_copy(tmp_path, **change)
    code = main(["run", "--jsbsim-script", str(SCRIPT), "--overlay", str(p), "--out", str(tmp_path / "h.csv"), "--json"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and str(p) in err[0] and key in err[0]
    assert not (tmp_path / "h.csv").exists()


def test_a_wing_heavier_than_the_aircraft_is_refused(tmp_path):
    p = _overlay_copy(tmp_path)
    w = tmp_path / "c172x_wing.toml"
    w.write_text(w.read_text().replace("mass_per_length = 9.2", "mass_per_length = 92.0"))
    with pytest.raises(InputError) as e:
        load_overlay(p)
    assert e.value.key == "wing.model" and "empty weight" in str(e.value)


def test_a_script_for_another_aircraft_is_refused(tmp_path):
    s = tmp_path / "s.xml"
    s.write_text(SCRIPT.read_text().replace('aircraft="c172x"', 'aircraft="c172p"'))
    with pytest.raises(InputError) as e:
        run_jsbsim_script(s, OVERLAY)
    assert e.value.key == "use.aircraft"


def test_generated_fcs_moves_the_surfaces_by_gain_and_limit():
    """The generated HALE's flight control system: fcs/elevator-cmd-norm times the elevator's limit (20 deg) is
    fcs/elevator-pos-rad, clipped at the limit (reference: aircraft/patil_hale [controls]; exact arithmetic of one
    product, tolerance one rounding)."""
    from flexflight.flight.aircraft import load_aircraft
    from flexflight.flight.jsbsim import JSBSimModel

    ac = load_aircraft(ROOT / "aircraft" / "patil_hale" / "aircraft.toml")
    jsb = JSBSimModel(ac)
    lim = np.radians(20.0)
    for cmd, want in ((0.5, 0.5 * lim), (-0.25, -0.25 * lim), (2.0, lim), (-3.0, -lim)):
        jsb.set("fcs/elevator-cmd-norm", cmd)
        jsb.apply()
        assert jsb.get("fcs/elevator-pos-rad") == pytest.approx(want, rel=1e-15, abs=0)
    jsb.set_controls({"elevator": 0.1}, 0.0)
    jsb.apply()
    assert jsb.get("fcs/elevator-pos-rad") == pytest.approx(0.1, rel=2e-16)
