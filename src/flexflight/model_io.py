"""Read a :class:`flexflight.model.Model` from a TOML file.

The file format is documented in ``docs/model-format.md``. Every problem with
the input raises exactly one :class:`flexflight.errors.InputError` naming the
file, the dotted key (e.g. ``members.bend.section``) and what was expected.

Public functions
----------------
load_model(path)
    Parse a TOML file and build the model.
model_from_dict(data, source)
    Build the model from an already-parsed TOML document.
member_start_tangent(start, end, arc_center)
    Unit tangent of a member at its start point (straight or circular arc).
"""

from __future__ import annotations

import math

import numpy as np


from flexflight.tables import Checks, is_number, join, read_toml
from flexflight.model import (
    DEFAULT_FORMULATION,
    SECTION_DIRECTIONS,
    STATIC_SOLVERS,
    AERO_MODELS,
    STALL_MODELS,
    UNSTEADY_MODELS,
    AeroModel,
    LeishmanBeddoes,
    AeroSurface,
    FORMULATION_CODES,
    LOAD_KINDS,
    SUPPORT_KINDS,
    HarmonicMotion,
    Load,
    Member,
    Model,
    MountedEngine,
    PointMass,
    Section,
    StaticOptions,
    SubstructureOptions,
    Support,
)

__all__ = ["load_model", "model_from_dict", "member_start_tangent"]

#: Smallest angle [rad] accepted between a member's orientation vector and its
#: start tangent, and between the radii to the two ends of an arc (and pi minus it).
ANGLE_TOLERANCE = 1e-6
#: Relative tolerance on the equality of the two radii of an arc.
RADIUS_TOLERANCE = 1e-6
#: The most elements a model may have, all members together: a mistyped count fails before any work (statics and
#: dynamics run in seconds at this size; the dense eigenproblems of i- and s-beam modes need gigabytes well below
#: it, docs/model-format.md)
MAX_ELEMENTS = 2000

_TOP_KEYS = ("title", "description", "gravity", "points", "sections", "members", "supports", "loads",
             "substructure", "static", "aero", "masses",
             "engines")
_AERO_KEYS = ("density", "unsteady", "peters_states", "speed", "root_angle_deg", "flutter_speeds", "gust",
              "controls_deg", "surfaces", "model", "vlm", "stall", "leishman_beddoes", "viscosity")
_VLM_KEYS = ("chord_panels", "mirror_y")
#: [aero.leishman_beddoes]: key -> (the LeishmanBeddoes field, whether the key is in degrees)
_LB_KEYS = {"alpha1_deg": ("alpha1", True), "s1_deg": ("s1", True), "s2_deg": ("s2", True), "k0": ("k0", False),
            "k1": ("k1", False), "k2": ("k2", False), "t_p": ("t_p", False), "t_f": ("t_f", False),
            "t_v": ("t_v", False), "t_vl": ("t_vl", False), "cn1": ("cn1", False), "eta": ("eta", False)}
_LB_POSITIVE = ("alpha1_deg", "s1_deg", "s2_deg", "t_p", "t_f", "t_v", "t_vl", "cn1")
_SURFACE_KEYS = ("members", "chord", "elastic_axis", "aerodynamic_centre", "chord_direction", "lift_direction",
                 "cl0", "cl_alpha", "cd0", "cd2", "cm0", "alpha_stall_deg", "flap", "flap_hinge", "cl_delta",
                 "cm_delta", "polar")
_SUBSTRUCTURE_KEYS = ("modes", "load_vectors", "structure")
_STATIC_KEYS = ("solver",)
_SHORTHAND_KEYS = ("EA", "GA2", "GA3", "GJ", "EI2", "EI3")
_SECTION_KEYS = _SHORTHAND_KEYS + ("stiffness", "compliance", "mass_per_length", "inertia", "cg_offset")
_MEMBER_KEYS = (
    "start", "end", "section", "elements", "nodes_per_element", "formulation",
    "orientation", "arc_center", "twist_deg",
)
_SUPPORT_KEYS = ("point", "type", "displacement", "rotation", "motion")
_PRESCRIBED_ONLY_KEYS = ("displacement", "rotation", "motion")
_MOTION_KEYS = ("frequency_hz", "translation_amplitude", "rotation_amplitude", "phase_deg")
_LOAD_KEYS = ("type", "point", "member", "value", "follower")
_MASS_KEYS = ("point", "mass", "offset", "inertia")
_ENGINE_KEYS = ("point", "max_thrust", "direction", "offset")
_POINT_LOADS = ("point_force", "point_moment")
_DISTRIBUTED_LOADS = ("distributed_force", "distributed_moment")
_LOAD_UNITS = {
    "point_force": "N",
    "point_moment": "N m",
    "distributed_force": "N/m",
    "distributed_moment": "N m/m",
}


# --------------------------------------------------------------------------- geometry


