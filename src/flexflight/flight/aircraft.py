r"""One definition per aircraft: flexible wings, rigid tail surfaces, masses, bodies, propulsion, controls, and an
optional flexible fuselage and tail.

``aircraft/<name>/aircraft.toml`` (docs/model-format.md) names the semi-wing model (a clamped i-beam or s-beam
wing with an ``[aero]`` surface, e.g. ``aircraft/patil_hale/wing.toml``), where its root sits, and the rigid
parts. Everything is in the structural frame (x aft, y right, z up, metres; :mod:`flexflight.flight.units`).
The JSBSim aircraft is generated from it (:mod:`flexflight.flight.jsbsim_xml`), so the two agree in mass, CG,
inertia and rigid aerodynamic derivatives by construction.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from flexflight.aero.rigid import RigidAero
from flexflight.aero.strip import StripAero
from flexflight.beams.ibeam import IBeamSystem
from flexflight.beams.substructure import beam_structure
from flexflight.beams.tree import mass_centres
from flexflight.errors import InputError
from flexflight.fingerprint import ContentMemo
from flexflight.flight.propulsion import Engine, engines_symmetric_about_xz, read_engines
from flexflight.model import (UNSTEADY_MODELS, AeroModel, AeroSurface, LinearStructure, Member, Model, Section, Support,
                              rigid_body_fields)
from flexflight.model_io import load_model
from flexflight.structure.body import with_point_masses
from flexflight.tables import TableReader, read_toml

_TOP = ("title", "description", "extends", "reference", "wing", "surfaces", "masses", "bodies", "propulsion",
        "controls", "fuselage")
_FUS = ("model", "structure", "modes", "damping_ratio")
_REF = ("point", "area", "span", "chord")
_WING = ("model", "root", "elements", "formulation", "unsteady", "cd0", "cd2", "mirror", "bending_moment_limit")
#: the wing formulations that fly (docs/flight.md): intrinsic beams, and strain-based beams with mean-axes wings
WING_FORMULATIONS = ("i", "s")
_SURF = ("root", "tip", "chord", "strips", "chord_direction", "lift_direction", "mirror", "cl_alpha", "cd0",
         "flap", "flap_hinge", "elastic_axis", "mass_per_length")
_MASS = ("mass", "location")
_BODY = ("start", "end", "mass_per_length")
_PROP = ("max_thrust", "location", "engines", "propellers")
_CTRL = ("elevator", "aileron", "rudder")


@dataclass(frozen=True)
class RigidSurface:
    """A rigid lifting surface (tail, fin): strips on a straight line from root to tip."""

    name: str
    root: np.ndarray
    tip: np.ndarray
    chord: float
    strips: int
    chord_direction: np.ndarray  # structural, leading to trailing edge
    lift_direction: np.ndarray  # structural
    mirror: bool
    cl_alpha: float
    cd0: float
    flap: str | None
    flap_hinge: float | None
    elastic_axis: float
    mass_per_length: float


@dataclass(frozen=True)
class FuselageSpec:
    """The flexible fuselage and tail: a free–free linear structure (a beam model's linear d-beams,
    :func:`~flexflight.beams.substructure.beam_structure`, or an FE model's matrices,
    :func:`~flexflight.fe_io.read_structure`) clamped at the wing root, its point ``attach``,
    reduced by Craig–Bampton to ``modes`` fixed-interface modes (plus static corrections), with modal
    damping ``damping_ratio``."""

    structure: LinearStructure
    modes: int
    damping_ratio: float
    attach: str  # the clamped point


@dataclass(frozen=True)
class Aircraft:
    """An aircraft definition (see the module docstring); ``source`` is its file."""

    name: str
    source: str
    reference_point: np.ndarray
    area: float
    span: float
    chord: float
    wing_model: Model  # right semi-wing, root at its support point
    wing_root: np.ndarray
    wing_mirror: bool
    unsteady: str
    surfaces: tuple[RigidSurface, ...]
    masses: tuple[tuple[str, float, np.ndarray], ...]
    bodies: tuple[tuple[str, np.ndarray, np.ndarray, float], ...]
    max_thrust: float
    thrust_location: np.ndarray
    control_limits: dict = field(default_factory=dict)  # name -> max deflection [rad]
    bending_moment_limit: float | None = None  # N m, any wing element; exceeding it stops a run
    fuselage: "FuselageSpec | None" = None  # a linear modal fuselage and tail; None: rigid
    engines: tuple[Engine, ...] = ()  # JSBSim engines; () : thrust from max_thrust (an external force)

    # ------------------------------------------------------------------ the parts
    @property
    def wing_formulation(self) -> str:
        """The wing's beam formulation: ``"i"`` (intrinsic) or ``"s"`` (strain-based; mean-axes wings only)."""
        return self.wing_model.members[0].formulation

    def wing_models(self) -> list[tuple[str, Model]]:
        """(name, model) of the right wing and, if mirrored, the left one (y -> -y)."""
        out = [("wing_right", self.wing_model)]
        if self.wing_mirror:
            out.append(("wing_left", mirror_wing(self.wing_model)))
        return out

    def rigid_mass_properties(self):
        """Mass [kg], CG [m] and inertia about that CG [kg m^2] (structural axes) of the rigid parts:
        point masses, bodies, rigid surfaces, and the wings' nodes' rotary inertia about their mass centres."""
        items = [(m, x) for _, m, x in self.masses] + self.structure_points()  # (mass, position)
        extra = np.zeros((3, 3))
        for _, wm in self.wing_models():
            beam = undeformed_beam(wm)
            frames = beam.node_frame0
            rotary = mass_centres(beam.node_mass)[2]
            for k in range(beam.n_nodes):
                extra += frames[k] @ rotary[k] @ frames[k].T
        mass = sum(m for m, _ in items)
        cg = sum(m * x for m, x in items) / mass
        inertia = extra.copy()
        for m, x in items:
            r = x - cg
            inertia += m * (r @ r * np.eye(3) - np.outer(r, r))
        return mass, cg, inertia

    def structure_points(self):
        """(mass [kg], position [m]) of the points that carry the bodies' and the rigid surfaces' mass in
        :meth:`rigid_mass_properties` (and JSBSim): what a flexible fuselage model (``[fuselage]``) models."""
        return structure_points(self.bodies, self.surfaces)

    def wing_point_masses(self):
        """(name, mass [kg], undeformed position [m]) of every wing node's mass (structural frame), at its mass centre
        (a section's CG offset or a point mass's from the node, :func:`~flexflight.beams.tree.mass_centres`)."""
        out = []
        for wname, wm in self.wing_models():
            beam = undeformed_beam(wm)
            m, offsets, _ = mass_centres(beam.node_mass)
            for k in range(beam.n_nodes):
                out.append((f"{wname}_{k}", float(m[k]), self.wing_root + beam.x0[k] - beam.x0[beam.root]
                            + beam.node_frame0[k] @ offsets[k]))
        return out

    def wing_engines(self):
        """(name, max_thrust [N], undeformed location [m], thrust direction) of every engine on the wings
        (``[engines]`` of the wing model, structural frame): what JSBSim applies while the wings are rigid."""
        out = []
        for wname, wm in self.wing_models():
            root = wm.points[wm.supports[0].point]
            for e in wm.engines:
                out.append((f"thrust_{wname}_{e.name}", float(e.max_thrust),
                            self.wing_root + wm.points[e.point] - root + e.offset, np.array(e.direction)))
        return out

    def symmetric_about_xz(self) -> bool:
        """Whether the aircraft is its own mirror image in y = 0: mirrored wings rooted on the plane; the
        reference point, thrust force, point masses and bodies on it; the engines in mirrored pairs
        turning opposite ways (their torques and gyroscopic moments cancel); every surface mirrored or
        lying in it; the fuselage model's points symmetric (its sections are taken as symmetric)."""
        def on(v):
            return abs(float(np.asarray(v)[1])) <= 1e-12

        if not (self.wing_mirror and on(self.wing_root) and on(self.reference_point) and on(self.thrust_location)):
            return False
        if not all(on(x) for _, _, x in self.masses) or not all(on(a) and on(b) for _, a, b, _ in self.bodies):
            return False
        if not engines_symmetric_about_xz(self.engines):
            return False
        if not all(s.mirror or (on(s.root) and on(s.tip) and on(s.chord_direction)) for s in self.surfaces):
            return False
        if self.fuselage is not None:
            st = self.fuselage.structure
            pts = st.nodes[list(st.points.values())]
            gap = np.linalg.norm(pts[:, None, :] - (pts * [1.0, -1.0, 1.0])[None, :, :], axis=2).min(axis=1)
            if np.any(gap > 1e-9):
                return False
        return True

    def total_mass_properties(self, wing_positions=None):
        """Mass, CG and inertia about the CG of the whole aircraft (structural axes), its wing nodes
        undeformed or at ``wing_positions`` (n, 3) (the order of :meth:`wing_point_masses`)."""
        pts = self.wing_point_masses()
        masses = np.array([m for _, m, _ in pts])
        positions = np.array([x for _, _, x in pts]) if wing_positions is None else np.asarray(wing_positions, float)
        if positions.shape != (len(pts), 3):
            raise ValueError(f"wing_positions: {len(pts)} positions expected, got shape {positions.shape}")
        return with_point_masses(*self.rigid_mass_properties(), masses, positions)


