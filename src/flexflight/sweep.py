"""``flexflight sweep SWEEP.toml``: many scenario runs (gust gradients, speeds, seeds, ...) on Dask.

A sweep file names a base scenario and the scenario keys to vary (lists or grids, full
factorial); see docs/sweep-format.md. Every case is the base scenario's TOML table with the
sweep's changes applied, parsed by the scenario parser itself, so a case is valid exactly
when the same scenario file would be.

Runs go to Dask distributed: an embedded ``LocalCluster`` on 127.0.0.1 (one single-threaded
worker process per core, no dashboard), or an existing scheduler. Only the client writes
files: it appends one row to ``DIR/results.csv`` (flushed and synced) as each case's future
completes, after writing that case's history to ``DIR/cases/<id>.csv``. A case's id is a
hash of its varied parameter values, so a re-run skips the ids already in the table; the
scheduler reruns the case of a worker that died (up to
``distributed.scheduler.allowed-failures`` times), and each future completes once, so no case
is lost or counted twice.

A results folder is checked whole before anything is written to it (:func:`inspect_folder`): a
new or empty folder, or one holding this sweep's ``sweep.json`` and a well-formed ``results.csv``;
anything else is refused (exit status 2) and left exactly as it was. At most ``MAX_CASES`` cases.
"""

from __future__ import annotations

import copy
import csv
import hashlib
import io
import itertools
import json
import math
import os
import re
import time
import uuid
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flexflight import __version__
from flexflight.errors import FlexflightError, InputError, NotConvergedError, StructuralFailureError
from flexflight.flight.scenario import Scenario, scenario_from_dict
from flexflight.interrupts import deferred, ignoring_sigint
from flexflight.outputs import write_atomic
from flexflight.tables import read_toml

_TOP = ("title", "description", "scenario", "remove", "set", "vary", "output")
_OUTPUT = ("histories", "envelope", "envelope_x")
_GRID = ("start", "stop", "count")
#: scenario keys a sweep may not change: the sweep decides where each case's history goes
_RESERVED = ("run.output",)
_SEGMENT = re.compile(r"^([A-Za-z_][A-Za-z0-9_\-]*)(?:\[(\d+)\])?$")
#: grid values are rounded to this many significant digits, so that ids and the table are tidy
_GRID_DIGITS = 12

#: a case's outcome in the table: the run's own failures are results, recorded with their message
STATUS = {NotConvergedError: "not_converged", StructuralFailureError: "structural_failure", InputError: "input_error"}
#: every status a row may have ("error": another FlexflightError)
STATUSES = ("ok", *STATUS.values(), "error")
#: the most cases a sweep may have (its grids and lists multiplied), checked before any case is built
MAX_CASES = 10_000
#: the largest results.csv and sweep.json read back [bytes]
MAX_RESULTS_BYTES = 256 * 2**20
MAX_MANIFEST_BYTES = 2**20
_ID = re.compile(r"^[0-9a-f]{16}$")

#: peaks and figures of a case, after its id, status and parameters
RESULT_COLUMNS = ("max_tip_deflection_m", "max_root_bending_moment_nm", "max_load_factor", "min_load_factor",
                  "gust_amplitude_m_s", "trim_alpha_deg", "trim_elevator_deg", "sim_time_s", "wall_s",
                  "real_time_factor", "worker", "history", "message")
#: the peaks the envelope plot shows
ENVELOPE = (("max_tip_deflection_m", "max tip deflection (m)"),
            ("max_root_bending_moment_nm", "max root bending moment (N m)"),
            ("max_load_factor", "max load factor"), ("min_load_factor", "min load factor"))


@dataclass(frozen=True)
class Case:
    """One run of a sweep: its id, the varied parameters' values (dotted key -> value) and its scenario
    as a TOML table (small to send to a worker: a turbulence field is generated where the case runs)."""

    id: str
    parameters: dict
    data: dict
    source: str
    base_dir: str

    def build_scenario(self) -> Scenario:
        return scenario_from_dict(self.data, self.source, self.base_dir)


@dataclass(frozen=True)
class Sweep:
    """A parsed sweep file: the base scenario, the fixed changes, the varied keys and every case."""

    source: str
    title: str
    scenario_path: Path
    scenario_sha256: str
    fixed: dict
    remove: tuple[str, ...]
    parameters: tuple[str, ...]
    cases: tuple[Case, ...]
    histories: bool
    envelope: bool
    envelope_x: str | None

    def manifest(self) -> dict:
        """What a results folder must agree with to be resumed (the varied values may grow)."""
        return {"scenario": str(self.scenario_path), "scenario_sha256": self.scenario_sha256,
                "set": self.fixed, "remove": list(self.remove), "parameters": list(self.parameters)}

    def columns(self) -> list[str]:
        return ["id", "status", *self.parameters, *RESULT_COLUMNS]


