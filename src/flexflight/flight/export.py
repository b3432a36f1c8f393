"""``flexflight export-jsbsim AIRCRAFT OUT``: a flexflight aircraft written as an ordinary JSBSim root.

The root holds ``aircraft/<name>/<name>.xml`` (the model the plugin flies, :func:`~flexflight.flight.jsbsim_xml.
jsbsim_xml`: its aerodynamic scales default to 1, the plugin's external reactions to zero, the wing nodes' point
masses undeformed), ``aircraft/<name>/reset00.xml`` and ``reset01.xml`` (level flight at the cruise condition, at
the rigid and at the flexible aircraft's trimmed angle of attack), the engine and propeller files in ``engine/`` and an empty ``systems/``. Plain JSBSim flies
it as the rigid aircraft.

With it, for flying it at once:

- ``scripts/<name>_cruise.xml`` (:func:`cruise_script`): from reset00 with the elevator and throttle of flexflight's
  rigid trim, the airframe frozen (JSBSim's four integrators off) while JSBSim's own shaft equation spins the
  propellers up from rest at the script's step (JSBSim's trim cannot: its propeller iteration, 0.5 s steps, flings
  a propeller at rest to tens of thousands of rpm, and FGTrim reports "qdot doesn't appear to be trimmable"), then
  released with JSBSim's default integrators, an elevator doublet through ``fcs/elevator-cmd-norm``. Plain JSBSim
  flies it as the trimmed rigid aircraft.
- ``scripts/<name>_cruise_flexible.xml``: the same from reset01 and flexflight's flexible trim with the wing in mean axes (the
  increment the overlay flies: JSBSim's tables plus the deformed wing's loads less the rigid wing's), the script the
  overlay's flexible aircraft is trimmed in (on the HALE the deformed wing changes the pitching moment by 250 N m).
- ``<name>_flex.toml`` and the wing's model file: an overlay naming the exported aircraft (``[jsbsim] root = "."``)
  and its flexible wing as the aircraft file has it (a flexible fuselage stays JSBSim's rigid one; the wing's
  unsteady model too: quasi-steady strips let the HALE's
  deformed wing flutter at 25 m/s), so ``flexflight run --jsbsim-script scripts/<name>_cruise_flexible.xml --overlay
  <name>_flex.toml`` flies it.
"""

from __future__ import annotations

import dataclasses
import math
import shutil
from pathlib import Path

import numpy as np

from flexflight.errors import InputError
from flexflight.flight import units
from flexflight.flight.aircraft import ANTISYMMETRIC, MIRROR_SUFFIX, Aircraft
from flexflight.flight.jsbsim_xml import control_gain, write_jsbsim_root
from flexflight.flight.simulation import FlightSimulation

#: the cruise script: the airframe frozen while the propellers spin up [s], then free; the elevator doublet's start
#: [s], length [s] and command (a fraction of the elevator's limit); the end [s]
SPIN_UP_S = 30.0
DOUBLET = (35.0, 2.0, 0.05)
SCRIPT_END_S = 60.0
#: JSBSim's default integrators (FGPropagate), restored when the airframe is released
_INTEGRATORS = (("rate/rotational", 1), ("rate/translational", 3), ("position/rotational", 1),
                ("position/translational", 4))


def reset_xml(*, altitude: float, speed: float, alpha: float = 0.0, name: str = "reset00") -> str:
    """A JSBSim initial-conditions file: level flight heading north at ``altitude`` [m] and true ``speed`` [m/s] at
    the angle of attack ``alpha`` [rad] (the pitch equal to it)."""
    return "\n".join(['<?xml version="1.0"?>', f'<initialize name="{name}">',
                      f'  <altitude unit="FT"> {units.m_to_ft(altitude):.6f} </altitude>',
                      f'  <ubody unit="FT/SEC"> {units.m_to_ft(speed * math.cos(alpha)):.12g} </ubody>',
                      f'  <wbody unit="FT/SEC"> {units.m_to_ft(speed * math.sin(alpha)):.12g} </wbody>',
                      f'  <theta unit="RAD"> {alpha:.12g} </theta>', '  <psi unit="DEG"> 0.0 </psi>',
                      '  <latitude unit="DEG"> 0.0 </latitude>', '  <longitude unit="DEG"> 0.0 </longitude>',
                      "</initialize>", ""])


