import math

import casadi as ca
import numpy as np
import pytest

from checkvalve.physics import orifice
from checkvalve.physics.valve import curtain_area

EQ28 = (0.7864, -0.8738, 0.1058, 0.9505)  # the paper's Eq. 28


def test_eq28_is_exactly_zero_at_re_zero():
    assert orifice.wu_discharge_coefficient(0.0, *EQ28) == 0.0


def test_eq27_matches_the_printed_form():
    Re = np.array([0.5, 5.0, 30.0, 68.0, 500.0])
    s = np.sqrt(Re)
    Cinf, A, B, C = EQ28
    printed = Cinf + A * np.exp(-B * s) - (Cinf + A) * np.exp(-C * s)
    np.testing.assert_allclose(orifice.wu_discharge_coefficient(Re, *EQ28), printed, rtol=1e-12)


def test_reynolds_number_uses_twice_the_port_circumference():
    rho, mu, d = 876.0, 0.0683, 0.01048
    Q = 5e-5
    assert orifice.reynolds_number(Q, rho, mu, d) == pytest.approx(4 * rho * Q / (mu * 2 * math.pi * d), rel=1e-15)


@pytest.mark.parametrize("x", [1e-6, 1e-4, 1.19e-3])
@pytest.mark.parametrize("dP", [1.0, 1e3, 1e5, 3e6])
def test_implicit_flow_satisfies_eqs_21_and_27(x, dP):
    rho, mu, d = 876.0, 0.0683, 0.01048
    A_o = curtain_area(x, d)
    Q = orifice.wu_orifice_flow(A_o, dP, rho, mu, d, *EQ28, dp_width=0.0)
    Cd = orifice.wu_discharge_coefficient(orifice.reynolds_number(Q, rho, mu, d), *EQ28)
    # the fixed Newton steps converge to machine precision (relative 1e-12 allows for the sqrt)
    assert Q == pytest.approx(orifice.orifice_flow(Cd, A_o, dP, rho), rel=1e-12)


def test_flow_is_odd_in_the_pressure_drop():
    args = (curtain_area(5e-4, 0.01048), 876.0, 0.0683, 0.01048)
    for dP in (10.0, 1e4, 1e6):
        q_plus = orifice.wu_orifice_flow(args[0], dP, *args[1:], *EQ28, dp_width=1.0)
        q_minus = orifice.wu_orifice_flow(args[0], -dP, *args[1:], *EQ28, dp_width=1.0)
        assert q_minus == -q_plus


def test_flow_is_linear_in_dp_at_low_reynolds_number():
    rho, mu, d = 876.0, 0.0683, 0.01048
    A_o = curtain_area(1e-3, d)
    dP = 1e-8
    Q = orifice.wu_orifice_flow(A_o, dP, rho, mu, d, *EQ28, dp_width=0.0)
    # at Re -> 0, Cd ~ c1 sqrt(Re) makes Q = k_Re A_o^2 (2 dP / rho) c1^2: linear, no sqrt singularity
    c1 = orifice.wu_low_reynolds_slope(*EQ28)
    limit = orifice.reynolds_coefficient(rho, mu, d) * A_o**2 * 2 / rho * c1**2
    assert Q / dP == pytest.approx(limit, rel=1e-4)  # next term is O(sqrt(Re)) ~ 1e-5 here


def test_casadi_derivatives_are_finite_and_match_finite_differences():
    x, dP = ca.SX.sym("x"), ca.SX.sym("dP")
    Q = orifice.wu_orifice_flow(curtain_area(x, 0.01048), dP, 876.0, 0.0683, 0.01048, *EQ28, dp_width=1.0)
    jac = ca.Function("j", [x, dP], [ca.jacobian(Q, ca.vertcat(x, dP))])
    flow = ca.Function("q", [x, dP], [Q])
    for xv, dv in ((0.0, 0.0), (-1e-4, 1e5), (1e-3, 0.0), (5e-4, -2e4), (8e-4, 3e3)):
        J = np.array(jac(xv, dv)).ravel()
        assert np.all(np.isfinite(J))
    for xv, dv in ((5e-4, -2e4), (8e-4, 3e3)):
        J = np.array(jac(xv, dv)).ravel()
        hx, hp = 1e-9, 1e-2 * abs(dv)
        fd = [
            (float(flow(xv + hx, dv)) - float(flow(xv - hx, dv))) / (2 * hx),
            (float(flow(xv, dv + hp)) - float(flow(xv, dv - hp))) / (2 * hp),
        ]
        np.testing.assert_allclose(J, fd, rtol=1e-5)


def test_coefficient_check_accepts_eq28_and_flags_a_breakdown():
    assert orifice.wu_flow_residual(*EQ28) < 1e-12
    assert orifice.wu_low_reynolds_slope(*EQ28) == pytest.approx(0.0093743, rel=1e-4)
    # Cd falling below zero at low Re (c1 < 0): no positive root
    assert orifice.wu_low_reynolds_slope(0.7, 2.0, 0.9, 0.1) < 0
    assert not orifice.wu_flow_residual(0.7, 2.0, 0.9, 0.1) < 1e-9
