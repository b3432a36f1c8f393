"""Overlay files: the flexible wings of a JSBSim aircraft that flexflight did not generate (docs/model-format.md,
"Overlay files").

An overlay names a JSBSim aircraft (a folder ``aircraft/<name>/`` under a JSBSim root: the jsbsim package's own
data by default) and its flexible wing: the beam model with its aero strips (the keys of an aircraft file's
``[wing]``), where its root sits in JSBSim's structural frame (in metres), and which JSBSim properties deflect its
flaps. The wing's mass is the beam model's. The aircraft's own files are only read: what the coupling needs is
added to a generated copy (:mod:`flexflight.flight.native_xml`).

Checked when read, each one :class:`~flexflight.errors.InputError` naming the file and key: the aircraft exists; the
wing's root lies inside the aircraft (the box of every ``<location>`` of its XML, widened by the reference chord,
and within half the wingspan of the plane of symmetry); the wing (both halves) weighs less than the aircraft's
empty weight. The flap properties are checked against the loaded model (:func:`check_properties`).
"""

from __future__ import annotations

import os
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flexflight.errors import InputError
from flexflight.flight import units
from flexflight.flight.aircraft import MIRROR_SUFFIX, mirror_wing, read_wing_model
from flexflight.model import Model
from flexflight.beams.ibeam import IBeamSystem
from flexflight.tables import TableReader, read_toml

_TOP = ("title", "description", "jsbsim", "wing", "run")
_JSBSIM = ("aircraft", "root")
_WING = ("model", "root", "mirror", "elements", "formulation", "unsteady", "cd0", "cd2", "flaps")
_RUN = ("structure_dt",)
#: JSBSim's length and weight units as they appear in its XML, in metres and kilograms
_LENGTH = {"IN": units.INCH, "FT": units.FT, "M": 1.0}
_WEIGHT = {"LBS": units.LBM, "KG": 1.0}


def jsbsim_package_root() -> Path:
    """The jsbsim package's own JSBSim root (its ``aircraft/``, ``engine/``, ``systems/``, ``scripts/``)."""
    os.environ.setdefault("JSBSIM_DEBUG", "0")
    import jsbsim

    return Path(jsbsim.__file__).resolve().parent


@dataclass(frozen=True)
class JSBSimAircraft:
    """What flexflight reads of a JSBSim aircraft's main XML: its name, folder, file, JSBSim root; the empty weight
    [kg]; the reference span and chord [m]; the box [m] (structural frame) of its XML's locations; the number of
    its point masses."""

    name: str
    folder: Path
    file: Path
    root: Path
    empty_mass: float
    span: float
    chord: float
    box: tuple[np.ndarray, np.ndarray]
    n_point_masses: int


@dataclass(frozen=True)
class Overlay:
    """An overlay file read (module docstring): ``wing_model`` the right semi-wing, ``wing_root`` its root [m],
    ``mirror`` a left wing reflected in y; ``flaps`` flap name -> JSBSim property [rad]; ``structure_dt`` the
    structural step [s] (None: JSBSim's)."""

    source: str
    title: str
    aircraft: JSBSimAircraft
    wing_model: Model
    wing_root: np.ndarray
    mirror: bool
    unsteady: str
    flaps: dict
    structure_dt: float | None

    @property
    def wing_formulation(self) -> str:
        return self.wing_model.members[0].formulation

    def wing_models(self) -> list[tuple[str, Model]]:
        """(name, model) of the right wing and, if mirrored, the left one (y -> -y)."""
        out = [("wing_right", self.wing_model)]
        if self.mirror:
            out.append(("wing_left", mirror_wing(self.wing_model)))
        return out

    @property
    def reference_point(self) -> np.ndarray:
        """The point the plugin's force acts at and its moment is taken about: the wing root on the plane of
        symmetry (mirrored wings), else the root."""
        return self.wing_root * ([1.0, 0.0, 1.0] if self.mirror else 1.0)

    def wing_point_masses(self):
        """(name, mass [kg], undeformed position [m]) of every wing node, structural frame."""
        out = []
        for wname, wm in self.wing_models():
            beam = IBeamSystem(wm)
            for k in range(beam.n_nodes):
                out.append((f"{wname}_{k}", float(beam.node_mass[k, 0, 0]),
                            self.wing_root * ([1.0, -1.0, 1.0] if wname == "wing_left" else 1.0)
                            + beam.x0[k] - beam.x0[beam.root]))
        return out

    def wing_roots(self):
        """(name, model, root) of every wing."""
        return [(n, m, self.wing_root * ([1.0, -1.0, 1.0] if n == "wing_left" else 1.0))
                for n, m in self.wing_models()]


def _number(text, file, where):
    try:
        return float(str(text).strip())
    except (TypeError, ValueError):
        raise InputError(str(file), where, "a number in the JSBSim aircraft's XML", text) from None


