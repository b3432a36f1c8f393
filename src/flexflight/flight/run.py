"""``flexflight run SCENARIO``: trim, then fly the gust encounter, writing the history as it goes.

The history goes through :class:`flexflight.outputs.OutputFile`: written under a temporary name beside the output,
renamed onto it when the run ends, kept as ``STEM.partial.csv`` with a last line ``# partial: WHY`` when the run
fails (exit status 3 or 4) or is interrupted (SIGINT, SIGTERM).
"""

from __future__ import annotations

import csv
import sys
import time
from contextlib import nullcontext
from typing import Protocol

import numpy as np

from flexflight.aero.gusts import symmetric_about_xz
from flexflight.errors import InputError
from flexflight.fingerprint import ContentMemo
from flexflight.flight.aircraft import load_aircraft
from flexflight.flight.scenario import Scenario
from flexflight.flight.simulation import FlightSimulation
from flexflight.outputs import OutputFile, OutputStream
from flexflight.progress import Progress

#: columns every history has first (SI, radians); then tip_z_m, root_moment_nm, iterations and the
#: right wing's lift per unit span at each strip (lift_0 = root) in N/m
BASE_COLUMNS = ("t", "north", "east", "altitude", "phi", "theta", "psi", "alpha", "airspeed", "load_factor",
                "elevator", "throttle", "q", "tip", "root_moment")


class HistoryWriter:
    """Writes history records to the text stream ``fh`` (None: nowhere) as CSV rows, flushed one by one: the header
    from the first record (:data:`BASE_COLUMNS`, then its other keys in their order), every value to 9 digits."""

    def __init__(self, fh):
        self.fh, self.columns, self._writer = fh, None, None

    def __call__(self, rec: dict):
        if self.fh is None:
            return
        if self._writer is None:
            self.columns = list(BASE_COLUMNS) + [k for k in rec if k not in BASE_COLUMNS]
            self._writer = csv.writer(self.fh)
            self._writer.writerow(self.columns)
        self._writer.writerow([f"{rec.get(c, float('nan')):.9g}" for c in self.columns])  # one write: a row is whole
        self.fh.flush()


def is_symmetric(sc: Scenario, aircraft) -> bool:
    """Whether the scenario's flight stays in the aircraft's plane of symmetry: a symmetric aircraft
    (:meth:`~flexflight.flight.aircraft.Aircraft.symmetric_about_xz`), a gust
    symmetric about the earth x-z plane (the aircraft starts on it, heading north), no aileron or
    rudder input and no ``[jsbsim]`` properties (JSBSim's own winds and turbulence may be lateral).
    Then only the right wing is computed (FlightSimulation ``symmetric``)."""
    return (aircraft.symmetric_about_xz() and symmetric_about_xz(sc.gust) and not sc.jsbsim_properties
            and all(inp.control not in ("aileron", "rudder") for inp in sc.inputs))


class Observer(Protocol):
    """What ``run_scenario`` calls on each of its ``observers`` (telemetry: Rerun, MAVLink, pacing).

    ``start(sim, scenario)`` once after trim; ``step(rec, sim)`` after every structural step with the
    history's record; ``close(summary)`` once at the end, with the summary (``None`` when the run
    failed), returning a dict for ``summary["telemetry"][name]`` or ``None``. An observer may also
    have ``name``, ``control_input(t) -> dict`` of control increments [rad] (a pilot in the loop),
    added to the scenario's inputs, and ``jsbsim_output``: a JSBSim output directive (XML text) that JSBSim itself
    writes when the observer calls ``sim.jsb.send_outputs()`` (FlightGear's native-fdm socket). Observers read the simulation; they never change its state.
    """

    def start(self, sim, scenario) -> None: ...

    def step(self, rec: dict, sim) -> None: ...

    def close(self, summary: dict | None) -> dict | None: ...


def jsbsim_property_problem(jsb, names) -> tuple[str, str] | None:
    """The first of the JSBSim property ``names`` the loaded model ``jsb`` (a JSBSimModel) cannot take, and why;
    None when it takes them all. (JSBSim would silently create a misspelt property and never read it.)"""
    for name in names:
        ok = jsb.property_writable(name)
        if ok is None:
            return name, ("a property of the loaded JSBSim model (this one does not exist: check its spelling, "
                          "e.g. atmosphere/cosine-gust/magnitude-ft_sec)")
        if not ok:
            return name, "a property JSBSim lets you set (this one is read-only)"
    return None


