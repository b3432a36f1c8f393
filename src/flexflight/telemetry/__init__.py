"""Telemetry: observers of a run (``flexflight run``), never imported by the physics.

- :mod:`flexflight.telemetry.rerun_log` -- :class:`RerunLogger`, a Rerun recording (file, live
  viewer or both) of the deformed aircraft, its loads, the gust field and time series;
- :mod:`flexflight.telemetry.mavlink_link` -- :class:`MavlinkLink`, a MAVLink 2 vehicle that
  streams the run to a ground station and answers what a ground station asks;
- :mod:`flexflight.telemetry.realtime` -- :class:`RealtimePacer`, paces the run to the wall clock;
- :mod:`flexflight.telemetry.flightgear` -- :class:`FlightGearOutput`, JSBSim's own FlightGear (native-fdm) output.

Each is an observer in the sense of :class:`flexflight.flight.run.Observer` and is handed to
``run_scenario(..., observers=[...])``. rerun-sdk and pymavlink are imported only when an
observer is made, so a run without telemetry imports neither. See docs/telemetry.md.
"""

from __future__ import annotations


def build_observers(*, rrd=None, spawn=False, rerun_url=None, display_rate=None, mavlink=None, mavlink_sysid=None,
                    mavlink_rates=(), mavlink_origin=None, pilot=False, realtime=False, mavlink_key_file=None,
                    mavlink_remote=False, force=False, progress=None, flightgear=None) -> list:
    """The observers the ``run`` command's options ask for (none: an empty list). Bad options raise
    InputError before anything is started (and what was built is shut down again); rerun / pymavlink are
    imported only when asked for. ``force``: the recording may replace an existing file."""
    from flexflight.errors import InputError

    obs, links = [], []
    try:
        if flightgear is not None:  # first: a bad address is refused before a viewer or a link starts
            from flexflight.telemetry.flightgear import FlightGearOutput

            obs.append(FlightGearOutput(flightgear))
        _build(obs, links, rrd, spawn, rerun_url, display_rate, mavlink, mavlink_sysid, mavlink_rates,
               mavlink_origin, pilot, realtime, mavlink_key_file, mavlink_remote, force, InputError)
    except BaseException:
        for o in obs:
            shutdown = getattr(o, "shutdown", None)
            if shutdown is not None:
                shutdown()
        raise
    return obs


def _build(obs, links, rrd, spawn, rerun_url, display_rate, mavlink, mavlink_sysid, mavlink_rates, mavlink_origin,
           pilot, realtime, mavlink_key_file, mavlink_remote, force, InputError):
    if pilot and mavlink is None:
        raise InputError("command line", "--pilot", "--mavlink too (the pilot's commands come over MAVLink)")
    if mavlink is not None:
        from flexflight.telemetry.mavlink_link import DEFAULT_ORIGIN_DEG, MavlinkLink, parse_rates, signing_key

        origin = DEFAULT_ORIGIN_DEG
        if mavlink_origin is not None:
            try:
                origin = tuple(float(v) for v in str(mavlink_origin).split(","))
            except ValueError:
                origin = ()
            if len(origin) != 2:
                raise InputError("command line", "--mavlink-origin", "LAT,LON in degrees", mavlink_origin)
        link = MavlinkLink(mavlink, system_id=1 if mavlink_sysid is None else mavlink_sysid,
                           rates=parse_rates(mavlink_rates), origin_deg=origin, pilot=pilot,
                           key=signing_key(mavlink_key_file), remote=mavlink_remote)
        obs.append(link)
        links.append(link)
    elif mavlink_rates or mavlink_origin is not None or mavlink_sysid is not None or mavlink_key_file is not None \
            or mavlink_remote:
        raise InputError("command line", "--mavlink-rate/--mavlink-origin/--mavlink-sysid/--mavlink-key-file/"
                         "--mavlink-remote", "--mavlink too")
    if rrd is not None or spawn or rerun_url is not None:
        from flexflight.telemetry.rerun_log import RerunLogger

        obs.append(RerunLogger(rrd=rrd, url=rerun_url, spawn=spawn,
                               display_rate=10.0 if display_rate is None else display_rate, force=force))
    elif display_rate is not None:
        raise InputError("command line", "--display-rate", "--rrd, --spawn or --rerun-url too")
    if realtime:
        from flexflight.telemetry.realtime import RealtimePacer

        obs.append(RealtimePacer(links))