def member_start_tangent(start, end, arc_center=None) -> np.ndarray:
    """Unit tangent at the start of a member.

    For a straight member (``arc_center`` None) this is (end - start)/|end - start|.
    For a circular arc about ``arc_center`` (the shorter arc from start to end)
    it is the unit vector in the plane of (start - c, end - c), perpendicular to
    (start - c) and pointing toward the end.

    Raises ``ValueError`` for degenerate geometry (coincident ends, zero radius,
    or start and end collinear with the centre).
    """
    p0 = np.asarray(start, dtype=float)
    p1 = np.asarray(end, dtype=float)
    if arc_center is None:
        d = p1 - p0
        n = np.linalg.norm(d)
        if not n > 0.0:
            raise ValueError("start and end coincide")
        return d / n
    c = np.asarray(arc_center, dtype=float)
    a, b = p0 - c, p1 - c
    ra, rb = np.linalg.norm(a), np.linalg.norm(b)
    if not (ra > 0.0 and rb > 0.0):
        raise ValueError("arc radius is zero")
    ahat = a / ra
    perp = b - np.dot(b, ahat) * ahat
    angle = math.atan2(np.linalg.norm(np.cross(ahat, b / rb)), float(np.dot(ahat, b / rb)))
    if angle <= ANGLE_TOLERANCE or angle >= math.pi - ANGLE_TOLERANCE:
        raise ValueError("start and end are collinear with the arc centre")
    return perp / np.linalg.norm(perp)


def _angle_between(u: np.ndarray, v: np.ndarray) -> float:
    """Angle in [0, pi] between two nonzero vectors."""
    return math.atan2(float(np.linalg.norm(np.cross(u, v))), float(np.dot(u, v)))


# --------------------------------------------------------------------------- reading


def load_model(path) -> Model:
    """Read and validate a model from the TOML file at ``path``.

    ``Model.source`` is ``str(path)``. Raises :class:`InputError` for a missing
    or unreadable file (key ``<file>``), a TOML syntax error (key ``<toml>``) or
    any schema violation.
    """
    return model_from_dict(read_toml(path), str(path))


def model_from_dict(data: dict, source: str) -> Model:
    """Validate a parsed TOML document and build the :class:`Model`.

    ``source`` names the origin in error messages and becomes ``Model.source``.
    """
    return _Reader(source).model(data)


