"""Point masses on flexible members ([masses.NAME]): the cantilever with a tip mass against the analytic values,
the frequency equation against Blevins' table, the mass riding with the deformation."""

import dataclasses

import numpy as np
import pytest

from flexflight.analysis.static import solve_static
from flexflight.model import PointMass
from flexflight.validation import cantilever_tip_mass, tip_mass_frequencies
from helpers import shipped


def test_frequency_equation_against_blevins_table():
    # Blevins (1979) table 8-8: cantilever with a tip mass M = m L, no rotary inertia: lambda_1 = 1.24792;
    # M = 0 gives the bare cantilever's 1.87510, 4.69409
    f = tip_mass_frequencies(1.0, 1.0, 1.0, 1.0, 0.0, 1)
    assert np.sqrt(2 * np.pi * f[0]) == pytest.approx(1.24792, abs=2e-5)
    f0 = tip_mass_frequencies(1.0, 1.0, 1.0, 0.0, 0.0, 2)
    assert np.sqrt(2 * np.pi * f0) == pytest.approx([1.8751040687, 4.6940911330], abs=1e-8)


@pytest.mark.parametrize("formulation", ["d", "i", "s"])
def test_cantilever_tip_mass(formulation):
    # the static tip deflection and the first two bending frequencies within 0.5 % of the analytic values
    checks = cantilever_tip_mass(formulation)
    assert len(checks) == 3
    for c in checks:
        assert c.passed, c


@pytest.mark.parametrize("formulation", ["d", "i", "s"])
def test_offset_mass_swings_with_the_section(formulation):
    # a mass hung below the tip of a cantilever that a tip moment turns by theta: its weight's moment about the
    # root is what a mass carried rigidly at the deformed offset gives (the root's reaction carries it)
    model = shipped("cantilever_tip_mass").with_formulation(formulation)
    base = dataclasses.replace(model, gravity=np.zeros(3), masses=())
    hung = dataclasses.replace(model, masses=(PointMass(name="pod", point="tip", mass=0.5, offset=[0.0, 0.0, -20.0]),))
    # without gravity the mass changes nothing static
    a = solve_static(base).points["tip"]
    b = solve_static(dataclasses.replace(hung, gravity=np.zeros(3))).points["tip"]
    assert np.allclose(a, b, atol=1e-12)
    # with gravity along +y (the beam's axis) a mass hung 20 m below the tip pulls the tip's section round: the
    # moment 0.5 g 20 about x bends the massless beam like a tip moment; the weight's pull along the beam stiffens
    # it by the order of F L^2 / EI = 5e-4 (and the turned arm is shorter by theta^2 / 2 = 5e-7)
    g = np.array([0.0, 9.81, 0.0])
    res = solve_static(dataclasses.replace(hung, gravity=g, sections={
        k: dataclasses.replace(v, mass_per_length=0.0) for k, v in hung.sections.items()}))
    ei = hung.sections["beam"].stiffness[4, 4]
    moment = 0.5 * 9.81 * 20.0
    w = res.points["tip"][2]  # M L^2 / 2 EI, upwards: the mass below the tip pulls its section's lower side out
    assert w == pytest.approx(moment * 10.0**2 / (2 * ei), rel=1e-3)


@pytest.mark.parametrize("change, key", [({"point": "nowhere"}, "masses.tip.point"), ({"mass": -1.0}, "masses.tip.mass"),
                                         ({"offset": [0.0, 1.0]}, "masses.tip.offset"),
                                         ({"colour": "red"}, "masses.tip"),
                                         ({"inertia": [[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 1.0]]},
                                          "masses.tip.inertia")])
def test_bad_point_mass_is_one_error_naming_the_key(change, key):
    import tomllib

    from flexflight.errors import InputError
    from flexflight.model_io import model_from_dict
    from flexflight.paths import validation_file

    path = validation_file("cantilever_tip_mass.toml")
    data = tomllib.loads(path.read_text())
    data["masses"]["tip"].update(change)
    with pytest.raises(InputError) as err:
        model_from_dict(data, str(path))
    assert key in str(err.value) and str(path) in str(err.value)
