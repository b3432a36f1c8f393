"""FlightGear: ``flexflight run --flightgear udp:HOST:PORT`` streams the flight to FlightGear with JSBSim's own
FlightGear output (``<output type="FLIGHTGEAR">``, FlightGear's native-fdm protocol, FGNetFDM version 24).

JSBSim fills every packet from its own state — position, attitude, angles of attack and sideslip, rates,
velocities, accelerations, the engines' states and the control surfaces: one packet of the trimmed state, then one
after every structural step (a row of the history; 1 / ``run.structure_dt`` packets per simulated second), none
from the trim. The protocol has no slot for a structural deflection:
the wings' bending is not in the packets (it is in the history, the Rerun recording and MAVLink's named values).
Watch it with ``fgfs --fdm=null --native-fdm=socket,in,60,,5500,udp`` and the run paced with ``--realtime``
(docs/telemetry.md). This is a sender: nothing listens.
"""

from __future__ import annotations

import re
import struct

from flexflight.errors import InputError

_HOST = re.compile(r"^[A-Za-z0-9](?:[A-Za-z0-9.-]{0,252})$")


def parse_address(url: str) -> tuple[str, int]:
    """``udp:HOST:PORT`` as (host, port); one InputError naming ``--flightgear`` otherwise."""
    m = re.fullmatch(r"udp:([^:]+):(\d{1,5})", str(url))
    if not m or not _HOST.match(m.group(1)) or not 1 <= int(m.group(2)) <= 65535:
        raise InputError("command line", "--flightgear", "udp:HOST:PORT (a host name or IPv4 address and a port "
                         "1..65535), e.g. udp:127.0.0.1:5500", url)
    return m.group(1), int(m.group(2))


class FlightGearOutput:
    """The observer that hands JSBSim its FlightGear output directive (:attr:`jsbsim_output`); JSBSim sends."""

    name = "FlightGear"

    def __init__(self, url: str):
        self.host, self.port = parse_address(url)
        self.packets = 0

    @property
    def jsbsim_output(self) -> str:
        """The ``<output>`` element JSBSim loads with the aircraft (flexflight.flight.jsbsim.JSBSimModel)."""
        return (f'<?xml version="1.0"?>\n<output name="{self.host}" type="FLIGHTGEAR" protocol="UDP" '
                f'port="{self.port}"/>\n')

    def start(self, sim, scenario) -> None:
        sim.jsb.send_outputs()  # the trimmed state, at t = 0
        self.packets = 1

    def step(self, rec, sim) -> None:
        sim.jsb.send_outputs()  # JSBSim fills and sends the packet
        self.packets += 1

    def close(self, summary):
        if summary is None:
            return None
        return {"address": f"udp:{self.host}:{self.port}", "protocol": "native-fdm (FGNetFDM 24)",
                "packets": self.packets}


# --------------------------------------------------------------------------- reading packets (tests, tools)

#: FGNetFDM version 24 as JSBSim sends it: network byte order, no padding beyond the struct's own
NET_FDM_VERSION = 24
_FIELDS = (("version", "I"), ("padding", "I"), ("longitude", "d"), ("latitude", "d"), ("altitude", "d"),
           ("agl", "f"), ("phi", "f"), ("theta", "f"), ("psi", "f"), ("alpha", "f"), ("beta", "f"),
           ("phidot", "f"), ("thetadot", "f"), ("psidot", "f"), ("vcas", "f"), ("climb_rate", "f"),
           ("v_north", "f"), ("v_east", "f"), ("v_down", "f"), ("v_wind_body_north", "f"),
           ("v_wind_body_east", "f"), ("v_wind_body_down", "f"), ("A_X_pilot", "f"), ("A_Y_pilot", "f"),
           ("A_Z_pilot", "f"), ("stall_warning", "f"), ("slip_deg", "f"), ("num_engines", "I"),
           ("eng_state", "4I"), ("rpm", "4f"), ("fuel_flow", "4f"), ("fuel_px", "4f"), ("egt", "4f"),
           ("cht", "4f"), ("mp_osi", "4f"), ("tit", "4f"), ("oil_temp", "4f"), ("oil_px", "4f"),
           ("num_tanks", "I"), ("fuel_quantity", "4f"), ("num_wheels", "I"), ("wow", "3I"), ("gear_pos", "3f"),
           ("gear_steer", "3f"), ("gear_compression", "3f"), ("cur_time", "I"), ("warp", "i"),
           ("visibility", "f"), ("elevator", "f"), ("elevator_trim_tab", "f"), ("left_flap", "f"),
           ("right_flap", "f"), ("left_aileron", "f"), ("right_aileron", "f"), ("rudder", "f"), ("nose_wheel", "f"),
           ("speedbrake", "f"), ("spoilers", "f"))
NET_FDM = struct.Struct(">" + "".join(f for _, f in _FIELDS))


def decode_net_fdm(packet: bytes) -> dict:
    """One native-fdm packet as a dict (arrays as tuples); ValueError for another size or version."""
    if len(packet) != NET_FDM.size:
        raise ValueError(f"a native-fdm packet is {NET_FDM.size} bytes, not {len(packet)}")
    values = list(NET_FDM.unpack(packet))
    out = {}
    for name, fmt in _FIELDS:
        n = int(fmt[:-1]) if len(fmt) > 1 else 1
        out[name] = tuple(values[:n]) if n > 1 else values[0]
        del values[:n]
    if out["version"] != NET_FDM_VERSION:
        raise ValueError(f"native-fdm version {out['version']}, not {NET_FDM_VERSION}")
    return out


__all__ = ["FlightGearOutput", "NET_FDM", "NET_FDM_VERSION", "decode_net_fdm", "parse_address"]
