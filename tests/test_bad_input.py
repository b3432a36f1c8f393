"""The standing bad-input suite: every malformed command line, file and output place the issue tracker and the
docs know of, through the CLI (``main``) as a user meets it.

Every case must end with exit status 2, one error line on stderr naming the file (or ``command line``) and the
key, no traceback, nothing on stdout, and no file created or changed in the case's folder (its outputs, victims
and results folders live there; the case runs with that folder as the working directory). Every check happens
before any work, so each case takes a fraction of a second. The model-file cases of tests/test_model_io.py
(``BAD_CASES``) run through ``flexflight static`` here too.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import pytest

from flexflight.cli import main
from flexflight.paths import aircraft_dir, scenarios_dir, validation_file
from test_model_io import BAD_CASES as MODEL_CASES
from test_model_io import VALID as VALID_MODEL

SCENARIO = scenarios_dir() / "hale_gust.toml"
WING = aircraft_dir() / "patil_hale" / "wing.toml"
STATIC = validation_file("bend45_dead.toml")


@dataclass(frozen=True)
class Case:
    """``make(tmp)`` writes what the case needs into ``tmp`` and returns (argv, text naming the file, the key)."""

    name: str
    make: Callable
    env: tuple = ()  # (variable, value) pairs set for the case


CASES: list[Case] = []


def case(name):
    def add(make):
        CASES.append(Case(name, make))
        return make

    return add


def options(name, argv, key):
    """A case of bad command-line options: ``argv`` may hold {tmp}, {scenario} (a copy of the shipped default in the
    case's folder, so that its run.output is there too), {wing} and {static}."""
    def make(tmp):
        subs = {"tmp": tmp, "scenario": scenario_file(tmp) if "{scenario}" in argv else SCENARIO, "wing": WING,
                "static": STATIC}
        return [a.format(**subs) for a in argv], "command line", key

    CASES.append(Case(name, make))


def scenario_file(tmp, edit=None, name="s.toml", extra=""):
    """The shipped default scenario, changed by ``edit`` (old, new) and followed by ``extra``, in ``tmp``."""
    text = SCENARIO.read_text()
    if edit is not None:
        assert edit[0] in text, edit
        text = text.replace(*edit)
    text = text.replace('aircraft = "patil_hale"', f'aircraft = "{aircraft_dir() / "patil_hale"}"')
    path = tmp / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text + extra)
    return path


def scenario_case(name, edit=None, key="", extra="", args=()):
    def make(tmp):
        path = scenario_file(tmp, edit, extra=extra)
        return ["run", str(path), "--json", *args], str(path), key

    CASES.append(Case(name, make))


# =========================================================================== command-line options
for value in ("nan", "-1", "0", "inf", "1", "0.5"):
    options(f"static --tol {value}", ["static", "{static}", "--tol", value], "--tol")
options("static --tol abc", ["static", "{static}", "--tol", "abc"], "--tol")
for value in ("0", "-3", "1000001"):
    options(f"static --max-iterations {value}", ["static", "{static}", "--max-iterations", value], "--max-iterations")
options("static --max-iterations x", ["static", "{static}", "--max-iterations", "x"], "--max-iterations")
options("static --formulation x", ["static", "{static}", "--formulation", "x"], "--formulation")
for value in ("0", "-1", "10001", "two"):
    options(f"modes --count {value}", ["modes", "{static}", "--count", value], "--count")
for value in ("0", "-2", "201"):
    options(f"flutter --modes {value}", ["flutter", "{wing}", "--modes", value], "--modes")
for speeds in (("nan", "10", "5"), ("0", "10", "1"), ("0", "10", "2.5"), ("10", "0", "5"), ("0", "inf", "5"),
               ("-1", "10", "5"), ("0", "10", "1e6")):
    options(f"flutter --speeds {' '.join(speeds)}", ["flutter", "{wing}", "--speeds", *speeds], "--speeds")
options("flutter --speeds with two values", ["flutter", "{wing}", "--speeds", "1", "2"], "--speeds")
for value in ("nan", "inf", "-inf"):
    options(f"flutter --load-scale {value}", ["flutter", "{wing}", "--load-scale", value], "--load-scale")
