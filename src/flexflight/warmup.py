"""Compiling ahead: the first run after installing (or updating) flexflight compiles its numerical kernels with
numba, and caches them on disk for every later run.

A run compiles in the order it needs them: the aircraft's tables and the static solves of the trim first, then the
coupled step's kernels when the trim primes the first step. When the step's kernels are not cached yet,
``flexflight run`` compiles them in a second process at the same time (:func:`ahead`): that process builds the same
simulation and takes one structural step from the undeformed, untrimmed aircraft — whether that step converges
does not matter, only the kernels it compiles — while the run trims. On a machine with two cores the first run then
takes about the larger of the two shares instead of their sum. The second process writes to the same numba cache
(each kernel's files are written whole and renamed, so two writers never leave a torn one); it is stopped when the
run ends, however it ends.

``flexflight warmup [SCENARIO ...]`` does the same ahead of time (the shipped default when none is given): it runs
each scenario's first step in the background process and the scenario for one structural step in this one.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from contextlib import contextmanager
from pathlib import Path

#: seconds a stopped background compile has to end before it is killed
STOP_TIMEOUT_S = 2.0


def step_kernels_cached() -> bool:
    """Whether the coupled step's kernels are in numba's cache (their index files exist): no compiling ahead
    then. (A cache made by another version of the sources is not detected: the run then compiles alone.)"""
    from flexflight.structure.body import body_fixed_kernel
    from flexflight.structure.ibeam_wing import ibeam_step_kernel

    try:
        return all(Path(k._cache._cache_file._index_path).exists() for k in (body_fixed_kernel, ibeam_step_kernel))
    except AttributeError:  # another numba's cache layout: never compile twice
        return True


def start(scenario) -> subprocess.Popen | None:
    """The background process compiling the step kernels of ``scenario`` (a path), or None when they are cached
    or no process can be started."""
    if step_kernels_cached():
        return None
    try:
        return subprocess.Popen([sys.executable, "-m", "flexflight.warmup", str(Path(scenario).resolve())],
                                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                start_new_session=True)  # (a terminal's Ctrl-C is this process's to handle)
    except OSError:
        return None


def stop(proc: subprocess.Popen | None) -> None:
    """End the background compile ``proc`` (if it still runs) and wait for it."""
    if proc is None:
        return
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@contextmanager
def ahead(scenario):
    """Compile the step kernels of ``scenario`` in a background process while the block runs (module docstring);
    nothing when they are cached."""
    proc = start(scenario)
    try:
        yield proc
    finally:
        stop(proc)


def compile_step(scenario) -> None:
    """Build the simulation that flies ``scenario`` and take one structural step from the undeformed aircraft at
    its initial condition: compiles (or loads) every kernel of the step. A failing step is of no concern here."""
    from flexflight.errors import FlexflightError
    from flexflight.flight.aircraft import load_aircraft
    from flexflight.flight.run import simulation_options
    from flexflight.flight.scenario import load_scenario
    from flexflight.flight.simulation import FlightSimulation

    sc = load_scenario(scenario)
    aircraft = load_aircraft(sc.aircraft_path)
    sim = FlightSimulation(aircraft, gust=sc.gust, **simulation_options(sc, aircraft))
    try:
        sim.run(sim.dt)
    except (FlexflightError, ValueError, ArithmeticError):
        pass


def _main(argv) -> int:
    signal.signal(signal.SIGTERM, lambda *_: os._exit(143))  # stopped: nothing of ours to finish
    for scenario in argv:
        compile_step(scenario)
    return 0


if __name__ == "__main__":
    sys.exit(_main(sys.argv[1:]))
