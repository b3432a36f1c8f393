"""A Rerun recording of a run: the deformed aircraft in 3D, its lift, the gust field, time series.

World frame: earth axes NED (x north, y east, z down; origin at the run's start point) logged as
they are, with ``ViewCoordinates.FRD`` on ``world`` so the viewer takes -z as up and the aircraft
appears upright. ``world/aircraft`` carries the pose (structural -> NED rotation and the NED position
of the structural origin, from ``FlightSimulation.pose()``); everything below it is in structural
axes (x aft, y right, z up, metres), exactly as ``FlightSimulation.geometry()`` returns it.

Timeline ``sim_time`` (a duration, the history's ``t``). Time series go to ``series/*`` at every
structural step, batched with ``send_columns`` every ``SERIES_FLUSH_S`` of simulated time; geometry, lift and the gust
field at the display rate. Entity paths, units and scales are listed in docs/telemetry.md.
"""

from __future__ import annotations

import math
import os
import re
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from urllib.parse import quote

import numpy as np

from flexflight.errors import FlexflightError, InputError
from flexflight.outputs import OutputFile

#: time series: (entity under ``series/``, record key, factor from the record's SI value, colour)
SERIES = (
    ("tip_deflection_m", "tip", 1.0, (31, 119, 180)),
    ("root_bending_moment_nm", "root_moment", 1.0, (214, 39, 40)),
    ("load_factor", "load_factor", 1.0, (44, 160, 44)),
    ("alpha_deg", "alpha", 180.0 / math.pi, (255, 127, 14)),
    ("airspeed_m_s", "airspeed", 1.0, (148, 103, 189)),
    ("altitude_m", "altitude", 1.0, (140, 86, 75)),
    ("elevator_deg", "elevator", 180.0 / math.pi, (227, 119, 194)),
)
#: lift arrows on the wings: metres of arrow per N/m of lift per unit span
LIFT_ARROW_M_PER_N_PER_M = 0.05
#: gust arrows: metres of arrow per m/s of gust velocity
GUST_ARROW_M_PER_M_S = 2.0
#: gust sampling grid around the aircraft: points along track x across track
GUST_GRID = (13, 5)
TIMELINE = "sim_time"
#: points of the flight path drawn at once (the last ones: 30 s at the default 10 Hz display rate)
PATH_POINTS = 300
#: the 3D view's eye at the start [NED, m]: behind, to the left of and above the aircraft, which it follows
EYE_NED = (-30.0, -35.0, -18.0)
VIEWER_PORT = 9876
#: the time series are sent in columns every this many simulated seconds (and at the end)
SERIES_FLUSH_S = 0.5
#: how long the end of a run waits for a live viewer to take the rest of the stream [s]
FLUSH_TIMEOUT_S = 10.0

_WING = (70, 130, 220)
_SURFACE = (120, 170, 120)
_BODY = (90, 90, 90)
_LIFT = (230, 160, 30)


def _panel_triangles(n: int) -> np.ndarray:
    """Triangles of the quad strip between two lines of n points (vertices: line a then line b)."""
    i = np.arange(n - 1)
    return np.concatenate([np.stack([i, i + 1, n + i], 1), np.stack([i + 1, n + i + 1, n + i], 1)]).astype(np.uint32)


def viewer_command(*args: str) -> list[str]:
    """The Rerun viewer shipped with rerun-sdk (the ``rerun`` beside this Python, as in a virtual environment that is
    not activated; else ``python -m rerun_cli``), bound to 127.0.0.1 (it binds 0.0.0.0 by default)."""
    exe = Path(sys.executable).parent / "rerun"
    base = [str(exe)] if exe.is_file() else [sys.executable, "-m", "rerun_cli"]
    return base + ["--bind", "127.0.0.1", *args]