def structure_points(bodies, surfaces):
    """(mass [kg], position [m]) of the points that carry bodies' and rigid surfaces' mass: 20 per body."""
    items = []
    for _, a, b, mpl in bodies:
        n = 20
        for s in (np.arange(n) + 0.5) / n:
            items.append((mpl * np.linalg.norm(b - a) / n, a + s * (b - a)))
    for surf in surfaces:
        for x, w in zip(*_surface_points(surf)):
            items.append((surf.mass_per_length * w, x))
    return items


#: the flap of a mirrored half is the control of the same name with this suffix (see surface_controls)
MIRROR_SUFFIX = "_left"
#: controls that deflect the mirrored half the other way (antisymmetric); the others move both alike
ANTISYMMETRIC = ("aileron",)


def surface_controls(controls: dict | None) -> dict:
    """Flap deflections by flap name from the pilot controls: ailerons antisymmetric, others symmetric."""
    out = {}
    for name, v in (controls or {}).items():
        out[name] = v
        out[name + MIRROR_SUFFIX] = -v if name in ANTISYMMETRIC else v
    return out


def mirror_wing(model: Model) -> Model:
    """The wing reflected in the x-z plane (y -> -y): points mirrored, the section frame keeps x2, so
    x3 = x1 x x2 flips and so does the surface's lift direction; its flap becomes ``<flap>_left``; its point
    masses are reflected (offset and inertia), its engines (offset and thrust direction). Sections must be
    symmetric."""
    for name, sec in model.sections.items():
        c = sec.stiffness
        coupled = [(i, j) for i in range(6) for j in range(6) if i != j and abs(c[i, j]) > 1e-12 * max(c[i, i], c[j, j])]
        if coupled or np.any(sec.cg_offset[1:] != 0) or np.any(sec.inertia - np.diag(np.diag(sec.inertia))):
            raise InputError(model.source, f"sections.{name}", "an uncoupled, symmetric section to mirror the wing")
    pts = {k: v * np.array([1.0, -1.0, 1.0]) for k, v in model.points.items()}
    members = tuple(dataclasses.replace(m, orientation=m.orientation * np.array([1.0, -1.0, 1.0]),
                                        arc_center=None if m.arc_center is None else m.arc_center * np.array([1.0, -1.0, 1.0]))
                    for m in model.members)
    flip = {"+x3": "-x3", "-x3": "+x3", "+x2": "+x2", "-x2": "-x2"}
    surfaces = tuple(dataclasses.replace(s, lift_direction=flip[s.lift_direction],
                                         chord_direction=flip[s.chord_direction],
                                         flap=None if s.flap is None else s.flap + MIRROR_SUFFIX)
                     for s in model.aero.surfaces)
    if model.loads:
        raise InputError(model.source, "loads", "no applied loads on a wing that is mirrored (its loads come from "
                         "the aerodynamics and gravity)")
    flip_y = np.diag([1.0, -1.0, 1.0])
    masses = tuple(dataclasses.replace(pm, offset=flip_y @ pm.offset, inertia=flip_y @ pm.inertia @ flip_y)
                   for pm in model.masses)
    engines = tuple(dataclasses.replace(e, offset=flip_y @ e.offset, direction=flip_y @ e.direction)
                    for e in model.engines)
    return dataclasses.replace(model, points=pts, members=members, masses=masses, engines=engines,
                               aero=dataclasses.replace(model.aero, surfaces=surfaces))