def read_jsbsim_aircraft(name: str, root: Path, source: str, key: str) -> JSBSimAircraft:
    """The JSBSim aircraft ``name`` under the JSBSim ``root`` (InputError at ``source``, ``key`` if it is not there)."""
    folder = root / "aircraft" / name
    file = folder / f"{name}.xml"
    if not re.fullmatch(r"[A-Za-z0-9_.\-]+", name) or not file.is_file():
        raise InputError(source, key, f"a JSBSim aircraft: a folder aircraft/<name>/ holding <name>.xml under the "
                         f"JSBSim root {root}", name)
    try:
        doc = ET.parse(file).getroot()
    except ET.ParseError as exc:
        raise InputError(str(file), "fdm_config", f"well-formed XML ({exc})") from None
    mb = doc.find("mass_balance")
    ew = None if mb is None else mb.find("emptywt")
    if ew is None:
        raise InputError(str(file), "mass_balance.emptywt", "the aircraft's empty weight in its main XML")
    unit = ew.get("unit", "LBS").upper()
    empty = _number(ew.text, file, "mass_balance.emptywt") * _WEIGHT.get(unit, units.LBM)

    def length(tag, default_unit="FT"):
        e = doc.find(f"metrics/{tag}")
        if e is None:
            raise InputError(str(file), f"metrics.{tag}", "the aircraft's reference dimensions in its main XML")
        return _number(e.text, file, f"metrics.{tag}") * _LENGTH.get(e.get("unit", default_unit).upper(), units.FT)

    span, chord = length("wingspan"), length("chord")
    points = []
    for loc in doc.iter("location"):
        f = _LENGTH.get(loc.get("unit", "IN").upper(), units.INCH)
        points.append([_number(loc.findtext(c, "0"), file, "location") * f for c in "xyz"])
    pts = np.array(points) if points else np.zeros((1, 3))
    n_pm = len(mb.findall("pointmass"))
    return JSBSimAircraft(name=name, folder=folder, file=file, root=root, empty_mass=empty, span=span, chord=chord,
                          box=(pts.min(axis=0), pts.max(axis=0)), n_point_masses=n_pm)


def load_overlay(path) -> Overlay:
    """Read an overlay file (strict: unknown keys and bad values are one InputError naming the key)."""
    path = Path(path)
    src = str(path)
    if not path.is_file():
        raise InputError(src, "<file>", "an overlay file (TOML)")
    r = TableReader(src)
    data = r.table(read_toml(path), "<toml>")
    r.keys(data, "", _TOP)
    js = r.section(data, "jsbsim")
    r.keys(js, "jsbsim", _JSBSIM)
    if "root" in js:
        jroot = (path.parent / r.text(js, "jsbsim", "root")).resolve()
        if not (jroot / "aircraft").is_dir():
            r.fail("jsbsim.root", "a JSBSim root folder (holding aircraft/, engine/, systems/)", str(jroot))
    else:
        jroot = jsbsim_package_root()
    ac = read_jsbsim_aircraft(r.text(js, "jsbsim", "aircraft"), jroot, src, "jsbsim.aircraft")
    wing = r.section(data, "wing")
    r.keys(wing, "wing", _WING)
    wm, unsteady = read_wing_model(r, wing, "wing", path)
    root = r.vec(wing, "wing", "root")
    lo, hi = ac.box
    pad = ac.chord
    inside = (lo[0] - pad <= root[0] <= hi[0] + pad and lo[2] - pad <= root[2] <= hi[2] + pad
              and abs(root[1]) <= 0.5 * ac.span)
    if not inside:
        to_in = 1.0 / units.INCH
        r.fail("wing.root", f"a point inside the aircraft {ac.name} in JSBSim's structural frame, in metres (x within "
               f"{lo[0] - pad:.3f} .. {hi[0] + pad:.3f}, z within {lo[2] - pad:.3f} .. {hi[2] + pad:.3f}: its XML's "
               f"locations widened by its chord; |y| <= {0.5 * ac.span:.3f}, half its wingspan; JSBSim's inches "
               f"times 0.0254)", f"{list(root)} m = {[round(v * to_in, 1) for v in root]} in")
    flaps_t = r.section(wing, "flaps", required=False) if "flaps" in wing else {}
    flaps_t = r.table(flaps_t, "wing.flaps")
    mirror = r.flag(wing, "wing", "mirror", True)
    known = {s.flap for s in wm.aero.surfaces if s.flap}
    known |= {f + MIRROR_SUFFIX for f in known} if mirror else set()
    flaps = {}
    for name, prop in flaps_t.items():
        if name not in known:
            r.fail(f"wing.flaps.{name}", f"a flap of the wing's strips ({', '.join(sorted(known)) or 'none'})")
        flaps[name] = r.text(flaps_t, "wing.flaps", name)
    run = r.section(data, "run", required=False)
    r.keys(run, "run", _RUN)
    sdt = r.num(run, "run", "structure_dt", above=0.0, default=None)
    ov = Overlay(source=src, title=r.text(data, "", "title", ""), aircraft=ac, wing_model=wm, wing_root=root,
                 mirror=mirror, unsteady=unsteady, flaps=flaps, structure_dt=sdt)
    wing_mass = sum(m for _, m, _ in ov.wing_point_masses())
    if not wing_mass < ac.empty_mass:
        r.fail("wing.model", f"a wing lighter than the aircraft's empty weight ({ac.empty_mass:.1f} kg in {ac.file}): "
               "the wing's mass is part of it", f"{wing_mass:.1f} kg ({'both halves' if mirror else 'one wing'})")
    return ov


def check_properties(ov: Overlay, has_property) -> None:
    """Every flap property of the overlay is a property of the loaded JSBSim model (``has_property(name)``)."""
    for name, prop in ov.flaps.items():
        if not has_property(prop):
            raise InputError(ov.source, f"wing.flaps.{name}", f"a property of the JSBSim aircraft {ov.aircraft.name} "
                             "(this one does not exist: check its spelling, e.g. fcs/right-aileron-pos-rad)", prop)


__all__ = ["Overlay", "JSBSimAircraft", "load_overlay", "read_jsbsim_aircraft", "check_properties",
           "jsbsim_package_root"]
