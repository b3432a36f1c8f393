"""A JSBSim aircraft flexflight did not generate, flown with flexible wings from an overlay (flexflight.flight.native,
docs/flight.md "Your own JSBSim aircraft"): the jsbsim package's c172x and its own script c172_elevator_doublet.xml."""

import hashlib
import json
import os
import shutil
import tempfile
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


def test_user_files_untouched_and_no_scratch_left(tmp_path, monkeypatch):
    """A run reads the user's aircraft and script, never writes them (their hashes before and after), and removes
    every file it generated: its scratch root, a private TMPDIR of this test (other processes on the machine make
    their own scratch folders meanwhile), is empty when the run ends."""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    monkeypatch.setenv("TMPDIR", str(tmp))
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    assert scratch_root().parent == tmp
    before = (_tree_hash(JROOT / "aircraft" / "c172x"), hashlib.sha256(SCRIPT.read_bytes()).hexdigest(),
              _tree_hash(OVERLAY.parent))
    out = tmp_path / "h.csv"
    code = main(["run", "--jsbsim-script", str(SCRIPT), "--overlay", str(OVERLAY), "--out", str(out), "--rigid",
                 "--json"])
    assert code == 0
    assert out.is_file() and len(out.read_text().splitlines()) == 4801 + 1
    after = (_tree_hash(JROOT / "aircraft" / "c172x"), hashlib.sha256(SCRIPT.read_bytes()).hexdigest(),
             _tree_hash(OVERLAY.parent))
    assert before == after
    assert os.listdir(scratch_root()) == []
    assert [p.name for p in tmp.iterdir()] == [scratch_root().name]


def test_stiff_wings_fly_as_plain_jsbsim_and_the_fcs_runs_once_a_step():
    """Stiffness x1e3: the increment goes to zero with the deformation, and the history of the whole script (trims,
    elevator and aileron doublets, the spiral) stays within 1 % of plain JSBSim (the Must-hold of issue 21; relative
    to max(|value|, 1)), the increment's force below 1e-3 of the weight. JSBSim's FCS runs once a step as it does
    alone: the elevator (c172x's actuator: 60 /s lag, 0.05 rad hysteresis) follows plain JSBSim's to 1e-4 rad over
    the elevator doublet (5-7 s; it moves 9e-3 rad a step there: an FCS run twice a step was that far ahead)."""
    import jsbsim

    f = jsbsim.FGFDMExec(str(JROOT))
    f.set_debug_level(0)
    f.load_script(str(SCRIPT))
    f.disable_output()
    f.run_ic()
    ref = []
    while f.run():
        ref.append((f["simulation/sim-time-sec"], f["position/h-sl-ft"] * 0.3048, f["attitude/theta-rad"],
                    f["attitude/phi-rad"], f["velocities/vt-fps"] * 0.3048, f["fcs/elevator-pos-rad"]))
    ref = np.array(ref)
    rows, fz = [], []
    with scratch_dir("jsbsim") as d:
        flight = NativeFlight(load_overlay(OVERLAY), SCRIPT, scratch=d, stiffness_scale=1e3)
        flight.run(lambda r: (rows.append((r["t"], r["altitude"], r["theta"], r["phi"], r["airspeed"],
                                           r["elevator"])), fz.append(abs(r["corr_fz"]))))
        weight = flight.weight
    got = np.array(rows)
    assert got.shape == ref.shape and np.array_equal(got[:, 0], ref[:, 0])
    rel = np.abs(got[:, 1:5] - ref[:, 1:5]) / np.maximum(np.abs(ref[:, 1:5]), 1.0)
    assert rel.max() < 0.01
    assert max(fz) < 1e-3 * weight
    doublet = (ref[:, 0] >= 5.0) & (ref[:, 0] <= 7.0)
    assert np.abs(got[doublet, 5] - ref[doublet, 5]).max() < 1e-4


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
    w.write_text(w.read_text().replace("mass_per_length = 10.3", "mass_per_length = 103.0"))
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


def test_the_autopilot_holds_altitude_through_a_gust_with_flexible_wings():
    """c172x's own altitude hold (c172ap.xml) engaged at 2 s, a vertical 25 ft/s 1-cos gust switched on by a script
    event at 10 s (scenarios/jsbsim/c172x_gust_altitude_hold.xml; figure in docs/flight.md). Reference: the rigid
    aircraft in plain JSBSim (--rigid, = plain JSBSim), whose autopilot keeps it within 9.14 m of the set point.
    With the flexible wings the gust bends them (the tip swings by more than 3 cm) and the autopilot keeps the
    aircraft within 1 m of that band (the wings change the gust's load factor peaks by about 1 %) and within 0.5 m
    of the rigid aircraft's altitude at every step."""
    script = ROOT / "scenarios" / "jsbsim" / "c172x_gust_altitude_hold.xml"
    set_point = 4000 * 0.3048
    hist = {}
    with scratch_dir("jsbsim") as d:
        for flexible in (False, True):
            rows = []
            NativeFlight(load_overlay(OVERLAY), script, scratch=d / str(flexible), flexible=flexible).run(
                lambda r: rows.append((r["t"], r["altitude"], r["tip"], r["load_factor"])))
            hist[flexible] = np.array(rows)
    rigid, flex = hist[False], hist[True]
    held = rigid[:, 0] > 2.0
    band = np.abs(rigid[held, 1] - set_point).max()
    assert 8.0 < band < 10.0  # the reference: plain JSBSim's own hold
    gust = (flex[:, 0] >= 10.0) & (flex[:, 0] <= 13.0)
    assert np.ptp(flex[gust, 2]) > 0.03 and flex[gust, 3].max() > 1.5
    assert np.abs(flex[held, 1] - set_point).max() < band + 1.0
    assert np.abs(flex[:, 1] - rigid[:, 1]).max() < 0.5


