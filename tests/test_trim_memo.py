"""The trim's search and its memo: fingerprints of values, the quasi-Newton trim, and runs of one process sharing
a trim (the cases of a sweep on one worker) with the same history to the bit as a run alone."""

from __future__ import annotations

import dataclasses
import io

import numpy as np
import pytest

import flexflight.flight.run as run_module
from flexflight.fingerprint import ContentMemo, fingerprint
from flexflight.flight.aircraft import load_aircraft
from flexflight.flight.run import run_scenario
from flexflight.flight.scenario import load_scenario
from flexflight.flight.simulation import TRIM_TOL, FlightSimulation
from flexflight.paths import aircraft_dir, scenarios_dir


def test_fingerprints_see_every_field_to_the_bit():
    ac = load_aircraft(aircraft_dir() / "patil_hale" / "aircraft.toml")
    assert fingerprint(ac) == fingerprint(load_aircraft(aircraft_dir() / "patil_hale" / "aircraft.toml"))
    moved = dataclasses.replace(ac, wing_root=ac.wing_root + [0.0, 0.0, np.spacing(ac.wing_root[2] + 1.0)])
    assert fingerprint(moved) != fingerprint(ac)  # one ulp of one coordinate
    assert fingerprint((1.0, 2)) != fingerprint((1, 2.0)) != fingerprint([1.0, 2])  # types count
    assert fingerprint({"a": 1, "b": 2}) != fingerprint({"b": 2, "a": 1})  # so does order (a table's keys)
    assert fingerprint(np.zeros((2, 3))) != fingerprint(np.zeros((3, 2)))
    with pytest.raises(TypeError, match="no fingerprint of a builtins.object"):
        fingerprint((ac, object()))


def test_the_memo_keeps_the_most_recently_used_and_never_an_unseen_value():
    memo, made = ContentMemo(2), []

    def make(v):
        made.append(v)
        return v * 10

    assert [memo.get(v, lambda v=v: make(v)) for v in (1, 2, 1, 3, 1, 2)] == [10, 20, 10, 30, 10, 20]
    assert made == [1, 2, 3, 2]  # 2, the least recently used when 3 came, was dropped; 1 stayed
    assert len(memo) == 2
    odd = object()
    assert memo.get(odd, lambda: "made") == "made" and len(memo) == 2  # no fingerprint: made, not remembered
    memo.clear()
    assert len(memo) == 0


def test_the_trim_converges_to_its_tolerance_in_few_evaluations():
    """Level flight of the default aircraft at 25 m/s, 20 km, flexible: the residual (u̇/g, ẇ/g, q̇) at the
    solver's tolerance, in at most 15 static aeroelastic solves (3 for the first Jacobian; a bounded-least-squares
    search with finite differences took 32), and the memo's start reproduces it."""
    ac = load_aircraft(aircraft_dir() / "patil_hale" / "aircraft.toml")
    rigid = FlightSimulation(ac, altitude=20000.0, flexible=False).trim(25.0)
    assert rigid.residual <= TRIM_TOL
    sim = FlightSimulation(ac, altitude=20000.0, flexible=True, symmetric=True)
    trim = sim.trim(25.0, x0=[rigid.alpha, rigid.elevator, rigid.throttle])
    assert trim.residual <= TRIM_TOL and trim.evaluations <= 15
    assert trim.alpha > rigid.alpha + np.radians(1.0)  # the flexible wing's washout (8.88 against 7.28 deg)
    starts = [FlightSimulation(ac, altitude=20000.0, flexible=True, symmetric=True).trim(25.0, start=trim.point)
              for _ in range(2)]
    a, b = ((t.alpha, t.elevator, t.throttle, t.tip_displacement) for t in starts)
    assert a == b  # every start from the point ends in the same state, to the bit
    # the search's own simulation within round-off of it (its propellers started from the last evaluation's speed)
    assert np.allclose(a, (trim.alpha, trim.elevator, trim.throttle, trim.tip_displacement), rtol=1e-12, atol=0)


def _scenario(duration=0.5):
    sc = load_scenario(scenarios_dir() / "hale_gust.toml")
    return dataclasses.replace(sc, duration=duration)


def test_runs_of_one_process_share_the_trim_and_fly_the_same_history(monkeypatch):
    searches = []
    real = FlightSimulation.trim

    def counting(self, speed, **kw):
        if kw.get("start") is None:
            searches.append(self.flexible)
        return real(self, speed, **kw)

    monkeypatch.setattr(FlightSimulation, "trim", counting)
    monkeypatch.setattr(run_module, "TRIM_MEMO", ContentMemo(64))
    sc = _scenario()
    first, second = io.StringIO(), io.StringIO()
    a = run_scenario(sc, out=first)
    assert searches == [False, True]  # the rigid guess, then the flexible trim
    b = run_scenario(dataclasses.replace(sc, duration=0.25), out=second)  # another case: same trim
    assert searches == [False, True]
    assert second.getvalue() == first.getvalue()[:len(second.getvalue())]  # the same rows to the bit
    assert a["trim"] == b["trim"]
    run_scenario(sc, stiffness_scale=2.0)  # another aircraft, as far as the trim is concerned
    assert searches == [False, True, False, True]
