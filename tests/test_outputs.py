"""Outputs that lose nothing (flexflight.outputs, docs/cli.md "Outputs"): the overwrite refusal and --force, the
temporary name and the rename, partial outputs kept and marked, killed writers' files recovered."""

from __future__ import annotations

import csv
import json
import os
import re
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from flexflight.cli import main
from flexflight.errors import InputError, NotConvergedError
from flexflight.outputs import PARTIAL_MARK, OutputFile, file_output, partial_name, recover_stale
from flexflight.paths import aircraft_dir, scenarios_dir

WING = aircraft_dir() / "patil_hale" / "wing.toml"


def _scenario(tmp_path, duration=0.5, output=None):
    text = (scenarios_dir() / "hale_gust.toml").read_text()
    text = text.replace('aircraft = "patil_hale"', f'aircraft = "{aircraft_dir() / "patil_hale"}"')
    text = re.sub(r"(?m)^duration = .*$", f"duration = {duration}", text)
    text = re.sub(r"(?m)^output = .*$", "" if output is None else f'output = "{output}"', text)
    path = tmp_path / "s.toml"
    path.write_text(text)
    return path


def _rows(path):
    lines = path.read_text().splitlines()
    return list(csv.DictReader(ln for ln in lines if not ln.startswith(PARTIAL_MARK))), lines


# ---------------------------------------------------------------------------- OutputFile
def test_output_file_appears_only_when_committed(tmp_path):
    target = tmp_path / "h.csv"
    with OutputFile(target) as out:
        out.fh.write("a,b\r\n1,2\r\n")
        assert not target.exists() and out.temp.exists() and out.temp.parent == tmp_path
    assert target.read_bytes() == b"a,b\r\n1,2\r\n" and not out.temp.exists()
    assert oct(target.stat().st_mode & 0o777) == oct(0o666 & ~_umask())


def _umask():
    m = os.umask(0)
    os.umask(m)
    return m


def test_force_replaces_and_keeps_the_permissions(tmp_path):
    target = tmp_path / "h.csv"
    target.write_text("old\n")
    target.chmod(0o640)
    with pytest.raises(InputError, match="--force replaces it"):
        OutputFile(target)
    with OutputFile(target, force=True) as out:
        out.fh.write("new\n")
        assert target.read_text() == "old\n"  # until the end
    assert target.read_text() == "new\n" and target.stat().st_mode & 0o777 == 0o640


def test_a_file_that_appears_meanwhile_is_not_replaced(tmp_path):
    target = tmp_path / "h.csv"
    out = OutputFile(target)
    out.fh.write("mine\n")
    target.write_text("someone else's\n")
    with pytest.raises(InputError, match="appeared meanwhile") as info:
        out.commit()
    assert target.read_text() == "someone else's\n"
    assert (tmp_path / "h.new.csv").read_text() == "mine\n" and "h.new.csv" in str(info.value)


def test_a_failure_keeps_a_marked_partial_and_never_replaces_one(tmp_path):
    target = tmp_path / "h.csv"
    target.write_text("the old complete history\n")
    for k in (1, 2):
        with pytest.raises(NotConvergedError) as info:
            with OutputFile(target, force=True) as out:
                out.fh.write("t,x\r\n0.1,1")  # a last row without its newline
                raise NotConvergedError("the flight diverged at t = 0.100 s")
        kept = tmp_path / ("h.partial.csv" if k == 1 else "h.partial-2.csv")
        assert info.value.partial_outputs == (kept,)
        assert kept.read_bytes() == b"t,x\r\n0.1,1\n# partial: the flight diverged at t = 0.100 s (exit status 3)\n"
    assert target.read_text() == "the old complete history\n"  # a failed run replaces nothing
    assert partial_name(target) == tmp_path / "h.partial-3.csv"


def test_nothing_written_nothing_kept(tmp_path):
    with pytest.raises(ValueError):
        with OutputFile(tmp_path / "h.csv"):
            raise ValueError("before the first row")
    assert list(tmp_path.iterdir()) == []


def test_a_binary_partial_is_renamed_without_a_trailer(tmp_path):
    out = OutputFile(tmp_path / "x.rrd", text=False)
    out.fh.write(b"\x00\x01")
    assert out.keep_partial("the run failed") == tmp_path / "x.partial.rrd"
    assert (tmp_path / "x.partial.rrd").read_bytes() == b"\x00\x01"


def test_a_killed_writers_file_becomes_a_partial(tmp_path):
    """A writer killed outright (SIGKILL) leaves its temporary file, unlocked; the next OutputFile in that folder
    turns it into a marked partial, and leaves a living writer's file alone."""
    code = textwrap.dedent(f"""
        import os, sys, time
        from flexflight.outputs import OutputFile
        out = OutputFile({str(tmp_path / 'h.csv')!r})
        out.fh.write("t,x\\r\\n0.1,1\\r\\n0.2,2\\r\\n")
        out.fh.flush()
        print(out.temp, flush=True)
        time.sleep(60)
    """)
    living = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    killed = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        temps = [p.stdout.readline().strip() for p in (living, killed)]
        killed.send_signal(signal.SIGKILL)
        killed.wait()
        old = time.time() - 10
        for t in temps:
            os.utime(t, (old, old))  # older than a writer still taking its lock
        made = recover_stale(tmp_path)
        assert made == [tmp_path / "h.partial.csv"]
        lines = made[0].read_text().splitlines()
        assert lines[:3] == ["t,x", "0.1,1", "0.2,2"] and lines[3].startswith("# partial: left unfinished by a "
                                                                            "process that was killed")
        assert os.path.exists(temps[0]) and not os.path.exists(temps[1])
    finally:
        for p in (living, killed):
            p.kill()
            p.wait()


