"""What every flexible wing part shares, whatever its beam formulation: its layout on the aircraft, its mass as
JSBSim carries it, its outputs, and the step's predictor.

A wing model is given in its own coordinates with its root at its support point; on the aircraft its root sits
at ``root`` (structural axes) with the undeformed root frame, and moves with the body.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np
from numba import njit

from flexflight.aero.rigid import RigidAero
from flexflight.aero.strip import StripAero
from flexflight.errors import InputError
from flexflight.beams.tree import mass_centres
from flexflight.structure.body import point_inertia

_S = np.array([1.0, -1.0, 1.0])  # the reflection y -> -y of a polar vector
_AXIAL = -_S  # of an axial vector (a moment)
_FRAME_SIGNS = np.outer(_S, [1.0, 1.0, -1.0])  # S C diag(1, 1, -1) = C * _FRAME_SIGNS (the mirrored wing's frames)


def strip_aero_only(model):
    """A wing in flight flies strip theory with the quasi-static stall: a model whose [aero] asks for another
    model or stall is refused (the vortex lattice's correction and dynamic stall run in the clamped-wing
    analyses, ``flexflight aerostatic`` and ``gust``)."""
    if model.aero is not None and model.aero.model != "strip":
        raise InputError(model.source, "aero.model", "'strip' for a wing in flight (the vortex lattice corrects "
                         "the clamped-wing analyses, aerostatic and gust, only)", model.aero.model)
    if model.aero is not None and model.aero.stall != "quasi_static":
        raise InputError(model.source, "aero.stall", "'quasi_static' for a wing in flight (Leishman-Beddoes "
                         "dynamic stall runs in the clamped-wing analyses, aerostatic, gust and flutter)",
                         model.aero.stall)


def scaled_stiffness(model, scale: float):
    """``model`` with every section's stiffness times ``scale`` (a practically rigid wing through the flexible
    path: the coupling's checks)."""
    if scale == 1.0:
        return model
    return dataclasses.replace(model, sections={k: dataclasses.replace(s, stiffness=s.stiffness * scale)
                                                for k, s in model.sections.items()})


class WingOutputs(NamedTuple):
    """A wing's state as the flight reports it (structural axes): every node's ``positions`` and ``frames``, the
    strips' global forces ``lift`` (na, 3) and the strip lines' ``width`` (na,), the air loads' ``force`` and
    ``moment`` about the reference point, the ``tip`` and its displacement from the undeformed tip, the bending
    moment the wing puts on its root ``root_bending`` (3,), and its largest bending moment anywhere
    (``max_bending_element``: -1 the root, else the element)."""

    positions: np.ndarray
    frames: np.ndarray
    lift: np.ndarray
    width: np.ndarray
    force: np.ndarray
    moment: np.ndarray
    tip: np.ndarray
    tip_displacement: np.ndarray
    root_bending: np.ndarray
    max_bending_moment: float
    max_bending_element: int
    mirrored: bool = False

    def mirror(self) -> "WingOutputs":
        """The outputs of this wing's mirror image (y -> -y) in symmetric flight: positions and forces reflect,
        moments are axial vectors, node frames become S C diag(1, 1, -1) (a mirrored wing keeps x2, flips x3)."""
        return self._replace(positions=self.positions * _S, frames=self.frames * _FRAME_SIGNS,
                                   lift=self.lift * _S, force=self.force * _S, moment=self.moment * _AXIAL,
                                   tip=self.tip * _S, tip_displacement=self.tip_displacement * _S,
                                   root_bending=self.root_bending * _AXIAL, mirrored=True)

    @property
    def lift_per_span(self) -> np.ndarray:
        """The strips' vertical force per unit span [N/m]."""
        return self.lift[:, 2] / self.width