def _surface_points(surf: RigidSurface):
    """Strip centres and widths of a rigid surface (both halves if mirrored)."""
    n = surf.strips
    s = (np.arange(n) + 0.5) / n
    length = np.linalg.norm(surf.tip - surf.root)
    xs = [surf.root + si * (surf.tip - surf.root) for si in s]
    ws = [length / n] * n
    if surf.mirror:
        m = np.array([1.0, -1.0, 1.0])
        xs += [x * m for x in xs]
        ws += ws
    return np.array(xs), np.array(ws)


# ---------------------------------------------------------------------- rigid strips
def rigid_aero(aircraft: "Aircraft", density: float, *, include_wings: bool = True, include_surfaces: bool = True):
    """The quasi-steady strips of the undeformed aircraft's wings (``include_wings``) and rigid surfaces
    (``include_surfaces``), moments about the reference point (:class:`~flexflight.aero.rigid.RigidAero`); None
    if there are none."""
    parts = []
    if include_wings:
        for _, wm in aircraft.wing_models():
            wm = dataclasses.replace(wm, aero=dataclasses.replace(wm.aero, unsteady="quasi_steady"))
            beam = IBeamSystem(wm)
            st = StripAero(beam, wm.aero, density=density, unsteady="quasi_steady")
            parts.append((st, beam.node_frame0[st.nodes], aircraft.wing_root + beam.x0[st.nodes] - beam.x0[beam.root]))
    if include_surfaces:
        for surf in aircraft.surfaces:
            for sm in surface_models(surf):
                beam = IBeamSystem(sm)
                st = StripAero(beam, sm.aero, density=density, unsteady="quasi_steady")
                parts.append((st, beam.node_frame0[st.nodes], beam.x0[st.nodes]))
    return RigidAero(aircraft.reference_point, parts) if parts else None


