"""Leishman-Beddoes dynamic stall on a strip (flexflight.aero.dynamic_stall): the analytic limits -- small
amplitudes are Theodorsen's loads with the Kirchhoff lift slope, a vanishing rate gives the static curve -- and
the wiring into the model file and the aeroelastic system. The NACA 0012 through stall against McAlister et al.
(1982) is tests/test_dynamic_stall_validation.py."""

import math

import numpy as np
import pytest

from flexflight.aero.dynamic_stall import N_STATES
from flexflight.aero.section import RigidSection
from flexflight.aero.unsteady import WAGNER
from flexflight.errors import InputError
from flexflight.model import LeishmanBeddoes
from flexflight.model_io import model_from_dict

#: NACA 0012 at M = 0.3 (Leishman & Beddoes 1989, Table 1): lift slope 0.113 /deg, zero-lift angle 0.17 deg
CL_ALPHA = 0.113 * 180.0 / math.pi
CL0 = -CL_ALPHA * math.radians(0.17)


def _kirchhoff_static(alpha, lb, cl_alpha, cl0, cd0, cm0):
    """The static curve recomputed here from the published fit: f(alpha), Kirchhoff's normal force, the chord
    force and the moment (Leishman & Beddoes 1989, eqs. for f, C_N, C_C, C_M)."""
    a0 = -cl0 / cl_alpha
    x = alpha - a0
    m = abs(x)
    if m <= lb.alpha1:
        f = 1 - 0.3 * math.exp((m - lb.alpha1) / lb.s1)
    else:
        f = 0.04 + 0.66 * math.exp((lb.alpha1 - m) / lb.s2)
    cn = cl_alpha * x * ((1 + math.sqrt(f)) / 2) ** 2
    cc = lb.eta * cl_alpha * x * x * math.sqrt(f)
    cm = cm0 + cn * (lb.k0 + lb.k1 * (1 - f) + lb.k2 * math.sin(math.pi * f * f))
    return (cn * math.cos(alpha) + cc * math.sin(alpha), cd0 + cn * math.sin(alpha) - cc * math.cos(alpha), cm)


def test_small_amplitudes_are_theodorsen_with_the_kirchhoff_slope():
    """About zero angle (leading edge attached, f'' at f(0)), the linearised strip is Theodorsen's loads with
    Jones' C(k) times K_N = ((1 + sqrt f(0))/2)^2 -- the Kirchhoff factor of the attached flow -- at k = 0.1
    and 0.5, plunge and pitch (round-off: the same arithmetic as the flat-plate check in test_aero.py); the
    moment terms K0..K2 set to zero, so the moment is the circulatory lift's at the aerodynamic centre."""
    lb = LeishmanBeddoes(k0=0.0, k1=0.0, k2=0.0)
    sec = RigidSection(speed=5.0, density=1.0, elastic_axis=0.4, stall="leishman_beddoes", leishman_beddoes=lb)
    f0 = 1 - 0.3 * math.exp(-lb.alpha1 / lb.s1)
    kn = ((1 + math.sqrt(f0)) / 2) ** 2
    k = np.array([0.1, 0.5])
    om = k * sec.speed / sec.b
    for motion in ("plunge", "pitch"):
        lift, mom = sec.frequency_response(om, motion)
        lt, mt = sec.theodorsen_loads(om, motion, kn * WAGNER.transfer(k))
        assert np.abs(lift - lt).max() <= 1e-9 * np.abs(lt).max()
        assert np.abs(mom - mt).max() <= 1e-9 * np.abs(mt).max()


def test_held_angle_gives_the_published_static_curve():
    """A section held at an angle settles on the static curve of the published fit (recomputed in this file)
    from 0 to 30 deg, through the stall at alpha1 = 15.25 deg, to round-off: the lags relax, the vortex lift
    decays (the steady states, by Newton on the strip's state equations)."""
    lb = LeishmanBeddoes()
    sec = RigidSection(speed=1.0, density=1.0, elastic_axis=0.25, stall="leishman_beddoes", unsteady="wagner",
                       cl_alpha=CL_ALPHA, cl0=CL0, cd0=0.005, cm0=-0.0037)
    st = sec.strip
    for deg in (0.0, 5.0, 12.0, 15.0, 16.0, 18.0, 22.0, 30.0):
        a = math.radians(deg)
        got = sec.steady(a)
        ref = _kirchhoff_static(a, lb, CL_ALPHA, CL0, 0.005, -0.0037)
        assert np.allclose(got, ref, rtol=0.0, atol=1e-10), (deg, got, ref)
    assert st.n_z == 4 + N_STATES


