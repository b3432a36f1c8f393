"""The wheel's package data: a copy of the checkout's shipped ``aircraft/`` and ``scenarios/`` folders as
``flexflight/shipped/`` (``flexflight.paths.shipped_root``). Everything else is in pyproject.toml.

Only the files the examples are made of are copied (SHIPPED_SUFFIXES), so the histories, recordings and figures
a run leaves beside a scenario never reach a wheel. An editable install copies nothing: it reads the checkout's
folders where they are.
"""

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = Path(__file__).resolve().parent
SHIPPED = ("aircraft", "scenarios")
#: the kinds of file the shipped folders are made of: model, aircraft, scenario and sweep files; JSBSim XML;
#: FE matrices; the scripts that made them; their notes
SHIPPED_SUFFIXES = (".toml", ".xml", ".mtx", ".op4", ".pch", ".py", ".md", ".txt")


def _not_shipped(folder, names):
    return [n for n in names if n.startswith(".") or n == "__pycache__"
            or (not (Path(folder) / n).is_dir() and not n.endswith(SHIPPED_SUFFIXES))]


class BuildPyWithShipped(build_py):
    """build_py, then the shipped folders into the build's flexflight/shipped/."""

    def run(self):
        super().run()
        if getattr(self, "editable_mode", False):
            return
        for name in SHIPPED:
            dest = Path(self.build_lib) / "flexflight" / "shipped" / name
            if dest.exists():
                shutil.rmtree(dest)
            shutil.copytree(HERE / name, dest, ignore=_not_shipped)


setup(cmdclass={"build_py": BuildPyWithShipped})