for value in ("nan", "0", "-1", "inf"):
    options(f"flutter --density {value}", ["flutter", "{wing}", "--density", value], "--density")
for value in ("nan", "95", "inf"):
    options(f"flutter --root-angle-deg {value}", ["flutter", "{wing}", "--root-angle-deg", value],
            "--root-angle-deg")
options("flutter --unsteady bogus", ["flutter", "{wing}", "--unsteady", "bogus"], "--unsteady")
for value in ("inf", "nan", "-1"):
    options(f"aerostatic --speed {value}", ["aerostatic", "{wing}", "--speed", value], "--speed")
options("aerostatic --root-angle-deg nan", ["aerostatic", "{wing}", "--root-angle-deg", "nan"], "--root-angle-deg")
options("aerostatic --density inf", ["aerostatic", "{wing}", "--density", "inf"], "--density")
for value in ("nan", "0", "-1", "inf"):
    options(f"gust --t-end {value}", ["gust", "{wing}", "--t-end", value], "--t-end")
for value in ("0", "nan", "-0.1"):
    options(f"gust --dt {value}", ["gust", "{wing}", "--dt", value], "--dt")
options("gust --dt above --t-end", ["gust", "{wing}", "--t-end", "1", "--dt", "10"], "--dt")
options("gust with 10^9 steps", ["gust", "{wing}", "--t-end", "1000", "--dt", "1e-6"], "--dt")
options("gust --speed nan", ["gust", "{wing}", "--speed", "nan"], "--speed")
for value in ("nan", "0", "-1", "inf"):
    options(f"run --display-rate {value}", ["run", "{scenario}", "--rrd", "{tmp}/x.rrd", "--display-rate", value],
            "--display-rate")
options("run --display-rate without a recording", ["run", "{scenario}", "--display-rate", "5"], "--display-rate")
for value in ("0", "256", "x"):
    options(f"run --mavlink-sysid {value}", ["run", "{scenario}", "--mavlink", "udpout:127.0.0.1:14551",
                                             "--mavlink-sysid", value], "--mavlink-sysid")
for value in ("attitude=nan", "attitude=inf", "attitude=-1", "gps=5", "attitude"):
    options(f"run --mavlink-rate {value}", ["run", "{scenario}", "--mavlink", "udpout:127.0.0.1:14551",
                                            "--mavlink-rate", value], "--mavlink-rate")
for value in ("nan,0", "95,10", "1", "0,200"):
    options(f"run --mavlink-origin {value}", ["run", "{scenario}", "--mavlink", "udpout:127.0.0.1:14551",
                                              "--mavlink-origin", value], "--mavlink-origin")
for value in ("0", "-1", "100000"):
    options(f"sweep --workers {value}", ["sweep", "x.toml", "--out", "{tmp}/o", "--workers", value], "--workers")
options("sweep --workers with --scheduler", ["sweep", "x.toml", "--out", "{tmp}/o", "--workers", "2",
                                             "--scheduler", "tcp://127.0.0.1:1"], "--workers")
for value in ("0", "-1", "5000"):
    options(f"bench --repeat {value}", ["bench", "--repeat", value], "--repeat")
options("an unknown command", ["fly", "x"], "command")
options("an unknown option", ["static", "{static}", "--bogus"], "--bogus")
options("a missing argument", ["static"], "file")
options("sweep without --out", ["sweep", "x.toml"], "--out")

# =========================================================================== MAVLink
for url in ("udpin:0.0.0.0:14553", "udpin:10.11.12.13:14553", "udpout:8.8.8.8:14550", "udpout:192.0.2.1:14550"):
    options(f"--mavlink {url} without --mavlink-remote", ["run", "{scenario}", "--mavlink", url], "--mavlink")
for url in ("udpout:127.0.0.1", "tcp:127.0.0.1:5760", "udpout:ground:14550", "udpout:127.0.0.1:70000",
            "udpin:127.0.0.1:x"):
    options(f"--mavlink {url}", ["run", "{scenario}", "--mavlink", url], "--mavlink")