def test_vanishing_rate_recovers_the_static_curve():
    """Pitching 12 +- 9.9 deg through stall ever more slowly, the loop closes onto the static curve: its
    largest distance from it falls in proportion to the reduced frequency (first order in the rate: the lags
    are linear in it), ratio 0.5 +- 0.1 from k = 0.01 to 0.005, and is under 0.1 in cl at k = 0.005 (from
    about 0.9 at the experiment's k = 0.1)."""
    sec = RigidSection(speed=1.0, density=1.0, elastic_axis=0.25, stall="leishman_beddoes", unsteady="wagner",
                       cl_alpha=CL_ALPHA, cl0=CL0, cd0=0.005, cm0=-0.0037)
    lb = LeishmanBeddoes()
    err = []
    for k in (0.01, 0.005):
        w = k * sec.speed / sec.b
        am, aa = math.radians(12.0), math.radians(9.9)
        t = np.linspace(0.0, 2 * math.pi / w, 601)
        cl, _, _ = sec.pitch_history(t, lambda s: am + aa * np.sin(w * s), lambda s: aa * w * np.cos(w * s),
                                     lambda s: -aa * w * w * np.sin(w * s))
        static = np.array([_kirchhoff_static(am + aa * math.sin(w * s), lb, CL_ALPHA, CL0, 0.005, -0.0037)[0]
                           for s in t])
        err.append(np.abs(cl - static)[100:].max())  # after the start from rest at 12 deg
    assert 0.4 < err[1] / err[0] < 0.6, err
    assert err[1] < 0.1, err


def _doc(**aero):
    doc = {
        "points": {"a": [0, 0, 0], "b": [0, 1, 0]},
        "sections": {"s": {"EA": 1e6, "GA2": 1e6, "GA3": 1e6, "GJ": 1e3, "EI2": 1e3, "EI3": 1e3,
                           "mass_per_length": 1.0}},
        "members": {"w": {"start": "a", "end": "b", "section": "s", "elements": 2, "orientation": [1, 0, 0]}},
        "supports": {"a": {"point": "a", "type": "clamped"}},
        "aero": {"surfaces": {"w": {"members": ["w"], "chord": 1.0}}},
    }
    doc["aero"].update(aero)
    return doc


def test_model_file_selects_the_stall_model():
    """[aero] stall and [aero.leishman_beddoes] (degrees where the key says so); the default is the
    quasi-static blend with the NACA 0012 constants ready."""
    m = model_from_dict(_doc(), "wing.toml")
    assert m.aero.stall == "quasi_static" and m.aero.leishman_beddoes == LeishmanBeddoes()
    m = model_from_dict(_doc(stall="leishman_beddoes", leishman_beddoes={"alpha1_deg": 14.0, "t_v": 5.0}), "wing.toml")
    assert m.aero.stall == "leishman_beddoes"
    assert m.aero.leishman_beddoes.alpha1 == pytest.approx(math.radians(14.0))
    assert m.aero.leishman_beddoes.t_v == 5.0 and m.aero.leishman_beddoes.t_p == 1.7


@pytest.mark.parametrize("aero, key", [
    ({"stall": "dynamic"}, "aero.stall"),
    ({"leishman_beddoes": {"t_v": -1.0}}, "aero.leishman_beddoes.t_v"),
    ({"leishman_beddoes": {"alpha1": 15.0}}, "aero.leishman_beddoes.alpha1"),
    ({"leishman_beddoes": {"k1": "x"}}, "aero.leishman_beddoes.k1"),
])
def test_bad_stall_input_names_the_key(aero, key):
    with pytest.raises(InputError) as e:
        model_from_dict(_doc(**aero), "wing.toml")
    assert key in str(e.value) and "wing.toml" in str(e.value)


def test_a_wing_in_flight_refuses_dynamic_stall():
    from flexflight.structure.wing import strip_aero_only

    with pytest.raises(InputError, match="aero.stall"):
        strip_aero_only(model_from_dict(_doc(stall="leishman_beddoes"), "wing.toml"))


