r"""Engines and propellers: the ``[propulsion]`` definition, its prediction, and its JSBSim files.

An aircraft is propelled either by a thrust force (``max_thrust``, a JSBSim external force
set to throttle x max_thrust along body x) or by JSBSim engines (``[propulsion.engines.NAME]``),
each an electric motor driving a fixed-pitch propeller. For the latter this module holds the
definition (:class:`Propeller`, :class:`Engine`), what it predicts (thrust, absorbed power and
the equilibrium shaft speed), and the JSBSim engine and propeller files generated from it.

The propeller model is JSBSim's (``FGPropeller``), restated here so the tests can check JSBSim
against it:

* advance ratio J = V / (n D), with V the air velocity along the thrust axis, n the propeller's
  speed [rev/s] and D its diameter;
* thrust T = C_T(J) rho n^2 D^4 along the thrust axis, power absorbed P = C_P(J) rho n^3 D^5;
  C_T and C_P are the definition's tables, interpolated linearly in J and held constant
  beyond the first and last J (as JSBSim's ``FGTable``);
* an electric motor gives the shaft power P_max x throttle whatever its speed (``FGElectric``);
* the shaft accelerates as I dOmega/dt = (P_motor - P) / Omega (Omega = 2 pi n); in steady
  state the propeller absorbs the motor's power, C_P(J) rho n^3 D^5 = throttle x P_max;
* on the airframe the propeller also puts its reaction torque, -sense P_motor / Omega about
  the thrust axis, and the gyroscopic moment omega x (sense I Omega e) of its angular momentum
  (e the thrust direction, omega the body rate). A mirrored pair with opposite senses cancels
  both.

``sense`` is JSBSim's: +1 turns clockwise seen from behind (angular momentum along the thrust
direction), -1 counter-clockwise.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from flexflight.flight import units

#: engine types and what the reader calls them
ENGINE_TYPES = ("electric",)
_PROPELLER_KEYS = ("diameter", "blades", "inertia", "gear_ratio", "advance_ratio", "thrust_coefficient",
                   "power_coefficient")
_ENGINE_KEYS = ("type", "power", "propeller", "location", "direction", "sense")
_NAME = re.compile(r"^[A-Za-z0-9_-]+$")


@dataclass(frozen=True)
class Propeller:
    """A fixed-pitch propeller: diameter [m], blade count, shaft inertia [kg m^2] (propeller and motor
    rotor, about the shaft), gear ratio (motor speed / propeller speed) and the tables C_T(J), C_P(J)
    on the advance ratios ``advance_ratio`` (strictly increasing)."""

    name: str
    diameter: float
    blades: int
    inertia: float
    gear_ratio: float
    advance_ratio: np.ndarray
    thrust_coefficient: np.ndarray
    power_coefficient: np.ndarray

    def coefficients(self, j):
        """(C_T, C_P) at advance ratio ``j``: linear in J, constant beyond the table (JSBSim's FGTable)."""
        return (np.interp(j, self.advance_ratio, self.thrust_coefficient),
                np.interp(j, self.advance_ratio, self.power_coefficient))

    def thrust(self, n, v_axial, density):
        """Thrust [N] at ``n`` [rev/s] in air of ``density`` [kg/m^3] moving at ``v_axial`` [m/s] along the shaft."""
        ct, _ = self.coefficients(v_axial / (n * self.diameter))
        return ct * density * n ** 2 * self.diameter ** 4

    def power(self, n, v_axial, density):
        """Power absorbed [W] at ``n`` [rev/s] (see :meth:`thrust`)."""
        _, cp = self.coefficients(v_axial / (n * self.diameter))
        return cp * density * n ** 3 * self.diameter ** 5

    def equilibrium_speed(self, power, v_axial, density) -> float:
        """The propeller speed n [rev/s] at which it absorbs ``power`` [W]: C_P(V/nD) rho n^3 D^5 = power.

        The absorbed power grows without bound with n (C_P(J_first) > 0, checked at reading), so a
        root lies above the speed of the table's last J; the bracket is widened until it holds one.
        With no power the propeller windmills where C_P = 0 (as JSBSim's does, from a turning start),
        or stands still if its C_P table stays positive."""
        d = self.diameter
        if power <= 0.0 and (v_axial <= 0.0 or self.power_coefficient[-1] >= 0.0):
            return 0.0
        if v_axial <= 0.0:  # static: J = 0 (negative V is outside this model)
            return float((power / (self.power_coefficient[0] * density * d ** 5)) ** (1.0 / 3.0))
        lo = v_axial / (d * max(self.advance_ratio[-1], 1e-6))  # below: C_P constant at its last value
        while self.power(lo, v_axial, density) > power:
            lo *= 0.5
        hi = 2.0 * lo
        while self.power(hi, v_axial, density) < power:
            hi *= 2.0
        return float(brentq(lambda n: self.power(n, v_axial, density) - power, lo, hi, xtol=1e-13))


@dataclass(frozen=True)
class Engine:
    """An electric motor of shaft power ``power`` [W] at full throttle driving ``propeller``, its hub at
    ``location`` [m] with thrust along the unit vector ``direction`` (structural axes), turning with
    ``sense`` (+1 clockwise seen from behind, -1 counter-clockwise)."""

    name: str
    kind: str
    power: float
    propeller: Propeller
    location: np.ndarray
    direction: np.ndarray
    sense: int

    def steady_state(self, throttle, v_air_struct, density) -> dict:
        """The propeller in equilibrium with the motor at ``throttle`` in air moving at ``v_air_struct``
        (the air's velocity relative to the aircraft, structural axes [m/s]; the axial inflow is its
        component against the thrust direction): speed ``rpm``, ``advance_ratio``, ``thrust`` [N],
        ``power`` [W], reaction ``torque`` [N m] about the thrust direction."""
        v = -float(np.asarray(v_air_struct) @ self.direction)
        p = float(throttle) * self.power
        n = self.propeller.equilibrium_speed(p, v, density)
        if n == 0.0:
            return {"rpm": 0.0, "advance_ratio": math.inf, "thrust": 0.0, "power": 0.0, "torque": 0.0}
        return {"rpm": 60.0 * n, "advance_ratio": v / (n * self.propeller.diameter),
                "thrust": float(self.propeller.thrust(n, v, density)), "power": p,
                "torque": -self.sense * p / (2.0 * math.pi * n)}

    def mirror_of(self, other: Engine, tol: float = 1e-12) -> bool:
        """Whether this engine is ``other`` reflected in y = 0, turning the other way (its torque and
        gyroscopic moment then cancel other's)."""
        s = np.array([1.0, -1.0, 1.0])
        return (np.allclose(self.location, s * other.location, rtol=0.0, atol=tol)
                and np.allclose(self.direction, s * other.direction, rtol=0.0, atol=tol)
                and self.kind == other.kind and self.power == other.power and self.sense == -other.sense
                and _same_propeller(self.propeller, other.propeller))


def _same_propeller(a: Propeller, b: Propeller) -> bool:
    return (a.diameter == b.diameter and a.inertia == b.inertia and a.gear_ratio == b.gear_ratio
            and a.blades == b.blades and np.array_equal(a.advance_ratio, b.advance_ratio)
            and np.array_equal(a.thrust_coefficient, b.thrust_coefficient)
            and np.array_equal(a.power_coefficient, b.power_coefficient))


def engines_symmetric_about_xz(engines) -> bool:
    """Whether the engines are pairs of mirror images about y = 0 turning opposite ways (every engine
    has its own twin; an engine in the plane has none: its torque would roll the aircraft)."""
    engines = list(engines)
    free = list(range(len(engines)))
    for i, e in enumerate(engines):
        if i not in free:
            continue
        twin = next((j for j in free if j != i and engines[j].mirror_of(e)), None)
        if twin is None:
            return False
        free.remove(i)
        free.remove(twin)
    return True


# ---------------------------------------------------------------------- reading
def read_engines(r, prop: dict) -> tuple[Engine, ...]:
    """The engines of a ``[propulsion]`` table (``r``: the file's TableReader), () if it has none."""
    engines_t = r.section(prop, "engines", required=False) if "engines" in prop else {}
    props_t = r.section(prop, "propellers", required=False) if "propellers" in prop else {}
    if not engines_t:
        if "engines" in prop:
            r.fail("propulsion.engines", "one or more [propulsion.engines.NAME] tables")
        if props_t:
            r.fail("propulsion.propellers", "propellers only with [propulsion.engines.NAME] that use them")
        return ()
    for k in ("max_thrust", "location"):
        if k in prop:
            r.fail(f"propulsion.{k}", "no thrust force (max_thrust, location) on an aircraft with "
                   "[propulsion.engines]: the engines give its thrust")
    propellers = {name: _read_propeller(r, name, t) for name, t in props_t.items()}
    if not propellers:
        r.fail("propulsion.propellers", "one or more [propulsion.propellers.NAME] tables for the engines' propellers")
    out, used = [], set()
    for name, t in engines_t.items():
        key = f"propulsion.engines.{name}"
        _check_name(r, key, name)
        t = r.table(t, key, f"a table [{key}]")
        r.keys(t, key, _ENGINE_KEYS)
        kind = r.text(t, key, "type", choices=ENGINE_TYPES)
        power = r.num(t, key, "power", above=0.0)
        pname = r.text(t, key, "propeller", choices=tuple(propellers))
        used.add(pname)
        sense = r.integer(r.require(t, key, "sense", "1 or -1"), f"{key}.sense", "1 or -1")
        if sense not in (1, -1):
            r.fail(f"{key}.sense", "1 (clockwise seen from behind) or -1 (counter-clockwise)", sense, has_got=True)
        out.append(Engine(name=name, kind=kind, power=power, propeller=propellers[pname],
                          location=r.vec(t, key, "location"),
                          direction=r.unit(t, key, "direction", [-1.0, 0.0, 0.0]), sense=sense))
    for pname in propellers:
        if pname not in used:
            r.fail(f"propulsion.propellers.{pname}", "a propeller that an engine uses (its `propeller` key)")
    return tuple(out)


def _check_name(r, key, name):
    if not _NAME.match(name):
        r.fail(key, "a name of letters, digits, '_' and '-' (it names the JSBSim files)", name, has_got=True)


def _read_propeller(r, name, t) -> Propeller:
    key = f"propulsion.propellers.{name}"
    _check_name(r, key, name)
    t = r.table(t, key, f"a table [{key}]")
    r.keys(t, key, _PROPELLER_KEYS)
    j = _numbers(r, t, key, "advance_ratio")
    if len(j) < 2:
        r.fail(f"{key}.advance_ratio", "a list of at least 2 advance ratios", t["advance_ratio"], has_got=True)
    if np.any(np.diff(j) <= 0.0):
        k = int(np.argmax(np.diff(j) <= 0.0))
        r.fail(f"{key}.advance_ratio", f"advance ratios strictly increasing (advance_ratio[{k + 1}] = {j[k + 1]:g} "
               f"does not exceed advance_ratio[{k}] = {j[k]:g})")
    tables = {}
    for col in ("thrust_coefficient", "power_coefficient"):
        v = _numbers(r, t, key, col)
        if len(v) != len(j):
            r.fail(f"{key}.{col}", f"{len(j)} numbers, one per advance ratio", t[col], has_got=True)
        tables[col] = v
    if not tables["power_coefficient"][0] > 0.0:
        r.fail(f"{key}.power_coefficient", "a positive power coefficient at the first advance ratio (the propeller "
               "must absorb power at high speed, or the motor runs away)", float(tables["power_coefficient"][0]),
               has_got=True)
    return Propeller(name=name, diameter=r.num(t, key, "diameter", above=0.0),
                     blades=r.int_at_least(t, key, "blades", 1), inertia=r.num(t, key, "inertia", above=0.0),
                     gear_ratio=r.num(t, key, "gear_ratio", above=0.0, default=1.0), advance_ratio=j,
                     thrust_coefficient=tables["thrust_coefficient"], power_coefficient=tables["power_coefficient"])


def _numbers(r, t, key, name) -> np.ndarray:
    kk = f"{key}.{name}"
    v = r.require(t, key, name, "a list of numbers")
    if not isinstance(v, list):
        r.fail(kk, "a list of numbers", v, has_got=True)
    return np.array([r.number(x, f"{kk}[{i}]") for i, x in enumerate(v)], float)


# ---------------------------------------------------------------------- JSBSim files
def motor_file(engine: Engine) -> str:
    return f"motor_{engine.name}"


def propeller_file(prop: Propeller) -> str:
    return f"propeller_{prop.name}"


def _g(x) -> str:
    return repr(float(x))  # every digit: JSBSim reads doubles


def engine_files(engines) -> dict[str, str]:
    """{file name without .xml: text} of the JSBSim engine and propeller files (the root's ``engine/``)."""
    out = {}
    for e in engines:
        out[motor_file(e)] = "\n".join([
            '<?xml version="1.0"?>',
            f"<!-- generated by flexflight: engine {e.name}; do not edit -->",
            f'<electric_engine name="{e.name}">',
            f'  <power unit="WATTS">{_g(units.w_to_jsbsim_watts(e.power))}</power>',
            "</electric_engine>", ""])
        p = e.propeller

        def rows(col, j=p.advance_ratio):
            return "\n".join(f"      {_g(a)} {_g(b)}" for a, b in zip(j, col))

        out[propeller_file(p)] = "\n".join([
            '<?xml version="1.0"?>',
            f"<!-- generated by flexflight: propeller {p.name}; do not edit -->",
            f'<propeller name="{p.name}">',
            f'  <ixx unit="SLUG*FT2">{_g(units.kgm2_to_slugft2(p.inertia))}</ixx>',
            f'  <diameter unit="FT">{_g(units.m_to_ft(p.diameter))}</diameter>',
            f"  <numblades>{p.blades}</numblades>",
            f"  <gearratio>{_g(p.gear_ratio)}</gearratio>",
            '  <table name="C_THRUST" type="internal">',
            "    <tableData>", rows(p.thrust_coefficient), "    </tableData>",
            "  </table>",
            '  <table name="C_POWER" type="internal">',
            "    <tableData>", rows(p.power_coefficient), "    </tableData>",
            "  </table>",
            "</propeller>", ""])
    return out


def thrust_orientation(direction_struct) -> tuple[float, float]:
    """(pitch, yaw) [rad] of JSBSim's thruster orientation whose thrust axis is ``direction_struct``:
    JSBSim turns the thruster's x axis to (cos p cos y, cos p sin y, -sin p) in body axes."""
    d = units.struct_to_body(np.asarray(direction_struct, float))
    return float(math.asin(-np.clip(d[2], -1.0, 1.0))), float(math.atan2(d[1], d[0]))


def propulsion_xml(engines) -> list[str]:
    """The aircraft file's ``<propulsion>`` section: one engine per definition, its thruster at the hub."""
    lines = ["  <propulsion>"]
    for e in engines:
        pitch, yaw = thrust_orientation(e.direction)
        loc = units.m_to_in(e.location)
        lines += [f'    <engine file="{motor_file(e)}">',
                  f'      <thruster file="{propeller_file(e.propeller)}">',
                  f'        <location unit="IN"><x>{_g(loc[0])}</x><y>{_g(loc[1])}</y><z>{_g(loc[2])}</z></location>',
                  (f'        <orient unit="DEG"><roll>0</roll><pitch>{_g(math.degrees(pitch))}</pitch>'
                   f"<yaw>{_g(math.degrees(yaw))}</yaw></orient>"),
                  f"        <sense>{e.sense}</sense>",
                  "      </thruster>",
                  "    </engine>"]
    lines.append("  </propulsion>")
    return lines


__all__ = ["ENGINE_TYPES", "Engine", "Propeller", "engine_files", "engines_symmetric_about_xz", "propulsion_xml",
           "read_engines", "thrust_orientation"]
