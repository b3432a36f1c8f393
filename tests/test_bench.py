"""flexflight bench --quick: the suite's contract (one JSON object, every group, consistent ratios)."""

from __future__ import annotations

import json
import math

import pytest

from flexflight.bench import format_table
from flexflight.cli import main


@pytest.fixture(scope="module")
def quick():
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(io.StringIO()):
        code = main(["bench", "--quick", "--json"])
    return code, buf.getvalue()


def test_bench_quick_json(quick):
    code, out = quick
    assert code == 0
    res = json.loads(out)  # exactly one JSON object on stdout
    assert {"cases", "ratios"} <= set(res)
    groups = {}
    for c in res["cases"]:
        groups.setdefault(c["group"], []).append(c)
    assert set(groups) == {"static", "wing_body_tail", "wing_body_tail_step", "dynamic_step", "flight", "sweep"}
    static = {(c["case"], c["formulation"], c["elements"]): c for c in groups["static"]}
    assert {k[:2] for k in static} == {(case, f) for case in ("bend45_dead", "bend45_follower", "pai_horizontal")
                                       for f in "dsi"}
    # iteration counts of docs/performance.md (regression pins: the code's own earlier output)
    assert (static["bend45_dead", "d", 8]["iterations"], static["bend45_dead", "i", 8]["iterations"]) == (11, 5)
    assert (static["bend45_follower", "i", 8]["iterations"], static["bend45_follower", "i", 8]["load_steps"]) == (8, 1)
    assert [c["case"] for c in groups["wing_body_tail"]] == ["all-d", "d+i", "modal+i", "modal+s"]
    assert len(groups["dynamic_step"]) >= 2 and math.isfinite(res["exponents"]["dynamic_step_time_vs_elements"])
    assert [c["case"] for c in groups["flight"]] == ["hale_gust flexible", "hale_gust flexible both wings",
                                                     "hale_gust rigid", "hale_gust flexible mean axes"]
    assert [c["workers"] for c in groups["sweep"]] == [1, 2]
    for c in res["cases"]:
        for k in ("median_s", "median_step_s", "real_time_factor", "cases_per_minute"):
            if k in c:
                assert math.isfinite(c[k]) and c[k] > 0, (c, k)
    # every ratio is the quotient of figures of this run
    d, i = static["bend45_follower", "d", 8], static["bend45_follower", "i", 8]
    assert res["ratios"]["static/bend45_follower/8/i_over_d_time"] == pytest.approx(i["median_s"] / d["median_s"])
    wbt = {c["case"]: c for c in groups["wing_body_tail"]}
    assert res["ratios"]["wing_body_tail/all-d_over_modal+i_time"] == pytest.approx(
        wbt["all-d"]["median_s"] / wbt["modal+i"]["median_s"])
    sw = groups["sweep"]
    assert res["ratios"]["sweep/2_over_1_workers_throughput"] == pytest.approx(
        sw[1]["cases_per_minute"] / sw[0]["cases_per_minute"])
    fl = groups["flight"]
    assert fl[2]["real_time_factor"] > fl[0]["real_time_factor"]  # rigid is JSBSim alone: always faster
    assert res["ratios"]["flight/one_over_two_wings_real_time_factor"] == pytest.approx(
        fl[0]["real_time_factor"] / fl[1]["real_time_factor"])
    assert res["ratios"]["flight/mean_axes_over_coupled_real_time_factor"] == pytest.approx(
        fl[3]["real_time_factor"] / fl[0]["real_time_factor"])
    table = format_table(res)
    for g in groups:
        assert g in table
    assert "ratios" in table and "exponent" in table


def test_bench_bad_repeat(capsys):
    assert main(["bench", "--repeat", "0"]) == 2
    assert "--repeat" in capsys.readouterr().err