options("--pilot over plain udpin", ["run", "{scenario}", "--mavlink", "udpin:127.0.0.1:14554", "--pilot"], "--pilot")
options("--pilot without --mavlink", ["run", "{scenario}", "--pilot"], "--pilot")
options("--mavlink-remote without --mavlink", ["run", "{scenario}", "--mavlink-remote"], "--mavlink-remote")
options("--mavlink-key-file missing", ["run", "{scenario}", "--mavlink", "udpin:127.0.0.1:14554",
                                       "--mavlink-key-file", "{tmp}/none.key"], "--mavlink-key-file")
options("--mavlink-key-file a folder", ["run", "{scenario}", "--mavlink", "udpin:127.0.0.1:14554",
                                        "--mavlink-key-file", "{tmp}"], "--mavlink-key-file")


@case("--mavlink-key-file empty")
def _(tmp):
    (tmp / "k").write_text("  \n")
    return ["run", str(scenario_file(tmp)), "--mavlink", "udpin:127.0.0.1:14554", "--mavlink-key-file", str(tmp / "k")], \
        str(tmp / "k"), "<key>"


@case("--mavlink-key-file not UTF-8")
def _(tmp):
    (tmp / "k").write_bytes(b"\xff\xfe\x00key")
    return ["run", str(scenario_file(tmp)), "--mavlink", "udpin:127.0.0.1:14554", "--mavlink-key-file", str(tmp / "k")], \
        str(tmp / "k"), "<key>"


@case("--mavlink-key-file too large")
def _(tmp):
    (tmp / "k").write_text("x" * 5000)
    return ["run", str(scenario_file(tmp)), "--mavlink", "udpin:127.0.0.1:14554", "--mavlink-key-file", str(tmp / "k")], \
        "command line", "--mavlink-key-file"


CASES.append(Case("$FLEXFLIGHT_MAVLINK_KEY blank", lambda tmp: (
    ["run", str(scenario_file(tmp)), "--mavlink", "udpin:127.0.0.1:14554"], "$FLEXFLIGHT_MAVLINK_KEY", "<key>"),
    env=(("FLEXFLIGHT_MAVLINK_KEY", "   "),)))


# =========================================================================== outputs
@case("run --out onto an existing file")
def _(tmp):
    (tmp / "keep.csv").write_text("keep me\n")
    return ["run", str(scenario_file(tmp)), "--out", str(tmp / "keep.csv")], "command line", "--out"


options("run --out a folder", ["run", "{scenario}", "--out", "{tmp}"], "--out")
options("run --out in a missing folder", ["run", "{scenario}", "--out", "{tmp}/no/such/h.csv"], "--out")
options("run --out a special file other than the null device, even with --force",
        ["run", "{scenario}", "--out", "/dev/zero", "--force"], "--out")


@case("run --out under a file")
def _(tmp):
    (tmp / "file.txt").write_text("a file\n")
    return ["run", str(scenario_file(tmp)), "--out", str(tmp / "file.txt" / "h.csv")], "command line", "--out"


@case("run --out deep under a file")
def _(tmp):
    (tmp / "file.txt").write_text("a file\n")
    return ["run", str(scenario_file(tmp)), "--out", str(tmp / "file.txt" / "a" / "h.csv")], "command line", "--out"


@case("run --rrd onto an existing file")
def _(tmp):
    (tmp / "x.rrd").write_bytes(b"an old recording")
    return ["run", str(scenario_file(tmp)), "--out", str(tmp / "h.csv"), "--rrd", str(tmp / "x.rrd")], "command line", "--rrd"


options("run --rrd a folder", ["run", "{scenario}", "--out", "{tmp}/h.csv", "--rrd", "{tmp}"], "--rrd")
options("run --rrd in a missing folder", ["run", "{scenario}", "--out", "{tmp}/h.csv", "--rrd", "{tmp}/no/x.rrd"],
        "--rrd")


@case("gust --out onto an existing file")
def _(tmp):
    (tmp / "g.csv").write_text("keep me\n")
    return ["gust", str(WING), "--out", str(tmp / "g.csv")], "command line", "--out"


options("gust --out a folder", ["gust", "{wing}", "--out", "{tmp}"], "--out")


@case("flutter --plot onto an existing file")
def _(tmp):
    (tmp / "f.png").write_bytes(b"an old plot")
    return ["flutter", str(WING), "--plot", str(tmp / "f.png")], "command line", "--plot"


