"""Where the shipped scenario and model files are found."""

from __future__ import annotations

import os
from pathlib import Path


def scenarios_dir() -> Path:
    """The ``scenarios/`` folder: $FLEXFLIGHT_SCENARIOS, else ./scenarios, else the source checkout's."""
    env = os.environ.get("FLEXFLIGHT_SCENARIOS")
    candidates = ([Path(env)] if env else []) + [Path.cwd() / "scenarios",
                                                  Path(__file__).resolve().parents[2] / "scenarios"]
    for c in candidates:
        if (c / "validation").is_dir():
            return c
    raise FileNotFoundError("no scenarios/ folder found (set FLEXFLIGHT_SCENARIOS or run from the project root)")


def validation_file(name: str) -> Path:
    """Path of ``scenarios/validation/<name>``."""
    return scenarios_dir() / "validation" / name