# --------------------------------------------------------------------------- parsing


def _canonical(value):
    """A value as the case id sees it: an integral float is its integer (25.0 and 25 are one case)."""
    if isinstance(value, float) and value.is_integer():
        return int(value)
    if isinstance(value, list):
        return [_canonical(v) for v in value]
    if isinstance(value, dict):
        return {k: _canonical(v) for k, v in value.items()}
    return value


def case_id(parameters: dict) -> str:
    """A stable id of a case: the first 16 hex digits of the SHA-256 of its parameters as canonical JSON
    (numbers by value: 25 and 25.0 give one id, so a refined grid keeps the old cases' ids)."""
    text = json.dumps(_canonical(parameters), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _split(key: str) -> list[tuple[str, int | None]] | None:
    """``"gust.gradient"`` -> [("gust", None), ("gradient", None)]; ``"inputs[0].start"``; ``"jsbsim.a/b"``."""
    head, _, rest = key.partition(".")
    if head == "jsbsim" and rest:
        return [("jsbsim", None), (rest, None)]
    out = []
    for seg in key.split("."):
        m = _SEGMENT.match(seg)
        if m is None:
            return None
        out.append((m.group(1), None if m.group(2) is None else int(m.group(2))))
    return out


def _walk(data: dict, path, create: bool):
    """The table holding the last segment of ``path`` and that segment's name (None when absent)."""
    node = data
    for name, index in path[:-1]:
        if name not in node:
            if not create or index is not None:
                return None, None
            node[name] = {}
        node = node[name]
        if index is not None:
            if not isinstance(node, list) or index >= len(node):
                return None, None
            node = node[index]
        if not isinstance(node, dict):
            return None, None
    name, index = path[-1]
    if index is not None:
        if not isinstance(node.get(name), list) or index >= len(node[name]):
            return None, None
        return node[name], index
    return node, name


def _assign(data: dict, path, value) -> bool:
    node, name = _walk(data, path, create=True)
    if node is None:
        return False
    node[name] = copy.deepcopy(value)
    return True


def _delete(data: dict, path) -> bool:
    node, name = _walk(data, path, create=False)
    if node is None or (isinstance(node, dict) and name not in node):
        return False
    del node[name]
    return True


class _SweepReader:
    def __init__(self, source: str):
        self.source = source

    def fail(self, key, expected, got=None, *, has_got=None):
        raise InputError(self.source, key, expected, got, has_got=has_got)

    def key(self, where: str, key) -> list:
        label = f'{where}."{key}"'
        path = _split(key) if isinstance(key, str) else None
        if path is None:
            self.fail(label, 'a dotted scenario key such as "gust.gradient", "flight.speed" or "inputs[0].start"')
        if key in _RESERVED:
            self.fail(label, f"a key other than {', '.join(_RESERVED)} (the sweep writes each case's history "
                      "to DIR/cases/<id>.csv)")
        return path

    def values(self, key: str, spec) -> list:
        label = f'vary."{key}"'
        if isinstance(spec, list):
            if not spec:
                self.fail(label, "a non-empty list of values, or a grid {start, stop, count}", spec, has_got=True)
            if len(spec) > MAX_CASES:
                self.fail(label, f"a list of at most {MAX_CASES:,} values", f"{len(spec):,} values", has_got=True)
            seen = set()
            for v in spec:
                token = json.dumps(_canonical(v), sort_keys=True)
                if token in seen:
                    self.fail(label, "a list of distinct values", v, has_got=True)
                seen.add(token)
            return list(spec)
        if isinstance(spec, dict):
            for k in spec:
                if k not in _GRID:
                    self.fail(f"{label}.{k}", f"a known key (allowed keys in a grid: {', '.join(_GRID)})",
                              "unknown key", has_got=False)
            for k in ("start", "stop"):
                v = spec.get(k)
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                    self.fail(f"{label}.{k}", "a finite number" + (" (required key is missing)" if k not in spec
                                                                  else ""), v, has_got=k in spec)
            n = spec.get("count")
            if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_CASES:
                self.fail(f"{label}.count", f"an integer 1..{MAX_CASES:,}" + ("" if "count" in spec else
                                                                              " (required key is missing)"), n,
                          has_got="count" in spec)
            if n == 1 and spec["stop"] != spec["start"]:
                self.fail(f"{label}.count", "an integer >= 2 when stop differs from start", n, has_got=True)
            a, b = spec["start"], spec["stop"]
            if isinstance(a, int) and isinstance(b, int) and (n == 1 or (b - a) % (n - 1) == 0):
                return [a + k * ((b - a) // (n - 1) if n > 1 else 0) for k in range(n)]  # integers stay integers
            grid = np.linspace(float(a), float(b), n)
            return [float(f"{v:.{_GRID_DIGITS}g}") for v in grid]
        self.fail(label, "a list of values, or a grid {start = ..., stop = ..., count = ...}", spec, has_got=True)


def load_sweep(path) -> Sweep:
    """Parse a sweep file and build every case's scenario (so every case is checked before any runs)."""
    path = Path(path)
    src = str(path)
    data = read_toml(path)
    r = _SweepReader(src)
    for k in data:
        if k not in _TOP:
            r.fail(k, f"a known key (allowed keys at the top level: {', '.join(_TOP)})", "unknown key",
                   has_got=False)
    for k in ("title", "description"):
        if k in data and not isinstance(data[k], str):
            r.fail(k, "a string", data[k], has_got=True)
    name = data.get("scenario")
    if not isinstance(name, str) or not name:
        r.fail("scenario", "the base scenario: a file, relative to the sweep file, or the name of one"
               + ("" if "scenario" in data else " (required key is missing)"), name, has_got="scenario" in data)
    base = (path.parent / name).resolve()
    if not base.is_file():
        from flexflight.paths import find_file

        try:  # a name (hale_gust): looked up as flexflight run looks it up
            base = find_file(name, "scenario")[0].resolve() if not (path.parent / name).exists() else base
        except InputError as exc:
            r.fail("scenario", f"a scenario file relative to the sweep file ({base} is none), or {exc.expected}",
                   name, has_got=True)
        if not base.is_file():
            r.fail("scenario", f"an existing scenario file (looked for {base})", name, has_got=True)
    base_data = read_toml(base)
    base_text = base.read_bytes()

    remove = data.get("remove", [])
    if not isinstance(remove, list) or not all(isinstance(k, str) for k in remove):
        r.fail("remove", "a list of dotted scenario keys to delete from the base scenario", remove, has_got=True)
    remove_paths = [(k, r.key("remove", k)) for k in remove]
    fixed = data.get("set", {})
    if not isinstance(fixed, dict):
        r.fail("set", 'a table of dotted scenario keys -> values, e.g. "run.duration" = 4.0', fixed, has_got=True)
    fixed_paths = [(k, r.key("set", k)) for k in fixed]
    vary = data.get("vary")
    if not isinstance(vary, dict) or not vary:
        r.fail("vary", 'a table of dotted scenario keys -> lists or grids, e.g. "gust.gradient" = [10.0, 20.0]'
               + ("" if "vary" in data else " (required key is missing)"), vary, has_got="vary" in data)
    vary_paths = [(k, r.key("vary", k)) for k in vary]
    for k, _ in vary_paths:
        if k in fixed:
            r.fail(f'vary."{k}"', 'a key not also in [set]', vary[k], has_got=True)
    values = {k: r.values(k, v) for k, v in vary.items()}
    n_cases = math.prod(len(v) for v in values.values())
    if n_cases > MAX_CASES:
        r.fail("vary", f"at most {MAX_CASES:,} cases (the product of the varied values' counts)",
               f"{n_cases:,} cases", has_got=True)

    out = data.get("output", {})
    if not isinstance(out, dict):
        r.fail("output", "a table [output]", out, has_got=True)
    for k in out:
        if k not in _OUTPUT:
            r.fail(f"output.{k}", f"a known key (allowed keys in [output]: {', '.join(_OUTPUT)})", "unknown key",
                   has_got=False)
    flags = {}
    for k in ("histories", "envelope"):
        v = out.get(k, True)
        if not isinstance(v, bool):
            r.fail(f"output.{k}", "true or false", v, has_got=True)
        flags[k] = v
    numeric = [k for k in vary if all(not isinstance(v, bool) and isinstance(v, (int, float)) for v in values[k])]
    ex = out.get("envelope_x")
    if ex is not None and ex not in numeric:
        r.fail("output.envelope_x", f"one of the numeric varied keys ({', '.join(numeric) or 'none'})", ex,
               has_got=True)
    if ex is None:
        ex = "gust.gradient" if "gust.gradient" in numeric else (numeric[0] if numeric else None)

    for k, p in remove_paths:
        if not _delete(base_data, p):
            r.fail(f'remove."{k}"', f"a key present in the base scenario {base}", k, has_got=True)
    blame = {k: f'remove."{k}"' for k in remove} | {k: f'set."{k}"' for k in fixed} | {k: f'vary."{k}"' for k in vary}
    cases, aircraft_dirs = [], set()
    for combo in itertools.product(*values.values()):
        params = dict(zip(values, combo))
        cid = case_id(params)  # distinct values (checked above) give distinct JSON, hence distinct ids
        case_data = copy.deepcopy(base_data)
        for (k, p), (_, v) in itertools.chain(zip(fixed_paths, fixed.items()), zip(vary_paths, params.items())):
            if not _assign(case_data, p, v):
                r.fail(blame[k], f"a key whose enclosing tables (and array items) exist as such in the base "
                       f"scenario {base}", v, has_got=True)
        case = Case(id=cid, parameters=params, data=case_data, source=f"{base} [sweep case {cid}]",
                    base_dir=str(base.parent))
        try:
            aircraft_dirs.add(str(case.build_scenario().aircraft_path.parent))  # every case checked; workers build their own
        except InputError as exc:
            culprit = next((k for k in [*vary, *fixed, *remove]
                            if exc.key == k or exc.key.startswith((k + ".", k + "["))), None)
            if culprit in remove and culprit not in params and culprit not in fixed:
                r.fail(blame[culprit], f"a key the scenario can do without ({exc.key}: expected {exc.expected})",
                       culprit, has_got=True)
            value = params.get(culprit, fixed.get(culprit))
            if culprit is None:
                r.fail("scenario", f"a base scenario that is valid with this sweep's changes (case {params}: "
                       f"{exc})", name, has_got=True)
            r.fail(blame[culprit], f"a value the scenario accepts ({exc.key}: expected {exc.expected})", value,
                   has_got=True)
        cases.append(case)
    _check_jsbsim_properties(cases, base, blame, r)
    # the physics the results come from: the base scenario, the aircraft files its cases fly, the code
    digest = hashlib.sha256(base_text)
    for folder in sorted(aircraft_dirs):
        for f in sorted(Path(folder).glob("*.toml")):
            digest.update(f.name.encode() + f.read_bytes())
    digest.update(f"flexflight {__version__}".encode())
    return Sweep(source=src, title=data.get("title", ""), scenario_path=base,
                 scenario_sha256=digest.hexdigest(), fixed=dict(fixed), remove=tuple(remove),
                 parameters=tuple(vary), cases=tuple(cases), histories=flags["histories"],
                 envelope=flags["envelope"], envelope_x=ex)


def _check_jsbsim_properties(cases, base, blame, r):
    """Every case's ``[jsbsim]`` properties exist in its aircraft's JSBSim model and are writable, checked once
    per aircraft and property set (a JSBSim model is loaded for each); the key that brought a bad one is named."""
    from flexflight.flight.aircraft import load_aircraft
    from flexflight.flight.jsbsim import JSBSimModel
    from flexflight.flight.run import jsbsim_property_problem

    wanted = {}
    for case in cases:
        sc = case.build_scenario()
        if sc.jsbsim_properties:
            wanted.setdefault(sc.aircraft_path, set()).update(name for name, _ in sc.jsbsim_properties)
    for path, names in wanted.items():
        problem = jsbsim_property_problem(JSBSimModel(load_aircraft(path)), sorted(names))
        if problem is not None:
            key = f"jsbsim.{problem[0]}"
            if key in blame:
                r.fail(blame[key], problem[1])
            raise InputError(str(base), key, problem[1])


# --------------------------------------------------------------------------- one case (on a worker)


def run_case(case: Case, histories: bool = True) -> dict:
    """Run one case; return its figures (and its history as CSV text when ``histories``).

    The run's own failures (not converged, structural failure, bad input) are results: they
    come back with their status and message. Anything else is raised, so that Dask reports it
    and the case stays unrecorded (a re-run tries it again).
    """
    from flexflight.flight.run import run_scenario

    try:
        from distributed import get_worker

        worker = get_worker().address
    except (ImportError, ValueError):
        worker = f"pid {os.getpid()}"
    row = {c: None for c in RESULT_COLUMNS}
    row["worker"] = worker
    scenario = case.build_scenario()
    amp = getattr(scenario.gust, "amplitude", None)
    row["gust_amplitude_m_s"] = None if amp is None else float(amp)
    out = io.StringIO() if histories else None  # in memory: a killed worker leaves no file behind
    try:
        s = run_scenario(scenario, out=out)
    except FlexflightError as exc:
        status = next((v for k, v in STATUS.items() if isinstance(exc, k)), "error")
        row.update(status=status, message=str(exc))
    else:
        row.update(status="ok", message="", **{k: s[k] for k in RESULT_COLUMNS[:4]},
                   trim_alpha_deg=s["trim"]["alpha_deg"], trim_elevator_deg=s["trim"]["elevator_deg"],
                   sim_time_s=s["sim_time_s"], wall_s=s["wall_s"], real_time_factor=s["real_time_factor"])
        if not s["flexible"]:  # rigid wings have no deflection or wing bending moment: not a zero peak
            row.update(max_tip_deflection_m=None, max_root_bending_moment_nm=None)
    text = None if out is None else out.getvalue()
    row["history_text"] = text or None  # a failed case's rows end with its "# partial:" line
    return row


# --------------------------------------------------------------------------- the results table


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)  # round-trips exactly
    if isinstance(v, (list, dict)):
        return json.dumps(v)
    return str(v)


def read_results(path) -> list[dict]:
    """The rows of a results.csv as dicts of strings (an empty list if there is no file)."""
    path = Path(path)
    if not path.is_file():
        return []
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


@dataclass(frozen=True)
class FolderState:
    """What :func:`inspect_folder` found in a results folder (nothing is changed by looking)."""

    exists: bool
    manifest: bool  # sweep.json is there (and agrees with the sweep)
    done: frozenset  # ids already in results.csv
    cut: int | None  # the length results.csv is cut to (a last row without its newline), or None


def _fail_folder(out: Path, expected: str, got=None):
    raise InputError(str(out), "--out", expected, got, has_got=got is not None)


def _read_manifest(path: Path, sweep: Sweep) -> None:
    expected_file = "the sweep.json flexflight writes (a JSON object)"
    if path.stat().st_size > MAX_MANIFEST_BYTES:
        raise InputError(str(path), "<file>", f"{expected_file} of at most {MAX_MANIFEST_BYTES:,} bytes: this is not "
                         "a results folder of flexflight's; use another --out folder")
    try:
        have = json.loads(path.read_bytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(str(path), "<json>", f"{expected_file}; it is damaged ({exc}): use another --out folder, or "
                         "delete the folder's sweep.json and results.csv to start again") from None
    if not isinstance(have, dict):
        raise InputError(str(path), "<json>", f"{expected_file}; use another --out folder", type(have).__name__,
                         has_got=True)
    for k, v in sweep.manifest().items():
        if have.get(k) != v:
            raise InputError(str(path), k, f"{v!r} as in {sweep.source} (the folder holds the results of a "
                             "sweep with other fixed settings; use another --out folder)", have.get(k),
                             has_got=True)


def _read_table(path: Path, columns: list[str]) -> tuple[frozenset, int | None]:
    """The ids of a results.csv checked row by row, and the length to cut a last row without its newline to."""
    size = path.stat().st_size
    if size > MAX_RESULTS_BYTES:
        raise InputError(str(path), "<file>", f"a results table of at most {MAX_RESULTS_BYTES:,} bytes",
                         f"{size:,} bytes", has_got=True)
    raw = path.read_bytes()
    cut = None
    if raw and not raw.endswith(b"\n"):  # a row cut short by a crash: dropped, its case runs again
        cut = raw.rfind(b"\n") + 1
        raw = raw[:cut]
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        raise InputError(str(path), f"line {line}", "UTF-8 text as flexflight writes it (this is not a results "
                         "table of flexflight's; use another --out folder)") from None
    rows = csv.reader(io.StringIO(text, newline=""))
    header = next(rows, None)
    if header is None:
        return frozenset(), cut
    if header != columns:
        raise InputError(str(path), "<header>", f"the columns of this sweep ({', '.join(columns)}): it "
                         "holds another sweep's results; use another --out folder", header, has_got=True)
    done = {}
    for n, row in enumerate(rows, 2):
        why = None
        if len(row) != len(columns):
            why = f"{len(columns)} fields (it has {len(row)})"
        elif not _ID.match(row[0]):
            why = "a case id of 16 hexadecimal digits first"
        elif row[1] not in STATUSES:
            why = f"a status ({', '.join(STATUSES)}) second"
        elif row[0] in done:
            why = f"a case not recorded before (line {done[row[0]]} has it already)"
        if why is not None:
            raise InputError(str(path), f"line {n}", f"a row as flexflight writes it: {why}; the table was edited or "
                             "damaged (repair or delete the line to resume)", ",".join(row)[:80], has_got=True)
        done[row[0]] = n
    return frozenset(done), cut


def inspect_folder(out, sweep: Sweep) -> FolderState:
    """Check the results folder ``out`` for ``sweep`` without changing anything: a new or empty folder, or one
    with this sweep's sweep.json and a well-formed results.csv (rows of this sweep's columns, distinct case ids,
    known statuses). Anything else is one InputError."""
    out = Path(out)
    if not out.exists():
        up = out.parent
        while not up.exists() and up != up.parent:
            up = up.parent
        if not up.is_dir():
            _fail_folder(out, f"a folder that can be made ({up} is a file)")
        return FolderState(exists=False, manifest=False, done=frozenset(), cut=None)
    if not out.is_dir():
        _fail_folder(out, "a results folder (this is a file)")
    manifest, results = out / "sweep.json", out / "results.csv"
    names = sorted(p.name for p in out.iterdir() if p.name != ".lock")
    if not manifest.is_file():
        if names:
            _fail_folder(out, "a new or empty folder, or a results folder of this sweep (this one holds "
                         f"{', '.join(names[:5])}{', ...' if len(names) > 5 else ''} and no sweep.json)")
        return FolderState(exists=True, manifest=False, done=frozenset(), cut=None)
    _read_manifest(manifest, sweep)
    if (out / "cases").exists() and not (out / "cases").is_dir():
        _fail_folder(out, "a results folder whose cases/ is a folder")
    done, cut = frozenset(), None
    if results.exists():
        if not results.is_file():
            _fail_folder(out, "a results folder whose results.csv is a file")
        done, cut = _read_table(results, sweep.columns())
    return FolderState(exists=True, manifest=True, done=done, cut=cut)


def _open_results(path: Path, columns: list[str], state: FolderState):
    """Open results.csv for appending (after :func:`inspect_folder`): drop a last row cut short by a crash, write
    the header of a new table; return (file, writer)."""
    with deferred():
        if state.cut is not None:
            with open(path, "r+b") as fh:
                fh.truncate(state.cut)
        fresh = not path.is_file() or path.stat().st_size == 0
        fh = open(path, "a", newline="", encoding="utf-8")
        writer = csv.writer(fh)
        if fresh:
            writer.writerow(columns)
            fh.flush()
            os.fsync(fh.fileno())
    return fh, writer


@contextmanager
def _folder_lock(out: Path):
    """Hold an exclusive lock on ``out`` for the sweep's lifetime: two sweeps appending to one table would
    run and record the same cases twice. The lock (flock) goes with the process, so none is ever stale."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX: no lock
        yield
        return
    fd = os.open(out / ".lock", os.O_RDWR | os.O_CREAT, 0o666)  # not truncated: another sweep's pid stays
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise InputError(str(out), "--out", "a results folder no other flexflight sweep is writing to "
                             "(another one holds its lock)") from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        yield
    finally:
        os.close(fd)


# --------------------------------------------------------------------------- Dask


def _warm_worker():
    """Import the physics once per worker, before any case is timed."""
    import flexflight.flight.run  # noqa: F401

    return os.getpid()


@contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None):
    """A Dask client: connected to ``scheduler`` (an address), or to an embedded LocalCluster of ``workers``
    single-threaded worker processes (default: one per core) on 127.0.0.1 without a dashboard, started
    here and closed on exit."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:  # pragma: no cover - a core dependency
        raise InputError("command line", "sweep", "the dask[distributed] package (pip install 'dask[distributed]')")
    if scheduler is not None:
        if workers is not None:
            raise InputError("command line", "--workers", "no --workers with --scheduler (the cluster has its own)",
                             workers)
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError("command line", "--scheduler", f"the address of a running Dask scheduler ({exc})",
                             scheduler) from None
        with client:
            yield client
        return
    from flexflight.scratch import scratch_dir

    n = (os.cpu_count() or 1) if workers is None else workers
    if n < 1:
        raise InputError("command line", "--workers", "an integer >= 1", n)
    # the workers' space in a scratch folder (removed however the sweep ends); the worker processes ignore SIGINT
    # (a terminal's Ctrl-C reaches them too): this process closes them
    import dask

    with scratch_dir("dask") as space, dask.config.set({"temporary-directory": str(space)}):
        with ignoring_sigint():
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                                   dashboard_address=None, local_directory=str(space))
        with cluster, Client(cluster) as client:
            client.wait_for_workers(n)
            yield client


def _mark_folder(out: Path, sweep: Sweep, state: str) -> None:
    """sweep.json: the manifest, and how the last sweep on the folder ended (``state``)."""
    write_atomic(out / "sweep.json", json.dumps({"sweep": sweep.source, **sweep.manifest(), "state": state},
                                                indent=1) + "\n")


def _describe(params: dict) -> str:
    return " ".join(f"{k}={_cell(v)}" for k, v in params.items())


def run_sweep(sweep: Sweep, out, *, scheduler: str | None = None, workers: int | None = None,
              client=None, log=None) -> dict:
    """Run the cases of ``sweep`` not yet in ``out/results.csv``; return a summary.

    ``client``: an existing ``distributed.Client`` to use (else one from :func:`dask_client`).
    ``log``: a text stream for one line per finished case (default: none).
    """
    out = Path(out)
    inspect_folder(out, sweep)  # a folder that is refused is left exactly as it was
    out.mkdir(parents=True, exist_ok=True)
    with _folder_lock(out):
        return _run_locked(sweep, out, scheduler, workers, client, log)


def _run_locked(sweep: Sweep, out: Path, scheduler, workers, client, log) -> dict:
    state = inspect_folder(out, sweep)  # again, under the lock
    _mark_folder(out, sweep, "running (a sweep that was killed leaves this: the same command resumes it)")
    cases_dir = out / "cases"
    if sweep.histories:
        cases_dir.mkdir(exist_ok=True)
        for p in cases_dir.glob(".*.part"):  # a history a killed sweep was writing: its case runs again
            p.unlink(missing_ok=True)
    results = out / "results.csv"
    columns = sweep.columns()
    fh, writer = _open_results(results, columns, state)
    done = set(state.done)
    todo = [c for c in sweep.cases if c.id not in done]
    skipped = len(sweep.cases) - len(todo)
    statuses, unfinished = {}, []
    wall0 = time.perf_counter()
    run_wall = 0.0
    n_workers = None
    try:
        if todo:
            if log is not None and client is None:
                print(f"{len(todo)} cases to run; " + (f"connecting to {scheduler}" if scheduler else
                      f"starting {workers or os.cpu_count() or 1} local Dask workers on 127.0.0.1"), file=log,
                      flush=True)
            ctx = dask_client(scheduler, workers) if client is None else _as_context(client)
            with ctx as cl:
                cl.run(_warm_worker)
                n_workers = len(cl.scheduler_info(n_workers=-1)["workers"])
                from distributed import as_completed

                token = uuid.uuid4().hex[:8]
                t0 = time.perf_counter()
                futures = {}
                for c in todo:
                    f = cl.submit(run_case, c, sweep.histories, key=f"flexflight-case-{c.id}-{token}",
                                  pure=False)
                    futures[f.key] = (f, c)
                for k, fut in enumerate(as_completed([f for f, _ in futures.values()]), 1):
                    _, case = futures.pop(fut.key)
                    try:
                        res = fut.result()
                    except Exception as exc:  # the case did not run to an outcome (e.g. KilledWorker): not recorded
                        unfinished.append({"id": case.id, "parameters": case.parameters,
                                           "error": f"{type(exc).__name__}: {exc}"})
                        if log is not None:
                            print(f"[{k}/{len(todo)}] {case.id} NOT RUN ({type(exc).__name__}: {exc}); "
                                  f"{_describe(case.parameters)}", file=log, flush=True)
                        continue
                    finally:
                        fut.release()
                    text = res.pop("history_text")
                    with deferred():  # the history, then its row: a signal waits until both are on disk
                        if text is not None:
                            # a failed case's history (its last line "# partial: ...") is named as partial
                            hist = cases_dir / f"{case.id}{'' if res['status'] == 'ok' else '.partial'}.csv"
                            write_atomic(hist, text)
                            res["history"] = str(Path("cases") / hist.name)
                        writer.writerow([_cell(v) for v in
                                         [case.id, res["status"], *case.parameters.values(),
                                          *(res[c] for c in RESULT_COLUMNS)]])
                        fh.flush()
                        os.fsync(fh.fileno())
                    done.add(case.id)
                    statuses[res["status"]] = statuses.get(res["status"], 0) + 1
                    if log is not None:
                        what = res["message"]
                        if res["status"] == "ok":
                            what = f"n {res['min_load_factor']:.3f}..{res['max_load_factor']:.3f}"
                            if res["max_tip_deflection_m"] is not None:
                                what += (f", tip {res['max_tip_deflection_m']:.3f} m, root "
                                         f"{res['max_root_bending_moment_nm']:.1f} N m")
                        print(f"[{k}/{len(todo)}] {case.id} {res['status']}  {_describe(case.parameters)}  {what}",
                              file=log, flush=True)
                run_wall = time.perf_counter() - t0
    except BaseException as exc:
        fh.close()
        from flexflight.outputs import reason_of

        n_done = sum(c.id in done for c in sweep.cases)
        _mark_folder(out, sweep, f"stopped: {reason_of(exc)}; {n_done} of {len(sweep.cases)} cases in results.csv "
                     "(the same command resumes)")
        exc.partial_outputs = (*getattr(exc, "partial_outputs", ()),
                               f"{results}: {n_done} of {len(sweep.cases)} cases; the same command resumes the sweep")
        raise
    fh.close()
    n_done = sum(c.id in done for c in sweep.cases)
    _mark_folder(out, sweep, "complete" if n_done == len(sweep.cases) else
                 f"incomplete: {n_done} of {len(sweep.cases)} cases in results.csv (the same command resumes)")
    envelope = None
    if sweep.envelope:
        envelope = plot_envelope(sweep, results, out / "envelope.png", log=log)
    return {"sweep": sweep.source, "out": str(out), "results": str(results), "cases": len(sweep.cases),
            "skipped": skipped, "run": len(todo) - len(unfinished), "statuses": statuses,
            "unfinished": unfinished, "workers": n_workers, "scheduler": scheduler,
            "run_wall_s": run_wall, "wall_s": time.perf_counter() - wall0,
            "cases_per_minute": (len(todo) - len(unfinished)) / run_wall * 60.0 if run_wall > 0 else None,
            "envelope": None if envelope is None else str(envelope)}


@contextmanager
def _as_context(client):
    yield client


# --------------------------------------------------------------------------- envelope plot


def plot_envelope(sweep: Sweep, results, png, *, log=None):
    """Peaks against ``sweep.envelope_x`` (H by default), one line per combination of the other
    parameters, from every ``ok`` row of ``results``. Returns the PNG path, or None (no numeric
    parameter, no finished case, or matplotlib missing: the reason goes to ``log``)."""
    x = sweep.envelope_x
    rows = [r for r in read_results(results) if r["status"] == "ok"]
    why = None
    if x is None:
        why = "no numeric parameter to plot against"
    elif not rows:
        why = "no finished case"
    else:
        try:
            import matplotlib

            matplotlib.use("Agg")
            import matplotlib.pyplot as plt
        except ImportError:
            why = "matplotlib is not installed (pip install matplotlib)"
    if why is not None:
        if log is not None:
            print(f"envelope plot skipped: {why}", file=log, flush=True)
        return None
    others = [k for k in sweep.parameters if k != x]
    groups = {}
    for r in rows:
        groups.setdefault(tuple(r[k] for k in others), []).append(r)
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5), sharex=True)
    for label, grp in sorted(groups.items()):
        xs = np.array([float(r[x]) for r in grp])
        order = np.argsort(xs)
        name = ", ".join(f"{k} = {v}" for k, v in zip(others, label)) or None
        for ax, (col, _) in zip(axes.flat, ENVELOPE):
            ys = np.array([float(r[col]) if r[col] != "" else np.nan for r in grp])  # blank: rigid wings
            ax.plot(xs[order], ys[order], "o-", label=name)  # all-NaN draws nothing but keeps the colours
    for ax, (_, title) in zip(axes.flat, ENVELOPE):
        ax.set_ylabel(title)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel(f"{x} (m)" if x == "gust.gradient" else x)
    if x == "gust.gradient":
        from flexflight.aero.atmosphere import FOOT

        for ax in axes[0]:
            top = ax.secondary_xaxis("top", functions=(lambda m: m / FOOT, lambda ft: ft * FOOT))
            top.set_xlabel("H (ft)")
    if len(groups) > 1:
        axes[1, 0].legend(fontsize=8)
    fig.suptitle(sweep.title or sweep.source, fontsize=10)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, dpi=110, format="png")
    plt.close(fig)
    return write_atomic(png, buf.getvalue())


__all__ = ["Case", "Sweep", "load_sweep", "run_sweep", "run_case", "case_id", "dask_client", "read_results",
           "inspect_folder", "plot_envelope", "RESULT_COLUMNS", "MAX_CASES"]
