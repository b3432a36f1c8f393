"""``flexflight replay FILE --web`` in a real browser: the served web viewer, opened in headless Chromium (Debian's
chromium, driven by playwright), draws the recording's aircraft. The screenshot is kept under the test's tmp_path.

The browser comes from Debian (``apt-get install chromium``, which .ci/run does and which this test's set-up does
as root where apt-get exists); playwright is a test extra and downloads no browser. Only where no Chromium can be
had does the test skip, saying why.
"""

import os
import re
import select
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from flexflight.cli import main
from flexflight.paths import scenarios_dir

#: the wing mesh's colour in the recording (flexflight.telemetry.rerun_log's _WING = (70, 130, 220)), lit and
#: blended by the viewer into light blues: a pixel counts as the mesh where blue exceeds red by 40 and green by 20
#: (grid lines and the background are grey or white, the flight path red, the bodies grey, the tail green)
BLUE_OVER_RED, BLUE_OVER_GREEN = 40, 20
#: the 3D view is the left part of the default layout (rerun_log.blueprint: the plots are on the right)
VIEW_FRACTION = 0.55
#: mesh pixels the 3D view must show: the HALE wing at the default camera covers about 1400 of a 1280 x 800
#: page (seen on Chromium 156 with SwiftShader); a blank or failed page has none. A third of it allows
#: another camera distance or font size, still far from zero.
MIN_MESH_PIXELS = 450
#: how long the page may take to load the viewer (about 20 MB of WebAssembly) and draw the recording
RENDER_TIMEOUT_S = 90.0
#: Chromium's flags as root in a closed network (no sandbox; no background connections, which are refused here;
#: WebGL on the CPU through SwiftShader)
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--use-angle=swiftshader",
                 "--enable-unsafe-swiftshader"]


def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    return None


def _install_chromium() -> str:
    """Why Chromium could not be installed ('' when it was): Debian's package, as root."""
    if shutil.which("apt-get") is None:
        return "no apt-get here (install Chromium, e.g. the chromium package, to run this test)"
    if hasattr(os, "geteuid") and os.geteuid() != 0:
        return "not root: apt-get install chromium needs it"
    for cmd in (["apt-get", "install", "-y", "-qq", "chromium"], ["apt-get", "update", "-qq"],
                ["apt-get", "install", "-y", "-qq", "chromium"]):
        r = subprocess.run(cmd, capture_output=True, text=True, stdin=subprocess.DEVNULL, timeout=900,
                           env={**os.environ, "DEBIAN_FRONTEND": "noninteractive"})
        if cmd[1] == "install" and r.returncode == 0 and _chromium():
            return ""
    return f"apt-get install chromium failed: {(r.stderr or r.stdout).strip()[-200:]}"


@pytest.fixture(scope="module")
def chromium():
    path = _chromium()
    if path is None:
        why = _install_chromium()
        path = _chromium()
        if path is None:
            print(f"\ntest_web_viewer: skipped: no Chromium: {why}")
            pytest.skip(f"no Chromium: {why}")
    return path


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("webrec")
    text = (scenarios_dir() / "hale_gust.toml").read_text()
    text = re.sub(r"(?m)^duration = .*$", "duration = 1.0", text)
    text = re.sub(r"(?m)^output = .*$", "", text)
    sc = tmp / "short.toml"
    sc.write_text(text)
    assert main(["run", str(sc), "--rrd", str(tmp / "short.rrd"), "--quiet"]) == 0
    return tmp / "short.rrd"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _mesh_pixels(png: Path) -> int:
    from PIL import Image

    rgb = np.asarray(Image.open(png).convert("RGB")).astype(int)
    h, w, _ = rgb.shape
    view = rgb[int(0.06 * h):int(0.94 * h), :int(VIEW_FRACTION * w)]
    r, g, b = view[..., 0], view[..., 1], view[..., 2]
    return int(((b - r > BLUE_OVER_RED) & (b - g > BLUE_OVER_GREEN)).sum())


def test_the_web_viewer_draws_the_aircraft_in_a_headless_browser(chromium, recording, tmp_path):
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright (a test extra: pip install -e '.[test]')")
    web = _free_port()
    grpc = _free_port()
    while grpc == web:
        grpc = _free_port()
    proc = subprocess.Popen([sys.executable, "-m", "flexflight", "replay", str(recording), "--web", "--web-port",
                             str(web), "--grpc-port", str(grpc)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, stdin=subprocess.DEVNULL)
    try:
        ready, _, _ = select.select([proc.stdout], [], [], 90)
        line = proc.stdout.readline() if ready else ""
        assert line, f"replay --web printed no address (exit {proc.poll()}): {proc.stderr.read() if proc.poll() is not None else ''}"
        m = re.search(r"http://127\.0\.0\.1:\d+/\S*", line)
        assert m and f":{web}/" in m.group(0), line
        shot = tmp_path / "web_viewer.png"
        with sync_api.sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium, headless=True, args=CHROMIUM_ARGS)
            try:
                page = browser.new_page(viewport={"width": 1280, "height": 800})
                page.goto(m.group(0))
                deadline = time.monotonic() + RENDER_TIMEOUT_S
                count = 0
                while time.monotonic() < deadline:
                    time.sleep(3)
                    page.screenshot(path=str(shot))
                    count = _mesh_pixels(shot)
                    if count >= MIN_MESH_PIXELS:
                        break
            finally:
                browser.close()
        assert shot.is_file() and shot.stat().st_size > 10_000
        assert count >= MIN_MESH_PIXELS, f"{count} mesh pixels in the 3D view of {shot} (expected >= {MIN_MESH_PIXELS})"
    finally:
        proc.send_signal(signal.SIGINT)  # Ctrl-C: replay stops its viewer
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, proc.stderr.read()[-500:]
    for port in (web, grpc):  # the viewer went with it
        with socket.socket() as s:
            assert s.connect_ex(("127.0.0.1", port)) != 0


def test_replay_without_a_display_says_so_in_one_line_and_offers_web(recording, capsys, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    if not sys.platform.startswith("linux"):
        pytest.skip("the display check is Linux's and the BSDs' ($DISPLAY / $WAYLAND_DISPLAY)")
    assert main(["replay", str(recording)]) == 2
    out, err = capsys.readouterr()
    assert out == "" and len(err.strip().splitlines()) == 1
    assert "no display" in err and f"flexflight replay {recording} --web" in err


def test_spawn_without_a_display_fails_at_once(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    if not sys.platform.startswith("linux"):
        pytest.skip("the display check is Linux's and the BSDs' ($DISPLAY / $WAYLAND_DISPLAY)")
    from flexflight.telemetry.rerun_log import VIEWER_PORT

    with socket.socket() as s:
        if s.connect_ex(("127.0.0.1", VIEWER_PORT)) == 0:
            pytest.skip(f"a viewer already listens on 127.0.0.1:{VIEWER_PORT}, which --spawn would reuse")
    monkeypatch.chdir(tmp_path)
    t0 = time.monotonic()
    assert main(["run", "hale_gust", "--spawn"]) == 2
    err = capsys.readouterr().err.strip()
    assert time.monotonic() - t0 < 10  # before the trim
    assert len(err.splitlines()) == 1 and "--spawn" in err and "no display" in err and "--web" in err
    assert list(tmp_path.iterdir()) == []
