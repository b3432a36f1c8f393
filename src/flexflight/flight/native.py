"""A JSBSim script flown by the user's own JSBSim aircraft with flexible wings (``flexflight run --jsbsim-script
SCRIPT --overlay OVERLAY``; docs/flight.md, "Your own JSBSim aircraft").

JSBSim loads a generated copy of the aircraft (:mod:`flexflight.flight.native_xml`: the user's files plus the wing's
point-mass pairs and the plugin's external reactions) and runs the script as it would alone: its initial
conditions, events, property settings, trims, its FCS and autopilot, its integrators and time step. Every
structural step (JSBSim's step unless the overlay's ``[run] structure_dt``):

1. **Read JSBSim** (:class:`~flexflight.flight.jsbsim.Exchange`): the body's motion, gravity, JSBSim's wind (its
   gusts and turbulence), the flap deflections the FCS gives (the overlay's ``[wing.flaps]`` properties).
2. **Step the wings** (:class:`~flexflight.structure.step.CoupledStep`, mean axes): driven by JSBSim's motion,
   in JSBSim's air.
3. **Write the increments**: the wing nodes' point masses at their deformed positions (their undeformed twins,
   of negative weight, cancel the wing's share of the empty weight), and the wings' air loads less the rigid
   strip loads of the same undeformed wings on the same motion (:func:`~flexflight.flight.simulation.wing_increment`)
   as the external force and moment, both at the structural step's end and the body's velocity there (the state
   JSBSim's next step takes its derivatives at). JSBSim's own aerodynamics keep the rigid aircraft, so the rigid
   limit is exactly plain JSBSim.
4. **Run JSBSim** one step, as it would alone. What the plugin set acts in the derivatives JSBSim computes at the
   step's end, as a property an FCS sets does. No run with integration suspended is made to make it act sooner
   (:meth:`~flexflight.flight.jsbsim.Exchange.apply`): that run executes the aircraft's FCS once more, and its
   stateful components — an actuator's lag, a rate limit, hysteresis, an autopilot's integrator — would advance
   a second time every step.

**Resets.** When the script resets JSBSim (``simulation/reset``: its time back to 0, the initial conditions the
script may have changed through ``ic/*``), the wings are built again in the new air and put in their equilibrium;
the history follows JSBSim's time, and the position starts again from 0.

**Trims.** When JSBSim's trim has run (a script event ``simulation/do_simple_trim``, or the start), the wings are
put in their static aeroelastic equilibrium at the trimmed state, their increments handed to JSBSim, and JSBSim's
trim (``FGTrim``, the same mode) run again, until the increments change by less than :data:`TRIM_TOLERANCE` of the
weight: the trimmed aircraft carries its deformed wing in equilibrium.

``flexible=False`` (``--rigid``): the copy carries no point masses, the increments are zero and nothing is stepped:
the history is plain JSBSim's.
"""

from __future__ import annotations

import math
import os
from contextlib import nullcontext
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from flexflight.errors import InputError, NotConvergedError
from flexflight.flight import units
from flexflight.flight.jsbsim import Exchange
from flexflight.flight.native_xml import write_native_aircraft
from flexflight.flight.overlay import Overlay, check_properties
from flexflight.flight.simulation import WING_PARTS, wing_increment
from flexflight.rotations import cross
from flexflight.structure.body import MassModel, MeanAxes
from flexflight.structure.motion import Drive, rest_drive
from flexflight.structure.step import CoupledStep, StepInputs

#: the trim's fixed point ends when the wings' increments change by less than this fraction of the weight (force)
#: and of the weight times the reference chord (moment)
TRIM_TOLERANCE = 1e-9
TRIM_ITERATIONS = 20
TRIM_COMPLETED = "simulation/trim-completed"


def script_trim_modes(script: Path) -> list[int]:
    """The trim modes the script's events ask for (``simulation/do_simple_trim``), in order."""
    modes = []
    for el in ET.parse(script).getroot().iter("set"):
        if el.get("name", "").strip() == "simulation/do_simple_trim" and el.get("value") is not None:
            modes.append(int(float(el.get("value"))))
    return modes


def script_aircraft(script: Path) -> str | None:
    """The aircraft the script's ``<use aircraft=...>`` names."""
    use = ET.parse(script).getroot().find("use")
    return None if use is None else use.get("aircraft")


