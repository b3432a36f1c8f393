"""The CLI contract (DESIGN.md): one JSON object with --json, exit 2 bad input, exit 3 not converged."""

import json
import subprocess
import sys

import numpy as np
import pytest

from flexflight.cli import main
from flexflight.paths import validation_file


def run(args, capsys):
    code = main(args)
    out, err = capsys.readouterr()
    return code, out, err


def test_static_json_contract(capsys):
    code, out, _ = run(["static", str(validation_file("bend45_dead.toml")), "--json"], capsys)
    assert code == 0
    data = json.loads(out)
    assert set(data) >= {"converged", "iterations", "load_steps", "wall_s", "points"}
    assert data["converged"] is True and data["load_steps"] == 1
    assert np.allclose(data["points"]["tip"], [22.33, 58.84, 40.08], atol=0.4)
    assert data["points"]["root"] == [0.0, 0.0, 0.0]


def test_static_formulation_override(capsys):
    tips = {}
    for form in ("d", "i", "s"):
        code, out, _ = run(["static", str(validation_file("bend45_dead.toml")), "--formulation", form, "--json"], capsys)
        data = json.loads(out)
        assert code == 0 and data["converged"]
        tips[form] = np.array(data["points"]["tip"])
    # two discretisations of the same beam (20 elements): they agree to ~1 cm (docs/validation)
    assert np.linalg.norm(tips["d"] - tips["i"]) < 0.02
    assert np.linalg.norm(tips["s"] - tips["i"]) < 0.02
    code, out, err = run(["static", str(validation_file("bend45_dead.toml")), "--formulation", "x"], capsys)
    assert code == 2 and out == "" and "--formulation" in err


@pytest.mark.parametrize("form", ["d", "i", "s"])
def test_modes_json_ascending(capsys, form):
    code, out, _ = run(["modes", str(validation_file("cantilever_modes.toml")), "--count", "5", "--formulation", form,
                        "--json"], capsys)
    assert code == 0
    f = json.loads(out)["frequencies_hz"]
    assert len(f) == 5 and f == sorted(f)


def test_not_converged_exit_3_prints_no_result(capsys):
    code, out, err = run(["static", str(validation_file("bend45_dead.toml")), "--max-iterations", "1", "--json"], capsys)
    assert code == 3
    assert out == ""
    assert "did not converge" in err


@pytest.mark.parametrize("content,key", [
    ("[points]\na = [0, 0, 0]\nb = [1, 0, 0]\n", "sections"),
    ("bogus = 1\n", "bogus"),
])
def test_bad_input_exit_2_names_file_and_key(tmp_path, capsys, content, key):
    path = tmp_path / "bad.toml"
    path.write_text(content)
    code, out, err = run(["static", str(path), "--json"], capsys)
    assert code == 2 and out == ""
    assert "bad.toml" in err and key in err


def test_missing_file_exit_2(tmp_path, capsys):
    code, out, err = run(["static", str(tmp_path / "none.toml")], capsys)
    assert code == 2 and "none.toml" in err


def test_validate_json(capsys):
    code, out, _ = run(["validate", "--json"], capsys)
    data = json.loads(out)
    assert code == 0 and data["passed"]
    for case in data["cases"]:
        assert set(case) >= {"case", "quantity", "value", "reference", "tolerance", "source", "passed"}
        assert case["passed"]


def test_python_dash_m_entry_point():
    out = subprocess.run([sys.executable, "-m", "flexflight", "--version"], capture_output=True, text=True, check=True)
    assert out.stdout.startswith("flexflight")


def test_static_and_modes_of_a_mixed_model(capsys):
    """The shipped wing-body-tail (Craig-Bampton fuselage/tail + i-beam wings) through the CLI."""
    path = str(validation_file("wing_body_tail.toml"))
    code, out, _ = run(["static", path, "--json"], capsys)
    data = json.loads(out)
    assert code == 0 and data["converged"] and data["load_steps"] == 1
    # CB + i against the all-d model: the linear fuselage's foreshortening (docs/validation/wing_body_tail.md)
    assert np.allclose(data["points"]["wing_right"], [1.576, 5.175, 12.685], atol=0.1)
    code, out, _ = run(["modes", path, "--count", "4", "--json"], capsys)
    assert code == 0 and len(json.loads(out)["frequencies_hz"]) == 4


