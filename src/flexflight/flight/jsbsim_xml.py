"""The JSBSim aircraft generated from an aircraft definition: mass balance, metrics, rigid aerodynamics, external
reactions and propulsion.

The mass balance holds the rigid parts as the empty mass and inertia and every flexible wing node as a point mass
the plugin moves with the deformation; the aerodynamics are tables and derivatives over α computed from the same
strip model on the undeformed aircraft (:func:`aero_coefficients`), in two shares, the wings' scaled by
:data:`WING_AERO_SCALE` (0 when the plugin applies the flexible wings' air loads whole); the external reactions
are the plugin's force and moment at the reference point (and the thrust of an aircraft propelled by
``max_thrust``); the engines and propellers come from :mod:`flexflight.flight.propulsion`. The undeformed model
and the JSBSim model therefore agree in mass, CG, inertia and rigid aerodynamic derivatives by construction
(tests/test_flight.py checks it through JSBSim).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from flexflight.fingerprint import ContentMemo
from flexflight.flight import units
from flexflight.flight.aircraft import Aircraft, rigid_aero, surface_controls
from flexflight.flight.propulsion import engine_files, propulsion_xml

#: the property that scales every aerodynamic term of the generated model (set to 1 at load)
AERO_SCALE = "flexflight/aero-scale"
#: scales the wings' share of JSBSim's aerodynamics (1; 0 when the plugin applies the flexible wings' air
#: loads whole: the parts stepped with the body, flexflight.structure.step)
WING_AERO_SCALE = "flexflight/wing-aero-scale"
ALPHA_TABLE_DEG = np.arange(-10.0, 20.01, 1.0)


def aero_coefficients(aircraft: Aircraft, *, density: float = 1.0, speed: float = 20.0,
                      include_wings: bool = True) -> dict:
    """Rigid aerodynamic coefficients of the undeformed aircraft, body axes, about the reference point
    (``include_wings=False``: of everything but the wings).

    Tables over alpha (beta = 0, no rates, controls neutral) for CX, CZ, Cm, and, also as tables
    over alpha, their derivatives by complex step with respect to beta, the rates
    (nondimensional p b/2V, q c/2V, r b/2V) and the controls. Quasi-steady strip theory: the
    coefficients do not depend on speed or density.
    """
    ra = rigid_aero(aircraft, density, include_wings=include_wings)
    q = 0.5 * density * speed ** 2
    S, b, c = aircraft.area, aircraft.span, aircraft.chord
    cg0 = aircraft.total_mass_properties()[1]

    def body_coeffs(alpha, beta=0.0, p=0.0, qr=0.0, r=0.0, controls=None):
        # JSBSim's alpha and beta are those of the CG's velocity: the rates turn the aircraft about the
        # (undeformed) CG, and the reference point moves with v_cg + omega x (ref - cg)
        vb = speed * np.array([np.cos(alpha) * np.cos(beta), np.sin(beta), np.sin(alpha) * np.cos(beta)])
        omega = units.body_to_struct(np.array([p, qr, r]))
        v_ref = units.body_to_struct(vb) + np.cross(omega, aircraft.reference_point - cg0)
        if ra is None:  # nothing but the wings (a flying wing's share without them): no loads
            return np.zeros(6, dtype=np.result_type(v_ref, omega))
        f, m = ra.loads(v_ref, omega, np.zeros(3), surface_controls(controls))
        fb, mb = units.struct_to_body(f), units.struct_to_body(m)
        return np.concatenate([fb / (q * S), mb / (q * S * np.array([b, c, b]))])

    alphas = np.radians(ALPHA_TABLE_DEG)
    table = np.array([body_coeffs(a).real for a in alphas])
    h = 1e-30
    out = {"alpha_rad": alphas, "CX": table[:, 0], "CY0": table[:, 1], "CZ": table[:, 2], "Cl0": table[:, 3],
           "Cm": table[:, 4], "Cn0": table[:, 5]}
    names = ("CX", "CY", "CZ", "Cl", "Cm", "Cn")
    derivs = {}
    variables = [("beta", "beta", 1.0), ("p", "p", 2 * speed / b), ("q", "qr", 2 * speed / c),
                 ("r", "r", 2 * speed / b)]
    for var, kw, sc in variables:
        d = np.array([body_coeffs(a, **{kw: 1j * h * sc}).imag / h for a in alphas])
        for k, nm in enumerate(names):
            derivs[f"{nm}_{var}"] = d[:, k]
    for ctrl in aircraft.control_limits:
        d = np.array([body_coeffs(a, controls={ctrl: 1j * h}).imag / h for a in alphas])
        for k, nm in enumerate(names):
            derivs[f"{nm}_{ctrl}"] = d[:, k]
    out["derivatives"] = derivs  # each a table over alpha_rad
    return out


def vector_xml(tag, v_in, unit="IN", name=None, digits=None):
    """``<tag name=... unit=...><x>..</x><y>..</y><z>..</z></tag>``: six decimals, or ``digits`` significant ones."""
    nm = f' name="{name}"' if name else ""
    f = ".6f" if digits is None else f".{digits}g"
    return (f'<{tag}{nm} unit="{unit}"><x>{v_in[0]:{f}}</x><y>{v_in[1]:{f}}</y><z>{v_in[2]:{f}}</z></{tag}>')


#: properties the plugin writes (its flexible corrections and thrust) and the control positions
FORCE_NAMES = ("flex_fx", "flex_fy", "flex_fz")
MOMENT_NAMES = ("flex_mx", "flex_my", "flex_mz")


def jsbsim_xml(aircraft: Aircraft) -> str:
    """The JSBSim aircraft XML of ``aircraft`` (see the module docstring)."""
    m0, c0, j0 = aircraft.rigid_mass_properties()
    ft2 = units.m_to_ft(1.0) ** 2
    # the aerodynamics in two shares, the wings' scaled by WING_AERO_SCALE: everything but the wings, and
    # the wings (the whole aircraft's less the rest's; the strip loads add)
    full = aero_coefficients(aircraft)
    rest = aero_coefficients(aircraft, include_wings=False)
    wing = {k: full[k] - rest[k] for k in full if k not in ("alpha_rad", "derivatives")}
    wing["derivatives"] = {k: full["derivatives"][k] - rest["derivatives"][k] for k in full["derivatives"]}
    coef = full
    ref_in = units.m_to_in(aircraft.reference_point)
    lines = ['<?xml version="1.0"?>',
             f'<fdm_config name="{aircraft.name}" version="2.0" release="BETA">',
             f"  <!-- generated by flexflight from {aircraft.source}; do not edit -->",
             "  <metrics>",
             f'    <wingarea unit="FT2">{aircraft.area * ft2:.6f}</wingarea>',
             f'    <wingspan unit="FT">{units.m_to_ft(aircraft.span):.6f}</wingspan>',
             f'    <chord unit="FT">{units.m_to_ft(aircraft.chord):.6f}</chord>',
             "    " + vector_xml("location", ref_in, name="AERORP"),
             "    " + vector_xml("location", ref_in, name="EYEPOINT"),
             "    " + vector_xml("location", ref_in, name="VRP"),
             "  </metrics>",
             "  <mass_balance>"]
    jb = units.kgm2_to_slugft2(units.STRUCT_TO_BODY @ j0 @ units.STRUCT_TO_BODY)  # body-axis inertia tensor
    # JSBSim builds its body-axis tensor from the XML as J_xy = -ixy, J_xz = +ixz, J_yz = -iyz (measured
    # with get_J; tests/test_flight.py checks the whole tensor)
    for tag, val in (("ixx", jb[0, 0]), ("iyy", jb[1, 1]), ("izz", jb[2, 2]), ("ixy", -jb[0, 1]), ("ixz", jb[0, 2]),
                     ("iyz", -jb[1, 2])):
        lines.append(f'    <{tag} unit="SLUG*FT2">{val:.9g}</{tag}>')
    lines.append(f'    <emptywt unit="LBS">{units.kg_to_lbm(m0):.9g}</emptywt>')
    lines.append("    " + vector_xml("location", units.m_to_in(c0), name="CG"))
    for name, m, x in aircraft.wing_point_masses():
        lines.append(f'    <pointmass name="{name}"><weight unit="LBS">{units.kg_to_lbm(m):.9g}</weight>'
                     + vector_xml("location", units.m_to_in(x)) + "</pointmass>")
    lines += ["  </mass_balance>", "  <ground_reactions/>"]
    lines += propulsion_xml(aircraft.engines) if aircraft.engines else ["  <propulsion/>"]
    lines.append("  <external_reactions>")
    # the thrust force only without engines (max_thrust: the plugin sets it from the throttle)
    thrust = () if aircraft.engines else ("thrust",)
    for name, axis in zip(FORCE_NAMES + thrust, ((1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 0, 0))):
        loc = units.m_to_in(aircraft.thrust_location if name == "thrust" else aircraft.reference_point)
        lines.append(f'    <force name="{name}" frame="BODY">' + vector_xml("location", loc)
                     + f"<direction><x>{axis[0]}</x><y>{axis[1]}</y><z>{axis[2]}</z></direction></force>")
    # the wings' engines while the wings are rigid (the flexible wings carry their thrust through the plugin's loads)
    for name, _, location, direction in aircraft.wing_engines():
        axis = units.STRUCT_TO_BODY @ direction
        lines.append(f'    <force name="{name}" frame="BODY">' + vector_xml("location", units.m_to_in(location))
                     + f"<direction><x>{float(axis[0])!r}</x><y>{float(axis[1])!r}</y><z>{float(axis[2])!r}</z></direction></force>")
    for name, axis in zip(MOMENT_NAMES, ((1, 0, 0), (0, 1, 0), (0, 0, 1))):
        lines.append(f'    <moment name="{name}" frame="BODY"><direction><x>{axis[0]}</x><y>{axis[1]}</y>'
                     f"<z>{axis[2]}</z></direction></moment>")
    lines += ["  </external_reactions>",
              # the plugin's scales of the aerodynamics, 1 unless it sets them (plain JSBSim flies the whole model)
              '  <system name="flexflight">',
              f'    <property value="1">{AERO_SCALE}</property>',
              f'    <property value="1">{WING_AERO_SCALE}</property>',
              "  </system>"]
    lines += flight_control_xml(aircraft)
    lines += ["  <aerodynamics>"]
    alpha_rows = "\n".join(f"            {a:.8f} {{}}" for a in coef["alpha_rad"])

    def table(values):
        return ("<table><independentVar>aero/alpha-rad</independentVar><tableData>\n"
                + alpha_rows.format(*[f"{v:.9g}" for v in values]) + "\n          </tableData></table>")

    axes = {"X": ("qbar-area", "CX", "CX"), "Y": ("qbar-area", None, "CY"), "Z": ("qbar-area", "CZ", "CZ"),
            "ROLL": ("qbar-area-span", None, "Cl"), "PITCH": ("qbar-area-chord", "Cm", "Cm"),
            "YAW": ("qbar-area-span", None, "Cn")}
    rate_props = {"p": ("aero/bi2vel", "velocities/p-aero-rad_sec"), "q": ("aero/ci2vel", "velocities/q-aero-rad_sec"),
                  "r": ("aero/bi2vel", "velocities/r-aero-rad_sec")}
    for axis, (base, static, cname) in axes.items():
        parts = []
        for share, scale in ((rest, ""), (wing, f"<property>{WING_AERO_SCALE}</property>")):
            # every term carries AERO_SCALE (1; 0 switches JSBSim's aerodynamics off, for structural checks)
            qs = (f"<property>aero/qbar-psf</property><property>metrics/Sw-sqft</property>"
                  f"<property>{AERO_SCALE}</property>{scale}")
            prod = {"qbar-area": qs, "qbar-area-span": qs + "<property>metrics/bw-ft</property>",
                    "qbar-area-chord": qs + "<property>metrics/cbarw-ft</property>"}[base]
            if static is not None:
                parts.append(f"<product>{prod}{table(share[static])}</product>")
            d = share["derivatives"]
            for var in ("beta", "p", "q", "r") + tuple(aircraft.control_limits):
                val = d.get(f"{cname}_{var}")
                if val is None or np.abs(val).max() < 1e-12:
                    continue
                if var == "beta":
                    x = "<property>aero/beta-rad</property>"
                elif var in rate_props:
                    x = f"<property>{rate_props[var][0]}</property><property>{rate_props[var][1]}</property>"
                else:
                    x = f"<property>fcs/{var}-pos-rad</property>"
                parts.append(f"<product>{prod}{x}{table(val)}</product>")
        lines.append(f'    <axis name="{axis}">')
        lines.append(f'      <function name="aero/coefficient/{cname}"><sum>' + "".join(parts)
                     + "<value>0</value></sum></function>")
        lines.append("    </axis>")
    lines += ["  </aerodynamics>", "</fdm_config>", ""]
    return "\n".join(lines)


#: the pilot controls, each a channel of the generated flight control system
CONTROLS = ("elevator", "aileron", "rudder")
#: JSBSim's trim command of each control (FGFCS's, summed with the pilot's command as in any JSBSim FCS)
TRIM_COMMANDS = {"elevator": "fcs/pitch-trim-cmd-norm", "aileron": "fcs/roll-trim-cmd-norm",
                 "rudder": "fcs/yaw-trim-cmd-norm"}


def control_gain(aircraft: Aircraft, name: str) -> float:
    """The FCS's gain of a control [rad per unit command]: its deflection limit (``[controls]``), else 1."""
    return float(aircraft.control_limits.get(name, 1.0))


