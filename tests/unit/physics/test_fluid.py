import casadi as ca
import numpy as np
import pytest

from checkvalve.physics.fluid import P_FLOOR, chamber_pressure_rate, effective_bulk_modulus


def beta_eff(P, pset):
    f = pset.fluid
    return effective_bulk_modulus(P, f.beta, f.P_atm, f.gamma, f.air_fraction)


def test_tends_to_air_free_modulus_at_high_pressure(pset):
    # at 200 MPa the 1 % air is compressed to ~1e-4 of its volume: within 0.1 % of beta
    assert abs(beta_eff(200e6, pset) / pset.fluid.beta - 1) < 1e-3


def test_tends_to_gamma_p_at_low_pressure(pset):
    # beta_eff / (gamma P) = 1 + (P/P_o)^(1/gamma) / R + O(P/beta): 2.6 % above 1 at the 1 Pa floor
    ratios = [beta_eff(P, pset) / (pset.fluid.gamma * P) for P in (1e3, 1e2, P_FLOOR)]
    assert ratios[0] > ratios[1] > ratios[2] > 1
    assert ratios[2] - 1 < 0.03


def test_increases_monotonically_with_pressure(pset):
    P = np.logspace(3, 8, 400)
    assert np.all(np.diff(beta_eff(P, pset)) > 0)


def test_air_free_oil_is_beta_at_atmospheric(pset):
    f = pset.fluid
    # R = 0: Eq. 2 reduces to beta (exactly, for any P)
    assert abs(effective_bulk_modulus(3e6, f.beta, f.P_atm, f.gamma, 0.0) - f.beta) < 1e-3


def test_guard_below_zero_pressure(pset):
    assert beta_eff(-5e3, pset) == beta_eff(P_FLOOR, pset) > 0


def test_casadi_matches_numpy(pset):
    P = ca.SX.sym("P")
    f = ca.Function("f", [P], [beta_eff(P, pset)])
    for v in (5e4, 1e6, 4e6):
        assert abs(float(f(v)) / beta_eff(v, pset) - 1) < 1e-14


def test_eq1_pressure_rate():
    assert chamber_pressure_rate(1.5e9, 2e-5, 3e-5, 1e-5, 1e-5) == pytest.approx(1.5e9 / 2e-5 * 1e-5, rel=1e-15)
