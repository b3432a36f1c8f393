"""``flexflight plot`` and ``run --plot``: the figure of one or several histories, and its errors."""

import re

import numpy as np
import pytest

from flexflight.cli import main
from flexflight.paths import scenarios_dir
from flexflight.plot import read_history


@pytest.fixture(scope="module")
def histories(tmp_path_factory):
    """A short flexible run (with its figure drawn by run --plot) and its rigid twin."""
    tmp = tmp_path_factory.mktemp("plot")
    text = (scenarios_dir() / "hale_gust.toml").read_text()
    text = re.sub(r"(?m)^duration = .*$", "duration = 1.0", text)
    text = re.sub(r"(?m)^output = .*$", "", text)
    sc = tmp / "short.toml"
    sc.write_text(text)
    assert main(["run", str(sc), "--out", str(tmp / "flexible.csv"), "--plot", str(tmp / "run.png"), "--quiet"]) == 0
    assert main(["run", str(sc), "--rigid", "--out", str(tmp / "rigid.csv"), "--quiet"]) == 0
    return tmp


def _png_size(path):
    from PIL import Image

    with Image.open(path) as im:
        return im.format, im.size


def test_run_plot_draws_the_runs_history(histories):
    assert _png_size(histories / "run.png") == ("PNG", (1300, 720))


def test_plot_overlays_runs(histories, capsys):
    out = histories / "both.png"
    assert main(["plot", str(histories / "flexible.csv"), str(histories / "rigid.csv"), "--label", "flexible",
                 "--label", "rigid", "--out", str(out)]) == 0
    assert _png_size(out) == ("PNG", (1300, 720))
    assert str(out) in capsys.readouterr().out
    # a second figure of the same name is refused, --force replaces it
    assert main(["plot", str(histories / "flexible.csv"), "--out", str(out)]) == 2
    assert "--force" in capsys.readouterr().err
    assert main(["plot", str(histories / "flexible.csv"), "--out", str(out), "--force"]) == 0


def test_read_history_orders_the_strips_and_finds_the_peak(histories):
    h = read_history(histories / "flexible.csv")
    head = (histories / "flexible.csv").read_text().splitlines()[0].split(",")
    strips = [k for k in head if k.startswith("lift_")]
    assert h.lift.shape == (len(h.columns["t"]), len(strips)) and len(strips) > 10  # lift_10 after lift_9
    assert np.array_equal(h.lift[:, 10], h.columns["lift_10"])
    assert h.columns["root_moment"][h.peak] == h.columns["root_moment"].max()


def test_a_partial_history_plots_what_it_has(histories, tmp_path):
    text = (histories / "flexible.csv").read_text().splitlines()
    part = tmp_path / "h.partial.csv"
    part.write_text("\n".join(text[:6] + ["# partial: interrupted (SIGINT)"]) + "\n")
    assert len(read_history(part).columns["t"]) == 5


@pytest.mark.parametrize("content, key", [("", "<header>"), ("t,alpha\n0,1\n", "<header>"),
                                          ("t,altitude,alpha,load_factor,tip,root_moment\n", "<rows>"),
                                          ("t,altitude,alpha,load_factor,tip,root_moment\n0,1,2,x,4,5\n", "<rows>")])
def test_a_bad_history_is_one_error_naming_the_file(content, key, tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text(content)
    assert main(["plot", str(bad), "--out", str(tmp_path / "f.png")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(bad) in err and key in err
    assert not (tmp_path / "f.png").exists()


def test_run_plot_needs_a_history_and_says_so_before_any_work(tmp_path, monkeypatch, capsys):
    text = re.sub(r"(?m)^output = .*$", "", (scenarios_dir() / "hale_gust.toml").read_text())
    (tmp_path / "s.toml").write_text(text)
    monkeypatch.chdir(tmp_path)
    assert main(["run", "s.toml", "--plot", "f.png"]) == 2
    assert "--plot" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


def test_a_rigid_history_is_known_by_its_missing_wing_loads(histories):
    rigid, flexible = read_history(histories / "rigid.csv"), read_history(histories / "flexible.csv")
    assert flexible.wings and not rigid.wings
    assert not rigid.columns["tip"].any() and not rigid.columns["root_moment"].any()  # zeros: left out of the figure