options("flutter --plot a folder", ["flutter", "{wing}", "--plot", "{tmp}"], "--plot")
options("flutter --plot in a missing folder", ["flutter", "{wing}", "--plot", "{tmp}/no/f.png"], "--plot")


@case("run.output onto an existing file")
def _(tmp):
    path = scenario_file(tmp)
    (tmp / "hale_gust.csv").write_text("keep me\n")
    return ["run", str(path)], str(path), "run.output"


for name, value in (("absolute", "/tmp/flexflight-victim.csv"), ("parent", "../victim.csv"),
                    ("parent inside", "a/../../victim.csv"), ("home", "~/victim.csv"), ("empty", "")):
    scenario_case(f"run.output {name}", ('output = "hale_gust.csv"', f'output = "{value}"'), "run.output")


@case("run.output through a symbolic link out of the folder")
def _(tmp):
    (tmp / "outside").mkdir()
    (tmp / "in").mkdir()
    (tmp / "in" / "link").symlink_to(tmp / "outside", target_is_directory=True)
    path = scenario_file(tmp / "in", ('output = "hale_gust.csv"', 'output = "link/victim.csv"'))
    return ["run", str(path)], str(path), "run.output"


# =========================================================================== scenarios
scenario_case("a misspelt [jsbsim] property", key="jsbsim.atmosphere/cosine-gust/magnitud-ft_sec",
              extra='\n[jsbsim]\n"atmosphere/cosine-gust/magnitud-ft_sec" = 5.0\n')
scenario_case("a read-only [jsbsim] property", key="jsbsim.velocities/u-fps",
              extra='\n[jsbsim]\n"velocities/u-fps" = 5.0\n')
scenario_case("a [jsbsim] value nan", key="jsbsim", extra='\n[jsbsim]\n"atmosphere/turb-type" = nan\n')
scenario_case("a [jsbsim] name that is no path", key="jsbsim.not a property", extra='\n[jsbsim]\n"not a property" = 1\n')
scenario_case("flight.speed inf", ("speed = 25.0", "speed = inf"), "flight.speed")
scenario_case("flight.altitude nan", ("altitude = 20000.0", "altitude = nan"), "flight.altitude")
scenario_case("run.duration negative", ("duration = 8.0", "duration = -8.0"), "run.duration")
scenario_case("an unknown key in [run]", ("[run]", "[run]\nspeed = 3"), "run.speed")
scenario_case("inputs not an array of tables", ("title = ", "inputs = 3\ntitle = "), "inputs")
scenario_case("an unknown aircraft", ('aircraft = "patil_hale"', 'aircraft = "nope"'), "aircraft")


@case("a scenario that is not UTF-8")
def _(tmp):
    (tmp / "s.toml").write_bytes(b"title = '\xff'\n")
    return ["run", str(tmp / "s.toml")], str(tmp / "s.toml"), "<toml>"


@case("a scenario larger than 16 MiB")
def _(tmp):
    with open(tmp / "s.toml", "w") as fh:
        fh.write("# " + "x" * (17 * 2**20) + "\n")
    return ["run", str(tmp / "s.toml")], str(tmp / "s.toml"), "<file>"


CASES.append(Case("a missing scenario", lambda tmp: (["run", str(tmp / "none.toml")], str(tmp / "none.toml"), "<file>")))


# =========================================================================== models
def model_case(name, text, key, argv=("static",)):
    def make(tmp):
        path = tmp / "m.toml"
        if isinstance(text, bytes):
            path.write_bytes(text)
        else:
            path.write_text(text)
        return [*argv, str(path)], str(path), key

    CASES.append(Case(name, make))


for name, (edit, key) in MODEL_CASES.items():
    model_case(f"model: {name}", edit(VALID_MODEL), key)
model_case("model: elements = 10000000", VALID_MODEL.replace("elements = 8", "elements = 10000000"),
           "members.bend.elements")
model_case("model: elements above the limit", VALID_MODEL.replace("elements = 8", "elements = 2001"),
           "members.bend.elements")
model_case("model: two members above the limit together",
           VALID_MODEL.replace("elements = 8", "elements = 1999"), "members.stub.elements")
