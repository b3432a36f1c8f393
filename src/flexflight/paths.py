"""Where the shipped aircraft, scenarios, sweeps and validation cases are, and how a name on the command line or in
a file finds one.

The shipped files live in the source checkout's ``aircraft/`` and ``scenarios/`` folders; a wheel carries a copy of
them as package data (``flexflight/shipped/``, put there by ``setup.py`` when the wheel is built). :func:`shipped_root`
is whichever of the two this installation has: an installed package's data first, else the checkout it runs from (an
editable install).

A scenario, sweep, aircraft or model may be given as a path or **named**. A name is looked up in the folders of an
environment variable (``$FLEXFLIGHT_SCENARIOS`` for scenarios, sweeps and validation cases; ``$FLEXFLIGHT_AIRCRAFT``
for aircraft; each a list of folders separated by ``os.pathsep``), then among the shipped files. An aircraft named in
a scenario is looked up next to the scenario first. What is not found is one :class:`~flexflight.errors.InputError`
naming every place searched and the environment variable (docs/cli.md, "Names and shipped files").
"""

from __future__ import annotations

import os
import tomllib
from dataclasses import dataclass
from pathlib import Path

from flexflight.errors import InputError

#: the environment variables that add folders to the search of a name, by kind
SCENARIO_PATH_VARIABLE = "FLEXFLIGHT_SCENARIOS"
AIRCRAFT_PATH_VARIABLE = "FLEXFLIGHT_AIRCRAFT"
#: the package data of a wheel: a copy of the checkout's aircraft/ and scenarios/
PACKAGE_DATA = Path(__file__).resolve().parent / "shipped"
#: the source checkout this module is in (an editable install)
CHECKOUT = Path(__file__).resolve().parents[2]
#: the kinds of shipped file, and the folder of each under the shipped root
KINDS = {"scenario": "scenarios", "sweep": "scenarios/sweeps", "validation": "scenarios/validation",
         "aircraft": "aircraft"}


def _is_root(folder: Path) -> bool:
    return (folder / "scenarios" / "validation").is_dir() and (folder / "aircraft").is_dir()


def shipped_root() -> Path:
    """The folder holding the shipped ``aircraft/`` and ``scenarios/``: the installed package's data, else the source
    checkout's (an editable install). Neither is a FileNotFoundError saying where it looked (a broken install)."""
    for folder in (PACKAGE_DATA, CHECKOUT):
        if _is_root(folder):
            return folder
    raise FileNotFoundError(f"the shipped aircraft and scenarios are missing: neither {PACKAGE_DATA} (an installed "
                            f"wheel) nor {CHECKOUT} (a source checkout) has aircraft/ and scenarios/validation/ "
                            "(reinstall flexflight)")


def scenarios_dir() -> Path:
    """The shipped ``scenarios/`` folder."""
    return shipped_root() / "scenarios"


def aircraft_dir() -> Path:
    """The shipped ``aircraft/`` folder."""
    return shipped_root() / "aircraft"


def aircraft_file(aircraft: str, name: str) -> Path:
    """Path of the shipped ``aircraft/<aircraft>/<name>``."""
    return aircraft_dir() / aircraft / name


def validation_file(name: str) -> Path:
    """Path of the shipped ``scenarios/validation/<name>``."""
    return scenarios_dir() / "validation" / name


def load_validation(name: str, **member_changes):
    """Load the shipped ``scenarios/validation/<name>.toml``, optionally changing fields of every member.

    ``load_validation("bend45_dead", elements=80, nodes_per_element=3)`` is the shipped case
    on another mesh: tests, benchmarks and figure scripts all start from the one file.
    """
    import dataclasses

    from flexflight.model_io import load_model

    model = load_model(validation_file(f"{name}.toml"))
    if member_changes:
        model = dataclasses.replace(
            model, members=tuple(dataclasses.replace(m, **member_changes) for m in model.members))
    return model


# --------------------------------------------------------------------------- the catalogue of shipped files


@dataclass(frozen=True)
class Example:
    """One shipped file (or aircraft folder) that ``flexflight examples`` lists and copies."""

    kind: str  # "scenario", "sweep", "validation", "aircraft"
    name: str  # what names it on the command line
    path: Path  # the file; an aircraft's folder
    title: str

    def as_dict(self) -> dict:
        return {"kind": self.kind, "name": self.name, "path": str(self.path), "title": self.title}


def _title(path: Path) -> str:
    try:
        with open(path, "rb") as fh:
            title = tomllib.load(fh).get("title", "")
    except (OSError, tomllib.TOMLDecodeError):
        return ""
    return title if isinstance(title, str) else ""


