"""The generated copy of a user's JSBSim aircraft: the aircraft's folder copied, its main XML with only what the
coupling needs added.

Added to the main XML's text (everything else byte for byte the user's):

- in ``<mass_balance>``, per wing node two point masses of the node's mass: one the plugin moves to the node's
  deformed position (``flexflight_<wing>_<k>``), one of negative weight that stays at its undeformed position
  (``flexflight_<wing>_<k>_undeformed``). The aircraft's empty weight already holds the undeformed wing, so the pair
  adds only the change of the mass distribution: nothing when the wing is undeformed. A rigid run adds no pairs.
- in ``<external_reactions>`` (made if there is none), the plugin's force (:data:`FORCE_NAMES`, body axes) at the
  overlay's reference point and its moment (:data:`MOMENT_NAMES`); an aircraft flexflight exported declares them
  already (at its reference point, the export overlay's) and they are reused.

The user's files are read, never written; the copy lives in a scratch folder (:func:`flexflight.scratch.scratch_dir`)
removed when the run ends.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

from flexflight.errors import InputError
from flexflight.flight import units
from flexflight.flight.jsbsim_xml import FORCE_NAMES, MOMENT_NAMES, vector_xml
from flexflight.flight.overlay import Overlay


def coupling_xml(ov: Overlay, *, point_masses: bool) -> tuple[str, str]:
    """(the point masses' XML, the external reactions' XML) the copy adds."""
    pm = []
    if point_masses:
        pts = ov.wing_point_masses()
        for suffix, sign in (("", 1.0), ("_undeformed", -1.0)):
            for name, m, x in pts:
                pm.append(f'    <pointmass name="flexflight_{name}{suffix}"><weight unit="LBS">'
                          f"{sign * units.kg_to_lbm(m):.17g}</weight>"
                          + vector_xml("location", units.m_to_in(x), digits=17) + "</pointmass>")
    loc = units.m_to_in(ov.reference_point)
    er = []
    for name, axis in zip(FORCE_NAMES, ((1, 0, 0), (0, 1, 0), (0, 0, 1))):
        er.append(f'    <force name="{name}" frame="BODY">' + vector_xml("location", loc, digits=17)
                  + f"<direction><x>{axis[0]}</x><y>{axis[1]}</y><z>{axis[2]}</z></direction></force>")
    for name, axis in zip(MOMENT_NAMES, ((1, 0, 0), (0, 1, 0), (0, 0, 1))):
        er.append(f'    <moment name="{name}" frame="BODY"><direction><x>{axis[0]}</x><y>{axis[1]}</y>'
                  f"<z>{axis[2]}</z></direction></moment>")
    return "\n".join(pm), "\n".join(er)


def native_xml(ov: Overlay, *, point_masses: bool = True) -> str:
    """The user's main aircraft XML with the coupling's point masses and external reactions added (module
    docstring)."""
    file = ov.aircraft.file
    text = file.read_text()
    pm, er = coupling_xml(ov, point_masses=point_masses)
    comment = "<!-- added by flexflight (its overlay {}): -->".format(ov.source.replace("--", "- -"))
    ends = [m.start() for m in re.finditer(r"</mass_balance\s*>", text)]
    if len(ends) != 1:
        raise InputError(str(file), "mass_balance", "one <mass_balance> section written in the aircraft's main XML "
                         "(flexflight adds the wing's point masses to it)")
    if pm:
        text = text[:ends[0]] + f"  {comment}\n{pm}\n    " + text[ends[0]:]
    if has_plugin_reactions(text):  # an aircraft flexflight exported: the plugin's reactions are there already
        return text
    closed = re.search(r"<external_reactions\s*/>", text)
    end = re.search(r"</external_reactions\s*>", text)
    if closed:
        text = text[:closed.start()] + f"<external_reactions>\n  {comment}\n{er}\n  </external_reactions>" \
            + text[closed.end():]
    elif end:
        text = text[:end.start()] + f"  {comment}\n{er}\n  " + text[end.start():]
    else:
        close = [m.start() for m in re.finditer(r"</fdm_config\s*>", text)]
        if not close:
            raise InputError(str(file), "fdm_config", "a JSBSim aircraft file (<fdm_config> ... </fdm_config>)")
        text = text[:close[-1]] + f"  {comment}\n  <external_reactions>\n{er}\n  </external_reactions>\n" \
            + text[close[-1]:]
    return text


def has_plugin_reactions(text: str) -> bool:
    """Whether the aircraft XML ``text`` declares every one of the plugin's external forces and moments (an aircraft
    ``flexflight export-jsbsim`` wrote: they are reused, not added twice)."""
    return all(re.search(rf'<(force|moment)\s+name="{re.escape(n)}"', text) for n in FORCE_NAMES + MOMENT_NAMES)


def write_native_aircraft(ov: Overlay, directory, *, point_masses: bool = True) -> Path:
    """Copy the aircraft's folder to ``directory/<name>/`` with its main XML replaced by :func:`native_xml`; returns
    ``directory`` (JSBSim's aircraft path for the run)."""
    directory = Path(directory)
    ac = ov.aircraft
    dest = directory / ac.name
    shutil.copytree(ac.folder, dest, symlinks=True, ignore=shutil.ignore_patterns(ac.file.name))
    (dest / ac.file.name).write_text(native_xml(ov, point_masses=point_masses))
    return directory


__all__ = ["native_xml", "write_native_aircraft", "coupling_xml", "has_plugin_reactions"]