def surface_models(surf: RigidSurface) -> list[Model]:
    """Stiff one-member i-beam models whose nodes are the strips of a rigid surface (both halves)."""
    out = []
    halves = [(surf.root, surf.tip, 1.0)] + ([(surf.root * [1, -1, 1], surf.tip * [1, -1, 1], -1.0)]
                                             if surf.mirror else [])
    for k, (a, b, sgn) in enumerate(halves):
        span = (b - a) / np.linalg.norm(b - a)
        cdir = surf.chord_direction - (surf.chord_direction @ span) * span
        cdir = cdir / np.linalg.norm(cdir)
        x3 = np.cross(span, cdir)
        lift_dir = surf.lift_direction * (np.array([1.0, -1.0, 1.0]) if sgn < 0 else 1.0)
        lift = "+x3" if x3 @ lift_dir > 0 else "-x3"
        flap = surf.flap if (surf.flap is None or sgn > 0) else surf.flap + MIRROR_SUFFIX
        aero = AeroModel(surfaces=(AeroSurface(name=surf.name, members=("m",), chord=surf.chord,
                                               elastic_axis=surf.elastic_axis, chord_direction="+x2",
                                               lift_direction=lift, cl_alpha=surf.cl_alpha, cd0=surf.cd0,
                                               flap=flap, flap_hinge=surf.flap_hinge),),
                         unsteady="quasi_steady")
        # strips at the element midpoints: nodes at the two ends carry half strips; use n elements and
        # n+1 nodes -- the node strips then integrate the span with the trapezoidal rule
        out.append(Model(points={"a": a, "b": b},
                         sections={"s": Section(name="s", stiffness=np.eye(6) * 1e12)},
                         members=(Member(name="m", start="a", end="b", section="s", elements=surf.strips,
                                         orientation=cdir),),
                         supports=(Support(name="a", point="a", kind="clamped"),), aero=aero,
                         source=f"surface {surf.name}{'' if k == 0 else ' (mirror)'}"))
    return out


