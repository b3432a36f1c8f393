"""Linearised state space (A, B, C, D) about an equilibrium, for control design.

The arrays are plain numpy arrays in python-control's convention
(``control.ss(A, B, C, D)`` accepts them); names of states, inputs and outputs are
returned beside them so that the flight and telemetry layers wire by name.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, kw_only=True)
class LinearSystem:
    """dx/dt = A x + B u, y = C x + D u about ``equilibrium``."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    state_names: list
    input_names: list
    output_names: list
    equilibrium: np.ndarray

    def eigenvalues(self) -> np.ndarray:
        return np.linalg.eigvals(self.A)


def linearize(model, *, system=None, equilibrium=None) -> LinearSystem:
    """Linearise ``model`` about its static equilibrium (under its loads and gravity) or ``equilibrium``.

    Intrinsic beams give the paper's Eq. (34) with inputs the root velocities and
    follower loads at the named points; see ``IBeamSystem.linear_system``.
    """
    from flexflight.analysis.static import solve_static
    from flexflight.formulations import discretize

    system = discretize(model) if system is None else system
    if not hasattr(system, "linear_system"):
        from flexflight.errors import InputError

        raise InputError(model.source, "members.*.formulation", "intrinsic beams ('i') for a state-space export")
    if equilibrium is None:
        has_load = bool(model.loads) or bool(np.any(model.gravity))
        equilibrium = solve_static(model, system=system).state if has_load else system.initial_state()
    a, b, c, d, sn, un, yn = system.linear_system(equilibrium)
    return LinearSystem(A=a, B=b, C=c, D=d, state_names=sn, input_names=un, output_names=yn,
                        equilibrium=equilibrium)