model_case("model: nodes_per_element differing in one mesh",  # both members d-beams: one mesh
           VALID_MODEL.replace("elements = 8", 'elements = 8\nformulation = "d"'), "members.stub.nodes_per_element")
model_case("model: not UTF-8", b"title = '\xff'\n", "<toml>")
model_case("model: bad TOML", "[points\n", "<toml>")
CASES.append(Case("model: a missing file",
                  lambda tmp: (["static", str(tmp / "none.toml")], str(tmp / "none.toml"), "<file>")))


@case("model: a file larger than 16 MiB")
def _(tmp):
    with open(tmp / "m.toml", "w") as fh:
        fh.write("# " + "x" * (17 * 2**20) + "\n")
    return ["modes", str(tmp / "m.toml")], str(tmp / "m.toml"), "<file>"


# =========================================================================== sweeps
def sweep_file(tmp, body='"gust.gradient" = [10.0, 20.0]', extra="", name="w.toml"):
    path = tmp / name
    path.write_text(f'scenario = "{SCENARIO}"\n[set]\n"run.duration" = 0.5\n{extra}[vary]\n{body}\n')
    return path


def sweep_case(name, body='"gust.gradient" = [10.0, 20.0]', key="", extra="", where="sweep"):
    def make(tmp):
        path = sweep_file(tmp, body, extra)
        return ["sweep", str(path), "--out", str(tmp / "out")], str(path) if where == "sweep" else where, key

    CASES.append(Case(name, make))


sweep_case("sweep: a grid of 10^7 cases", '"gust.gradient" = { start = 1.0, stop = 100.0, count = 10000000 }',
           'vary."gust.gradient".count')
sweep_case("sweep: grids multiplying above the limit",
           '"gust.gradient" = { start = 1.0, stop = 100.0, count = 200 }\n'
           '"flight.speed" = { start = 20.0, stop = 30.0, count = 200 }', "vary")
sweep_case("sweep: a list above the limit", '"gust.seed" = [' + ", ".join(map(str, range(10001))) + "]",
           'vary."gust.seed"')
sweep_case("sweep: a misspelt JSBSim property varied", '"jsbsim.atmosphere/turb-typ" = [1.0, 2.0]',
           'vary."jsbsim.atmosphere/turb-typ"')
sweep_case("sweep: a misspelt JSBSim property set", key='set."jsbsim.atmosphere/cosine-gust/magnitud-ft_sec"',
           extra='"jsbsim.atmosphere/cosine-gust/magnitud-ft_sec" = 2.0\n')


def results_case(name, key, setup):
    """A results folder holding this sweep's manifest (and what ``setup(out, sweep)`` adds)."""
    def make(tmp):
        from flexflight.sweep import load_sweep

        path = sweep_file(tmp)
        sweep = load_sweep(path)
        out = tmp / "out"
        out.mkdir()
        (out / "sweep.json").write_text(json.dumps({"sweep": str(path), **sweep.manifest()}))
        where = setup(out, sweep)
        return ["sweep", str(path), "--out", str(out)], where, key

    CASES.append(Case(name, make))


def _header(sweep):
    return ",".join(sweep.columns()) + "\r\n"


def _row(sweep, cid, status="ok"):
    return ",".join([cid, status] + [""] * (len(sweep.columns()) - 2)) + "\r\n"


results_case("sweep: results.csv of another sweep", "<header>",
             lambda out, sw: (out / "results.csv").write_text("id,status,x\r\n") and str(out / "results.csv"))
results_case("sweep: results.csv not UTF-8", "line 2",
             lambda out, sw: (out / "results.csv").write_bytes(_header(sw).encode() + b"\xff\xfe garbage\r\n")
             and str(out / "results.csv"))
results_case("sweep: a case twice in results.csv", "line 3",
             lambda out, sw: (out / "results.csv").write_text(_header(sw) + _row(sw, "0123456789abcdef") * 2)
             and str(out / "results.csv"))
results_case("sweep: a row of the wrong length", "line 2",
             lambda out, sw: (out / "results.csv").write_text(_header(sw) + "0123456789abcdef,ok\r\n")
             and str(out / "results.csv"))
results_case("sweep: a row without a case id", "line 2",
             lambda out, sw: (out / "results.csv").write_text(_header(sw) + _row(sw, "not-an-id"))
             and str(out / "results.csv"))