# ---------------------------------------------------------------------- reading the definition
def load_aircraft(path) -> Aircraft:
    """Read ``aircraft.toml`` (strict: unknown keys and bad values are one InputError naming the key)."""
    path = Path(path)
    src = str(path)
    data = _read_extended(path)
    r = TableReader(src)
    data = r.table(data, "<toml>")
    r.keys(data, "", _TOP)
    ref = r.section(data, "reference")
    r.keys(ref, "reference", _REF)
    wing = r.section(data, "wing")
    r.keys(wing, "wing", _WING)
    wm, unsteady = read_wing_model(r, wing, "wing", path)
    surfaces = []
    for name, t in r.section(data, "surfaces", required=False).items():
        key = f"surfaces.{name}"
        t = r.table(t, key, f"a table [{key}]")
        r.keys(t, key, _SURF)
        surfaces.append(RigidSurface(
            name=name, root=r.vec(t, key, "root"), tip=r.vec(t, key, "tip"),
            chord=r.num(t, key, "chord", 1e-9), strips=r.int_at_least(t, key, "strips", 1, default=6),
            chord_direction=r.unit(t, key, "chord_direction", [1.0, 0.0, 0.0]),
            lift_direction=r.unit(t, key, "lift_direction", [0.0, 0.0, 1.0]),
            mirror=r.flag(t, key, "mirror", False), cl_alpha=r.num(t, key, "cl_alpha", default=2 * math.pi),
            cd0=r.num(t, key, "cd0", 0.0, default=0.0), flap=r.text(t, key, "flap", None),
            flap_hinge=r.num(t, key, "flap_hinge", 1e-6, default=None),
            elastic_axis=r.num(t, key, "elastic_axis", 0.0, default=0.25),
            mass_per_length=r.num(t, key, "mass_per_length", 0.0, default=0.0)))
    masses = []
    for name, t in r.section(data, "masses", required=False).items():
        key = f"masses.{name}"
        t = r.table(t, key, f"a table [{key}]")
        r.keys(t, key, _MASS)
        masses.append((name, r.num(t, key, "mass", 1e-12), r.vec(t, key, "location")))
    bodies = []
    for name, t in r.section(data, "bodies", required=False).items():
        key = f"bodies.{name}"
        t = r.table(t, key, f"a table [{key}]")
        r.keys(t, key, _BODY)
        bodies.append((name, r.vec(t, key, "start"), r.vec(t, key, "end"),
                       r.num(t, key, "mass_per_length", 0.0)))
    fuselage = None
    if "fuselage" in data:
        fus = r.section(data, "fuselage")
        r.keys(fus, "fuselage", _FUS)
        root = r.vec(wing, "wing", "root")
        modes = r.int_at_least(fus, "fuselage", "modes", 1, default=6)
        damping = r.num(fus, "fuselage", "damping_ratio", 0.0, default=0.0)
        if ("model" in fus) == ("structure" in fus):
            r.fail("fuselage", "either model (a beam model file) or structure (an FE substructure file), not both")
        if "model" in fus:
            ffile, fm = _part_model(r, fus, "fuselage", path)
            if len(fm.supports) != 1 or fm.supports[0].kind != "clamped" or np.linalg.norm(
                    fm.points[fm.supports[0].point] - root) > 1e-9:
                raise InputError(str(ffile), "supports", f"one clamped support at the wing root {list(root)}: the "
                                 "fuselage and tail are clamped to the aircraft where the wings are")
            if fm.loads or fm.aero is not None:
                raise InputError(str(ffile), "loads" if fm.loads else "aero", "no loads and no [aero] in a fuselage "
                                 "model (its loads come from the aircraft's surfaces, gravity and the flight)")
            structure, attach, what = beam_structure(fm.with_formulation("d")), fm.supports[0].point, "sections"
        else:
            from flexflight.fe_io import read_structure

            ffile = path.parent / r.text(fus, "fuselage", "structure")
            if not ffile.is_file():
                r.fail("fuselage.structure", f"an FE substructure file next to the aircraft file ({ffile} does not "
                       "exist)")
            fe = read_structure(ffile)
            if len(fe.interface) != 1 or np.linalg.norm(fe.structure.nodes[fe.structure.points[fe.interface[0]]]
                                                         - root) > 1e-9:
                raise InputError(str(ffile), "interface", f"one interface point, at the wing root {list(root)}: the "
                                 "fuselage and tail are clamped to the aircraft where the wings are",
                                 [(p, fe.structure.nodes[fe.structure.points[p]].tolist()) for p in fe.interface])
            structure, attach, what = fe.structure, fe.interface[0], "matrices.mass"
        fuselage = FuselageSpec(structure=structure, modes=modes, damping_ratio=damping, attach=attach)
        _check_fuselage_mass(fuselage, bodies, surfaces, str(ffile), what)
    prop = r.section(data, "propulsion", required=False)
    r.keys(prop, "propulsion", _PROP)
    engines = read_engines(r, prop)
    ctrl = r.section(data, "controls", required=False)
    r.keys(ctrl, "controls", _CTRL)
    limits = {k: math.radians(r.num(ctrl, "controls", k, 0.0)) for k in ctrl}
    return Aircraft(
        name=path.parent.name, source=src, reference_point=r.vec(ref, "reference", "point"),
        area=r.num(ref, "reference", "area", 1e-9), span=r.num(ref, "reference", "span", 1e-9),
        chord=r.num(ref, "reference", "chord", 1e-9), wing_model=wm,
        wing_root=r.vec(wing, "wing", "root"), wing_mirror=r.flag(wing, "wing", "mirror", True), unsteady=unsteady,
        surfaces=tuple(surfaces), masses=tuple(masses), bodies=tuple(bodies),
        max_thrust=r.num(prop, "propulsion", "max_thrust", 0.0, default=0.0),
        thrust_location=r.vec(prop, "propulsion", "location", default=[0.0, 0.0, 0.0]), control_limits=limits,
        bending_moment_limit=r.num(wing, "wing", "bending_moment_limit", 1e-12, default=None), fuselage=fuselage,
        engines=engines)



