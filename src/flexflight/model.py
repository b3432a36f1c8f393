"""What a user defines: sections, points, members, supports, loads, gravity.

Frozen keyword-only dataclasses of numpy arrays, SI units throughout. No solver
code lives here; `flexflight.model_io` reads these objects from TOML files and
`flexflight.beams` turns them into discretisations.

Conventions
-----------
* Section axes: x1 along the beam reference line (tangent), x2 and x3 span the
  cross section. Strains are ordered (gamma_11, gamma_12, gamma_13, kappa_1,
  kappa_2, kappa_3), i.e. extension, two shears, torsion and two bendings, and
  stress resultants (F1, F2, F3, M1, M2, M3) in the same order.
* A member's local x2 axis is the part of its ``orientation`` vector normal to
  the tangent at the start of the member; x3 = x1 x x2.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

import numpy as np

#: Formulation codes a member may name. The mapping from code to implementation
#: lives in :mod:`flexflight.formulations`.
FORMULATION_CODES = ("d", "i", "s", "modal")

#: formulation of a member whose file does not name one: intrinsic beams, the paper's
#: recommendation for wings (geometrically nonlinear, quadratic, constant matrices)
DEFAULT_FORMULATION = "i"

#: static iterations of the s-beams: Newton with the consistent tangent, or the paper's fixed point on the
#: constant strain stiffness (d- and i-beams always iterate by Newton)
STATIC_SOLVERS = ("newton", "fixed_point")

SUPPORT_KINDS = ("clamped", "pinned", "prescribed")
LOAD_KINDS = ("point_force", "point_moment", "distributed_force", "distributed_moment")


def _frozen_array(a, shape=None, dtype=float) -> np.ndarray:
    arr = np.array(a, dtype=dtype)
    if shape is not None and arr.shape != shape:
        raise ValueError(f"expected shape {shape}, got {arr.shape}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, kw_only=True)
class Section:
    """Cross-section properties of a beam.

    Parameters
    ----------
    stiffness : (6, 6) array
        Symmetric positive-definite cross-section stiffness C with
        (F, M) = C (gamma, kappa), in N and N m.
    mass_per_length : float
        Mass per unit length m [kg/m].
    inertia : (3, 3) array
        Mass moment of inertia per unit length about the reference line, in
        section axes [kg m].
    cg_offset : (3,) array
        Centre of mass offset xi_cg from the reference line in section axes
        [m]; the first component must be zero.
    """

    name: str
    stiffness: np.ndarray
    mass_per_length: float = 0.0
    inertia: np.ndarray = field(default_factory=lambda: _frozen_array(np.zeros((3, 3))))
    cg_offset: np.ndarray = field(default_factory=lambda: _frozen_array(np.zeros(3)))

    def __post_init__(self):
        object.__setattr__(self, "stiffness", _frozen_array(self.stiffness, (6, 6)))
        object.__setattr__(self, "inertia", _frozen_array(self.inertia, (3, 3)))
        object.__setattr__(self, "cg_offset", _frozen_array(self.cg_offset, (3,)))

    @property
    def compliance(self) -> np.ndarray:
        """The 6x6 compliance matrix, inverse of :attr:`stiffness`."""
        return np.linalg.inv(self.stiffness)

    @property
    def mass_matrix(self) -> np.ndarray:
        """6x6 sectional mass matrix [[m I, -m xi~], [m xi~, J]] (paper Eq. 2)."""
        from flexflight.rotations import skew

        m = self.mass_per_length
        xs = skew(self.cg_offset)
        out = np.zeros((6, 6))
        out[:3, :3] = m * np.eye(3)
        out[:3, 3:] = -m * xs
        out[3:, :3] = m * xs
        out[3:, 3:] = self.inertia
        return out


@dataclass(frozen=True, kw_only=True)
class Member:
    """A beam member from one named point to another.

    Parameters
    ----------
    name : str
    start, end : str
        Names of the end points.
    section : str
        Name of the section (constant along the member).
    elements : int
        Number of finite elements.
    nodes_per_element : int
        2 (linear) or 3 (quadratic) nodes per element.
    formulation : str
        One of :data:`FORMULATION_CODES`.
    orientation : (3,) array
        Reference vector fixing the section's x2 axis at the start of the member.
    arc_center : (3,) array or None
        Centre of a circular arc from ``start`` to ``end`` (the shorter arc); None
        for a straight member.
    twist : float
        Pretwist of the section axes about the tangent from start to end [rad],
        varying linearly along the arc length.
    """

    name: str
    start: str
    end: str
    section: str
    elements: int
    nodes_per_element: int = 2
    formulation: str = DEFAULT_FORMULATION
    orientation: np.ndarray = field(default_factory=lambda: _frozen_array([0.0, 0.0, 1.0]))
    arc_center: np.ndarray | None = None
    twist: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "orientation", _frozen_array(self.orientation, (3,)))
        if self.arc_center is not None:
            object.__setattr__(self, "arc_center", _frozen_array(self.arc_center, (3,)))


@dataclass(frozen=True, kw_only=True)
class HarmonicMotion:
    """Harmonic motion of a support about its reference pose.

    Translation d(t) = translation_amplitude * sin(2 pi f t + phase) [m] and rotation
    vector r(t) = rotation_amplitude * sin(2 pi f t + phase) [rad].
    """

    frequency_hz: float
    translation_amplitude: np.ndarray = field(default_factory=lambda: _frozen_array(np.zeros(3)))
    rotation_amplitude: np.ndarray = field(default_factory=lambda: _frozen_array(np.zeros(3)))
    phase: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "translation_amplitude", _frozen_array(self.translation_amplitude, (3,)))
        object.__setattr__(self, "rotation_amplitude", _frozen_array(self.rotation_amplitude, (3,)))

    def evaluate(self, t: float):
        """Return (d, d_dot, d_ddot, r, r_dot, r_ddot) at time t."""
        w = 2.0 * np.pi * self.frequency_hz
        s, c = np.sin(w * t + self.phase), np.cos(w * t + self.phase)
        a, b = self.translation_amplitude, self.rotation_amplitude
        return a * s, a * w * c, -a * w * w * s, b * s, b * w * c, -b * w * w * s


@dataclass(frozen=True, kw_only=True)
class Support:
    """A boundary condition at a named point.

    ``clamped`` fixes position and rotation, ``pinned`` fixes position only, and
    ``prescribed`` imposes a displacement and rotation (rotation vector, rad) on
    the point, optionally plus a harmonic motion for dynamics.
    """

    name: str
    point: str
    kind: str
    displacement: np.ndarray = field(default_factory=lambda: _frozen_array(np.zeros(3)))
    rotation: np.ndarray = field(default_factory=lambda: _frozen_array(np.zeros(3)))
    motion: HarmonicMotion | None = None

    def __post_init__(self):
        object.__setattr__(self, "displacement", _frozen_array(self.displacement, (3,)))
        object.__setattr__(self, "rotation", _frozen_array(self.rotation, (3,)))


@dataclass(frozen=True, kw_only=True)
class Load:
    """An applied load.

    ``point_force`` / ``point_moment`` act at ``target`` (a point name) in N / N m;
    ``distributed_force`` / ``distributed_moment`` act along member ``target``
    per unit length (N/m, N m/m). A ``follower`` load rotates with the section
    it acts on; ``value`` is then its direction and size in the undeformed
    configuration. A dead load keeps its global direction.
    """

    name: str
    kind: str
    target: str
    value: np.ndarray
    follower: bool = False

    def __post_init__(self):
        object.__setattr__(self, "value", _frozen_array(self.value, (3,)))


@dataclass(frozen=True, kw_only=True)
class PointMass:
    """A rigid point mass attached to a beam point, riding with that point's section.

    ``mass`` [kg] at ``offset`` [m] from the point ``point`` (global axes of the undeformed model), ``inertia``
    (3, 3) [kg m^2] about its own centre in the same axes. It is rigidly fixed to the point's section frame: it
    translates and rotates with it, so an offset mass swings as the beam turns (a pod hung below a wing).
    """

    name: str
    point: str
    mass: float
    offset: np.ndarray = field(default_factory=lambda: _frozen_array(np.zeros(3)))
    inertia: np.ndarray = field(default_factory=lambda: _frozen_array(np.zeros((3, 3))))

    def __post_init__(self):
        object.__setattr__(self, "offset", _frozen_array(self.offset, (3,)))
        object.__setattr__(self, "inertia", _frozen_array(self.inertia, (3, 3)))

    def mass_matrix(self, frame: np.ndarray) -> np.ndarray:
        """6x6 rigid-body mass about the point, in the section axes ``frame`` (columns: local axes, global
        components): [[m I, -m r~], [m r~, J_c - m r~ r~]], r the offset in those axes (the form of
        :attr:`Section.mass_matrix`, a point's instead of a length's)."""
        from flexflight.rotations import skew

        r = frame.T @ self.offset
        rs = skew(r)
        out = np.zeros((6, 6))
        out[:3, :3] = self.mass * np.eye(3)
        out[:3, 3:] = -self.mass * rs
        out[3:, :3] = self.mass * rs
        out[3:, 3:] = frame.T @ self.inertia @ frame - self.mass * rs @ rs
        return out


@dataclass(frozen=True, kw_only=True)
class MountedEngine:
    """A thrust force mounted on a beam point, riding with that point's section.

    Its thrust, throttle x ``max_thrust`` [N], acts along the unit vector ``direction`` at ``offset`` [m] from the
    point ``point`` (both in global axes of the undeformed model); both are fixed in the point's section frame, so
    the thrust line turns and moves with the deformed beam (a follower force, with the moment of its offset). The
    throttle is the aircraft's in flight; a model file's own analyses (static, modes, aeroelastic) fly none."""

    name: str
    point: str
    max_thrust: float
    direction: np.ndarray
    offset: np.ndarray = field(default_factory=lambda: _frozen_array(np.zeros(3)))

    def __post_init__(self):
        object.__setattr__(self, "direction", _frozen_array(self.direction, (3,)))
        object.__setattr__(self, "offset", _frozen_array(self.offset, (3,)))


@dataclass(frozen=True, kw_only=True)
class SubstructureOptions:
    """How members with formulation ``modal`` are reduced (Craig–Bampton).

    ``modes``: fixed-interface vibration modes kept; ``load_vectors``: add one static
    correction vector per distributed load on the substructure's interior (the linear
    static response to it, mass-orthogonalised against the kept modes), which makes the
    reduced statics exact for the model's own load shapes. ``structure``: the host as a linear structure
    read from an FE substructure file (:class:`flexflight.fe_io.FEStructure`; the model's members
    are then its branches), or None: the host is the model's ``modal`` members.
    """

    modes: int = 10
    load_vectors: bool = True
    structure: object = None


@dataclass(frozen=True, kw_only=True)
class StaticOptions:
    """How a static solution is iterated.

    ``solver``: the s-beams' iteration, one of :data:`STATIC_SOLVERS`: ``"newton"`` (the consistent tangent
    K_s - dQ/d eps: quadratic convergence) or ``"fixed_point"`` (K_s eps_{k+1} = Q(eps_k), the paper's constant
    matrix: linear convergence, and only while the loads' stiffness stays below K_s).
    """

    solver: str = "newton"


#: unsteady models of the circulatory lift (see :mod:`flexflight.aero.strip`)
UNSTEADY_MODELS = ("quasi_steady", "wagner", "peters")
#: the aerodynamic models of a wing's [aero] table (``model``) and ``--aero``
AERO_MODELS = ("strip", "vlm")
#: the strips' stall models: the quasi-static blend to the flat plate, or Leishman-Beddoes dynamic stall
STALL_MODELS = ("quasi_static", "leishman_beddoes")
#: section axes a surface's chord and lift directions may name
SECTION_DIRECTIONS = ("+x2", "-x2", "+x3", "-x3")


@dataclass(frozen=True, kw_only=True)
class AeroSurface:
    """Strip-theory lifting surface on a set of members (their nodes are the strips).

    Chordwise positions are fractions of the chord from the leading edge: the beam
    reference line (elastic axis) is at ``elastic_axis``, the aerodynamic centre at
    ``aerodynamic_centre``. ``chord_direction`` is the section axis pointing from the
    leading to the trailing edge and ``lift_direction`` the one on the suction side
    (positive lift at positive angle of attack). Polar: cl = cl0 + cl_alpha alpha
    + cl_delta delta, cd = cd0 + cd2 cl^2, cm (about the aerodynamic centre, nose up)
    = cm0 + cm_delta delta; ``alpha_stall`` [rad] turns on a quasi-static stall blend
    to the flat plate. A ``polar`` (a :class:`Polar` table) replaces cl0, cl_alpha, cd0, cd2, cm0 (and, if
    it has a flap axis, the flap's effectiveness). A flap hinged at ``flap_hinge`` (chord fraction) gets thin-airfoil
    effectiveness unless ``cl_delta`` / ``cm_delta`` are given; its deflection is the
    control ``flap`` (name) of the analysis.
    """

    name: str
    members: tuple[str, ...]
    chord: float
    elastic_axis: float = 0.5
    aerodynamic_centre: float = 0.25
    chord_direction: str = "+x2"
    lift_direction: str = "+x3"
    cl0: float = 0.0
    cl_alpha: float = 2.0 * np.pi
    cd0: float = 0.0
    cd2: float = 0.0
    cm0: float = 0.0
    alpha_stall: float | None = None
    flap: str | None = None
    flap_hinge: float | None = None
    cl_delta: float | None = None
    cm_delta: float | None = None
    polar: Polar | None = None

    def flap_effectiveness(self) -> tuple[float, float]:
        """(cl_delta, cm_delta) per radian: given values, else thin-airfoil theory for the hinge.

        With cos(theta_h) = 1 - 2 x_h: cl_delta = cl_alpha (1 - theta_h/pi + sin(theta_h)/pi),
        cm_delta (quarter chord) = -sin(theta_h) (1 - cos(theta_h)) / 2.
        """
        if self.flap_hinge is None:
            return (self.cl_delta or 0.0, self.cm_delta or 0.0)
        th = np.arccos(1.0 - 2.0 * self.flap_hinge)
        cl_d = self.cl_alpha * (1.0 - th / np.pi + np.sin(th) / np.pi)
        cm_d = -0.5 * np.sin(th) * (1.0 - np.cos(th))
        return (cl_d if self.cl_delta is None else self.cl_delta,
                cm_d if self.cm_delta is None else self.cm_delta)


@dataclass(frozen=True, kw_only=True, eq=False)
class Polar:
    """An aerofoil section's coefficients on a grid (a polar file, docs/model-format.md#polar-files).

    ``alpha`` (n_a,) [rad] strictly increasing; ``reynolds`` (n_re,) strictly increasing, empty for one
    Reynolds number; ``flap`` (n_fl,) [rad] strictly increasing, empty for no flap axis; ``cl``, ``cd``,
    ``cm`` (max(n_fl, 1), max(n_re, 1), n_a): lift, drag and the moment about the surface's aerodynamic
    centre (nose up). ``source`` names the file (for messages).
    """

    alpha: np.ndarray
    cl: np.ndarray
    cd: np.ndarray
    cm: np.ndarray
    reynolds: np.ndarray = field(default_factory=lambda: _frozen_array(np.zeros(0)))
    flap: np.ndarray = field(default_factory=lambda: _frozen_array(np.zeros(0)))
    source: str = "<polar>"

    def __post_init__(self):
        for name in ("alpha", "cl", "cd", "cm", "reynolds", "flap"):
            object.__setattr__(self, name, _frozen_array(np.asarray(getattr(self, name), float)))
        shape = (max(len(self.flap), 1), max(len(self.reynolds), 1), len(self.alpha))
        for name in ("cl", "cd", "cm"):
            if getattr(self, name).shape != shape:
                raise ValueError(f"Polar.{name} has shape {getattr(self, name).shape}, not {shape}")


@dataclass(frozen=True, kw_only=True)
class LeishmanBeddoes:
    """The section constants of Leishman-Beddoes dynamic stall (:mod:`flexflight.aero.dynamic_stall`).

    Angles in radians, time constants in semichords travelled (s = U t / b). The static separation point
    f(alpha) = 1 - 0.3 exp((|alpha - alpha_0| - alpha1)/s1) below ``alpha1``, 0.04 + 0.66 exp((alpha1 -
    |alpha - alpha_0|)/s2) above; ``t_p`` the leading-edge pressure lag, ``t_f`` the boundary-layer lag of
    f, ``cn1`` the critical (lagged) normal-force coefficient of leading-edge separation, ``t_v`` the vortex
    lift's decay, ``t_vl`` the vortex's passage over the chord, ``eta`` the chord-force recovery, ``k0``,
    ``k1``, ``k2`` the Kirchhoff moment's centre-of-pressure terms. The defaults are the NACA 0012 at
    M = 0.3 of Leishman & Beddoes (1989), Table 1. The lift slope, zero-lift angle, cd0 and cm0 are the
    surface's own (``cl_alpha``, ``-cl0/cl_alpha``, ``cd0``, ``cm0``).
    """

    alpha1: float = float(np.radians(15.25))
    s1: float = float(np.radians(3.0))
    s2: float = float(np.radians(2.3))
    k0: float = 0.0025
    k1: float = -0.135
    k2: float = 0.04
    t_p: float = 1.7
    t_f: float = 3.0
    t_v: float = 6.0
    t_vl: float = 7.0
    cn1: float = 1.45
    eta: float = 0.965

    def __post_init__(self):
        for name in ("alpha1", "s1", "s2", "t_p", "t_f", "t_v", "t_vl", "cn1"):
            if not getattr(self, name) > 0:
                raise ValueError(f"LeishmanBeddoes.{name} must be positive")


@dataclass(frozen=True, kw_only=True)
class AeroModel:
    """The aerodynamics of a model and the conditions of its wing analyses.

    ``density`` [kg/m^3], ``speed`` [m/s] and ``root_angle`` [rad] (the free stream's
    angle of attack at the root section) are the defaults of the static, flutter and gust
    analyses of a clamped wing; ``flutter_speeds`` = (first, last, count) of the sweep;
    ``gust`` a gust field (see :mod:`flexflight.aero.gusts`) or None; ``controls`` the
    flap deflections [rad] by name. ``model``: "strip" (every strip on its own) or "vlm" (the strips with
    the 3D induced velocity of a vortex lattice on the deformed surfaces, :mod:`flexflight.aero.strip_lattice`:
    ``vlm_chord_panels`` chordwise panels per strip, the lattice mirrored in the plane y = ``vlm_mirror_y``
    of the model's frame, or not if None). ``stall``: "quasi_static" (each surface's ``alpha_stall`` blend) or
    "leishman_beddoes" (dynamic stall on every strip with the constants ``leishman_beddoes``; four more
    states per strip; replaces the blend and ``cd2``). ``viscosity`` [Pa s] (dynamic; default ISA sea level)
    gives the strips' Reynolds number rho U chord / viscosity where a surface's polar has a Reynolds axis.
    """

    surfaces: tuple[AeroSurface, ...]
    density: float = 1.225
    unsteady: str = "wagner"
    peters_states: int = 6
    speed: float = 0.0
    root_angle: float = 0.0
    flutter_speeds: tuple[float, float, int] | None = None
    gust: object = None
    controls: Mapping[str, float] = field(default_factory=dict)
    model: str = "strip"
    vlm_chord_panels: int = 4
    vlm_mirror_y: float | None = None
    stall: str = "quasi_static"
    leishman_beddoes: LeishmanBeddoes = field(default_factory=LeishmanBeddoes)
    viscosity: float = 1.7894e-5

    def __post_init__(self):
        object.__setattr__(self, "surfaces", tuple(self.surfaces))
        object.__setattr__(self, "controls", MappingProxyType(dict(self.controls)))


@dataclass(frozen=True, kw_only=True)
class Model:
    """A structural model: the input of every analysis.

    ``points`` maps names to undeformed positions [m]. Every named point is an
    output point. ``masses``: rigid point masses on beam points (:class:`PointMass`), in every
    analysis's inertia and weight. ``engines``: thrust forces on beam points (:class:`MountedEngine`), acting in
    flight only. ``source`` is the file the model was read from (for messages).
    """

    points: Mapping[str, np.ndarray]
    sections: Mapping[str, Section]
    members: tuple[Member, ...]
    supports: tuple[Support, ...] = ()
    loads: tuple[Load, ...] = ()
    masses: tuple[PointMass, ...] = ()
    engines: tuple[MountedEngine, ...] = ()
    gravity: np.ndarray = field(default_factory=lambda: _frozen_array(np.zeros(3)))
    substructure: SubstructureOptions = field(default_factory=SubstructureOptions)
    static: StaticOptions = field(default_factory=StaticOptions)
    aero: AeroModel | None = None
    source: str = "<memory>"

    def __post_init__(self):
        pts = {k: _frozen_array(v, (3,)) for k, v in self.points.items()}
        object.__setattr__(self, "points", MappingProxyType(pts))
        object.__setattr__(self, "sections", MappingProxyType(dict(self.sections)))
        object.__setattr__(self, "members", tuple(self.members))
        object.__setattr__(self, "supports", tuple(self.supports))
        object.__setattr__(self, "loads", tuple(self.loads))
        object.__setattr__(self, "masses", tuple(self.masses))
        object.__setattr__(self, "engines", tuple(self.engines))
        object.__setattr__(self, "gravity", _frozen_array(self.gravity, (3,)))

    def with_formulation(self, code: str) -> "Model":
        """Return a copy with every member's formulation replaced by ``code``."""
        return dataclasses.replace(
            self, members=tuple(dataclasses.replace(m, formulation=code) for m in self.members)
        )

    def scaled_loads(self, factor: float) -> "Model":
        """Return a copy with every applied load (not gravity) multiplied by ``factor``."""
        return dataclasses.replace(
            self, loads=tuple(dataclasses.replace(l, value=l.value * factor) for l in self.loads)
        )


# ---------------------------------------------------------------------- linear structures
@dataclass(frozen=True, kw_only=True, eq=False)
class LinearStructure:
    """A linear structure about its undeformed state, free–free: what a Craig–Bampton substructure is reduced
    from (the flexible fuselage and tail of an aircraft, :mod:`flexflight.structure.modal`).

    Six dofs per node, in node order: displacement (x, y, z) and small rotation (x, y, z), structural axes, SI.
    ``mass``, ``stiffness``: (6 N, 6 N) dense symmetric matrices; ``nodes`` (N, 3): the nodes' positions;
    ``points``: named points -> node index; ``lines``: name -> node indices in order along a member (the
    targets of distributed loads, :func:`~flexflight.beams.substructure.structure_loads`, and for drawing); ``source``: where it came from
    (error messages)."""

    mass: np.ndarray
    stiffness: np.ndarray
    nodes: np.ndarray
    points: dict
    lines: dict
    source: str = "<memory>"

    @property
    def n_dof(self) -> int:
        return 6 * len(self.nodes)


def rigid_body_fields(nodes, about=None) -> np.ndarray:
    """(6 N, 6): the rigid-body displacement fields of nodes (N, 3), six dofs per node (u, theta): translations
    x, y, z, then small rotations about x, y, z through ``about`` (default the origin), u = theta x (x - about)."""
    rel = np.asarray(nodes, float) - (np.zeros(3) if about is None else np.asarray(about, float))
    r = np.zeros((6 * len(rel), 6))
    for i, (x, y, z) in enumerate(rel):
        r[6 * i: 6 * i + 3, :3] = np.eye(3)
        r[6 * i: 6 * i + 3, 3:] = [[0.0, z, -y], [-z, 0.0, x], [y, -x, 0.0]]  # -skew(x): theta x r
        r[6 * i + 3: 6 * i + 6, 3:] = np.eye(3)
    return r
