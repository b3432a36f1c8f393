"""Compiling ahead (flexflight.warmup): the cache test, the background process's start and stop, its one step,
and the command."""

from __future__ import annotations

import os
import subprocess
import sys

import flexflight.warmup as warmup
from flexflight.cli import main
from flexflight.paths import scenarios_dir

SCENARIO = scenarios_dir() / "hale_gust.toml"


def test_an_empty_cache_is_seen_as_one(tmp_path):
    code = "from flexflight.warmup import step_kernels_cached as c; print(c())"
    cold = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                          env={**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)})
    assert cold.stdout.strip() == "False"
    warmup.compile_step(SCENARIO)  # this process's cache now has the step's kernels
    assert warmup.step_kernels_cached()


def test_the_background_compile_starts_only_when_needed_and_ends_with_the_block(monkeypatch):
    monkeypatch.setattr(warmup, "step_kernels_cached", lambda: True)
    with warmup.ahead(SCENARIO) as proc:
        assert proc is None
    monkeypatch.setattr(warmup, "step_kernels_cached", lambda: False)
    with warmup.ahead(SCENARIO) as proc:
        assert proc is not None and proc.args[1:3] == ["-m", "flexflight.warmup"]
    assert proc.poll() is not None  # stopped (or done) when the block ends, and waited for


def test_the_background_process_takes_its_step_and_exits_0():
    done = subprocess.run([sys.executable, "-m", "flexflight.warmup", str(SCENARIO)], capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0 and done.stderr == ""


def test_the_warmup_command(capsys):
    assert main(["warmup", str(SCENARIO), "--quiet"]) == 0
    assert capsys.readouterr().out.strip() == "kernels compiled and cached for 1 scenario"