class NativeFlight:
    """The overlay's JSBSim aircraft loaded with its flexible wings (module docstring), running ``script``;
    ``scratch``: the folder the generated copy goes into (the caller removes it). ``stiffness_scale`` multiplies the
    wings' stiffness; ``flexible=False``: plain JSBSim (``--rigid``)."""

    def __init__(self, ov: Overlay, script, *, scratch, flexible: bool = True, stiffness_scale: float = 1.0):
        os.environ.setdefault("JSBSIM_DEBUG", "0")
        import jsbsim

        script = Path(script).resolve()  # (JSBSim reads a relative path from its own root)
        if not script.is_file():
            raise InputError(str(script), "<file>", "a JSBSim script (<runscript>)")
        try:
            named = script_aircraft(script)
            self.trim_modes = script_trim_modes(script)
        except (ET.ParseError, ValueError) as exc:
            raise InputError(str(script), "runscript", f"a JSBSim script of well-formed XML ({exc})") from None
        if named != ov.aircraft.name:
            raise InputError(str(script), "use.aircraft", f"the overlay's aircraft {ov.aircraft.name} ({ov.source})",
                             named)
        self.ov, self.flexible = ov, bool(flexible)
        scratch = Path(scratch)
        apath = write_native_aircraft(ov, scratch / "aircraft", point_masses=self.flexible)
        fdm = jsbsim.FGFDMExec(str(ov.aircraft.root))
        fdm.set_debug_level(0)
        fdm.set_aircraft_path(str(apath))
        fdm.set_output_path(str(scratch))  # (JSBSim's own <output> files, switched off below, would go there)
        if not fdm.load_script(str(script)):
            raise InputError(str(script), "runscript", "a JSBSim script JSBSim can load with the aircraft "
                             f"{ov.aircraft.name} (JSBSim refused it)")
        fdm.disable_output()
        self.fdm = fdm
        pm = fdm.get_property_manager()
        check_properties(ov, lambda p: pm.get_node(p.lstrip("-")) is not None)
        pts = ov.wing_point_masses()
        self.n_points = len(pts)
        first = ov.aircraft.n_point_masses
        self.exchange = Exchange(fdm, points=range(first, first + self.n_points) if self.flexible else ())
        self._flap_nodes = [(name, pm.get_node(p.lstrip("-")).get_double_value, -1.0 if p.startswith("-") else 1.0)
                            for name, p in ov.flaps.items()]
        # the history's control columns (0 where the aircraft has no such property: a glider's throttle)
        self._control_nodes = [(col, None if pm.get_node(prop) is None else pm.get_node(prop).get_double_value)
                               for col, prop in (("elevator", "fcs/elevator-pos-rad"),
                                                 ("throttle", "fcs/throttle-pos-norm"))]
        self.jsbsim_dt = fdm.get_delta_t()
        self.substeps = 1 if ov.structure_dt is None else max(1, int(round(ov.structure_dt / self.jsbsim_dt)))
        self.dt = self.substeps * self.jsbsim_dt
        self.stiffness_scale = float(stiffness_scale)
        self.ref = ov.reference_point
        self.wings, self.step = [], None
        self.position_ned = np.zeros(3)
        self._wing_out = []
        self._increment = (np.zeros(3), np.zeros(3))
        self._trim_index = 0
        self.trims = []  # per trim: (time, fixed-point iterations, last change of the increment [N])

    # ------------------------------------------------------------------ set-up at the initial conditions
    def _start(self):
        """JSBSim at the script's initial conditions; the wings built in its air and at rest in their equilibrium."""
        fdm = self.fdm
        fdm.run_ic()
        if not self.flexible:
            return
        st = self.exchange.state()
        # the aircraft as JSBSim carries it at the start, its wing nodes (the pairs undeformed) taken out
        mass = fdm.get_mass_balance()
        total = fdm["inertia/mass-slugs"] * units.SLUG
        cg = st.cg_struct
        j_body = np.array(np.asarray(mass.get_J()).tolist()) * units.SLUG * units.FT ** 2
        j = units.STRUCT_TO_BODY @ j_body @ units.STRUCT_TO_BODY
        pts = self.ov.wing_point_masses()
        m = np.array([p[1] for p in pts])
        x = np.array([p[2] for p in pts])
        m_r = total - m.sum()
        c_r = (total * cg - m @ x) / m_r
        r = x - cg
        j_r = j - ((m @ np.einsum("ni,ni->n", r, r)) * np.eye(3) - np.einsum("n,ni,nj->ij", m, r, r))
        d = c_r - cg
        j_r = j_r - m_r * (d @ d * np.eye(3) - np.outer(d, d))
        self._mass = MassModel((m_r, c_r, j_r), m, x)
        self.weight = total * units.G0
        self._attach()

    def _attach(self):
        """The wings built in JSBSim's current air (its density), stepped with the body, and put in their static
        equilibrium: at the start and after the script resets JSBSim (``simulation/reset``)."""
        st = self.exchange.state()
        self.density = st.density
        cls = WING_PARTS[self.ov.wing_formulation]
        self.wings = [cls(name, model, root=root, ref=self.ref, density=st.density, unsteady=self.ov.unsteady,
                          stiffness_scale=self.stiffness_scale) for name, model, root in self.ov.wing_roots()]
        self.step = CoupledStep(self.wings, self._mass, self.ref, body=MeanAxes())
        self.__dict__.pop("_static_guess", None)
        self._settle()

    def _controls(self):
        return {name: sign * get() for name, get, sign in self._flap_nodes}

    def _settle(self):
        """Every wing in its static aeroelastic equilibrium in JSBSim's current state; its increments and deformed
        masses to JSBSim. Returns the change of the increments."""
        st = self.exchange.state()
        v_ref, omega, wind, gravity = st.struct_kinematics(self.ref)
        controls = self._controls()
        drive = rest_drive(self.ref, v_ref, wind, gravity, controls=controls)
        guess = self.__dict__.setdefault("_static_guess", [None] * len(self.wings))
        states, outs = [], []
        for k, part in enumerate(self.wings):
            y, guess[k] = part.trim_state(drive, y0=guess[k])
            states.append(y)
            outs.append(part.outputs(y, drive))
        self.step.reset(states)
        return self._hand_over(outs, v_ref, np.zeros(3), wind, controls)

    def _hand_over(self, outs, v_ref, omega, wind, controls):
        """The wings' outputs ``outs`` to JSBSim: their deformed point masses, their increments in the motion
        (``v_ref``, ``omega``). Returns the change of the increments (force, moment)."""
        self._wing_out = outs
        force, moment = wing_increment(self.wings, outs, v_ref, omega, wind, controls)
        self.exchange.set_point_masses(np.concatenate([o.positions for o in outs]))
        self.exchange.set_correction(force, moment)
        f0, m0 = self._increment
        self._increment = (force, moment)
        return float(np.linalg.norm(force - f0)), float(np.linalg.norm(moment - m0))

    def _retrim(self, mode: int, t: float):
        """JSBSim's trim again with the wings held at equilibrium, until their increments settle (module
        docstring)."""
        chord = self.ov.aircraft.chord
        for it in range(1, TRIM_ITERATIONS + 1):
            df, dm = self._settle()
            if df <= TRIM_TOLERANCE * self.weight and dm <= TRIM_TOLERANCE * self.weight * chord:
                self.trims.append((t, it, df))
                return
            self.fdm.do_trim(mode)
        raise NotConvergedError(f"{self.ov.source}: JSBSim's trim at t = {t:.3f} s with the wings at equilibrium did "
                                f"not settle in {TRIM_ITERATIONS} trims (the increment still changes by {df:.3e} N)",
                                iterations=TRIM_ITERATIONS, residual=df)

    # ------------------------------------------------------------------ the run
    def _structure_step(self, t):
        st = self.exchange.state()
        s_n, sdot = st.struct_motion()
        wind, gravity = st.struct_air_gravity()
        controls = self._controls()
        res = self.step.step(StepInputs(t=t, h=self.dt, s_n=s_n, sdot=sdot, wind=wind, gravity=gravity,
                                        controls=controls))
        # the wings' end state with the rigid strips on the same motion: the body's velocity at the step's end (the
        # time JSBSim's next derivatives are taken at), not its mid-point
        m = res.motion
        s_end = res.s_end
        drive = Drive(m.ref, s_end[:3], s_end[3:], m.gravity - m.h * cross(res.s_mid[3:], m.gravity), m.wind,
                      t_ref=m.t + m.h, t=m.t + m.h, controls=controls)
        outs = [w.outputs(y, drive) for w, y in zip(self.wings, self.step.states)]
        self._hand_over(outs, drive.v, drive.w, drive.wind, controls)
        return res.iterations

    def run(self, on_output=None) -> dict:
        """Run the script to its end; ``on_output(record)`` after every JSBSim step. Returns the summary."""
        fdm = self.fdm
        wall0 = time.perf_counter()
        self._start()
        peaks = {"tip": 0.0, "root_moment": 0.0, "load_factor_max": -math.inf, "load_factor_min": math.inf}
        trim_node = fdm.get_property_manager().get_node(TRIM_COMPLETED)
        if self.flexible and trim_node.get_double_value():  # the initial conditions asked for a trim
            self._retrim(self.trim_modes[0] if self.trim_modes else 1, 0.0)
            trim_node.set_double_value(0)
        k, its, steps = 0, 0, 0
        ft = units.FT
        g0, g1, g2 = self.exchange.v_ned_nodes
        while True:
            t = fdm.get_sim_time()
            if self.flexible and k % self.substeps == 0:
                its = self._structure_step(t)
                steps += 1
            v0, v1, v2 = g0() * ft, g1() * ft, g2() * ft
            more = fdm.run()
            if not more:
                break
            k += 1
            self.position_ned = self.position_ned + self.jsbsim_dt * np.array([v0, v1, v2])
            if fdm.get_sim_time() < t + 0.5 * self.jsbsim_dt:  # the script reset JSBSim (its time back to 0)
                self.position_ned = np.zeros(3)
                if self.flexible:
                    self._attach()
            if self.flexible and trim_node.get_double_value():
                mode = self.trim_modes[min(self._trim_index, len(self.trim_modes) - 1)] if self.trim_modes else 1
                self._trim_index += 1
                self._retrim(mode, fdm.get_sim_time())
                trim_node.set_double_value(0)
            st = self.exchange.state()
            if not all(map(math.isfinite, st.v_cg_body.tolist())):
                raise NotConvergedError(f"the flight diverged at t = {st.t:.3f} s")
            rec = self._record(st, its)
            peaks["tip"] = max(peaks["tip"], abs(rec["tip"]))
            peaks["root_moment"] = max(peaks["root_moment"], rec["root_moment"])
            peaks["load_factor_max"] = max(peaks["load_factor_max"], rec["load_factor"])
            peaks["load_factor_min"] = min(peaks["load_factor_min"], rec["load_factor"])
            if on_output is not None:
                on_output(rec)
        wall = time.perf_counter() - wall0
        return {"sim_time_s": fdm.get_sim_time(), "wall_s": wall, "jsbsim_steps": k, "structural_steps": steps,
                "trims": [{"t": t, "trims": n, "last_change_n": c} for t, n, c in self.trims], **peaks}

    def _record(self, st, its) -> dict:
        f, m = self._increment
        rec = {"t": st.t, "north": self.position_ned[0], "east": self.position_ned[1], "altitude": st.altitude,
               "phi": st.euler[0], "theta": st.euler[1], "psi": st.euler[2], "alpha": st.alpha,
               "airspeed": st.airspeed, "load_factor": st.load_factor,
               **{col: 0.0 if get is None else get() for col, get in self._control_nodes},
               "q": st.omega_body[1], "tip": 0.0, "root_moment": 0.0}
        if self._wing_out:
            o = self._wing_out[0]
            rec["tip"] = float(o.tip_displacement[2])
            rec["root_moment"] = math.sqrt(o.root_bending @ o.root_bending)
            rec["iterations"] = its
            rec["corr_fz"], rec["corr_my"] = float(f[2]), float(m[1])
            for name, _, sign in self._flap_nodes:
                rec[f"flap_{name}"] = sign * self.fdm[self.ov.flaps[name].lstrip("-")]
        return rec