@pytest.fixture(scope="module")
def hale_export(tmp_path_factory):
    """aircraft/patil_hale written out by flexflight export-jsbsim (its scripts and overlay with it)."""
    out = tmp_path_factory.mktemp("hale_export") / "root"
    assert main(["export-jsbsim", str(ROOT / "aircraft" / "patil_hale"), str(out)]) == 0
    return out


def _plain_in(root, script):
    import jsbsim

    f = jsbsim.FGFDMExec(str(root))
    f.set_debug_level(0)
    f.load_script(str(script))
    f.disable_output()
    f.run_ic()
    rows = []
    while f.run():
        rows.append((f["simulation/sim-time-sec"], f["position/h-sl-ft"] * 0.3048, f["attitude/theta-rad"],
                     f["attitude/phi-rad"], f["velocities/vt-fps"] * 0.3048))
    return np.array(rows)


def _flown(overlay, script, **kw):
    rows = []
    with scratch_dir("jsbsim") as d:
        NativeFlight(load_overlay(overlay), script, scratch=d, **kw).run(
            lambda r: rows.append((r["t"], r["altitude"], r["theta"], r["phi"], r["airspeed"])))
    return np.array(rows)


def test_hale_export_flies_in_plain_jsbsim_rigid_exactly_and_stiff_within_one_percent(hale_export):
    """The exported HALE's cruise script (propellers spun up by JSBSim with the airframe frozen, then free from
    flexflight's rigid trim, an elevator doublet at 35 s) in plain JSBSim: level flight after the release (pitch
    within 1e-4 rad of the trim's until the doublet: the trim's own residual, 1e-12 g, gives far less; JSBSim's
    propellers are within 1 % of their steady speed then). flexflight --rigid with the export's overlay: the same
    history to the bit. Stiffness x1e3: within 1 % of plain JSBSim (issue 21's Must-hold)."""
    script = hale_export / "scripts" / "patil_hale_cruise.xml"
    overlay = hale_export / "patil_hale_flex.toml"
    ref = _plain_in(hale_export, script)
    assert ref[-1, 0] == pytest.approx(60.0, abs=0.01)
    theta0 = ref[0, 2]
    free = (ref[:, 0] > 30.0) & (ref[:, 0] < 35.0)
    assert np.abs(ref[free, 2] - theta0).max() < 1e-4
    rigid = _flown(overlay, script, flexible=False)
    assert np.array_equal(rigid, ref)
    stiff = _flown(overlay, script, stiffness_scale=1e3)
    assert stiff.shape == ref.shape
    rel = np.abs(stiff[:, 1:] - ref[:, 1:]) / np.maximum(np.abs(ref[:, 1:]), 1.0)
    assert rel.max() < 0.01


def test_hale_export_flexible_cruise_holds_its_flexible_trim(hale_export):
    """The export's flexible cruise script, from flexflight's flexible trim (mean axes: the increment the overlay
    flies), with the overlay's flexible wings (Wagner strips, 8.1 m tip at 1 g): after the release at 30 s the
    pitch stays within 1e-4 rad of the trim's until the doublet (the trim's residual and the propellers' last
    per cent give less; a wing not at the trim's equilibrium, or the rigid trim, leaves it by 0.1 rad in 2 s)."""
    script = hale_export / "scripts" / "patil_hale_cruise_flexible.xml"
    h = _flown(hale_export / "patil_hale_flex.toml", script)
    free = (h[:, 0] > 30.0) & (h[:, 0] < 35.0)
    assert np.abs(h[free, 2] - h[0, 2]).max() < 1e-4


def test_script_resets_rebuild_the_wings():
    """The jsbsim package's c172_cruise_8K.xml resets JSBSim twice (simulation/reset, three runs at three
    temperatures, the time back to 0 each time): --rigid gives plain JSBSim's every step across the resets (tolerance
    0), and with stiffness x1e3 — the wings built again in each run's air and put in their equilibrium — the history
    stays within 1 % of plain JSBSim (issue 21's Must-hold; relative to max(|value|, 1))."""
    script = JROOT / "scripts" / "c172_cruise_8K.xml"
    ref = _plain_in(JROOT, script)
    assert int(np.sum(np.diff(ref[:, 0]) < 0)) == 2
    assert np.array_equal(_flown(OVERLAY, script, flexible=False), ref)
    stiff = _flown(OVERLAY, script, stiffness_scale=1e3)
    assert stiff.shape == ref.shape and np.array_equal(stiff[:, 0], ref[:, 0])
    assert (np.abs(stiff[:, 1:] - ref[:, 1:]) / np.maximum(np.abs(ref[:, 1:]), 1.0)).max() < 0.01
