"""The one explicit mapping from a formulation code in a file to its implementation."""

from __future__ import annotations

from flexflight.beams.dbeam import DBeam
from flexflight.beams.ibeam import IBeam
from flexflight.beams.sbeam import SBeam
from flexflight.errors import InputError


def formulation(code: str, model):
    """The formulation object of ``code`` ("d", "i" or "s") for ``model``: the s-beams iterate their statics by
    the model's ``static.solver``."""
    if code == "s":
        return SBeam(solver=model.static.solver)
    return {"d": DBeam, "i": IBeam}[code]()


def discretize(model):
    """Discretise ``model`` with the formulations its members name.

    One formulation for every member: that formulation's system. Members of different
    formulations, any ``modal`` member, or a linear structure from an FE model as the host
    (``[substructure] structure``): a :class:`flexflight.beams.coupled.CoupledSystem`
    (a ``d`` or ``modal`` host carrying ``i``/``s`` branches, paper section III).

    Raises :class:`~flexflight.errors.InputError` for ``static.solver = "fixed_point"`` on a model without
    s-beam members (the fixed point is the s-beams' iteration; d- and i-beams iterate by Newton).
    """
    codes = {m.formulation for m in model.members}
    if model.static.solver == "fixed_point" and "s" not in codes:
        raise InputError(model.source, "static.solver",
                         "'newton' for a model without s-beam members (the fixed point is the s-beams' iteration)",
                         "fixed_point")
    if len(codes) == 1 and "modal" not in codes and model.substructure.structure is None:
        return formulation(codes.pop(), model).discretize(model)
    from flexflight.beams.coupled import CoupledSystem

    return CoupledSystem(model)
