"""Small utilities shared by the tests (no model data: tests load the shipped files)."""

from __future__ import annotations

import dataclasses

from flexflight.model_io import load_model
from flexflight.paths import validation_file


def shipped(name: str, **member_changes):
    """Load ``scenarios/validation/<name>.toml``, optionally changing every member's fields."""
    model = load_model(validation_file(f"{name}.toml"))
    if member_changes:
        model = dataclasses.replace(
            model, members=tuple(dataclasses.replace(m, **member_changes) for m in model.members))
    return model