class WingLayout:
    """A wing's beam (``beam``, with its ``strip`` set) on the aircraft: root at ``root``, moments about ``ref``.

    Holds the undeformed node positions, the point masses JSBSim carries for every node, the free nodes'
    lumped masses (local 6x6) and undeformed rotary inertia, the tip (the node farthest from the root) and the
    undeformed wing's quasi-steady strips (what JSBSim's tables apply for it)."""

    def __init__(self, name, beam, strip: StripAero, aero_model, *, root, ref, density):
        self.name = name
        self.root = np.asarray(root, float)
        self.ref = np.asarray(ref, float)
        rel = beam.x0 - beam.x0[beam.root]
        self.positions0 = self.root + rel
        self.root_frame = np.ascontiguousarray(beam.node_frame0[beam.root], float)
        m, offsets, rotary = mass_centres(beam.node_mass)
        self.point_masses = np.ascontiguousarray(m, float)
        #: each node's mass centre in its frame (a section's CG offset, a point mass's): JSBSim holds the node's
        #: mass there
        self.mass_offsets = np.ascontiguousarray(offsets, float)
        fn = self.free_nodes = np.asarray(beam.free_nodes, np.int64)
        self.free_mass = np.ascontiguousarray(beam.node_mass[fn])
        c0 = beam.node_frame0[fn]
        self.mass_positions0 = self.positions0 + np.einsum("nij,nj->ni", beam.node_frame0, offsets)
        self.free_rotary0 = np.einsum("nij,njk,nlk->il", c0, rotary[fn], c0)  # about the mass centres
        self.tip = int(np.argmax(np.linalg.norm(rel, axis=1)))
        self.tip0 = self.positions0[self.tip]
        self.strip_nodes = np.asarray(strip.nodes, np.int64)
        self.width = np.asarray(strip.width, float)
        quasi = StripAero(beam, aero_model, density=density, unsteady="quasi_steady")
        self.rigid = RigidAero(self.ref, [(quasi, beam.node_frame0[quasi.nodes], self.positions0[quasi.nodes])])

    def exchange_inertia(self):
        """(the 6x6 inertia about the reference point that JSBSim's rigid body gives the free nodes — point masses
        at their undeformed positions plus their undeformed rotary inertia —, the inertia the part adds back to
        the body: none, the part carries its free nodes' whole momentum)."""
        fn = self.free_nodes
        removed = point_inertia(self.point_masses[fn], self.mass_positions0[fn], self.ref, self.free_rotary0)
        return removed, np.zeros((6, 6))

    def mass_centres(self, frames, positions):
        """Where JSBSim holds the nodes' masses: their mass centres at the nodes' ``frames`` and ``positions``."""
        return positions + np.einsum("nij,nj->ni", frames, self.mass_offsets)

    def record(self, frames, pos, lift, force, moment, root_m, bending) -> WingOutputs:
        """:class:`WingOutputs` from the deformed ``frames``, ``pos``, the strips' global forces, the air loads'
        total, the bending moment on the root ``root_m`` and the bending moments (root first, then elements)."""
        k = int(bending.argmax())
        tip = pos[self.tip]
        return WingOutputs(positions=pos, frames=frames, lift=lift, width=self.width, force=force, moment=moment,
                           tip=tip, tip_displacement=tip - self.tip0, root_bending=root_m,
                           max_bending_moment=float(bending[k]), max_bending_element=k - 1)


def predicted(y, changes):
    """A step's first guess from the state ``y`` at its start and the changes over the last steps (oldest
    first): with three, y + Δ₋₁ + Δ₋₂ − Δ₋₃, exact for a state that drifts quadratically plus one that
    alternates in sign from step to step (the mid-point rule leaves the near-rigid axial and shear modes of an
    i-beam alternating at the step rate, which the last change alone extrapolates the wrong way); else y + Δ₋₁
    (or y)."""
    if len(changes) >= 3:
        return y + changes[-1] + changes[-2] - changes[-3]
    return y + changes[-1] if changes else y.copy()


@njit(cache=True)
def bending_kernel(c_root, m_root, elements, root_m, bending):
    """The bending part of the moment on the root ``m_root`` (structural axes), normal to the root's span axis
    (the first column of its frame ``c_root``), in ``root_m`` (3,); the bending moments, |root_m| then those of
    ``elements``, in ``bending`` (1 + ne,)."""
    d = m_root[0] * c_root[0, 0] + m_root[1] * c_root[1, 0] + m_root[2] * c_root[2, 0]
    for r in range(3):
        root_m[r] = m_root[r] - d * c_root[r, 0]
    bending[0] = np.sqrt(root_m[0] * root_m[0] + root_m[1] * root_m[1] + root_m[2] * root_m[2])
    for e in range(elements.shape[0]):
        bending[1 + e] = elements[e]