def check_jsbsim_properties(sc: Scenario, jsb) -> None:
    """Every ``[jsbsim]`` property of ``sc`` exists in the loaded model ``jsb`` and is writable (InputError)."""
    problem = jsbsim_property_problem(jsb, [name for name, _ in sc.jsbsim_properties])
    if problem is not None:
        raise InputError(sc.source, f"jsbsim.{problem[0]}", problem[1])


def simulation_options(sc: Scenario, aircraft, *, flexible: bool | None = None, stiffness_scale=None,
                       pilot: bool = False) -> dict:
    """The keyword arguments of the :class:`FlightSimulation` that flies ``sc`` (but its gust): ``flexible`` and
    ``stiffness_scale`` override the scenario's; a ``pilot`` in the loop may move the ailerons or the rudder (both
    wings are computed then)."""
    return {"altitude": sc.altitude, "flexible": sc.flexible if flexible is None else flexible,
            "substeps": sc.substeps, "jsbsim_dt": sc.jsbsim_dt,
            "stiffness_scale": sc.stiffness_scale if stiffness_scale is None else stiffness_scale,
            "inertial_coupling": sc.inertial_coupling, "symmetric": is_symmetric(sc, aircraft) and not pilot}


#: the trims of this process (:func:`_trim_key` gives what they depend on), 64 kept
TRIM_MEMO = ContentMemo(64)


def _trim_key(aircraft, options: dict, sc: Scenario) -> tuple:
    """What a run's trim depends on: the aircraft's content, the simulation's options (everything but the gust,
    which comes after the trim) and the trim's speed and kind. Runs of one process with the same content (the cases
    of a sweep on one worker) share the trim: the first one searches, the others start where it ended
    (:meth:`FlightSimulation.trim` ``start``)."""
    return aircraft, sorted(options.items()), float(sc.speed), sc.trim


def _history(out, force):
    """The context the history is written in: an OutputFile (a path), an OutputStream (a text stream) or none."""
    if out is None:
        return nullcontext(None)
    if hasattr(out, "write"):
        return OutputStream(out)
    return OutputFile(out, force=force)


def run_scenario(sc: Scenario, *, out=None, force: bool = False, flexible: bool | None = None,
                 progress: Progress | None = None, stiffness_scale: float | None = None, observers=()) -> dict:
    """Trim and run ``sc``; write every structural step to ``out`` (CSV, flushed per row). Returns the summary.

    ``out``: a path (an :class:`~flexflight.outputs.OutputFile`: an existing file is refused unless ``force``; the
    file appears when the run succeeds, a failed or interrupted run's rows are kept as its partial), a text stream
    (the rows, then a ``# partial:`` line if the run fails), or None. ``progress``: what the run is doing
    (:class:`~flexflight.progress.Progress`; none by default). ``observers``: see :class:`Observer`; none by default
    (then nothing else runs per step)."""
    with _history(out, force) as hist:
        return _run(sc, hist, flexible, progress or Progress(None), stiffness_scale, observers)