def examples() -> list[Example]:
    """Every shipped scenario, sweep, validation case and aircraft, by kind and then name."""
    root = shipped_root()
    out = []
    for kind, sub in KINDS.items():
        folder = root / sub
        if kind == "aircraft":
            files = sorted(p / "aircraft.toml" for p in folder.iterdir() if (p / "aircraft.toml").is_file())
            out += [Example(kind, f.parent.name, f.parent, _title(f)) for f in files]
        else:
            out += [Example(kind, f.stem, f, _title(f)) for f in sorted(folder.glob("*.toml"))]
    return out


def example(name: str) -> Example:
    """The shipped example ``name`` (InputError listing them otherwise)."""
    every = examples()
    for e in every:
        if e.name == name:
            return e
    raise InputError("command line", "NAME", "the name of a shipped example: " + ", ".join(e.name for e in every),
                     name)


# --------------------------------------------------------------------------- names


def _variable_dirs(variable: str) -> list[Path]:
    return [Path(p) for p in os.environ.get(variable, "").split(os.pathsep) if p]


def _looks_like_name(arg: str) -> bool:
    """A bare name (``hale_gust``, ``patil_hale/wing``), not a path someone meant as one (``./x.toml``, ``/a/b``)."""
    return bool(arg) and not arg.endswith(".toml") and not os.path.isabs(arg) and not arg.startswith(".") \
        and "\\" not in arg and arg.count("/") <= 1 and "\x00" not in arg


def _not_found(what: str, arg: str, searched: list[Path], variable: str, hint: str) -> InputError:
    places = "; ".join(str(p) for p in searched)
    return InputError("command line", what, f"an existing {what} file, or the name of one (searched: {places}; "
                      f"${variable} adds folders to the search; {hint})", arg)


def find_file(arg, kind: str) -> tuple[Path, bool]:
    """The file ``arg`` names: (path, named). ``kind``: "scenario", "sweep" or "model".

    An existing file, or a path that is no name (``x.toml``, ``./x``, ``/a/b``), is itself (``named`` False: its
    loader reports a missing file). Otherwise a name — ``NAME`` for a scenario, sweep or validation
    case, ``AIRCRAFT/PART`` for a file of an aircraft (``patil_hale/wing``) — is ``NAME.toml`` in the folders of
    ``$FLEXFLIGHT_SCENARIOS`` (for an aircraft's part, ``$FLEXFLIGHT_AIRCRAFT``), then among the shipped files.
    Neither is one InputError naming the places searched."""
    arg = os.fspath(arg)
    path = Path(arg)
    if path.is_file():
        return path, False
    if not _looks_like_name(arg):  # a path (./x.toml, /a/b.toml): its loader says it is missing, naming it
        return path, False
    hint = "flexflight examples lists the shipped ones"
    root = shipped_root()
    variable = SCENARIO_PATH_VARIABLE
    if "/" in arg:  # AIRCRAFT/PART: a file of an aircraft folder
        aircraft, part = arg.split("/")
        variable = AIRCRAFT_PATH_VARIABLE
        searched = [d / aircraft / f"{part}.toml" for d in _variable_dirs(variable) + [root / KINDS["aircraft"]]]
    else:
        subs = {"scenario": ["scenario"], "sweep": ["sweep"], "model": ["validation"]}[kind]
        dirs = _variable_dirs(variable)
        searched = [d / f"{arg}.toml" for d in dirs] \
            + [d / "sweeps" / f"{arg}.toml" for d in dirs if kind == "sweep"] \
            + [root / KINDS[s] / f"{arg}.toml" for s in subs]
    for p in searched:
        if p.is_file():
            return p, True
    raise _not_found(kind, arg, [Path.cwd() / arg] + searched, variable, hint)


def aircraft_search(name: str, base) -> tuple[Path | None, list[Path]]:
    """The ``aircraft.toml`` a scenario in the folder ``base`` names with ``name`` (None if none), and every place
    looked at: ``base/NAME`` (a file), ``base/NAME/aircraft.toml``, ``DIR/NAME/aircraft.toml`` for each folder of
    ``$FLEXFLIGHT_AIRCRAFT``, then the shipped aircraft."""
    base = Path(base)
    searched = [base / name, base / name / "aircraft.toml"]
    if _looks_like_name(name) and "/" not in name:
        try:
            shipped = [aircraft_dir()]
        except FileNotFoundError:
            shipped = []
        searched += [d / name / "aircraft.toml" for d in _variable_dirs(AIRCRAFT_PATH_VARIABLE) + shipped]
    for c in searched:
        if c.is_file():
            return c, searched
    return None, searched


__all__ = ["AIRCRAFT_PATH_VARIABLE", "Example", "SCENARIO_PATH_VARIABLE", "aircraft_dir", "aircraft_file",
           "aircraft_search", "example", "examples", "find_file", "load_validation", "scenarios_dir", "shipped_root",
           "validation_file"]
