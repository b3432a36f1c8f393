"""The one explicit mapping from a formulation code in a file to its implementation."""

from __future__ import annotations

from flexflight.beams.dbeam import DBeam
from flexflight.beams.ibeam import IBeam
from flexflight.beams.sbeam import SBeam

FORMULATIONS = {"d": DBeam(), "i": IBeam(), "s": SBeam()}


def discretize(model):
    """Discretise ``model`` with the formulation its members name.

    Every member must currently use the same formulation (mixed models come with
    substructuring).
    """
    codes = {m.formulation for m in model.members}
    if len(codes) != 1:
        from flexflight.errors import InputError

        raise InputError(model.source, "members.*.formulation", "one formulation for all members", sorted(codes))
    return FORMULATIONS[codes.pop()].discretize(model)