def _run(sc, hist, flexible, progress, stiffness_scale, observers) -> dict:
    wall0 = time.perf_counter()
    progress.say(f"loading {sc.aircraft_path}")
    aircraft = load_aircraft(sc.aircraft_path)
    flex = sc.flexible if flexible is None else flexible
    if flex and aircraft.fuselage is not None and sc.inertial_coupling is False:
        raise InputError(sc.source, "run.inertial_coupling", "true or absent for an aircraft with a flexible fuselage "
                         "(its modes step with the body and the wings)", False)
    options = simulation_options(sc, aircraft, flexible=flex, stiffness_scale=stiffness_scale,
                                 pilot=any(hasattr(o, "control_input") for o in observers))
    sim = FlightSimulation(aircraft, gust=sc.gust, **options,
                           jsbsim_outputs=[o.jsbsim_output for o in observers if hasattr(o, "jsbsim_output")])
    check_jsbsim_properties(sc, sim.jsb)
    flex_trim = flex and sc.trim == "flexible"
    progress.say(f"trimming the {'flexible' if flex_trim else 'rigid'} aircraft in level flight "
                 f"at {sc.speed:g} m/s, {sc.altitude:g} m")

    def search():
        # on a simulation of its own (JSBSim's propellers start each evaluation from the last one's speeds): the
        # run's own then starts from the search's end exactly as the memo's later runs do, so that a case flown
        # alone and in a sweep give the same history to the bit. The rigid aircraft's trim is the first guess.
        guess = FlightSimulation(aircraft, altitude=sc.altitude, flexible=False).trim(sc.speed) if flex_trim else None
        found = FlightSimulation(aircraft, **options).trim(
            sc.speed, flexible=flex_trim, x0=None if guess is None else [guess.alpha, guess.elevator, guess.throttle])
        return guess, found.point

    guess, point = TRIM_MEMO.get(_trim_key(aircraft, options, sc), search)
    trim = sim.trim(sc.speed, flexible=flex_trim, start=point)
    for prop, value in sc.jsbsim_properties:  # JSBSim's own gust, turbulence, ... from the trimmed state on
        sim.jsb.set(prop, value)
    write_row = HistoryWriter(None if hist is None else hist.fh)
    n_total = max(1, int(round(sc.duration / sim.dt)))
    done = [0]

    def on_output(rec):
        write_row(rec)
        done[0] += 1
        for o in list(active):
            try:
                o.step(rec, sim)
            except Exception as exc:  # noqa: BLE001 -- an observer's failure must not stop the physics
                active.remove(o)
                failed.append((o, exc))
                sys.stderr.write(f"\nflexflight: {getattr(o, 'name', type(o).__name__)} stopped at t = {rec['t']:.3f} s "
                                 f"and the run goes on without it: {exc}\n")
        if progressing:
            progress.fraction(done[0], n_total, f"t = {rec['t']:7.3f} s")

    active, failed = list(observers), []
    pilots = [o.control_input for o in observers if hasattr(o, "control_input")]

    def control_input(t):
        u = sc.control_input(t)
        for pilot in pilots:
            for name, v in pilot(t).items():
                u[name] = u.get(name, 0.0) + v
        return u

    progressing = progress.enabled
    started = []
    try:
        for o in observers:
            o.start(sim, sc)
            started.append(o)
        progress.start(f"flying {sc.duration:g} s ({n_total} steps of {sim.dt:g} s)")
        res = sim.run(sc.duration, on_output=on_output, control_input=control_input if pilots else sc.control_input)
    except BaseException:
        for o in started:  # a failed run closes its observers too (files finished, sockets closed)
            try:
                o.close(None)
            except Exception:  # noqa: BLE001 -- the run's own error is the one to report
                pass
        raise
    wall = time.perf_counter() - wall0
    summary = {
        "scenario": sc.source,
        "aircraft": aircraft.name,
        "flexible": flex,
        "symmetric": sim.symmetric,
        "inertial_coupling": sim.inertial_coupling,
        "trim": {"speed_m_s": trim.speed, "altitude_m": trim.altitude, "alpha_deg": float(np.degrees(trim.alpha)),
                 "elevator_deg": float(np.degrees(trim.elevator)), "throttle": trim.throttle,
                 "flexible": trim.flexible, "tip_displacement_m": trim.tip_displacement,
                 "propeller_rpm": list(trim.propeller_rpm),
                 "rigid_alpha_deg": None if guess is None else float(np.degrees(guess.alpha))},
        "sim_time_s": res["sim_time_s"],
        "wall_s": wall,
        "run_wall_s": res["wall_s"],
        "real_time_factor": res["sim_time_s"] / res["wall_s"] if res["wall_s"] > 0 else None,
        "max_tip_deflection_m": res["tip"],
        "max_root_bending_moment_nm": res["root_moment"],
        "max_load_factor": res["load_factor_max"],
        "min_load_factor": res["load_factor_min"],
        "output": None if hist is None or hist.path is None else str(hist.path),
    }
    telemetry = {}
    for o in started:
        name = getattr(o, "name", type(o).__name__)
        try:
            telemetry[name] = o.close(summary)
        except Exception as exc:  # noqa: BLE001 -- the run's results stand whatever an observer does
            telemetry[name] = {"failed": str(exc)}
    for o, exc in failed:
        name = getattr(o, "name", type(o).__name__)
        telemetry[name] = {**(telemetry.get(name) or {}), "failed": str(exc)}
    if any(v is not None for v in telemetry.values()):
        summary["telemetry"] = {k: v for k, v in telemetry.items() if v is not None}
    return summary