def test_file_output_stays_in_its_folder(tmp_path):
    assert file_output("h.csv", source="s.toml", key="run.output", base_dir=tmp_path) == tmp_path.resolve() / "h.csv"
    assert file_output("sub/h.csv", source="s.toml", key="run.output", base_dir=tmp_path).parent.name == "sub"
    for bad in ("/etc/passwd", "../x.csv", "a/../../x.csv", "~/x.csv", "", "a\x00b"):
        with pytest.raises(InputError, match="run.output"):
            file_output(bad, source="s.toml", key="run.output", base_dir=tmp_path)


# ---------------------------------------------------------------------------- through the CLI
def test_the_null_device_discards(tmp_path, capsys):
    with OutputFile(os.devnull) as out:  # no temporary file beside /dev/null, nothing renamed onto it
        out.fh.write("a row\n")
    assert str(out.final) == os.devnull and out.state == "committed"
    with pytest.raises(ValueError), OutputFile(os.devnull) as out:
        out.fh.write("a row\n")
        raise ValueError("mid-run")
    assert out.state == "discarded"
    sc = _scenario(tmp_path, output="h.csv")
    assert main(["run", str(sc), "--json", "--out", os.devnull]) == 0
    assert json.loads(capsys.readouterr().out)["output"] == os.devnull
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


def test_run_refuses_then_force_replaces(tmp_path, capsys):
    sc = _scenario(tmp_path, output="h.csv")
    (tmp_path / "h.csv").write_text("keep me\n")
    assert main(["run", str(sc), "--json"]) == 2
    assert "run.output" in capsys.readouterr().err and (tmp_path / "h.csv").read_text() == "keep me\n"
    assert main(["run", str(sc), "--json", "--force"]) == 0
    summary = json.loads(capsys.readouterr().out)
    rows, _ = _rows(tmp_path / "h.csv")
    assert len(rows) == 10 and summary["output"] == str(tmp_path / "h.csv")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["h.csv", "s.toml"]  # no temporary file left


def test_gust_and_plot_refuse_then_force_replaces(tmp_path, capsys):
    out, png = tmp_path / "g.csv", tmp_path / "f.png"
    out.write_text("keep me\n")
    png.write_bytes(b"keep me")
    assert main(["gust", str(WING), "--t-end", "0.02", "--out", str(out), "--json"]) == 2
    assert main(["flutter", str(WING), "--speeds", "5", "10", "2", "--modes", "2", "--plot", str(png), "--json"]) == 2
    assert out.read_text() == "keep me\n" and png.read_bytes() == b"keep me"
    assert main(["gust", str(WING), "--t-end", "0.02", "--out", str(out), "--json", "--force"]) == 0
    assert main(["flutter", str(WING), "--speeds", "5", "10", "2", "--modes", "2", "--plot", str(png), "--json",
                 "--force"]) == 0
    capsys.readouterr()
    assert out.read_text().startswith("t_s,") and png.read_bytes()[:4] == b"\x89PNG"


def test_a_failed_run_replaces_nothing_and_keeps_its_rows_marked(tmp_path, capsys, monkeypatch):
    """A run that stops at its 7th step (exit status 3, the structural step not converging) with --force over an
    existing history and recording: both stay as they were; the rows so far are in h.partial.csv, whose last
    line says why; the recording in x.partial.rrd."""
    from flexflight.structure.step import CoupledStep

    real, calls = CoupledStep.step, [0]

    def failing(self, inputs):
        calls[0] += 1
        if calls[0] > 6:
            raise NotConvergedError(f"the structural step at t = {inputs.t:.3f} s did not converge")
        return real(self, inputs)

    monkeypatch.setattr(CoupledStep, "step", failing)
    sc = _scenario(tmp_path)
    (tmp_path / "h.csv").write_text("old history\n")
    (tmp_path / "x.rrd").write_bytes(b"old recording")
    status = main(["run", str(sc), "--out", str(tmp_path / "h.csv"), "--rrd", str(tmp_path / "x.rrd"), "--force",
                   "--json"])
    out, err = capsys.readouterr()
    assert status == 3 and out == ""
    assert (tmp_path / "h.csv").read_text() == "old history\n" and (tmp_path / "x.rrd").read_bytes() == b"old recording"
    rows, lines = _rows(tmp_path / "h.partial.csv")
    assert len(rows) == 6 and lines[-1] == ("# partial: the structural step at t = 0.300 s did not converge "
                                            "(exit status 3)")
    assert (tmp_path / "x.partial.rrd").stat().st_size > 0
    assert str(tmp_path / "h.partial.csv") in err and err.count("flexflight: error:") == 1
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".part")]