def cruise_script(aircraft: Aircraft, *, elevator: float, throttle: float, initialize: str = "reset00",
                  trim: str = "rigid") -> str:
    """The export's JSBSim script (module docstring) from the initial conditions ``initialize`` with the elevator
    [rad] and throttle of the ``trim`` they come from."""
    n = len(aircraft.engines)
    e_cmd = elevator / control_gain(aircraft, "elevator")
    t0, length, amp = DOUBLET
    sets = "\n".join([f'      <set name="simulation/integrator/{k}" value="0"/>' for k, _ in _INTEGRATORS]
                     + [f'      <set name="propulsion/engine[{i}]/set-running" value="1"/>' for i in range(n)]
                     + [f'      <set name="fcs/throttle-cmd-norm[{i}]" value="{throttle:.12g}"/>' for i in range(n)]
                     + [f'      <set name="fcs/elevator-cmd-norm" value="{e_cmd:.12g}"/>'])
    release = "\n".join(f'      <set name="simulation/integrator/{k}" value="{v}"/>' for k, v in _INTEGRATORS)
    return f"""<?xml version="1.0"?>
<!-- written by flexflight export-jsbsim (docs/flight.md, "Your own JSBSim aircraft"): plain JSBSim flies it as is;
     flexflight run -(-)jsbsim-script THIS -(-)overlay {aircraft.name}_flex.toml flies it with flexible wings. -->
<runscript name="{aircraft.name}: cruise from flexflight's {trim} trim, propellers spun up, an elevator doublet">
  <use aircraft="{aircraft.name}" initialize="{initialize}"/>
  <run start="0.0" end="{SCRIPT_END_S:g}" dt="{1.0 / 120.0!r}">
    <event name="Trimmed controls; the airframe frozen while the propellers spin up">
      <condition> simulation/sim-time-sec ge 0.0 </condition>
{sets}
    </event>
    <event name="Release the airframe">
      <condition> simulation/sim-time-sec ge {SPIN_UP_S:g} </condition>
{release}
    </event>
    <event name="Elevator doublet" continuous="true">
      <condition>
        simulation/sim-time-sec ge {t0:g}
        simulation/sim-time-sec le {t0 + length:g}
      </condition>
      <set name="fcs/elevator-cmd-norm">
        <function><sum><value> {e_cmd:.12g} </value><product><value> {amp:g} </value><sin><product>
          <difference><property> simulation/sim-time-sec </property><value> {t0:g} </value></difference>
          <value> {math.pi / length * 2.0:.12g} </value></product></sin></product></sum></function>
      </set>
    </event>
    <event name="Trimmed elevator again">
      <condition> simulation/sim-time-sec gt {t0 + length:g} </condition>
      <set name="fcs/elevator-cmd-norm" value="{e_cmd:.12g}"/>
    </event>
  </run>
</runscript>
"""


def overlay_toml(aircraft: Aircraft, wing_file: str) -> str:
    """The export's overlay (module docstring): the aircraft's wing from ``wing_file`` (next to the overlay)."""
    flaps = []
    for s in aircraft.wing_model.aero.surfaces:
        if s.flap:
            flaps.append(f'{s.flap} = "fcs/{s.flap}-pos-rad"')
            if aircraft.wing_mirror:
                sign = "-" if s.flap in ANTISYMMETRIC else ""
                flaps.append(f'{s.flap}{MIRROR_SUFFIX} = "{sign}fcs/{s.flap}-pos-rad"')
    sf = aircraft.wing_model.aero.surfaces[0]
    root = ", ".join(f"{v!r}" for v in np.asarray(aircraft.wing_root, float).tolist())
    return "\n".join([f'title = "{aircraft.name} (exported by flexflight) with its flexible wing"',
                      'description = "Written by flexflight export-jsbsim: the wing of the aircraft file '
                      '(docs/flight.md)."', "", "[jsbsim]", f'aircraft = "{aircraft.name}"', 'root = "."', "",
                      "[wing]", f'model = "{wing_file}"', f"root = [{root}]",
                      f"mirror = {'true' if aircraft.wing_mirror else 'false'}",
                      f'formulation = "{aircraft.wing_formulation}"', f'unsteady = "{aircraft.unsteady}"',
                      f"cd0 = {sf.cd0!r}", f"cd2 = {sf.cd2!r}", "", "[wing.flaps]", *flaps, ""])


def export_jsbsim(aircraft: Aircraft, out, *, force: bool = False, altitude: float = 20000.0,
                  speed: float = 25.0) -> Path:
    """Write the JSBSim root of ``aircraft`` to the folder ``out`` (refused if it exists and is not empty, unless
    ``force``: then its ``aircraft/<name>/`` is replaced); returns it."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError("command line", "out", "a folder to write the JSBSim root into (this is a file)", str(out))
    if out.is_dir() and any(out.iterdir()):
        if not force:
            raise InputError("command line", "out", "a new or empty folder (or --force to replace the aircraft in "
                             "it)", str(out))
        shutil.rmtree(out / "aircraft" / aircraft.name, ignore_errors=True)
    out.mkdir(parents=True, exist_ok=True)
    write_jsbsim_root(aircraft, out)
    (out / "scripts").mkdir(exist_ok=True)
    # the flexible trim with the wing in mean axes and a flexible fuselage rigid: what the overlay flies
    wings_only = dataclasses.replace(aircraft, fuselage=None)
    for name, flexible, ic in (("cruise", False, "reset00"), ("cruise_flexible", True, "reset01")):
        trim = FlightSimulation(wings_only, altitude=altitude, flexible=flexible, inertial_coupling=False).trim(speed)
        (out / "aircraft" / aircraft.name / f"{ic}.xml").write_text(reset_xml(altitude=altitude, speed=speed,
                                                                              alpha=trim.alpha, name=ic))
        (out / "scripts" / f"{aircraft.name}_{name}.xml").write_text(cruise_script(
            aircraft, elevator=trim.elevator, throttle=trim.throttle, initialize=ic,
            trim="flexible" if flexible else "rigid"))
    wing = Path(aircraft.wing_model.source)
    wing_file = f"{aircraft.name}_wing.toml"
    shutil.copyfile(wing, out / wing_file)
    (out / f"{aircraft.name}_flex.toml").write_text(overlay_toml(aircraft, wing_file))
    return out


__all__ = ["export_jsbsim", "reset_xml", "cruise_script", "overlay_toml"]
