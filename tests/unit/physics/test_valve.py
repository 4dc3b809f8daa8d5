import tomllib
from importlib import resources

import casadi as ca
import numpy as np
import pytest

from checkvalve import units
from checkvalve.physics import valve
from checkvalve.physics.kinematics import circle_area


def test_stiction_coefficient_eq17_reproduces_table1(pset):
    C = valve.stiction_coefficient(pset.fluid.mu, pset.disc.d_port, pset.disc.d_valve)
    assert C == pytest.approx(-3.162e-11, rel=1e-3)  # computed value, 4 significant figures
    table1 = tomllib.loads(resources.files("checkvalve.parameters").joinpath("data", "table1.toml").read_text("utf-8"))[
        "meta"
    ]["derived"]["stiction_coefficient"]
    printed = units.to_si(table1["value"], table1["unit"])
    assert C == pytest.approx(printed, rel=2e-3)  # Table 1 prints three significant figures


def test_spring_preload_opens_at_about_7_5_kpa(pset):
    d = pset.disc
    dp_open = -valve.spring_force(0.0, d.k_spring, d.x_preload) / circle_area(d.d_valve)
    assert dp_open == pytest.approx(7.47e3, rel=1e-3)


@pytest.mark.parametrize("law", valve.CONTACT_LAWS)
def test_contact_force_is_zero_between_seat_and_stop(law):
    for x, v in ((1e-9, -1.0), (5e-4, 2.0), (1.0e-3, -3.0)):
        assert valve.contact_force(x, v, 1e9, 1e4, 1e9, 1e4, 1.01e-3, law) == 0.0


def test_kelvin_voigt_contact_is_eq15_as_printed():
    k, c, x_stop = 1.5e6, 1e3, 1.01e-3
    assert valve.contact_force(-2e-4, 0.3, k, c, 1e9, 1e4, x_stop) == pytest.approx(-k * -2e-4 - c * 0.3)
    assert valve.contact_force(x_stop + 1e-6, 0.1, k, c, 1e9, 1e4, x_stop) == pytest.approx(-1e9 * 1e-6 - 1e4 * 0.1)


def test_unilateral_contact_only_pushes():
    k, c, x_stop = 1.5e6, 1e3, 1.01e-3
    x = np.linspace(-3e-4, 0, 50)
    v = np.linspace(-2, 2, 50)
    X, V = np.meshgrid(x, v)
    seat = valve.contact_force(X, V, k, c, 1e9, 1e4, x_stop, "unilateral")
    assert np.all(seat >= 0)
    stop = valve.contact_force(X + x_stop + 3e-4, V, k, c, 1e9, 1e4, x_stop, "unilateral")
    assert np.all(stop <= 0)
    # the disc leaving the seat fast: the literal damper pulls, the unilateral law gives zero
    assert valve.contact_force(-1e-5, 1.0, k, c, 1e9, 1e4, x_stop) < 0
    assert valve.contact_force(-1e-5, 1.0, k, c, 1e9, 1e4, x_stop, "unilateral") == 0


def test_smoothed_contact_is_exact_beyond_its_width_and_zero_outside():
    w = 1e-8
    for x in (-1e-6, 1e-6, 5e-4, 1e-3 + 1e-6):
        hard = valve.contact_force(x, -0.5, 1e9, 1e4, 1e9, 1e4, 1e-3)
        smooth = valve.contact_force(x, -0.5, 1e9, 1e4, 1e9, 1e4, 1e-3, width=w)
        # beyond the width only the elastic offset k w / 2 remains; a free disc feels nothing
        assert smooth == pytest.approx(hard, abs=1e9 * w / 2 * 1.000001)
    assert valve.contact_force(5e-4, 2.0, 1e9, 1e4, 1e9, 1e4, 1e-3, width=w) == 0.0
    # continuously differentiable through the contact onset
    x = np.linspace(-2 * w, w, 3001)
    F = valve.contact_force(x, 0.0, 1e9, 1e4, 1e9, 1e4, 1e-3, width=w)
    dF = np.diff(F) / np.diff(x)
    assert np.max(np.abs(np.diff(dF))) < 1e-2 * 1e9


def test_unknown_contact_law_is_rejected():
    with pytest.raises(ValueError, match="kelvin_voigt"):
        valve.contact_force(0.0, 0.0, 1, 1, 1, 1, 1, law="hertz")


def test_curtain_area_and_its_hydraulic_diameter():
    d, x = 0.01048, 5e-4
    A = valve.curtain_area(x, d)
    assert A == pytest.approx(np.pi * d * x)
    assert valve.curtain_area(-1e-4, d) == 0.0
    assert 4 * A / (2 * np.pi * d) == pytest.approx(2 * x)  # Eq. 26's perimeter gives D_h = 2x


def test_flow_forces_and_stiction():
    assert valve.steady_flow_force(-1e-4, 876.0, 1e-4) == -valve.steady_flow_force(1e-4, 876.0, 1e-4)
    assert valve.transient_flow_force(2.0, 876.0, 0.01) == pytest.approx(-17.52)
    C = -3.16e-11
    # the film is clamped at h while the seat is compressed
    assert valve.stiction_force(-2e-4, 0.1, C, 1e-5) == valve.stiction_force(0.0, 0.1, C, 1e-5)
    assert valve.stiction_force(0.0, 0.1, C, 1e-5) < 0  # opposes opening


def test_casadi_and_numpy_contact_agree():
    x, v = ca.SX.sym("x"), ca.SX.sym("v")
    for law in valve.CONTACT_LAWS:
        f = ca.Function("f", [x, v], [valve.contact_force(x, v, 1.5e6, 1e3, 1e9, 1e4, 1e-3, law)])
        for xv, vv in ((-1e-4, 0.5), (-1e-4, -0.5), (1.1e-3, 0.2), (5e-4, 1.0)):
            assert float(f(xv, vv)) == pytest.approx(valve.contact_force(xv, vv, 1.5e6, 1e3, 1e9, 1e4, 1e-3, law))