class _Reader(Checks):
    """A model file's tables (:func:`model_from_dict`)."""

    # ----------------------------------------------------------------- document

    def model(self, data) -> Model:
        data = self.table(data, "<toml>", "a TOML document (a table at the top level)")
        self.check_keys(data, "", _TOP_KEYS)

        for k in ("title", "description"):
            if k in data:
                self.string(data[k], k)
        gravity = self.vector(data["gravity"], "gravity", "m/s^2") if "gravity" in data else np.zeros(3)

        substructure = self.substructure(data["substructure"]) if "substructure" in data else SubstructureOptions()
        fe = substructure.structure
        points = self.points(self.require(data, "", "points", "a table [points] of at least 2 named points"))
        host_points = set()
        if fe is not None:  # the linear structure's named points join the model's
            host_points = set(fe.structure.points)
            for name, node in fe.structure.points.items():
                x = fe.structure.nodes[node]
                if name in points and np.linalg.norm(points[name] - x) > 1e-9 * max(1.0, float(np.abs(x).max())):
                    self.fail(join("points", name), f"the position of the point {name!r} of the linear structure "
                              f"{fe.source}, {_fmt(x)}, or another name", _fmt(points[name]), has_got=True)
                points[name] = x
        sections = self.sections(self.require(data, "", "sections", "a table [sections] of at least 1 section"))
        members = self.members(
            self.require(data, "", "members", "a table [members] of at least 1 member"), points, sections
        )
        if fe is not None:
            for m in members:
                if m.formulation not in ("i", "s"):
                    self.fail(join("members", m.name, "formulation"), "'i' or 's': with substructure.structure the "
                              f"host is the linear structure of {fe.source} and the members are its branches",
                              m.formulation, has_got=True)

        used = {m.start for m in members} | {m.end for m in members} | host_points
        for name in points:
            if name not in used:
                self.fail(join("points", name), "a point that is the start or end of at least one member "
                          "(this point is on no member)")

        supports = self.supports(data.get("supports", {}), points) if "supports" in data else ()
        targets = [m.name for m in members] + (list(fe.structure.lines) if fe is not None else [])
        loads = self.loads(data.get("loads", {}), points, targets) if "loads" in data else ()

        masses = self.masses(data["masses"], points) if "masses" in data else ()
        if masses and fe is not None:
            self.fail("masses", "no [masses] with substructure.structure (the linear structure's own mass matrix "
                      "holds its masses)")
        engines = self.engines(data["engines"], points) if "engines" in data else ()
        if engines and fe is not None:
            self.fail("engines", "no [engines] with substructure.structure (engines ride on beam points)")
        static = self.static(data["static"]) if "static" in data else StaticOptions()
        aero = self.aero(data["aero"], members) if "aero" in data else None

        return Model(
            points=points,
            sections=sections,
            members=tuple(members),
            supports=tuple(supports),
            loads=tuple(loads),
            masses=tuple(masses),
            engines=tuple(engines),
            gravity=gravity,
            substructure=substructure,
            static=static,
            aero=aero,
            source=self.source,
        )

    # ----------------------------------------------------------------- substructure

    def substructure(self, value) -> SubstructureOptions:
        t = self.table(value, "substructure", "a table [substructure]")
        self.check_keys(t, "substructure", _SUBSTRUCTURE_KEYS)
        opts = {}
        if "modes" in t:
            opts["modes"] = self.integer(t["modes"], "substructure.modes", "a whole number of modes >= 0")
            if opts["modes"] < 0:
                self.fail("substructure.modes", "a whole number of modes >= 0", opts["modes"], has_got=True)
        if "load_vectors" in t:
            opts["load_vectors"] = self.boolean(t["load_vectors"], "substructure.load_vectors")
        if "structure" in t:
            from pathlib import Path

            from flexflight.fe_io import read_structure

            name = self.string(t["structure"], "substructure.structure", "the name of an FE substructure file")
            file = Path(self.source).parent / name
            if not file.is_file():
                self.fail("substructure.structure", f"an FE substructure file next to the model file ({file} "
                          "does not exist)")
            opts["structure"] = read_structure(file)
        return SubstructureOptions(**opts)

    # ----------------------------------------------------------------- statics

    def static(self, value) -> StaticOptions:
        t = self.table(value, "static", "a table [static]")
        self.check_keys(t, "static", _STATIC_KEYS)
        opts = {}
        if "solver" in t:
            expected = f"one of {', '.join(map(repr, STATIC_SOLVERS))}"
            opts["solver"] = self.string(t["solver"], "static.solver", expected)
            if opts["solver"] not in STATIC_SOLVERS:
                self.fail("static.solver", expected, t["solver"], has_got=True)
        return StaticOptions(**opts)

    # ----------------------------------------------------------------- aerodynamics

    def aero(self, value, members: list[Member]) -> AeroModel:
        t = self.table(value, "aero", "a table [aero]")
        self.check_keys(t, "aero", _AERO_KEYS)
        opts = {}
        if "viscosity" in t:
            opts["viscosity"] = self.number(t["viscosity"], "aero.viscosity", "a positive dynamic viscosity in Pa s")
            if not opts["viscosity"] > 0:
                self.fail("aero.viscosity", "a positive dynamic viscosity in Pa s", t["viscosity"], has_got=True)
        for k in ("density", "speed"):
            if k in t:
                opts[k] = self.number(t[k], join("aero", k), "a number >= 0")
                if opts[k] < 0 or (k == "density" and opts[k] == 0):
                    self.fail(join("aero", k), "a positive number" if k == "density" else "a number >= 0",
                              t[k], has_got=True)
        if "unsteady" in t:
            expected = f"one of {', '.join(map(repr, UNSTEADY_MODELS))}"
            opts["unsteady"] = self.string(t["unsteady"], "aero.unsteady", expected)
            if opts["unsteady"] not in UNSTEADY_MODELS:
                self.fail("aero.unsteady", expected, t["unsteady"], has_got=True)
        if "model" in t:
            expected = f"one of {', '.join(map(repr, AERO_MODELS))}"
            opts["model"] = self.string(t["model"], "aero.model", expected)
            if opts["model"] not in AERO_MODELS:
                self.fail("aero.model", expected, t["model"], has_got=True)
        if "stall" in t:
            expected = f"one of {', '.join(map(repr, STALL_MODELS))}"
            opts["stall"] = self.string(t["stall"], "aero.stall", expected)
            if opts["stall"] not in STALL_MODELS:
                self.fail("aero.stall", expected, t["stall"], has_got=True)
        if "leishman_beddoes" in t:
            v = self.table(t["leishman_beddoes"], "aero.leishman_beddoes", "a table [aero.leishman_beddoes]")
            self.check_keys(v, "aero.leishman_beddoes", tuple(_LB_KEYS))
            lb = {}
            for k, (name, deg) in _LB_KEYS.items():
                if k in v:
                    key = join("aero.leishman_beddoes", k)
                    expected = ("a positive number" if k in _LB_POSITIVE else "a finite number") + (
                        " in degrees" if deg else "")
                    x = self.number(v[k], key, expected)
                    if k in _LB_POSITIVE and not x > 0:
                        self.fail(key, expected, v[k], has_got=True)
                    lb[name] = math.radians(x) if deg else x
            opts["leishman_beddoes"] = LeishmanBeddoes(**lb)
        if "vlm" in t:
            v = self.table(t["vlm"], "aero.vlm", "a table [aero.vlm]")
            self.check_keys(v, "aero.vlm", _VLM_KEYS)
            if "chord_panels" in v:
                expected = "a whole number of chordwise panels from 1 to 20"
                n = self.integer(v["chord_panels"], "aero.vlm.chord_panels", expected)
                if not 1 <= n <= 20:
                    self.fail("aero.vlm.chord_panels", expected, n, has_got=True)
                opts["vlm_chord_panels"] = n
            if "mirror_y" in v:
                opts["vlm_mirror_y"] = self.number(v["mirror_y"], "aero.vlm.mirror_y",
                                                   "a finite number: the y [m] of the symmetry plane")
        if "peters_states" in t:
            expected = "a whole number of inflow states from 2 to 10 (the expansion loses accuracy beyond)"
            n = self.integer(t["peters_states"], "aero.peters_states", expected)
            if not 2 <= n <= 10:
                self.fail("aero.peters_states", expected, n, has_got=True)
            opts["peters_states"] = n
        if "root_angle_deg" in t:
            opts["root_angle"] = math.radians(self.number(t["root_angle_deg"], "aero.root_angle_deg",
                                                          "a finite number in degrees"))
        if "flutter_speeds" in t:
            expected = "[first, last, count]: speeds 0 <= first < last in m/s and a count >= 2"
            v = t["flutter_speeds"]
            if not (isinstance(v, list) and len(v) == 3 and all(is_number(x) for x in v)
                    and float(v[2]).is_integer() and 0 <= v[0] < v[1] and v[2] >= 2):
                self.fail("aero.flutter_speeds", expected, v, has_got=True)
            opts["flutter_speeds"] = (float(v[0]), float(v[1]), int(v[2]))
        if "gust" in t:
            from flexflight.aero.gust_io import gust_from_dict

            opts["gust"] = gust_from_dict(self.table(t["gust"], "aero.gust", "a table [aero.gust]"),
                                          self.source, "aero.gust")
        surf_table = self.table(self.require(t, "aero", "surfaces", "a table [aero.surfaces] of lifting surfaces"),
                                "aero.surfaces", "a table of surfaces, [aero.surfaces.NAME]")
        names = {m.name for m in members}
        surfaces, flaps, used = [], set(), {}
        for name, sv in self.names(surf_table, "aero.surfaces"):
            surf = self.surface(name, sv, names)
            for m in surf.members:
                if m in used:
                    self.fail(join("aero.surfaces", name, "members"),
                              f"members on no other surface ({m!r} is on {used[m]!r})")
                used[m] = name
            surfaces.append(surf)
            if surf.flap:
                flaps.add(surf.flap)
        if not surfaces:
            self.fail("aero.surfaces", "at least one surface [aero.surfaces.NAME]")
        if opts.get("stall") == "leishman_beddoes":
            for surf in surfaces:
                if surf.polar is not None:
                    self.fail(join("aero.surfaces", surf.name, "polar"), "no polar table with [aero] stall = "
                              "'leishman_beddoes' (its static curve is the [aero.leishman_beddoes] fit on the "
                              "surface's cl_alpha and cl0)")
        if "controls_deg" in t:
            ct = self.table(t["controls_deg"], "aero.controls_deg", "a table of flap deflections in degrees")
            controls = {}
            for cname, cv in ct.items():
                kk = join("aero.controls_deg", cname)
                if cname not in flaps:
                    self.fail(kk, f"the name of a flap of a surface ({', '.join(sorted(flaps)) or 'none defined'})",
                              cname, has_got=True)
                controls[cname] = math.radians(self.number(cv, kk, "a finite number in degrees"))
            opts["controls"] = controls
        return AeroModel(surfaces=tuple(surfaces), **opts)

    def surface(self, name: str, value, member_names: set) -> AeroSurface:
        key = join("aero.surfaces", name)
        t = self.table(value, key, f"a table [{key}]")
        self.check_keys(t, key, _SURFACE_KEYS)
        kk = join(key, "members")
        mv = self.require(t, key, "members", "a list of member names")
        if not (isinstance(mv, list) and mv and all(isinstance(m, str) for m in mv)):
            self.fail(kk, "a non-empty list of member names", mv, has_got=True)
        for m in mv:
            if m not in member_names:
                self.fail(kk, f"names of members in [members] ({', '.join(sorted(member_names))})", m, has_got=True)
        opts = {}
        kk = join(key, "chord")
        opts["chord"] = self.number(self.require(t, key, "chord", "the chord in m"), kk, "a positive chord in m")
        if opts["chord"] <= 0:
            self.fail(kk, "a positive chord in m", t["chord"], has_got=True)
        for k in ("elastic_axis", "aerodynamic_centre", "flap_hinge"):
            if k in t:
                opts[k] = self.number(t[k], join(key, k), "a chord fraction from the leading edge, 0..1")
                if not 0.0 <= opts[k] <= 1.0 or (k == "flap_hinge" and opts[k] in (0.0, 1.0)):
                    self.fail(join(key, k), "a chord fraction from the leading edge, 0..1 (a hinge strictly inside)",
                              t[k], has_got=True)
        for k in ("chord_direction", "lift_direction"):
            if k in t:
                expected = f"one of {', '.join(map(repr, SECTION_DIRECTIONS))}"
                opts[k] = self.string(t[k], join(key, k), expected)
                if opts[k] not in SECTION_DIRECTIONS:
                    self.fail(join(key, k), expected, t[k], has_got=True)
        if opts.get("chord_direction", "+x2")[1:] == opts.get("lift_direction", "+x3")[1:]:
            self.fail(join(key, "lift_direction"), "a section axis other than the chord direction's")
        for k in ("cl0", "cl_alpha", "cd0", "cd2", "cm0", "cl_delta", "cm_delta"):
            if k in t:
                opts[k] = self.number(t[k], join(key, k), "a finite number (per radian for slopes)")
        if "alpha_stall_deg" in t:
            a = self.number(t["alpha_stall_deg"], join(key, "alpha_stall_deg"), "a stall angle in degrees, 0..45")
            if not 0 < a <= 45:
                self.fail(join(key, "alpha_stall_deg"), "a stall angle in degrees, 0..45", a, has_got=True)
            opts["alpha_stall"] = math.radians(a)
        if "polar" in t:
            from pathlib import Path

            from flexflight.polar_io import read_polar

            kk = join(key, "polar")
            fname = self.string(t["polar"], kk, "the name of a polar file (docs/model-format.md#polar-files)")
            file = Path(self.source).parent / fname
            if not file.is_file():
                self.fail(kk, f"a polar file next to the model file ({file} does not exist)", fname, has_got=True)
            given = [k for k in ("cl0", "cl_alpha", "cd0", "cd2", "cm0", "alpha_stall_deg") if k in t]
            if given:
                self.fail(join(key, given[0]), "no linear-polar or stall key beside a polar table (the table gives "
                          "cl, cd and cm)")
            opts["polar"] = read_polar(file)
        if "flap" in t:
            opts["flap"] = self.string(t["flap"], join(key, "flap"), "the name of the flap's control")
            if "flap_hinge" not in opts and "cl_delta" not in opts:
                self.fail(join(key, "flap_hinge"), "a hinge position (chord fraction) or cl_delta for the flap")
        return AeroSurface(name=name, members=tuple(mv), **opts)

    def names(self, table: dict, key: str):
        for name, value in table.items():
            if not name:
                self.fail(key, "non-empty names", name, has_got=True)
            yield name, value

    # ----------------------------------------------------------------- points

    def points(self, value) -> dict[str, np.ndarray]:
        table = self.table(value, "points", "a table of named points: name = [x, y, z] in m")
        if len(table) < 2:
            self.fail("points", "at least 2 points", f"{len(table)} point(s)", has_got=True)
        return {name: self.vector(v, join("points", name), "m") for name, v in self.names(table, "points")}

    # ----------------------------------------------------------------- sections

    def sections(self, value) -> dict[str, Section]:
        table = self.table(value, "sections", "a table of sections, [sections.NAME]")
        if len(table) < 1:
            self.fail("sections", "at least 1 section", "an empty table", has_got=True)
        return {name: self.section(name, v) for name, v in self.names(table, "sections")}

    def section(self, name: str, value) -> Section:
        key = join("sections", name)
        t = self.table(value, key, f"a table [{key}]")
        self.check_keys(t, key, _SECTION_KEYS)

        given_short = [k for k in _SHORTHAND_KEYS if k in t]
        forms = (["EA, GA2, GA3, GJ, EI2, EI3"] if given_short else []) + [
            k for k in ("stiffness", "compliance") if k in t
        ]
        if len(forms) != 1:
            self.fail(
                key,
                "exactly one of: all six of EA, GA2, GA3, GJ, EI2, EI3; stiffness (6x6); compliance (6x6)",
                "none" if not forms else " and ".join(forms),
                has_got=True,
            )

        if given_short:
            units = ("N", "N", "N", "N m^2", "N m^2", "N m^2")
            diag = []
            for k, unit in zip(_SHORTHAND_KEYS, units):
                kk = join(key, k)
                if k not in t:
                    self.fail(kk, f"a positive number in {unit} (all six of EA, GA2, GA3, GJ, EI2, EI3 "
                                  "are required for the diagonal form)")
                x = self.number(t[k], kk, f"a positive number in {unit}")
                if not x > 0.0:
                    self.fail(kk, f"a positive number in {unit}", t[k], has_got=True)
                diag.append(x)
            stiffness = np.diag(diag)
        elif "stiffness" in t:
            kk = join(key, "stiffness")
            m = self.matrix(t["stiffness"], kk, 6, "N, N m, N m^2")
            stiffness = self.symmetric(m, kk, "6x6 stiffness matrix")
            self.positive_definite(stiffness, kk, "6x6 stiffness matrix")
        else:
            kk = join(key, "compliance")
            m = self.matrix(t["compliance"], kk, 6, "1/N, 1/(N m), 1/(N m^2)")
            compliance = self.symmetric(m, kk, "6x6 compliance matrix")
            self.positive_definite(compliance, kk, "6x6 compliance matrix")
            stiffness = np.linalg.inv(compliance)
            stiffness = 0.5 * (stiffness + stiffness.T)

        mass = 0.0
        if "mass_per_length" in t:
            kk = join(key, "mass_per_length")
            mass = self.number(t["mass_per_length"], kk, "a number >= 0 in kg/m")
            if mass < 0.0:
                self.fail(kk, "a number >= 0 in kg/m", t["mass_per_length"], has_got=True)

        inertia = np.zeros((3, 3))
        if "inertia" in t:
            inertia = self.inertia(t["inertia"], join(key, "inertia"))

        cg = np.zeros(3)
        if "cg_offset" in t:
            kk = join(key, "cg_offset")
            cg = self.vector(t["cg_offset"], kk, "m")
            if cg[0] != 0.0:
                self.fail(kk, "a first (x1, along the beam) component of 0: the offset lies in the "
                              "section plane", t["cg_offset"], has_got=True)

        return Section(name=name, stiffness=stiffness, mass_per_length=mass, inertia=inertia, cg_offset=cg)

    def inertia(self, value, key: str, unit: str = "kg m") -> np.ndarray:
        expected = f"3 numbers >= 0 (diagonal) or a 3x3 symmetric positive semi-definite array, in {unit}"
        if isinstance(value, np.ndarray):
            value = value.tolist()
        if isinstance(value, (list, tuple)) and len(value) == 3 and all(
            not isinstance(v, (list, tuple)) for v in value
        ):
            d = self.vector(value, key, unit)
            if np.any(d < 0.0):
                self.fail(key, expected, value, has_got=True)
            return np.diag(d)
        if not (isinstance(value, (list, tuple)) and len(value) == 3):
            self.fail(key, expected, value, has_got=True)
        m = self.matrix(value, key, 3, unit)
        m = self.symmetric(m, key, "3x3 inertia matrix")
        eig = np.linalg.eigvalsh(m)
        scale = float(np.max(np.abs(m)))
        if eig.min() < -1e-12 * scale:
            self.fail(key, f"a positive semi-definite 3x3 inertia matrix in {unit} (its smallest eigenvalue "
                           f"is {eig.min():.6g})")
        return m

    # ----------------------------------------------------------------- members

    def members(self, value, points: dict, sections: dict) -> list[Member]:
        table = self.table(value, "members", "a table of members, [members.NAME]")
        if len(table) < 1:
            self.fail("members", "at least 1 member", "an empty table", has_got=True)
        members, total = [], 0
        for name, v in self.names(table, "members"):
            m = self.member(name, v, points, sections)
            total += m.elements
            if total > MAX_ELEMENTS:
                self.fail(join("members", name, "elements"), f"at most {MAX_ELEMENTS} elements in a model, all "
                          f"members together (this member brings the total to {total})", m.elements, has_got=True)
            members.append(m)
        return members

    def point_ref(self, t: dict, key: str, name: str, points: dict) -> str:
        kk = join(key, name)
        p = self.string(self.require(t, key, name, "the name of a point"), kk, "the name of a point")
        if p not in points:
            self.fail(kk, f"the name of a point in [points] ({', '.join(points)})", p, has_got=True)
        return p

    def member(self, name: str, value, points: dict, sections: dict) -> Member:
        key = join("members", name)
        t = self.table(value, key, f"a table [{key}]")
        self.check_keys(t, key, _MEMBER_KEYS)

        start = self.point_ref(t, key, "start", points)
        end = self.point_ref(t, key, "end", points)
        if end == start:
            self.fail(join(key, "end"), "a point different from start", end, has_got=True)

        kk = join(key, "section")
        sec = self.string(self.require(t, key, "section", "the name of a section"), kk, "the name of a section")
        if sec not in sections:
            self.fail(kk, f"the name of a section in [sections] ({', '.join(sections)})", sec, has_got=True)

        kk = join(key, "elements")
        expected = f"an integer 1..{MAX_ELEMENTS}"
        elements = self.integer(self.require(t, key, "elements", expected), kk, expected)
        if not 1 <= elements <= MAX_ELEMENTS:
            self.fail(kk, expected, t["elements"], has_got=True)

        npe = 2
        if "nodes_per_element" in t:
            kk = join(key, "nodes_per_element")
            npe = self.integer(t["nodes_per_element"], kk, "the integer 2 or 3")
            if npe not in (2, 3):
                self.fail(kk, "the integer 2 or 3", t["nodes_per_element"], has_got=True)

        formulation = DEFAULT_FORMULATION
        if "formulation" in t:
            kk = join(key, "formulation")
            expected = f"one of the formulation codes {', '.join(map(repr, FORMULATION_CODES))}"
            formulation = self.string(t["formulation"], kk, expected)
            if formulation not in FORMULATION_CODES:
                self.fail(kk, expected, formulation, has_got=True)

        p0, p1 = points[start], points[end]
        scale = max(1.0, float(np.max(np.abs(p0))), float(np.max(np.abs(p1))))
        if np.linalg.norm(p1 - p0) <= 1e-12 * scale:
            self.fail(join(key, "end"), f"a point at a different position from start {start!r} "
                                         f"({end!r} is at the same position)")

        center = None
        if "arc_center" in t:
            kk = join(key, "arc_center")
            center = self.vector(t["arc_center"], kk, "m")
            ra, rb = np.linalg.norm(p0 - center), np.linalg.norm(p1 - center)
            if not ra > 0.0:
                self.fail(kk, "an arc centre away from the start point (radius > 0)", t["arc_center"], has_got=True)
            if abs(ra - rb) > RADIUS_TOLERANCE * max(ra, rb):
                self.fail(kk, f"a centre equidistant from start and end (relative tolerance {RADIUS_TOLERANCE:g}; "
                              f"radius is {ra:.9g} m to start, {rb:.9g} m to end)")
            angle = _angle_between(p0 - center, p1 - center)
            if angle <= ANGLE_TOLERANCE or angle >= math.pi - ANGLE_TOLERANCE:
                self.fail(kk, "a centre not collinear with start and end (arc angle strictly between "
                              f"0 and 180 degrees; found {math.degrees(angle):.9g} degrees)")

        kk = join(key, "orientation")
        orientation = self.vector(
            self.require(t, key, "orientation", "3 numbers: a reference vector for the section x2 axis"), kk
        )
        if not np.linalg.norm(orientation) > 0.0:
            self.fail(kk, "a nonzero vector", t["orientation"], has_got=True)
        tangent = member_start_tangent(p0, p1, center)
        angle = _angle_between(orientation, tangent)
        if min(angle, math.pi - angle) <= ANGLE_TOLERANCE:
            self.fail(kk, f"a vector not parallel to the member's start tangent {_fmt(tangent)}",
                      t["orientation"], has_got=True)

        twist = 0.0
        if "twist_deg" in t:
            twist = math.radians(self.number(t["twist_deg"], join(key, "twist_deg"), "a finite number in degrees"))

        return Member(
            name=name, start=start, end=end, section=sec, elements=elements, nodes_per_element=npe,
            formulation=formulation, orientation=orientation, arc_center=center, twist=twist,
        )

    # ----------------------------------------------------------------- supports

    def supports(self, value, points: dict) -> list[Support]:
        table = self.table(value, "supports", "a table of supports, [supports.NAME]")
        out: list[Support] = []
        seen: dict[str, str] = {}
        for name, v in self.names(table, "supports"):
            s = self.support(name, v, points)
            if s.point in seen:
                self.fail(join("supports", name, "point"),
                          f"a point without another support (supports.{seen[s.point]} is already at it)",
                          s.point, has_got=True)
            seen[s.point] = name
            out.append(s)
        return out

    def support(self, name: str, value, points: dict) -> Support:
        key = join("supports", name)
        t = self.table(value, key, f"a table [{key}]")
        self.check_keys(t, key, _SUPPORT_KEYS)
        point = self.point_ref(t, key, "point", points)
        kk = join(key, "type")
        expected = f"one of {', '.join(map(repr, SUPPORT_KINDS))}"
        kind = self.string(self.require(t, key, "type", expected), kk, expected)
        if kind not in SUPPORT_KINDS:
            self.fail(kk, expected, kind, has_got=True)

        disp, rot, motion = np.zeros(3), np.zeros(3), None
        if kind != "prescribed":
            for k in _PRESCRIBED_ONLY_KEYS:
                if k in t:
                    self.fail(join(key, k),
                              f"no {k!r} for a {kind!r} support ({', '.join(_PRESCRIBED_ONLY_KEYS)} are only "
                              f"allowed with type = 'prescribed'; allowed keys here: point, type)")
        else:
            if "displacement" in t:
                disp = self.vector(t["displacement"], join(key, "displacement"), "m")
            if "rotation" in t:
                rot = self.vector(t["rotation"], join(key, "rotation"), "rad (rotation vector)")
            if "motion" in t:
                motion = self.motion(t["motion"], join(key, "motion"))
        return Support(name=name, point=point, kind=kind, displacement=disp, rotation=rot, motion=motion)

    def motion(self, value, key: str) -> HarmonicMotion:
        t = self.table(value, key, f"a table [{key}]")
        self.check_keys(t, key, _MOTION_KEYS)
        kk = join(key, "frequency_hz")
        f = self.number(self.require(t, key, "frequency_hz", "a positive number in Hz"), kk, "a positive number in Hz")
        if not f > 0.0:
            self.fail(kk, "a positive number in Hz", t["frequency_hz"], has_got=True)
        ta = self.vector(t["translation_amplitude"], join(key, "translation_amplitude"), "m") \
            if "translation_amplitude" in t else np.zeros(3)
        ra = self.vector(t["rotation_amplitude"], join(key, "rotation_amplitude"), "rad") \
            if "rotation_amplitude" in t else np.zeros(3)
        phase = math.radians(self.number(t["phase_deg"], join(key, "phase_deg"), "a finite number in degrees")) \
            if "phase_deg" in t else 0.0
        return HarmonicMotion(frequency_hz=f, translation_amplitude=ta, rotation_amplitude=ra, phase=phase)

    # ----------------------------------------------------------------- loads

    def loads(self, value, points: dict, members: list[str]) -> list[Load]:
        table = self.table(value, "loads", "a table of loads, [loads.NAME]")
        return [self.load(name, v, points, members) for name, v in self.names(table, "loads")]

    def load(self, name: str, value, points: dict, members: list[str]) -> Load:
        key = join("loads", name)
        t = self.table(value, key, f"a table [{key}]")
        self.check_keys(t, key, _LOAD_KEYS)
        kk = join(key, "type")
        expected = f"one of {', '.join(map(repr, LOAD_KINDS))}"
        kind = self.string(self.require(t, key, "type", expected), kk, expected)
        if kind not in LOAD_KINDS:
            self.fail(kk, expected, kind, has_got=True)

        if kind in _POINT_LOADS:
            wanted, other = "point", "member"
        else:
            wanted, other = "member", "point"
        if other in t:
            self.fail(join(key, other),
                      f"no {other!r} for a {kind!r} load (it acts on a {wanted}; use {wanted!r})",
                      t[other], has_got=True)
        if wanted == "point":
            target = self.point_ref(t, key, "point", points)
        else:
            kk = join(key, "member")
            target = self.string(self.require(t, key, "member", "the name of a member"), kk, "the name of a member")
            if target not in members:
                self.fail(kk, f"the name of a member in [members] ({', '.join(members)})", target, has_got=True)

        val = self.vector(self.require(t, key, "value", f"3 numbers in {_LOAD_UNITS.get(kind, '')}"),
                          join(key, "value"), _LOAD_UNITS.get(kind, ""))
        follower = self.boolean(t["follower"], join(key, "follower")) if "follower" in t else False
        return Load(name=name, kind=kind, target=target, value=val, follower=follower)


    # ----------------------------------------------------------------- point masses

    def masses(self, value, points: dict) -> list[PointMass]:
        table = self.table(value, "masses", "a table of point masses, [masses.NAME]")
        return [self.mass(name, v, points) for name, v in self.names(table, "masses")]

    def mass(self, name: str, value, points: dict) -> PointMass:
        key = join("masses", name)
        t = self.table(value, key, f"a table [{key}]")
        self.check_keys(t, key, _MASS_KEYS)
        point = self.point_ref(t, key, "point", points)
        kk = join(key, "mass")
        m = self.number(self.require(t, key, "mass", "a mass > 0 in kg"), kk, "a mass > 0 in kg")
        if not m > 0.0:
            self.fail(kk, "a mass > 0 in kg", m, has_got=True)
        offset = self.vector(t["offset"], join(key, "offset"), "m") if "offset" in t else np.zeros(3)
        inertia = self.inertia(t["inertia"], join(key, "inertia"), "kg m^2") if "inertia" in t else np.zeros((3, 3))
        return PointMass(name=name, point=point, mass=m, offset=offset, inertia=inertia)

    # ----------------------------------------------------------------- engines

    def engines(self, value, points: dict) -> list[MountedEngine]:
        table = self.table(value, "engines", "a table of engines, [engines.NAME]")
        return [self.engine(name, v, points) for name, v in self.names(table, "engines")]

    def engine(self, name: str, value, points: dict) -> MountedEngine:
        key = join("engines", name)
        t = self.table(value, key, f"a table [{key}]")
        self.check_keys(t, key, _ENGINE_KEYS)
        point = self.point_ref(t, key, "point", points)
        kk = join(key, "max_thrust")
        thrust = self.number(self.require(t, key, "max_thrust", "a thrust >= 0 in N"), kk, "a thrust >= 0 in N")
        if not thrust >= 0.0:
            self.fail(kk, "a thrust >= 0 in N", thrust, has_got=True)
        kd = join(key, "direction")
        d = self.vector(self.require(t, key, "direction", "a thrust direction [x, y, z]"), kd, "")
        if not np.linalg.norm(d) > 0.0:
            self.fail(kd, "a nonzero thrust direction [x, y, z]", list(d), has_got=True)
        offset = self.vector(t["offset"], join(key, "offset"), "m") if "offset" in t else np.zeros(3)
        return MountedEngine(name=name, point=point, max_thrust=thrust, direction=d / np.linalg.norm(d),
                             offset=offset)


# --------------------------------------------------------------------------- helpers


def _fmt(v: np.ndarray) -> str:
    return "[" + ", ".join(f"{x:.6g}" for x in v) + "]"