__all__ = ["NativeFlight", "script_trim_modes", "script_aircraft", "TRIM_TOLERANCE"]


def run_jsbsim_script(script, overlay, *, out=None, force: bool = False, flexible: bool = True,
                      stiffness_scale: float | None = None, progress=None) -> dict:
    """Run the JSBSim ``script`` with the flexible wings of the ``overlay`` file; the history (one row per JSBSim
    step, :class:`~flexflight.flight.run.HistoryWriter`) to ``out`` (a path: an
    :class:`~flexflight.outputs.OutputFile`). The generated copy of the aircraft is removed when the run ends,
    however it ends. Returns the summary."""
    from flexflight.flight.overlay import load_overlay
    from flexflight.flight.run import HistoryWriter
    from flexflight.outputs import OutputFile
    from flexflight.progress import Progress
    from flexflight.scratch import scratch_dir

    progress = progress or Progress(None)
    ov = load_overlay(overlay)
    progress.say(f"loading {ov.aircraft.name} from {ov.aircraft.folder} with {ov.source}")
    with scratch_dir("jsbsim") as d:
        flight = NativeFlight(ov, script, scratch=d, flexible=flexible,
                              stiffness_scale=1.0 if stiffness_scale is None else stiffness_scale)
        hist = OutputFile(out, force=force) if out is not None else None
        with (hist if hist is not None else nullcontext(None)) as h:
            write = HistoryWriter(None if h is None else h.fh)
            progress.say(f"running {script}")
            res = flight.run(write)
    return {"script": str(script), "overlay": ov.source, "aircraft": ov.aircraft.name, "flexible": bool(flexible),
            **res, "output": None if out is None else str(out)}