def flight_control_xml(aircraft: Aircraft) -> list[str]:
    """The generated ``<flight_control>``: per control a channel summing JSBSim's command ``fcs/<name>-cmd-norm``
    (-1 .. 1) and its trim command (:data:`TRIM_COMMANDS`, ``fcs/pitch-trim-cmd-norm`` …: what JSBSim's
    ``do_trim`` moves; 0 in flexflight's own runs) into ``fcs/<name>-sum``, times the control's limit to its
    position ``fcs/<name>-pos-rad``, clipped to the limit (a control without a limit: 1 rad per unit command,
    unclipped)."""
    out = ['  <flight_control name="flexflight">']
    for name in CONTROLS:
        gain = control_gain(aircraft, name)
        clip = (f"<clipto><min>{-gain:.17g}</min><max>{gain:.17g}</max></clipto>"
                if name in aircraft.control_limits else "")
        out += [f'    <channel name="{name}">',
                f'      <summer name="fcs/{name}-sum"><input>fcs/{name}-cmd-norm</input>'
                f"<input>{TRIM_COMMANDS[name]}</input></summer>",
                f'      <pure_gain name="fcs/{name}-position"><input>fcs/{name}-sum</input>'
                f"<gain>{gain:.17g}</gain>{clip}<output>fcs/{name}-pos-rad</output></pure_gain>",
                "    </channel>"]
    return out + ["  </flight_control>"]


#: the generated files of the last few aircraft (by content): every run of a sweep's case loads the same one
_FILES = ContentMemo(8)


def jsbsim_files(aircraft: Aircraft) -> dict[str, str]:
    """The generated JSBSim root's files, path (relative to the root) -> text; remembered per aircraft content
    (the aerodynamic tables take 60 ms to compute)."""
    def make():
        files = {f"aircraft/{aircraft.name}/{aircraft.name}.xml": jsbsim_xml(aircraft)}
        files.update({f"engine/{name}.xml": text for name, text in engine_files(aircraft.engines).items()})
        return files

    return _FILES.get(aircraft, make)


def write_jsbsim_root(aircraft: Aircraft, directory) -> Path:
    """Write ``directory/aircraft/<name>/<name>.xml`` and the engine and propeller files of its engines
    (``directory/engine/``), and return ``directory`` (the JSBSim root)."""
    root = Path(directory)
    for sub in (f"aircraft/{aircraft.name}", "engine", "systems"):
        (root / sub).mkdir(parents=True, exist_ok=True)
    for rel, text in jsbsim_files(aircraft).items():
        (root / rel).write_text(text)
    return root