def read_wing_model(r: TableReader, wing: dict, key: str, path: Path):
    """(model, unsteady) of a flight wing from its table ``wing`` (at ``key``) in the file ``path``: its ``model``
    file (an i- or s-beam wing with an [aero] surface, next to ``path``) with the table's ``formulation``,
    ``elements``, ``cd0``, ``cd2`` and ``unsteady``; no gravity, loads or gust of its own (the flight gives them)."""
    wfile, wm = _part_model(r, wing, key, path)
    if wm.aero is None:
        raise InputError(str(wfile), "aero", "a wing model with an [aero] surface")
    if "formulation" in wing:
        wm = wm.with_formulation(r.text(wing, key, "formulation", choices=WING_FORMULATIONS))
    codes = [m.formulation for m in wm.members]
    for m in wm.members:
        if m.formulation not in WING_FORMULATIONS or m.formulation != codes[0]:
            raise InputError(str(wfile), f"members.{m.name}.formulation", "'i' or 's' for every member of a flight "
                             f"wing (one formulation for the whole wing; the first member is '{codes[0]}'), or "
                             f"[{key}] formulation in the file that names it", m.formulation)
    if "elements" in wing:
        ne = r.int_at_least(wing, key, "elements", 1)
        wm = dataclasses.replace(wm, members=tuple(dataclasses.replace(m, elements=ne) for m in wm.members))
    polar = {k: r.num(wing, key, k, 0.0) for k in ("cd0", "cd2") if k in wing}
    if polar:
        wm = dataclasses.replace(wm, aero=dataclasses.replace(
            wm.aero, surfaces=tuple(dataclasses.replace(s, **polar) for s in wm.aero.surfaces)))
    unsteady = r.text(wing, key, "unsteady", wm.aero.unsteady, choices=UNSTEADY_MODELS)
    wm = dataclasses.replace(wm, aero=dataclasses.replace(wm.aero, unsteady=unsteady, gust=None), gravity=np.zeros(3),
                             loads=())
    return wm, unsteady