def display_problem() -> str | None:
    """Why a viewer window cannot open here (None: it may): on Linux and the BSDs a window needs an X11 or
    Wayland display, named by ``$DISPLAY`` or ``$WAYLAND_DISPLAY``."""
    if sys.platform.startswith(("linux", "freebsd", "openbsd", "netbsd")) and not (
            os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return "no display here ($DISPLAY and $WAYLAND_DISPLAY are unset)"
    return None


def _last_line(log: Path) -> str:
    """The last line of a viewer's log that says something (Rerun's banner and progress lines are skipped)."""
    try:
        lines = log.read_text(errors="replace").splitlines()
    except OSError:
        return ""
    lines = [re.sub(r"\x1b\[[0-9;]*m", "", ln).strip() for ln in lines]
    errors = [ln for ln in lines if "ERROR" in ln or "rror" in ln or "panicked" in ln]
    return (errors or [ln for ln in lines if ln] or [""])[-1][:300]


def _port_open(port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(0.2)
        return s.connect_ex(("127.0.0.1", port)) == 0


def spawn_viewer(port: int = VIEWER_PORT) -> str:
    """A live viewer on 127.0.0.1:``port`` (reused if one is already listening); its gRPC URL.
    Without a display (:func:`display_problem`), or a viewer that exits or does not listen within 20 s, it is one
    InputError naming ``--spawn``."""
    if not _port_open(port):
        problem = display_problem()
        if problem is not None:
            raise InputError("command line", "--spawn", f"a display for the live viewer ({problem}): record with "
                             "--rrd FILE and open it with flexflight replay FILE --web (a browser), or stream to a "
                             "viewer elsewhere with --rerun-url")
        log = Path(tempfile.mkstemp(prefix="flexflight-viewer-", suffix=".log")[1])
        with open(log, "wb") as fh:
            viewer = subprocess.Popen(viewer_command("--port", str(port), "--expect-data-soon"), stdin=subprocess.DEVNULL,
                                      stdout=fh, stderr=fh, start_new_session=True)
        deadline = time.monotonic() + 20.0
        while not _port_open(port):
            if viewer.poll() is not None or time.monotonic() > deadline:
                why = "did not listen within 20 s" if viewer.poll() is None else \
                    f"exited with status {viewer.returncode}: {_last_line(log)}"
                raise InputError("command line", "--spawn", f"a Rerun viewer that starts here (it {why}; record with "
                                 "--rrd FILE and open it with flexflight replay FILE --web)")
            time.sleep(0.1)
        log.unlink(missing_ok=True)  # the viewer keeps writing to it, unnamed, while it lives
    return f"rerun+http://127.0.0.1:{port}/proxy"


def require_rerun(option: str):
    """The rerun module, or one InputError naming ``option`` saying how to install it (the ``viewer`` extra)."""
    try:
        import rerun
    except ImportError:
        raise InputError("command line", option, "rerun-sdk, which Rerun recordings and the viewer need: pip install "
                         "'flexflight[viewer]'") from None
    return rerun


def blueprint():
    """The default layout: the 3D view following the aircraft beside a grid of plots and the lift."""
    import rerun.blueprint as rrb

    plots = [rrb.TimeSeriesView(origin=f"series/{name}", name=name) for name, *_ in SERIES]
    lift = rrb.BarChartView(origin="lift/span", name="lift per span (N/m) against y (m)")
    view3d = rrb.Spatial3DView(origin="world", name="aircraft (NED, -z up)",
                               eye_controls=rrb.EyeControls3D(kind=rrb.Eye3DKind.Orbital, position=EYE_NED,
                                                              look_target=(0.0, 0.0, 0.0), eye_up=(0.0, 0.0, -1.0),
                                                              tracking_entity="world/aircraft"))
    return rrb.Blueprint(rrb.Horizontal(view3d, rrb.Grid(*plots, lift, grid_columns=2), column_shares=[3, 2]),
                         collapse_panels=True)


class RerunLogger:
    """Observer of a run that records it with Rerun (see the module docstring).

    Parameters
    ----------
    rrd : path, optional
        Write the recording to this ``.rrd`` file.
    url : str, optional
        Stream to a running viewer or gRPC server at this URL (``rerun+http://HOST:PORT/proxy``).
    spawn : bool
        Start a viewer on 127.0.0.1 (or reuse the one listening on port 9876) and stream to it.
    display_rate : float
        Geometry, lift and gust frames per simulated second [Hz]; the time series get every step.
    """

    name = "rerun"

    def __init__(self, *, rrd=None, url: str | None = None, spawn: bool = False, display_rate: float = 10.0,
                 force: bool = False):
        if not (display_rate > 0 and math.isfinite(display_rate)):
            raise InputError("command line", "--display-rate", "a positive rate in Hz", display_rate)
        if rrd is None and url is None and not spawn:
            raise InputError("command line", "--rrd/--spawn/--rerun-url", "at least one Rerun destination")
        if spawn and url is not None:
            raise InputError("command line", "--spawn/--rerun-url", "one live destination, not both")
        if url is not None and not (url.startswith("rerun+http://") or url.startswith("rerun+https://")
                                    or url.startswith("rerun://")):
            raise InputError("command line", "--rerun-url",
                             "a Rerun gRPC URL such as rerun+http://127.0.0.1:9876/proxy", url)
        rr = require_rerun("--rrd" if rrd is not None else "--spawn" if spawn else "--rerun-url")
        self.rr = rr
        self.rrd = None if rrd is None else str(rrd)
        self.url = spawn_viewer() if spawn else url  # before the trim: a viewer that cannot start fails now
        # the recording is written under a temporary name and renamed when the run ends (a failed run's is kept as
        # STEM.partial.rrd); checked now, with one message, rather than in Rerun's writer thread later
        self.file = None if rrd is None else OutputFile(rrd, force=force, text=False, key="--rrd")
        self.display_dt = 1.0 / display_rate
        self.rec = rr.RecordingStream("flexflight", recording_id=None)
        self.frames = 0
        self.wall = 0.0

    # ------------------------------------------------------------------ observer
    def start(self, sim, scenario) -> None:
        t0 = time.perf_counter()
        rr = self.rr
        geo = sim.geometry()
        bp = blueprint()
        sinks = []
        if self.file is not None:
            sinks.append(rr.FileSink(str(self.file.temp)))
        if self.url is not None:
            sinks.append(rr.GrpcSink(self.url))
        self.rec.set_sinks(*sinks, default_blueprint=bp)
        self.rec.send_recording_name(scenario.title or scenario.source)
        log = self.rec.log
        log("world", rr.ViewCoordinates.FRD, static=True)
        for name, _key, _factor, colour in SERIES:
            log(f"series/{name}", rr.SeriesLines(names=name, colors=[colour]), static=True)
        self.logged = {}  # entity -> the arrays last logged there (parts that did not move are not sent again)
        self.gust = sim.gust
        # a rigid run's geometry never changes (and geometry() rebuilds the rigid wings on every call)
        self.rigid_geometry = None if getattr(sim, "flexible", True) else geo
        self.span = max(float(np.ptp(np.concatenate([le[:, 1] for le, _ in geo["wings"].values()]))), 1.0)
        self.buffer = {"t": []} | {key: [] for _name, key, _f, _c in SERIES}
        self.path = []
        # the first frame is the first step's: before it, geometry() has the undeformed wings, not the trimmed
        self.next_frame = 0.0
        self.next_flush = SERIES_FLUSH_S
        self.wall += time.perf_counter() - t0

    def step(self, rec: dict, sim) -> None:
        t0 = time.perf_counter()
        buf = self.buffer
        buf["t"].append(rec["t"])
        for _name, key, _f, _c in SERIES:
            buf[key].append(rec.get(key, math.nan))
        if rec["t"] >= self.next_flush - 1e-9:
            self._flush_series()
            self.next_flush = rec["t"] + SERIES_FLUSH_S
        if rec["t"] >= self.next_frame - 1e-9:
            self._frame(rec["t"], sim, self.rigid_geometry or sim.geometry(), rec)
        self.wall += time.perf_counter() - t0

    def close(self, summary) -> dict:
        t0 = time.perf_counter()
        self._flush_series()
        error = None
        try:  # a viewer that went away must not hold the run: bounded wait when streaming
            self.rec.flush(timeout_sec=FLUSH_TIMEOUT_S if self.url is not None else 1e9)
        except RuntimeError as exc:
            error = str(exc)
        self.rec.disconnect()  # finishes the file (footer) and lets a viewer know the stream ended
        if self.file is not None:
            if summary is None:
                kept = self.file.keep_partial("the run failed")
                self.rrd = None if kept is None else str(kept)
            else:
                self.rrd = str(self.file.commit())
        self.wall += time.perf_counter() - t0
        return {"rrd": self.rrd, "url": self.url, "frames": self.frames, "logging_wall_s": self.wall,
                "stream_error": error}

    def shutdown(self) -> None:
        """The command ends: a recording never started (the run failed before it) leaves no file."""
        if self.file is not None and self.file.state == "open":
            self.file.keep_partial("the run failed before it started")

    # ------------------------------------------------------------------ logging
    def _flush_series(self) -> None:
        buf = self.buffer
        if not buf["t"]:
            return
        rr = self.rr
        index = [rr.TimeColumn(TIMELINE, duration=np.asarray(buf["t"]))]
        for name, key, factor, _c in SERIES:
            self.rec.send_columns(f"series/{name}", indexes=index,
                                  columns=rr.Scalars.columns(scalars=factor * np.asarray(buf[key], float)))
        for v in buf.values():
            v.clear()

    def _frame(self, t: float, sim, geo: dict, rec: dict) -> None:
        """One display frame: pose, deformed wings with their lift, extra lines, gust field, path."""
        rr = self.rr
        log = self.rec.log
        self.rec.set_time(TIMELINE, duration=t)
        rot, origin = sim.pose()
        log("world/aircraft", rr.Transform3D(translation=origin, mat3x3=rot))
        self.path.append(origin)
        del self.path[:-PATH_POINTS]  # a trail of bounded size: a long flight's recording grows linearly
        log("world/path", rr.LineStrips3D([np.asarray(self.path)], colors=[(200, 60, 60)], radii=0.05))
        # all wings in one entity per kind (one log call each: the display frame's cost)
        les, tes = zip(*geo["wings"].values())
        n = [len(le) for le in les]
        offsets = np.concatenate([[0], np.cumsum(2 * np.asarray(n))[:-1]])
        log("world/aircraft/wings/edges", rr.LineStrips3D([*les, *tes], colors=[_WING], radii=0.03))
        log("world/aircraft/wings/surface",
            rr.Mesh3D(vertex_positions=np.concatenate([np.concatenate([le, te]) for le, te in zip(les, tes)]),
                      triangle_indices=np.concatenate([_panel_triangles(k) + o for k, o in zip(n, offsets)]),
                      albedo_factor=(*_WING, 170)))
        mid = 0.5 * (np.concatenate(les) + np.concatenate(tes))
        lift = np.concatenate([np.asarray(geo["wing_lift"][name], float) for name in geo["wings"]])
        vectors = np.zeros_like(mid)
        vectors[:, 2] = LIFT_ARROW_M_PER_N_PER_M * lift  # the history's lift: structural z, per unit span
        log("world/aircraft/wings/lift", rr.Arrows3D(origins=mid, vectors=vectors, colors=[_LIFT], radii=0.02))
        order = np.argsort(mid[:, 1], kind="stable")  # the whole span, left tip to right tip
        log("lift/span", rr.BarChart(lift[order], abscissa=mid[order, 1], color=_LIFT))
        # the tail surfaces and bodies: rigid, or riding on a flexible fuselage; sent again only when they moved
        for name, lines in geo["surfaces"].items():
            base = f"world/aircraft/surfaces/{name}"
            if self._moved(base, [a for pair in lines for a in pair]):
                strips, verts, tris = [], [], []
                for le, te in lines:
                    strips += [le, te]
                    tris.append(_panel_triangles(len(le)) + sum(len(v) for v in verts))
                    verts.append(np.concatenate([le, te]))
                log(f"{base}/edges", rr.LineStrips3D(strips, colors=[_SURFACE], radii=0.02))
                log(f"{base}/surface", rr.Mesh3D(vertex_positions=np.concatenate(verts),
                                                 triangle_indices=np.concatenate(tris), albedo_factor=(*_SURFACE, 160)))
        for name, line in geo["bodies"].items():
            if self._moved(f"world/aircraft/bodies/{name}", [line]):
                log(f"world/aircraft/bodies/{name}", rr.LineStrips3D([line], colors=[_BODY], radii=0.08))
        for key, entry in geo.items():  # anything else (e.g. a modal fuselage): name -> deformed (n, 3) line
            if key in ("wings", "wing_lift", "surfaces", "bodies") or not isinstance(entry, dict):
                continue
            for name, line in entry.items():
                line = np.asarray(line, float)
                if line.ndim == 2 and line.shape[1] == 3:
                    log(f"world/aircraft/{key}/{name}", rr.LineStrips3D([line], colors=[_BODY], radii=0.06))
        if self.gust is not None:
            pts = self._gust_points(rot, origin)
            try:
                vel = np.asarray(self.gust.velocity(t, pts), float)
            except ValueError:  # e.g. a turbulence field sampled beyond its generated extent: no arrows now
                vel = None
            if vel is not None:
                log("world/gust", rr.Arrows3D(origins=pts, vectors=GUST_ARROW_M_PER_M_S * vel,
                                              colors=[(40, 170, 200)], radii=0.04))
        self.frames += 1
        self.next_frame = self.frames * self.display_dt

    def _moved(self, entity, arrays) -> bool:
        """True (and remembered) when ``arrays`` differ from what was last logged at ``entity``."""
        last = self.logged.get(entity)
        if last is not None and len(last) == len(arrays) and all(
                a.shape == b.shape and np.array_equal(a, b) for a, b in zip(last, arrays)):
            return False
        self.logged[entity] = [np.array(a, float) for a in arrays]
        return True

    def _gust_points(self, rot, origin) -> np.ndarray:
        """A horizontal grid through the structural origin, from half a span behind to 2.5 spans ahead
        along the heading and one span wide [NED, m]."""
        fwd = -rot[:, 0]  # structural x is aft
        fwd = np.array([fwd[0], fwd[1], 0.0])
        fwd = fwd / np.linalg.norm(fwd) if np.linalg.norm(fwd) > 1e-9 else np.array([1.0, 0.0, 0.0])
        right = np.array([-fwd[1], fwd[0], 0.0])
        a = np.linspace(-0.5, 2.5, GUST_GRID[0]) * self.span
        c = np.linspace(-0.5, 0.5, GUST_GRID[1]) * self.span
        return (origin + a[:, None, None] * fwd + c[None, :, None] * right).reshape(-1, 3)


#: the web viewer's HTTP port and the gRPC port it reads the recording from (``flexflight replay --web``)
WEB_VIEWER_PORT = 9090
WEB_GRPC_PORT = 9877
#: how long ``replay --web`` waits for the viewer's server to listen [s]
WEB_START_TIMEOUT_S = 60.0


def check_recording(path) -> Path:
    """``path`` as a Rerun recording: one InputError if it is missing or is not one."""
    p = Path(path)
    if not p.is_file():
        raise InputError(str(path), "<file>", "an existing .rrd file (flexflight run SCENARIO --rrd FILE)")
    require_rerun("replay")
    import rerun.chunk

    try:
        if not rerun.chunk.RrdReader(str(p)).recordings():
            raise ValueError("no recording")
    except Exception as exc:  # noqa: BLE001 -- whatever the reader says, the file is not a recording
        raise InputError(str(path), "<file>", f"a Rerun recording (.rrd) ({exc})") from None
    return p


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except (ProcessLookupError, PermissionError):
        return False
    return True


def _stop_group(proc, timeout: float = 5.0) -> None:
    """End ``proc`` (started with ``start_new_session``) and every process of its group: SIGTERM, then SIGKILL to
    what is left after ``timeout`` seconds."""
    import signal

    pgid = proc.pid
    if proc.poll() is None or _group_alive(pgid):
        try:
            os.killpg(pgid, signal.SIGTERM)
        except (ProcessLookupError, PermissionError):
            pass
        deadline = time.monotonic() + timeout
        while _group_alive(pgid) and time.monotonic() < deadline:
            proc.poll()  # reaps the wrapper, so that its group can empty
            time.sleep(0.05)
        if _group_alive(pgid):
            try:
                os.killpg(pgid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        pass


def web_viewer_url(web_port: int, grpc_port: int) -> str:
    """The address that opens Rerun's web viewer on 127.0.0.1:``web_port`` reading 127.0.0.1:``grpc_port``."""
    return f"http://127.0.0.1:{web_port}/?url={quote(f'rerun+http://127.0.0.1:{grpc_port}/proxy', safe='')}"


def replay(path, *, web: bool = False, web_port: int = WEB_VIEWER_PORT, grpc_port: int = WEB_GRPC_PORT,
           out=None) -> int:
    """``flexflight replay FILE.rrd``: check that FILE is a Rerun recording, then open it in the viewer shipped
    with rerun-sdk (bound to 127.0.0.1); returns the viewer's exit status.

    ``web``: serve Rerun's web viewer instead, on 127.0.0.1:``web_port`` (HTTP) reading the recording from
    127.0.0.1:``grpc_port`` (gRPC), print its address on ``out`` (stdout) once it listens, and serve until the
    command is interrupted (Ctrl-C). Without ``web`` and without a display (:func:`display_problem`) it is one
    InputError offering ``--web``. The viewer's own output (Rerun's banner, its log) goes to a log file, named in
    the one-line error when it fails."""
    p = check_recording(path)
    if not web:
        problem = display_problem()
        if problem is not None:
            raise InputError("command line", "replay", f"a display for the viewer's window ({problem}): flexflight "
                             f"replay {path} --web serves the viewer to a browser at http://127.0.0.1:{web_port}")
    for name, port in (("--web-port", web_port), ("--grpc-port", grpc_port)) if web else ():
        if _port_open(port):
            raise InputError("command line", name, f"a free port on 127.0.0.1 ({port} is in use)", port)
    fd, log_name = tempfile.mkstemp(prefix="flexflight-viewer-", suffix=".log")
    log = Path(log_name)
    args = [str(p)] + (["--serve-web", "--web-viewer-port", str(web_port), "--port", str(grpc_port)] if web else [])
    with os.fdopen(fd, "wb") as fh:
        # its own process group: rerun-sdk's ``rerun`` is a Python wrapper that starts the viewer's binary as its
        # child, and stopping the wrapper alone would leave the binary serving
        viewer = subprocess.Popen(viewer_command(*args), stdin=subprocess.DEVNULL, stdout=fh, stderr=fh,
                                  start_new_session=True)
    keep_log = False  # kept when an error names it
    try:
        if web:
            deadline = time.monotonic() + WEB_START_TIMEOUT_S
            while not (_port_open(web_port) and _port_open(grpc_port)):
                if viewer.poll() is not None or time.monotonic() > deadline:
                    why = f"did not listen within {WEB_START_TIMEOUT_S:g} s" if viewer.poll() is None else \
                        f"exited with status {viewer.returncode}: {_last_line(log) or 'no message'}"
                    keep_log = True
                    raise FlexflightError(f"Rerun's web viewer did not start (it {why}; its log: {log})")
                time.sleep(0.1)
            print(f"serving {p} in Rerun's web viewer at {web_viewer_url(web_port, grpc_port)} (bound to 127.0.0.1; "
                  "Ctrl-C stops it)", file=out or sys.stdout, flush=True)
        status = viewer.wait()
        if status != 0:
            keep_log = True
            raise FlexflightError(f"the Rerun viewer exited with status {status}: {_last_line(log) or 'no message'} "
                                  f"(its log: {log})")
    finally:
        _stop_group(viewer)  # interrupted (Ctrl-C), or it did not start: the viewer goes too
        if not keep_log:
            log.unlink(missing_ok=True)
    return 0


__all__ = ["RerunLogger", "SERIES", "blueprint", "check_recording", "display_problem", "replay", "require_rerun", "spawn_viewer",
           "viewer_command", "web_viewer_url"]
