"""``flexflight run --flightgear udp:HOST:PORT``: JSBSim's own FlightGear output reaches a UDP socket as native-fdm
packets (FGNetFDM version 24, network byte order), one of the trimmed state and one per structural step, each
carrying the state of the history's row at the same instant."""

import csv
import math
import re
import socket

import numpy as np
import pytest

from flexflight.cli import main
from flexflight.paths import scenarios_dir
from flexflight.telemetry.flightgear import NET_FDM, decode_net_fdm

#: the history prints 9 significant digits: at 20 km that is 1e-4 m of altitude; angles near 0.155 rad to 1e-10 rad,
#: and the packet's angles are float32 (a relative 6e-8, 1e-8 rad here)
ALTITUDE_TOL_M = 2e-4
ANGLE_TOL_RAD = 5e-8
#: WGS84's meridian radius of curvature at the equator, a (1 - e^2) = 6 335 439 m, plus the 20 km of altitude: the
#: latitude the packets carry after the run's few tens of metres north. The run starts at 0 N 0 E (JSBSim's
#: default); 1e-3 relative covers the float formatting and the ellipsoid's change over that distance many times.
MERIDIAN_RADIUS_M = 6_335_439.0 + 20_000.0


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("fg")
    text = (scenarios_dir() / "hale_gust.toml").read_text()
    text = re.sub(r"(?m)^duration = .*$", "duration = 1.0", text)
    text = re.sub(r"(?m)^output = .*$", "", text)
    sc = tmp / "short.toml"
    sc.write_text(text)
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
    port = rx.getsockname()[1]
    try:
        assert main(["run", str(sc), "--out", str(tmp / "h.csv"), "--quiet",
                     "--flightgear", f"udp:127.0.0.1:{port}"]) == 0
        rx.settimeout(2.0)
        packets = []
        try:
            while True:
                packets.append(rx.recv(4096))
        except socket.timeout:
            pass
    finally:
        rx.close()
    with open(tmp / "h.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    history = {k: np.array([float(r[i]) for r in rows[1:]]) for i, k in enumerate(rows[0])}
    return packets, history


def test_one_packet_of_the_trim_and_one_per_structural_step(flown):
    packets, history = flown
    assert len(packets) == len(history["t"]) + 1
    assert {len(p) for p in packets} == {NET_FDM.size} and NET_FDM.size == 408  # FGNetFDM v24's size
    assert all(decode_net_fdm(p)["version"] == 24 for p in packets)


def test_the_packets_carry_the_history_state(flown):
    packets, history = flown
    fdm = [decode_net_fdm(p) for p in packets]
    first = fdm[0]  # the trimmed state: level flight at 20 km, pitch = alpha
    assert first["altitude"] == pytest.approx(20_000.0, abs=ALTITUDE_TOL_M)
    assert first["theta"] == pytest.approx(first["alpha"], abs=ANGLE_TOL_RAD)
    assert first["num_engines"] == 2 and first["eng_state"][:2] == (2, 2)  # both running
    for pkt, k in zip(fdm[1:], range(len(history["t"]))):
        assert pkt["altitude"] == pytest.approx(history["altitude"][k], abs=ALTITUDE_TOL_M)
        for name in ("phi", "theta", "psi", "alpha"):
            assert pkt[name] == pytest.approx(history[name][k], abs=ANGLE_TOL_RAD), (name, k)
    north = fdm[-1]["latitude"] * MERIDIAN_RADIUS_M
    assert north == pytest.approx(history["north"][-1], rel=1e-3)
    assert abs(fdm[-1]["longitude"]) * MERIDIAN_RADIUS_M < 1e-3  # straight north, no sideways drift


@pytest.mark.parametrize("bad", ["tcp:127.0.0.1:5500", "udp:127.0.0.1", "udp:127.0.0.1:0", "udp:127.0.0.1:70000",
                                 'udp:a"b:5500', "udp::5500"])
def test_a_bad_address_is_one_error_before_any_work(bad, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "hale_gust", "--flightgear", bad]) == 2
    err = capsys.readouterr().err
    assert "--flightgear" in err and "udp:HOST:PORT" in err and len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []  # no history started