def test_naca0012_through_stall_against_mcalister_frame_10022():
    """NACA 0012, alpha = 12 + 9.9 sin(w t) deg, k = 0.098 (McAlister et al. 1982, NASA TM 84245, frame 10022;
    docs/validation/dynamic_stall.md). Reference: the digitised loops' extremes, cl_max = 1.894 at 19.2 deg
    (upstroke) and the moment stall, cm_min = -0.297 at 19.8 deg. Held: cl_max within 5 % (the digitisation is
    about +-0.02, 1 %; the rest is our allowance for an engineering model -- the report's cycle-to-cycle scatter
    is not in the digitised average, so it cannot set the tolerance) and its angle within 1.5 deg (the
    vortex's passage T_vl = 7 semichords is 1.4 deg of pitch here); the moment stall's
    angle within 1.5 deg, its depth at least half the measured one; the lift loop open (the downstroke's lift
    at 15 deg at least 0.3 below the upstroke's; measured: 1.2, the model 0.59), and the quasi-static blend
    (same fit, stall at alpha1) 20 % or more short of the lift overshoot. The moment's depth itself is not
    held: -0.215 against -0.297 (docs/validation/dynamic_stall.md)."""
    from flexflight.validation import MCALISTER_10022, naca0012_frame_10022

    a, cl, _, cm = naca0012_frame_10022()
    a_ref, cl_ref = MCALISTER_10022["cl_max"]
    am_ref, cm_ref = MCALISTER_10022["cm_min"]
    i, j = np.argmax(cl), np.argmin(cm)
    assert abs(cl[i] - cl_ref) <= 0.05 * cl_ref, cl[i]
    assert abs(a[i] - a_ref) <= 1.5, a[i]
    assert abs(a[j] - am_ref) <= 1.5, a[j]
    assert cm[j] <= 0.5 * cm_ref, cm[j]
    n = len(a) - 1  # the cycle starts at the mean angle pitching up: 15 deg is passed in its first two quarters

    def opening(alpha, c):
        up, down = slice(0, n // 4 + 1), slice(n // 4, n // 2 + 1)
        return (np.interp(15.0, alpha[up], c[up]) - np.interp(15.0, alpha[down][::-1], c[down][::-1]))

    assert opening(a, cl) >= 0.3
    _, clq, _, _ = naca0012_frame_10022(stall="quasi_static", cycles=2)
    assert clq.max() < 0.8 * cl_ref  # the quasi-static blend misses the overshoot (1.39)


@pytest.mark.parametrize("formulation", ["i", "s"])
def test_monolithic_jacobian_is_exact_with_dynamic_stall(formulation):
    """The dynamic-stall states in the monolithic system: the Jacobian of r(y) (i-beam wing) and of the
    mid-point step residual (s-beam wing) against central differences, on the HALE wing (8 elements) at
    12 deg root angle at its equilibrium perturbed by 2 %, the dynamic-stall states set across their switches:
    the lagged angle about the leading-edge separation threshold (c_n' = C_N1 at 13.2 deg on this flat plate),
    the vortex lift and its time across the chord. Tolerance 1e-6 of each row's largest entry: central
    differences of step 1e-5 |y| carry about 1e-7 of it here (1e-7 |y|, test_sbeam_aero.py's step, leaves
    1e-5 of round-off in the beam rows at this state)."""
    import dataclasses

    from flexflight.aero.sbeam_system import SBeamAeroelasticSystem
    from flexflight.aero.system import AeroelasticSystem
    from flexflight.model_io import load_model
    from flexflight.paths import aircraft_file

    m = load_model(aircraft_file("patil_hale", "wing.toml"))
    m = dataclasses.replace(m, members=tuple(dataclasses.replace(x, elements=8) for x in m.members),
                            aero=dataclasses.replace(m.aero, stall="leishman_beddoes"))
    kw = dict(speed=25.0, root_angle=math.radians(12.0), gust=None)
    s = AeroelasticSystem(m, **kw) if formulation == "i" else SBeamAeroelasticSystem(m.with_formulation("s"), **kw)
    from flexflight.analysis.aeroelastic import equilibrium

    rng = np.random.default_rng(3)
    na, nz = s.strip.na, s.n_z
    y = equilibrium(s).y
    y = y + 0.02 * rng.standard_normal(s.n_state) * np.maximum(np.abs(y), 1e-3)
    y[s.velocity_dofs] = 0.0
    z = y[s.n_state - na * nz:].reshape(na, nz)
    z[:, nz - 4] = np.radians(12.5 + 1.5 * rng.random(na))  # alpha' across the separation switch (13.2 deg)
    z[:, nz - 2] = 0.3 * rng.random(na)  # vortex lift less its feed
    z[:, nz - 1] = 7.0 * rng.random(na)  # vortex time across the chord
    y[s.n_state - na * nz:] = z.ravel()

    def res(v):
        return s.rhs(v, 0.0, jacobian=False)[0] if formulation == "i" else s.step_residual(y, v, 0.0, 0.01,
                                                                                            jacobian=False)[0]
    jac = s.rhs(y, 0.0)[1].toarray() if formulation == "i" else s.step_residual(y, y, 0.0, 0.01)[1]
    jac = np.asarray(jac.toarray() if hasattr(jac, "toarray") else jac)
    fd = np.zeros_like(jac)
    for j in range(len(y)):
        d = 1e-5 * max(abs(y[j]), 1e-3)
        yp, ym = y.copy(), y.copy()
        yp[j] += d
        ym[j] -= d
        fd[:, j] = (res(yp) - res(ym)) / (2 * d)
    row = np.maximum(np.abs(fd).max(axis=1, keepdims=True), 1e-12)
    assert (np.abs(jac - fd) / row).max() < 1e-6