def _read_extended(path: Path, _seen: tuple = ()) -> dict:
    """The aircraft file's tables, on top of those of the aircraft its ``extends`` names (a folder with an
    ``aircraft.toml``, or the file, relative to this one): tables merge key by key, this file's values
    win. The base's ``model`` files stay relative to the base's folder. One aircraft is then defined
    once and a variant (another wing formulation, mesh or polar) states only what differs."""
    data = read_toml(path)
    if not isinstance(data, dict) or "extends" not in data:
        return data
    r = TableReader(str(path))
    name = r.text(data, "", "extends")
    base = path.parent / name
    if base.is_dir():
        base = base / "aircraft.toml"
    if not base.is_file():
        r.fail("extends", "an aircraft folder holding aircraft.toml, or an aircraft file, relative to this file",
               name, has_got=True)
    here = path.resolve()
    if base.resolve() in _seen + (here,):
        r.fail("extends", "an aircraft that does not extend this one (a cycle)", name, has_got=True)
    merged = _read_extended(base, _seen + (here,))
    for part in ("wing", "fuselage"):
        table = merged.get(part)
        for key in ("model", "structure"):
            if isinstance(table, dict) and isinstance(table.get(key), str):
                table = merged[part] = {**table, key: str(base.resolve().parent / table[key])}
    fus = data.get("fuselage")
    if isinstance(fus, dict) and ("model" in fus or "structure" in fus) and isinstance(merged.get("fuselage"), dict):
        # the variant's fuselage source replaces the base's (a beam model or an FE substructure file)
        merged["fuselage"] = {k: v for k, v in merged["fuselage"].items() if k not in ("model", "structure")}
    return _merge_tables(merged, {k: v for k, v in data.items() if k != "extends"})


