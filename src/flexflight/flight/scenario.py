"""Scenario files: an aircraft, a trimmed flight condition, a gust, control inputs, a duration.

See docs/scenario-format.md. Unknown keys and bad values are one InputError naming the
file and the dotted key (exit status 2).
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

from flexflight.outputs import file_output
from flexflight.paths import AIRCRAFT_PATH_VARIABLE, aircraft_search
from flexflight.tables import TableReader, read_toml

_TOP = ("title", "description", "aircraft", "flight", "gust", "inputs", "run", "jsbsim")
_PROPERTY = re.compile(r"^[a-z][a-z0-9_\-]*(/[A-Za-z0-9_\-\[\]]+)+$")
_FLIGHT = ("altitude", "speed", "trim")
_RUN = ("duration", "structure_dt", "jsbsim_dt", "flexible", "stiffness_scale", "output", "inertial_coupling")
_INPUT = ("control", "type", "start", "duration", "amplitude_deg")
CONTROLS = ("elevator", "aileron", "rudder")
INPUT_TYPES = ("step", "doublet", "pulse")


@dataclass(frozen=True)
class ControlInput:
    control: str
    kind: str
    start: float
    duration: float
    amplitude: float  # rad

    def __call__(self, t: float) -> float:
        s = t - self.start
        if self.kind == "step":
            return self.amplitude if s >= 0 else 0.0
        if s < 0 or s >= self.duration:
            return 0.0
        if self.kind == "pulse":
            return self.amplitude
        return self.amplitude if s < 0.5 * self.duration else -self.amplitude  # doublet


@dataclass(frozen=True)
class Scenario:
    source: str
    aircraft_path: Path
    altitude: float
    speed: float
    trim: str
    gust: object
    inputs: tuple[ControlInput, ...]
    duration: float
    structure_dt: float
    jsbsim_dt: float
    flexible: bool
    stiffness_scale: float
    inertial_coupling: bool | None  # None: coupled unless the aircraft has a flexible fuselage
    output: Path | None  # run.output: inside the scenario's folder (flexflight.outputs.file_output)
    title: str = ""
    jsbsim_properties: tuple[tuple[str, float], ...] = ()
    extra: dict = field(default_factory=dict)

    @property
    def substeps(self) -> int:
        return max(1, int(round(self.structure_dt / self.jsbsim_dt)))

    def control_input(self, t: float) -> dict:
        out = {}
        for inp in self.inputs:
            out[inp.control] = out.get(inp.control, 0.0) + inp(t)
        return out


def load_scenario(path, *, output_dir=None) -> Scenario:
    """The scenario file at ``path``. Its aircraft is looked up next to it first
    (:func:`flexflight.paths.aircraft_search`); ``run.output`` is relative to ``output_dir`` (default: the file's
    folder; the CLI passes the current folder for a scenario given by name)."""
    path = Path(path)
    return scenario_from_dict(read_toml(path), str(path), path.parent, output_dir=output_dir)


def scenario_from_dict(data: dict, source: str, base_dir, *, output_dir=None) -> Scenario:
    """A Scenario from a parsed scenario TOML (``data``); ``source`` names it in errors and
    ``base_dir`` is the folder relative to which the aircraft name is searched first and ``run.output`` is placed
    (the file's folder; the output may not leave it) unless ``output_dir`` is given.
    Sweeps build their cases with it from a modified copy of the base scenario's table."""
    src = source
    r = TableReader(src)
    r.keys(data, "", _TOP)
    name = r.text(data, "", "aircraft")
    apath, searched = aircraft_search(name, Path(base_dir))
    if apath is None:
        r.fail("aircraft", f"an aircraft file or folder with an aircraft.toml (searched: "
               f"{'; '.join(os.path.abspath(p) for p in searched)}; ${AIRCRAFT_PATH_VARIABLE} adds folders to the search; "
               "flexflight examples lists the shipped aircraft)", name, has_got=True)

    flight = r.section(data, "flight")
    r.keys(flight, "flight", _FLIGHT)
    altitude = r.num(flight, "flight", "altitude", 0.0, maximum=47000.0)
    speed = r.num(flight, "flight", "speed", above=0.0)
    trim = r.text(flight, "flight", "trim", "flexible", choices=("flexible", "rigid"))
    gust = None
    if "gust" in data:
        from flexflight.aero.gust_io import gust_from_dict

        gust = gust_from_dict(r.section(data, "gust"), src, "gust")
    inputs = []
    raw = data.get("inputs", [])
    if not isinstance(raw, list):
        r.fail("inputs", "an array of tables [[inputs]]", raw, has_got=True)
    for i, t in enumerate(raw):
        key = f"inputs[{i}]"
        t = r.table(t, key, "a table")
        r.keys(t, key, _INPUT)
        inputs.append(ControlInput(control=r.text(t, key, "control", choices=CONTROLS),
                                   kind=r.text(t, key, "type", choices=INPUT_TYPES),
                                   start=r.num(t, key, "start", 0.0, default=0.0),
                                   duration=r.num(t, key, "duration", default=1.0, above=0.0),
                                   amplitude=math.radians(r.num(t, key, "amplitude_deg"))))
    run = r.section(data, "run", required=False)
    r.keys(run, "run", _RUN)
    output = r.text(run, "run", "output", None)
    if output is not None:
        output = file_output(output, source=src, key="run.output",
                             base_dir=base_dir if output_dir is None else output_dir)
    jdt = r.num(run, "run", "jsbsim_dt", default=1.0 / 60.0, above=0.0, maximum=0.1)
    sdt = r.num(run, "run", "structure_dt", default=jdt, above=0.0, maximum=0.2)
    k = max(1, round(sdt / jdt))
    if abs(sdt - k * jdt) > 1e-6 * sdt:
        r.fail("run.structure_dt", f"a whole number (>= 1) of JSBSim steps ({jdt:g} s each), e.g. {k * jdt:.9g}",
               sdt, has_got=True)
    props = []
    jt = r.section(data, "jsbsim", required=False)
    for pname in jt:
        if not _PROPERTY.match(pname):
            r.fail(f"jsbsim.{pname}", "a JSBSim property path such as \"atmosphere/cosine-gust/magnitude-ft_sec\" "
                   "(quoted)")
        props.append((pname, r.num(jt, "jsbsim", pname)))
    return Scenario(source=src, aircraft_path=apath, jsbsim_properties=tuple(props), altitude=altitude, speed=speed,
                    trim=trim, gust=gust, inputs=tuple(inputs),
                    duration=r.num(run, "run", "duration", default=10.0, above=0.0),
                    structure_dt=sdt, jsbsim_dt=jdt, flexible=r.flag(run, "run", "flexible", True),
                    stiffness_scale=r.num(run, "run", "stiffness_scale", default=1.0, above=0.0), output=output,
                    inertial_coupling=r.flag(run, "run", "inertial_coupling", None),
                    title=r.text(data, "", "title", ""))


__all__ = ["Scenario", "ControlInput", "load_scenario", "scenario_from_dict"]
