"""Sweeps (flexflight sweep): the file format, the results table, resuming, and a worker killed mid-case.

Cases are tiny (1 s of flight, rigid where the physics does not matter) and run on at most 2 workers.
"""

from __future__ import annotations

import csv
import json
import os
import signal
import threading
import time

import pytest

import flexflight
from flexflight.aero.atmosphere import FOOT
from flexflight.aero.gusts import CS25_GRADIENT_MAX, OneMinusCosine
from flexflight.cli import main
from flexflight.flight.run import run_scenario
from flexflight.flight.scenario import load_scenario
from flexflight.paths import scenarios_dir
from flexflight.sweep import case_id, dask_client, load_sweep, read_results

BASE = scenarios_dir() / "hale_gust.toml"
PEAKS = ("max_tip_deflection_m", "max_root_bending_moment_nm", "max_load_factor", "min_load_factor")


def _sweep_file(tmp_path, body: str, name="sweep.toml"):
    path = tmp_path / name
    path.write_text(f'scenario = "{BASE}"\n' + body)
    return path


def _rows(out):
    return read_results(out / "results.csv")


def _serial(case) -> dict:
    return run_scenario(case.build_scenario())


# --------------------------------------------------------------------------- the shipped sweep


def test_shipped_cs25_sweep_expands():
    sweep = load_sweep(scenarios_dir() / "sweeps" / "cs25_gust_sweep.toml")
    base = load_scenario(BASE)
    assert sweep.parameters == ("gust.gradient", "run.flexible")
    assert len(sweep.cases) == 18 and len({c.id for c in sweep.cases}) == 18
    h_ft = sorted({c.parameters["gust.gradient"] / FOOT for c in sweep.cases})
    assert h_ft == pytest.approx([30.0 + 40.0 * i for i in range(9)], rel=1e-12)  # 30 .. 350 ft, in metres
    for c in sweep.cases:
        sc = c.build_scenario()
        g = sc.gust
        assert isinstance(g, OneMinusCosine)
        assert g.gradient == c.parameters["gust.gradient"]
        # the CS-25 gradient law with the sweep's 2.25 m/s at 350 ft: 1.494 m/s at 30 ft
        assert g.amplitude == pytest.approx(2.25 * (g.gradient / CS25_GRADIENT_MAX) ** (1 / 6), rel=1e-12)
        assert (g.front == base.gust.front).all() and (g.direction == base.gust.direction).all()
        assert sc.flexible is c.parameters["run.flexible"]
        assert (sc.speed, sc.altitude, sc.duration) == (base.speed, base.altitude, base.duration)
        assert c.id == case_id(c.parameters)
    assert min(c.build_scenario().gust.amplitude for c in sweep.cases) == pytest.approx(1.494, abs=1e-3)
    assert sweep.envelope_x == "gust.gradient"


def test_case_id_is_stable_and_distinguishes_values():
    a = case_id({"gust.gradient": 9.144, "run.flexible": True})
    assert a == case_id({"run.flexible": True, "gust.gradient": 9.144})  # key order does not matter
    assert a != case_id({"gust.gradient": 9.144, "run.flexible": False})
    assert a == "6e63d00e7b273025"  # regression pin: ids must not change between versions (resuming)


# --------------------------------------------------------------------------- bad input: exit 2, file and key


@pytest.mark.parametrize("body,key", [
    ('bogus = 1\n[vary]\n"flight.speed" = [25.0]\n', "bogus"),
    ('[vary]\n"flight.sped" = [25.0]\n', 'vary."flight.sped"'),
    ('[vary]\n"flight.speed" = [25.0, -1.0]\n', 'vary."flight.speed"'),
    ('[vary]\n"flight.speed" = [25.0, 25.0]\n', 'vary."flight.speed"'),
    ('[vary]\n"flight.speed" = []\n', 'vary."flight.speed"'),
    ('[vary]\n"flight.speed" = {start = 20.0, stop = 30.0, count = 0}\n', 'vary."flight.speed".count'),
    ('[vary]\n"flight.speed" = {start = 20.0, stop = 30.0, n = 3}\n', 'vary."flight.speed".n'),
    ('[vary]\n"flight.speed" = {start = 20.0, count = 3}\n', 'vary."flight.speed".stop'),
    ('[vary]\n"run.output" = ["a.csv"]\n', 'vary."run.output"'),
    ('[set]\n"gust.gradient" = 5.0\n"gust.design" = "cs25"\n[vary]\n"flight.speed" = [25.0]\n',
     'set."gust.design"'),
    ('remove = ["gust.nothing"]\n[vary]\n"flight.speed" = [25.0]\n', 'remove."gust.nothing"'),
    ('[vary]\n"flight.speed" = [25.0]\n[output]\nenvelope_x = "gust.gradient"\n', "output.envelope_x"),
    ('[vary]\n"flight.speed" = [25.0]\n[output]\nplot = true\n', "output.plot"),
    ('[set]\n"run.duration" = 1.0\n', "vary"),
    ('remove = ["flight.speed"]\n[vary]\n"run.duration" = [1.0]\n', 'remove."flight.speed"'),
])
def test_bad_sweep_file_exit_2_names_file_and_key(tmp_path, capsys, body, key):
    path = _sweep_file(tmp_path, body, "bad_sweep.toml")
    code = main(["sweep", str(path), "--out", str(tmp_path / "out"), "--json"])
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    assert f"bad_sweep.toml: {key}:" in err, err
    assert not (tmp_path / "out").exists()  # nothing runs before every case is valid