results_case("sweep: a row with an unknown status", "line 2",
             lambda out, sw: (out / "results.csv").write_text(_header(sw) + _row(sw, "0123456789abcdef", "great"))
             and str(out / "results.csv"))
results_case("sweep: a blank line in results.csv", "line 2",
             lambda out, sw: (out / "results.csv").write_text(_header(sw) + "\r\n" + _row(sw, "0123456789abcdef"))
             and str(out / "results.csv"))
results_case("sweep: a refused table is not cut", "line 2",
             lambda out, sw: (out / "results.csv").write_text(_header(sw) + "junk\r\n" + "0123456789abcdef,ok,1")
             and str(out / "results.csv"))
results_case("sweep: sweep.json damaged", "<json>",
             lambda out, sw: (out / "sweep.json").write_text('{"scenario": ') and str(out / "sweep.json"))
results_case("sweep: sweep.json not an object", "<json>",
             lambda out, sw: (out / "sweep.json").write_text("[1, 2]") and str(out / "sweep.json"))
results_case("sweep: sweep.json of another sweep", "parameters",
             lambda out, sw: (out / "sweep.json").write_text(json.dumps({**sw.manifest(), "parameters": ["x"]}))
             and str(out / "sweep.json"))
results_case("sweep: sweep.json larger than 1 MiB", "<file>",
             lambda out, sw: (out / "sweep.json").write_text(" " * (2**20 + 1)) and str(out / "sweep.json"))
results_case("sweep: cases/ is a file", "--out",
             lambda out, sw: (out / "cases").write_text("x") and str(out))


@case("sweep: --out a file")
def _(tmp):
    path = sweep_file(tmp)
    (tmp / "out").write_text("a file\n")
    return ["sweep", str(path), "--out", str(tmp / "out")], str(tmp / "out"), "--out"


@case("sweep: --out a folder of other files")
def _(tmp):
    path = sweep_file(tmp)
    (tmp / "out").mkdir()
    (tmp / "out" / "thesis.tex").write_text("precious\n")
    return ["sweep", str(path), "--out", str(tmp / "out")], str(tmp / "out"), "--out"


@case("sweep: --out under a file")
def _(tmp):
    path = sweep_file(tmp)
    (tmp / "file.txt").write_text("a file\n")
    return ["sweep", str(path), "--out", str(tmp / "file.txt" / "out")], str(tmp / "file.txt" / "out"), "--out"


# =========================================================================== the runner
def _snapshot(folder: Path) -> dict:
    """Every file and folder under ``folder`` (hidden ones too) with its size, time and content hash."""
    out = {}
    for root, dirs, files in os.walk(folder, followlinks=False):
        for d in dirs:
            p = Path(root, d)
            out[str(p.relative_to(folder))] = "dir" if not p.is_symlink() else f"link {os.readlink(p)}"
        for f in files:
            p = Path(root, f)
            if p.is_symlink():
                out[str(p.relative_to(folder))] = f"link {os.readlink(p)}"
                continue
            st = p.stat()
            out[str(p.relative_to(folder))] = (st.st_size, st.st_mtime_ns, hashlib.sha256(p.read_bytes()).hexdigest())
    return out


def test_the_suite_is_large():
    assert len(CASES) >= 120
    assert len({c.name for c in CASES}) == len(CASES)


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_bad_input_is_one_error_and_touches_nothing(case, tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("FLEXFLIGHT_MAVLINK_KEY", raising=False)
    for name, value in case.env:
        monkeypatch.setenv(name, value)
    monkeypatch.chdir(tmp_path)
    argv, where, key = case.make(tmp_path)
    before = _snapshot(tmp_path)
    status = main(argv)
    out, err = capsys.readouterr()
    assert status == 2, err
    assert out == ""
    assert "Traceback" not in err
    errors = [ln for ln in err.splitlines() if ln.startswith("flexflight: error: ")]
    assert len(errors) == 1 and err.rstrip().endswith(errors[0]), err
    assert where in errors[0] and key in errors[0], errors[0]
    assert re.search(r"expected|invalid|required|unrecognized", errors[0]), errors[0]
    assert _snapshot(tmp_path) == before
