"""flexflight stability: the trimmed aircraft's linearisation and its named modes (docs/stability.md)."""

import json
import subprocess
import sys

import numpy as np
import pytest

from flexflight.flight.aircraft import load_aircraft
from flexflight.flight.simulation import FlightSimulation
from flexflight.flight.stability import linearise, modes, stability_report
from flexflight.paths import aircraft_dir

HALE = aircraft_dir() / "patil_hale" / "aircraft.toml"


def _wn_zeta(ev):
    wn = abs(complex(*ev))
    return wn, -ev[0] / wn


@pytest.fixture(scope="module")
def rigid():
    sim = FlightSimulation(load_aircraft(HALE), altitude=20000.0, flexible=False)
    model = linearise(sim, 25.0, rigid=True)
    return sim, model


def test_rigid_equals_jsbsim_linearisation(rigid):
    """Reference: JSBSim's own FGLinearization of the same model at the same (flexflight's) trim — its state
    set (Vt, α, θ, q, β, φ, p, r, ψ, h and the propellers' speeds) differs from ours, its flight-mode eigenvalues
    must not. Tolerance: the issue's 2 % in natural frequency and 0.02 in damping ratio; measured within 1e-5."""
    import jsbsim

    sim, model = rigid
    jev = np.linalg.eigvals(jsbsim.FGLinearization(sim.jsb.fdm).system_matrix)
    jev = [(e.real, e.imag) for e in jev if abs(e) > 1e-3 and e.imag >= 0]
    ours = {m["name"]: m for m in modes(model.A, 25.0)}
    for name in ("phugoid", "dutch_roll", "short_period_fast", "short_period_slow", "roll", "spiral"):
        wn, z = _wn_zeta(ours[name]["eigenvalue"])
        bw, bz = min((_wn_zeta(e) for e in jev), key=lambda t: abs(t[0] - wn) / wn + abs(t[1] - z))
        assert abs(bw - wn) / bw < 0.02 and abs(bz - z) < 0.02, (name, wn, z, bw, bz)


def test_rigid_mode_names(rigid):
    """The HALE's rigid modes at 25 m/s, 20 km: one longitudinal pair (the phugoid, period about 45 s as flown,
    the issue), an overdamped short period, a Dutch roll, roll and spiral, the heading's zero root."""
    _, model = rigid
    ms = {m["name"]: m for m in modes(model.A, 25.0)}
    assert set(ms) >= {"phugoid", "short_period_fast", "short_period_slow", "dutch_roll", "roll", "spiral",
                       "heading", "altitude"}
    assert 38.0 < ms["phugoid"]["period_s"] < 48.0
    assert abs(ms["heading"]["eigenvalue"][0]) < 1e-6


def test_state_space_export(rigid, tmp_path):
    """python-control StateSpace with named states and inputs; the .npz holds the same A."""
    control = pytest.importorskip("control")
    _, model = rigid
    ss = model.state_space()
    assert isinstance(ss, control.StateSpace)
    assert list(ss.state_labels) == list(model.state_names) and list(ss.input_labels) == list(model.input_names)
    model.save_npz(tmp_path / "m.npz")
    d = np.load(tmp_path / "m.npz")
    assert np.array_equal(d["A"], model.A) and list(d["state_names"]) == list(model.state_names)


@pytest.mark.slow
def test_flexibility_moves_the_phugoid():
    """Flexible against rigid at 25 m/s: the phugoid's period roughly halves (the issue: rigid about 45 s,
    flexible about 24 s fitted from flown histories); tolerance: a 30 % difference at least."""
    flex = stability_report(HALE)
    rig = stability_report(HALE, rigid=True)
    pf = next(m for m in flex["modes"] if m["name"] == "phugoid")
    pr = next(m for m in rig["modes"] if m["name"] == "phugoid")
    assert pf["period_s"] < 0.7 * pr["period_s"]


def test_cli_json(tmp_path):
    """`flexflight stability SCENARIO --rigid --json` prints one object with the trim and named modes."""
    r = subprocess.run([sys.executable, "-m", "flexflight", "stability", "scenarios/hale_gust.toml", "--rigid",
                        "--json", "--npz", str(tmp_path / "a.npz")], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["trim"]["speed_m_s"] == 25.0 and any(m["name"] == "phugoid" for m in out["modes"])
    assert (tmp_path / "a.npz").is_file()


def test_cli_bad_speeds():
    r = subprocess.run([sys.executable, "-m", "flexflight", "stability", "scenarios/hale_gust.toml", "--speeds",
                        "20:30"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and "--speeds" in r.stderr