def test_scenario_relative_to_the_sweep_file(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text('scenario = "missing.toml"\n[vary]\n"flight.speed" = [25.0]\n')
    assert main(["sweep", str(path), "--out", str(tmp_path / "o")]) == 2
    assert "s.toml: scenario: expected an existing scenario file" in capsys.readouterr().err
    assert load_sweep(scenarios_dir() / "sweeps" / "cs25_gust_sweep.toml").scenario_path == BASE.resolve()


# --------------------------------------------------------------------------- running, recording, resuming


TINY = '[set]\n"run.duration" = 1.0\n"run.flexible" = false\n[vary]\n"flight.speed" = [25.0, 26.0, 3.0]\n'


def test_sweep_records_every_case_once_and_resumes(tmp_path, capsys):
    path = _sweep_file(tmp_path, TINY)
    out = tmp_path / "out"
    code = main(["sweep", str(path), "--out", str(out), "--workers", "2", "--json"])
    summary = json.loads(capsys.readouterr().out)
    assert code == 0 and summary["run"] == 3 and summary["skipped"] == 0 and summary["workers"] == 2
    assert summary["statuses"] == {"ok": 2, "not_converged": 1}
    sweep = load_sweep(path)
    rows = {r["id"]: r for r in _rows(out)}
    assert len(_rows(out)) == 3 and set(rows) == {c.id for c in sweep.cases}
    by_speed = {c.parameters["flight.speed"]: c for c in sweep.cases}
    failed = rows[by_speed[3.0].id]  # no trim at 3 m/s: recorded with its status and message, not a crash
    assert failed["status"] == "not_converged" and "trim at 3 m/s not found" in failed["message"]
    assert failed["max_load_factor"] == "" and failed["history"] == ""
    ok = rows[by_speed[25.0].id]
    serial = _serial(by_speed[25.0])
    for k in PEAKS[2:]:  # deterministic runs: the worker's peaks are the serial run's, to the last bit
        assert float(ok[k]) == serial[k], k
    assert ok["max_tip_deflection_m"] == ok["max_root_bending_moment_nm"] == ""  # rigid wings: no such peaks
    assert float(ok["flight.speed"]) == 25.0 and ok["gust_amplitude_m_s"] == "1.5"
    with open(out / ok["history"]) as fh:
        hist = list(csv.DictReader(fh))
    assert len(hist) == 20 and float(hist[-1]["t"]) == pytest.approx(1.0)  # 1 s of 50 ms steps
    assert max(float(h["load_factor"]) for h in hist) == pytest.approx(serial["max_load_factor"], rel=1e-8)  # %.9g

    # a crash mid-write leaves a cut row; another case's row is edited so that a re-run would show
    text = (out / "results.csv").read_text().splitlines(keepends=True)
    keep = [line for line in text if not line.startswith(by_speed[26.0].id)]
    keep = [line.replace(ok["max_load_factor"], "1234.5") for line in keep]
    (out / "results.csv").write_text("".join(keep) + by_speed[26.0].id + ",ok,26.0,0.")
    code = main(["sweep", str(path), "--out", str(out), "--workers", "1", "--json"])
    summary = json.loads(capsys.readouterr().out)
    assert code == 0 and summary["skipped"] == 2 and summary["run"] == 1 and summary["statuses"] == {"ok": 1}
    rows = _rows(out)
    assert sorted(r["id"] for r in rows) == sorted(c.id for c in sweep.cases)  # each exactly once
    assert {r["id"]: r for r in rows}[ok["id"]]["max_load_factor"] == "1234.5"  # finished cases are not re-run

    # the human-readable output: one line per finished case on stderr, the summary on stdout
    text = (out / "results.csv").read_text().splitlines(keepends=True)
    (out / "results.csv").write_text("".join(line for line in text if not line.startswith(ok["id"])))
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1"]) == 0
    stdout, stderr = capsys.readouterr()
    assert "3 cases: 2 already in" in stdout and "1 run (1 ok)" in stdout
    assert f"[1/1] {ok['id']} ok  flight.speed=25.0  n 0.983..0.983" in stderr  # rigid: no wing peaks

    # the same folder with other fixed settings is refused
    other = _sweep_file(tmp_path, TINY.replace('"run.duration" = 1.0', '"run.duration" = 2.0'), "other.toml")
    assert main(["sweep", str(other), "--out", str(out)]) == 2
    assert "sweep.json: set: expected" in capsys.readouterr().err


def test_worker_killed_mid_case_is_retried_and_recorded_once(tmp_path, capsys):
    """SIGKILL the worker process running a case of `flexflight sweep --scheduler`: the scheduler reruns
    it elsewhere, every case is in results.csv exactly once, with the serial run's peaks."""
    # flexible, 120 s of flight: about 1 s a case on an idle machine (a trim and a 2 s flight take 0.2 s now),
    # long enough to be caught running
    path = _sweep_file(tmp_path, '[set]\n"run.duration" = 120.0\n[vary]\n"flight.speed" = [24.0, 25.0, 26.0]\n')
    sweep = load_sweep(path)
    out = tmp_path / "out"
    with dask_client(workers=2) as client:
        # the workers import this checkout (PYTHONPATH is inherited by the worker processes)
        assert set(client.run(lambda: flexflight.__file__).values()) == {flexflight.__file__}
        address = client.scheduler_info()["address"]
        assert address.startswith("tcp://127.0.0.1:")
        codes = []
        thread = threading.Thread(target=lambda: codes.append(
            main(["sweep", str(path), "--out", str(out), "--scheduler", address, "--json"])))
        thread.start()
        killed = None
        deadline = time.monotonic() + 60.0
        while killed is None and time.monotonic() < deadline:
            running = client.run(lambda dask_worker: [str(ts.key) for ts in dask_worker.state.executing])
            for addr, keys in running.items():
                if keys:
                    pid = client.run(os.getpid, workers=[addr])[addr]
                    time.sleep(0.1)  # inside the case (its flight alone takes most of a second)
                    os.kill(pid, signal.SIGKILL)
                    killed = (addr, keys[0].split("-")[2])
                    break
            time.sleep(0.05)
        thread.join(120.0)
    assert killed is not None and not thread.is_alive() and codes == [0]
    result = json.loads(capsys.readouterr().out)
    assert result["unfinished"] == [] and result["run"] == 3 and result["statuses"] == {"ok": 3}
    rows = _rows(out)
    assert sorted(r["id"] for r in rows) == sorted(c.id for c in sweep.cases)  # nothing lost, nothing twice
    row = {r["id"]: r for r in rows}[killed[1]]
    assert row["worker"] != killed[0]  # it finished on another worker process
    serial = _serial(next(c for c in sweep.cases if c.id == killed[1]))
    for k in PEAKS:
        assert float(row[k]) == serial[k], k


def test_reference_velocity_design_gust():
    from flexflight.aero.gust_io import gust_from_dict
    from flexflight.errors import InputError

    g = gust_from_dict({"type": "one_minus_cosine", "design": "cs25", "reference_velocity": 2.0,
                        "gradient": 30 * FOOT}, "case.toml")
    assert g.amplitude == pytest.approx(2.0 * (30 / 350) ** (1 / 6), rel=1e-12)
    with pytest.raises(InputError, match="gust.altitude_m: expected no value when reference_velocity"):
        gust_from_dict({"type": "one_minus_cosine", "design": "cs25", "reference_velocity": 2.0,
                        "altitude_m": 0.0, "gradient": 30 * FOOT}, "case.toml")
    with pytest.raises(InputError, match="gust.reference_velocity"):
        gust_from_dict({"type": "one_minus_cosine", "amplitude": 1.0, "reference_velocity": 2.0,
                        "gradient": 10.0}, "case.toml")
    with pytest.raises(InputError, match="gust.reference_velocity"):
        gust_from_dict({"type": "one_minus_cosine", "design": "cs25", "reference_velocity": -1.0,
                        "gradient": 30 * FOOT}, "case.toml")


def test_grids_lists_and_keys_into_arrays_and_jsbsim(tmp_path):
    path = _sweep_file(tmp_path, '[set]\n"inputs" = [{control = "elevator", type = "pulse", amplitude_deg = 1.0}]\n'
                       '[vary]\n"flight.speed" = {start = 24.0, stop = 26.0, count = 3}\n'
                       '"inputs[0].start" = {start = 1, stop = 3, count = 2}\n'
                       '"jsbsim.atmosphere/turb-type" = [0, 3]\n')
    sweep = load_sweep(path)
    assert len(sweep.cases) == 3 * 2 * 2
    assert sorted({c.parameters["flight.speed"] for c in sweep.cases}) == [24.0, 25.0, 26.0]
    starts = {c.parameters["inputs[0].start"] for c in sweep.cases}
    assert starts == {1, 3} and all(isinstance(v, int) for v in starts)  # integer grids stay integers
    c = next(c for c in sweep.cases if c.parameters == {"flight.speed": 26.0, "inputs[0].start": 3,
                                                        "jsbsim.atmosphere/turb-type": 3})
    sc = c.build_scenario()
    assert sc.speed == 26.0 and sc.inputs[0].start == 3.0
    assert sc.jsbsim_properties == (("atmosphere/turb-type", 3.0),)
    bad = _sweep_file(tmp_path, '[vary]\n"inputs[2].start" = [1.0]\n', "bad.toml")
    with pytest.raises(Exception, match=r'bad.toml: vary."inputs\[2\].start": expected a key whose enclosing'):
        load_sweep(bad)


def test_envelope_plot_and_without_matplotlib(tmp_path, monkeypatch):
    """The plot is drawn from the table's ok rows; without matplotlib the sweep says so and goes on."""
    import io
    import sys

    import matplotlib  # noqa: F401 -- a dependency: the plot is drawn on every install
    from flexflight.sweep import plot_envelope

    path = _sweep_file(tmp_path, '[vary]\n"gust.gradient" = [10.0, 20.0]\n"run.flexible" = [true, false]\n')
    sweep = load_sweep(path)
    table = tmp_path / "results.csv"
    with open(table, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(sweep.columns())
        for k, c in enumerate(sweep.cases):
            flex = c.parameters["run.flexible"]
            peaks = [8.0 + k, 2600.0 + k] if flex else ["", ""]
            w.writerow([c.id, "ok", repr(c.parameters["gust.gradient"]), "true" if flex else "false", *peaks,
                        1.1, 0.9] + [""] * 9)
    png = plot_envelope(sweep, table, tmp_path / "envelope.png")
    assert png is not None and png.stat().st_size > 10_000
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib now raises ImportError
    log = io.StringIO()
    assert plot_envelope(sweep, table, tmp_path / "other.png", log=log) is None
    assert "matplotlib is not installed" in log.getvalue() and not (tmp_path / "other.png").exists()


def test_turbulence_seeds_are_sent_as_tables_not_fields(tmp_path):
    """Monte-Carlo seeds: each case is its TOML table (small); the field is generated where it runs."""
    import pickle

    path = _sweep_file(tmp_path, '[set]\n"gust" = {type = "dryden", severity = "light", altitude_m = 300.0, '
                       'length = 2000.0, spacing = 1.0}\n[vary]\n"gust.seed" = [0, 1]\n')
    a, b = load_sweep(path).cases
    assert len(pickle.dumps(a)) < 20_000
    ga, gb = a.build_scenario().gust, b.build_scenario().gust
    assert (ga.seed, gb.seed) == (0, 1)
    p = [[-100.0, 0.0, 0.0], [100.0, 0.0, 0.0]]
    assert (ga.velocity(0.0, p) != gb.velocity(0.0, p)).any()
    assert (ga.velocity(0.0, p) == a.build_scenario().gust.velocity(0.0, p)).all()  # deterministic


def test_one_sweep_at_a_time_per_folder(tmp_path):
    """Two sweeps appending to one table would record cases twice: the second is refused (exit 2)."""
    import fcntl

    from flexflight.errors import InputError
    from flexflight.sweep import run_sweep

    out = tmp_path / "out"
    out.mkdir()
    sweep = load_sweep(_sweep_file(tmp_path, TINY))
    with open(out / ".lock", "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)  # as a running sweep holds it
        with pytest.raises(InputError, match="no other flexflight sweep is writing to"):
            run_sweep(sweep, out)
    assert not (out / "results.csv").exists()


def test_case_ids_count_numbers_by_value():
    """25 and 25.0 are one case (a refined integer grid keeps its old points' ids); other values differ."""
    from flexflight.sweep import case_id

    assert case_id({"flight.speed": 25}) == case_id({"flight.speed": 25.0})
    assert case_id({"flight.speed": 25}) != case_id({"flight.speed": 25.5})
    assert case_id({"a": [1, 2.0]}) == case_id({"a": [1.0, 2]})