def _merge_tables(base: dict, over: dict) -> dict:
    """``base`` with ``over`` on top: tables merged recursively, anything else replaced."""
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge_tables(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _part_model(r: TableReader, table: dict, key: str, aircraft_path: Path):
    """(path, model) of the ``model`` file a part's table names, next to the aircraft file."""
    file = aircraft_path.parent / r.text(table, key, "model")
    if not file.is_file():
        r.fail(f"{key}.model", f"a {key} model file next to the aircraft file ({file} does not exist)")
    return file, load_model(file)


#: the inertia about the CG of the fuselage model's translational mass against the aircraft's bodies and
#: surfaces: within this fraction of the latter's largest principal inertia. Both describe the same line masses,
#: the aircraft's by points (20 a body, a surface's strips), the model by its mass matrix: 0.15 % apart on the
#: T-tail HALE. The model's rotary inertia (its rotational dofs' mass) is its own: JSBSim's points leave it out
FUSELAGE_INERTIA_TOLERANCE = 0.01


def _check_fuselage_mass(spec: FuselageSpec, bodies, surfaces, source, key):
    """The fuselage model's mass, first moment and inertia must be those of the aircraft's bodies and surfaces
    (JSBSim carries the latter): one mass distribution, two descriptions. Its rigid-body mass R^T M R gives
    them (R: :func:`~flexflight.model.rigid_body_fields`); mass and first moment to 1e-6, the
    inertia about the CG of its translational mass (M on the translations) to
    :data:`FUSELAGE_INERTIA_TOLERANCE`."""
    st = spec.structure
    rigid = rigid_body_fields(st.nodes)
    m6 = rigid.T @ st.mass @ rigid
    mass = m6[0, 0]
    first = np.array([m6[1, 5], m6[2, 3], m6[0, 4]])  # m x_cg from the force-rotation coupling
    items = structure_points(bodies, surfaces)
    ref_mass = sum(m for m, _ in items)
    ref_first = sum((m * x for m, x in items), np.zeros(3))
    size = max(1.0, float(np.abs(st.nodes).max()))
    if abs(mass - ref_mass) > 1e-6 * max(ref_mass, 1e-9) or np.linalg.norm(first - ref_first) > 1e-6 * ref_mass * size:
        raise InputError(source, key, f"the fuselage model's mass {mass:.6g} kg with first moment "
                         f"{np.round(first, 6).tolist()} kg m equal to the aircraft's bodies and surfaces "
                         f"({ref_mass:.6g} kg, {np.round(ref_first, 6).tolist()} kg m)")
    cg = ref_first / ref_mass
    ref_inertia = sum((m * ((x - cg) @ (x - cg) * np.eye(3) - np.outer(x - cg, x - cg)) for m, x in items),
                      np.zeros((3, 3)))
    shift = rigid_body_fields(st.nodes, about=cg)
    trans = np.zeros(st.n_dof, dtype=bool)
    trans[np.arange(st.n_dof) % 6 < 3] = True
    inertia = (shift[trans].T @ st.mass[np.ix_(trans, trans)] @ shift[trans])[3:, 3:]
    scale = float(np.linalg.eigvalsh(ref_inertia).max())
    worst = float(np.abs(inertia - ref_inertia).max())
    if worst > FUSELAGE_INERTIA_TOLERANCE * scale:
        raise InputError(source, key, f"the inertia about the CG of the fuselage model's translational mass {np.round(inertia, 4).tolist()} "
                         f"kg m^2 within {FUSELAGE_INERTIA_TOLERANCE:g} of the largest principal inertia "
                         f"({scale:.6g} kg m^2) of the aircraft's bodies and surfaces "
                         f"({np.round(ref_inertia, 4).tolist()} kg m^2; largest difference {worst:.4g})")



def wing_node_count(aircraft: Aircraft) -> int:
    return sum(undeformed_beam(wm).n_nodes for _, wm in aircraft.wing_models())


#: the i-beam systems of the last few wing models, by content (:func:`undeformed_beam`)
_BEAMS = ContentMemo(16)


def undeformed_beam(model: Model) -> IBeamSystem:
    """The i-beam system of ``model`` for its nodes' undeformed geometry and masses — read, never driven: the
    aircraft's mass properties and point masses read it several times a run (4 ms to build). Remembered per model
    content."""
    return _BEAMS.get(model, lambda: IBeamSystem(model))


__all__ = ["Aircraft", "RigidSurface", "load_aircraft", "mirror_wing", "rigid_aero", "surface_controls"]
