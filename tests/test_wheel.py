"""The wheel built from this checkout works from anywhere: built from a copy of the checkout's files, installed (with
its dependencies, as a user's ``pip install`` does) into a fresh virtual environment, it runs the main job by name,
``validate`` and ``bench --quick`` from an empty folder, with nothing of the checkout on its path, and its errors
name the places it searched.

A few minutes: the install comes from pip's cache once .ci/run has filled it (about 30 s), and numba compiles the
kernels of the new installation afresh (the three commands run side by side, about 2 minutes of CPU).
"""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: the main job's figures (README; CHANGELOG): the wheel carries the same files, so the same numbers to round-off
MAIN_TIP_M = 8.413172562
MAIN_ROOT_MOMENT_NM = 2709.5543
#: what a build must not copy from a working checkout: version control, earlier builds, caches
NOT_SOURCES = shutil.ignore_patterns(".git", "build", "dist", "*.egg-info", "__pycache__", "*.nbi", "*.nbc",
                                     ".pytest_cache")


def _clean_env():
    """The environment a new user has: no FLEXFLIGHT_* variables, no virtual environment active, no PYTHONPATH."""
    env = {k: v for k, v in os.environ.items()
           if not k.startswith("FLEXFLIGHT_") and k not in ("VIRTUAL_ENV", "PYTHONPATH", "PYTHONHOME")}
    here = str(Path(sys.executable).parent)
    env["PATH"] = os.pathsep.join(p for p in env.get("PATH", "").split(os.pathsep) if p != here)
    return env


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(the fresh environment's bin folder, an empty working folder, the wheel)."""
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "checkout"
    shutil.copytree(ROOT, src, ignore=NOT_SOURCES)
    env = _clean_env()
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp / "dist"), str(src)],
                       capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
    (wheel,) = (tmp / "dist").glob("flexflight-*.whl")
    venv = tmp / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    r = subprocess.run([str(venv / "bin" / "python"), "-m", "pip", "install", "-q", str(wheel)],
                       capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr[-3000:]
    work = tmp / "empty"
    work.mkdir()
    return venv / "bin", work, wheel


#: the three commands of the issue, started together from the empty folder (they compile the new installation's
#: kernels side by side: on 2 cores about half the time of one after the other)
COMMANDS = {"run": ["run", "hale_gust", "--json", "--out", "h.csv", "--quiet"],
            "validate": ["validate", "--json"],
            "bench": ["bench", "--quick", "--json"]}


@pytest.fixture(scope="module")
def ran(installed):
    """name -> (exit status, stdout, stderr) of COMMANDS."""
    bin_dir, work, _ = installed
    procs = {name: subprocess.Popen([str(bin_dir / "flexflight"), *args], cwd=work, stdout=subprocess.PIPE,
                                    stderr=subprocess.PIPE, text=True, env=_clean_env())
             for name, args in COMMANDS.items()}
    out = {}
    try:
        for name, p in procs.items():
            stdout, stderr = p.communicate(timeout=1200)
            out[name] = (p.returncode, stdout, stderr)
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.wait()
    return out


def _ff(installed, *args, timeout=900):
    bin_dir, work, _ = installed
    return subprocess.run([str(bin_dir / "flexflight"), *args], cwd=work, capture_output=True, text=True,
                          env=_clean_env(), timeout=timeout)


def test_the_wheel_carries_the_shipped_files_and_nothing_else(installed):
    import zipfile

    names = zipfile.ZipFile(installed[2]).namelist()
    shipped = [n for n in names if n.startswith("flexflight/shipped/")]
    for must in ("aircraft/patil_hale/aircraft.toml", "scenarios/hale_gust.toml", "scenarios/sweeps/cs25_gust_sweep.toml",
                 "scenarios/validation/bend45_dead.toml", "aircraft/ttail_hale_fe/fuselage_fe_K.mtx"):
        assert f"flexflight/shipped/{must}" in shipped, must
    # a run's leftovers beside a scenario (histories, recordings, figures) never reach a wheel
    assert not [n for n in shipped if n.endswith((".csv", ".rrd", ".png", ".part"))]


def test_the_installed_package_is_the_wheel_not_the_checkout(installed):
    bin_dir = installed[0]
    out = subprocess.run([str(bin_dir / "python"), "-c", "import flexflight, flexflight.paths as p; "
                          "print(flexflight.__file__); print(p.shipped_root())"],
                         cwd=installed[1], capture_output=True, text=True, env=_clean_env(), check=True).stdout
    package, shipped = out.split("\n")[:2]
    venv = str(bin_dir.parent)
    assert package.startswith(venv) and shipped.startswith(venv), out
    assert str(ROOT) not in out


def test_main_job_by_name_from_an_empty_folder(installed, ran):
    status, stdout, stderr = ran["run"]
    assert status == 0, stderr[-2000:]
    s = json.loads(stdout)
    assert s["max_tip_deflection_m"] == pytest.approx(MAIN_TIP_M, rel=1e-9)
    assert s["max_root_bending_moment_nm"] == pytest.approx(MAIN_ROOT_MOMENT_NM, rel=1e-7)
    assert (installed[1] / "h.csv").is_file()
    assert s["scenario"].startswith(str(installed[0].parent))  # the shipped scenario, from the wheel


def test_validate_from_an_empty_folder(ran):
    status, stdout, stderr = ran["validate"]
    assert status == 0, stdout[-1500:] + stderr[-1500:]
    out = json.loads(stdout)
    assert out["passed"] and len(out["cases"]) >= 100


def test_bench_quick_from_an_empty_folder(ran):
    status, stdout, stderr = ran["bench"]
    assert status == 0, stderr[-2000:]
    assert json.loads(stdout)["cases"]


def test_examples_lists_and_copies(installed):
    r = _ff(installed, "examples", "--json")
    assert r.returncode == 0, r.stderr
    kinds = {(e["kind"], e["name"]) for e in json.loads(r.stdout)["examples"]}
    assert {("scenario", "hale_gust"), ("sweep", "cs25_gust_sweep"), ("aircraft", "patil_hale"),
            ("validation", "bend45_dead")} <= kinds
    r = _ff(installed, "examples", "patil_hale")
    assert r.returncode == 0, r.stderr
    assert (installed[1] / "patil_hale" / "aircraft.toml").is_file()


def test_a_missing_aircraft_names_the_places_searched_and_the_variable(installed):
    work = installed[1]
    text = (ROOT / "scenarios" / "hale_gust.toml").read_text().replace('aircraft = "patil_hale"',
                                                                        'aircraft = "no_such_aircraft"')
    (work / "nosuch.toml").write_text(text)
    r = _ff(installed, "run", "nosuch.toml")
    assert r.returncode == 2
    err = r.stderr.strip()
    assert len(err.splitlines()) == 1, err
    assert "$FLEXFLIGHT_AIRCRAFT" in err and str(work / "no_such_aircraft") in err
    assert str(installed[0].parent) in err  # the wheel's shipped aircraft folder was searched too


def test_a_missing_scenario_name_names_the_places_searched_and_the_variable(installed):
    r = _ff(installed, "run", "no_such_scenario")
    assert r.returncode == 2
    err = r.stderr.strip()
    assert "$FLEXFLIGHT_SCENARIOS" in err and str(installed[1] / "no_such_scenario") in err
    assert "flexflight examples" in err
