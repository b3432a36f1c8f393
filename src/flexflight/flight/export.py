"""``flexflight export-jsbsim AIRCRAFT OUT``: a flexflight aircraft written as an ordinary JSBSim root.

The root holds ``aircraft/<name>/<name>.xml`` (the model the plugin flies, :func:`~flexflight.flight.jsbsim_xml.
jsbsim_xml`: its aerodynamic scales default to 1, the plugin's external reactions to zero, the wing nodes' point
masses undeformed), ``aircraft/<name>/reset00.xml`` (level flight at the aircraft's cruise condition), the engine
and propeller files in ``engine/`` and an empty ``systems/``. Plain JSBSim flies it as the rigid aircraft.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from flexflight.errors import InputError
from flexflight.flight import units
from flexflight.flight.aircraft import Aircraft
from flexflight.flight.jsbsim_xml import write_jsbsim_root


def reset_xml(*, altitude: float, speed: float) -> str:
    """A JSBSim initial-conditions file: level flight heading north at ``altitude`` [m] and true ``speed`` [m/s]."""
    return "\n".join(['<?xml version="1.0"?>', '<initialize name="reset00">',
                      f'  <altitude unit="FT"> {units.m_to_ft(altitude):.6f} </altitude>',
                      f'  <vt unit="FT/SEC"> {units.m_to_ft(speed):.6f} </vt>',
                      '  <gamma unit="DEG"> 0.0 </gamma>', '  <psi unit="DEG"> 0.0 </psi>',
                      '  <latitude unit="DEG"> 0.0 </latitude>', '  <longitude unit="DEG"> 0.0 </longitude>',
                      "</initialize>", ""])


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
    (out / "aircraft" / aircraft.name / "reset00.xml").write_text(reset_xml(altitude=altitude, speed=speed))
    return out


__all__ = ["export_jsbsim", "reset_xml"]