def _bend_at(tmp_path, load):
    """The shipped dead-loaded bend with its tip load set to ``load`` [N] (a user's edit of the file)."""
    text = validation_file("bend45_dead.toml").read_text()
    assert "value = [0.0, 0.0, 300.0]" in text
    path = tmp_path / f"bend45_dead_{load:g}.toml"
    path.write_text(text.replace("value = [0.0, 0.0, 300.0]", f"value = [0.0, 0.0, {load!r}]"))
    return path


def _elastica_at(tmp_path, alpha):
    """The shipped elastica with its load parameter P L^2 / EI set to ``alpha`` (the file's is 1, P = 100 N)."""
    text = validation_file("elastica.toml").read_text()
    assert "value = [0.0, 0.0, 100.0]" in text
    path = tmp_path / f"elastica_{alpha:g}.toml"
    path.write_text(text.replace("value = [0.0, 0.0, 100.0]", f"value = [0.0, 0.0, {100.0 * alpha!r}]"))
    return path


@pytest.mark.parametrize("case", ["bend 300", "bend 450", "bend 600", "follower", "elastica 1", "elastica 5",
                                  "elastica 10"])
def test_static_s_beams_converge_on_every_load(tmp_path, capsys, case):
    """``flexflight static --formulation s``: Newton (the default solver) on the whole load, at most 15 iterations;
    the tips against their references are checked in test_bend45.py and test_elastica.py."""
    kind, _, value = case.partition(" ")
    path = {"bend": lambda: _bend_at(tmp_path, float(value)), "elastica": lambda: _elastica_at(tmp_path, float(value)),
            "follower": lambda: validation_file("bend45_follower.toml")}[kind]()
    code, out, _ = run(["static", str(path), "--formulation", "s", "--json"], capsys)
    assert code == 0
    data = json.loads(out)
    assert data["converged"] and data["load_steps"] == 1 and data["iterations"] <= 15, data


def test_static_solver_option(tmp_path, capsys):
    """--solver fixed_point: the paper's constant-matrix iteration, which stops short of 450 N on the bend (exit 3);
    a bad name or the fixed point without s-beams is bad input (exit 2)."""
    code, out, err = run(["static", str(_bend_at(tmp_path, 450.0)), "--formulation", "s", "--solver", "fixed_point",
                          "--json"], capsys)
    assert code == 3 and out == "" and "did not converge" in err
    code, out, _ = run(["static", str(validation_file("bend45_dead.toml")), "--formulation", "s", "--solver",
                        "fixed_point", "--json"], capsys)
    assert code == 0 and json.loads(out)["iterations"] > 50  # 79: linear convergence
    for extra in (["--formulation", "s", "--solver", "quasi"], ["--solver", "fixed_point"]):
        code, out, err = run(["static", str(validation_file("bend45_dead.toml")), *extra, "--json"], capsys)
        assert code == 2 and out == "" and ("--solver" in err or "static.solver" in err), err


def test_a_name_is_the_shipped_file(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # nothing of the checkout here
    monkeypatch.delenv("FLEXFLIGHT_SCENARIOS", raising=False)
    code, out, _ = run(["static", "bend45_dead", "--json"], capsys)
    _, by_path, _ = run(["static", str(validation_file("bend45_dead.toml")), "--json"], capsys)
    assert code == 0 and json.loads(out)["points"] == json.loads(by_path)["points"]


def test_a_name_in_flexflight_scenarios_comes_first(capsys, tmp_path, monkeypatch):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "bend45_dead.toml").write_text("not = [toml")
    monkeypatch.setenv("FLEXFLIGHT_SCENARIOS", str(mine))
    monkeypatch.chdir(tmp_path)
    code, _, err = run(["static", "bend45_dead"], capsys)
    assert code == 2 and str(mine / "bend45_dead.toml") in err  # that file was read, and is bad TOML


def test_examples_lists_and_copies_and_refuses_to_overwrite(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, _ = run(["examples"], capsys)
    assert code == 0 and "hale_gust" in out and "cs25_gust_sweep" in out and "patil_hale" in out
    code, out, _ = run(["examples", "hale_gust", "--json"], capsys)
    assert code == 0 and json.loads(out)["copied"] == str(tmp_path / "hale_gust.toml")
    from flexflight.paths import scenarios_dir

    assert (tmp_path / "hale_gust.toml").read_bytes() == (scenarios_dir() / "hale_gust.toml").read_bytes()
    code, _, err = run(["examples", "hale_gust"], capsys)
    assert code == 2 and "--force" in err
    code, _, err = run(["examples", "no_such_example"], capsys)
    assert code == 2 and "hale_gust" in err  # the names it knows
