import casadi as ca
import numpy as np

from checkvalve.physics import kinematics as kin


def test_displaced_volume_is_2218_cc(pset):
    A = kin.circle_area(pset.pump.d_piston)
    V = kin.displaced_volume(A, pset.pump.crank_radius)
    # Table 6 prints 2.217 cc and Table 1 2.22 cc (rounding); the geometry gives 2.2182 cc
    assert abs(V * 1e6 - 2.218) < 5e-4


def test_piston_travel_is_zero_at_tdc_and_2r_at_bdc(pset):
    r, l = pset.pump.crank_radius, pset.pump.rod_length
    assert abs(kin.piston_displacement(0.0, r, l)) < 1e-18
    assert abs(kin.piston_displacement(np.pi, r, l) - 2 * r) < 1e-15


def test_eq4_is_the_time_derivative_of_eq3(pset):
    A = kin.circle_area(pset.pump.d_piston)
    r, l, V0 = pset.pump.crank_radius, pset.pump.rod_length, pset.pump.V_tdc
    omega = 62.15
    theta = np.linspace(0.0, 2 * np.pi, 73)
    h = 1e-6
    numeric = (
        (kin.cylinder_volume(theta + h, V0, A, r, l) - kin.cylinder_volume(theta - h, V0, A, r, l)) / (2 * h) * omega
    )
    analytic = kin.cylinder_volume_rate(theta, omega, A, r, l)
    # central difference error ~h^2 * V''' ~ 1e-12 relative to the peak rate
    np.testing.assert_allclose(analytic, numeric, atol=1e-9 * np.max(np.abs(analytic)))


def test_casadi_and_numpy_agree(pset):
    A = kin.circle_area(pset.pump.d_piston)
    r, l, V0 = pset.pump.crank_radius, pset.pump.rod_length, pset.pump.V_tdc
    th = ca.SX.sym("th")
    f = ca.Function("f", [th], [kin.cylinder_volume(th, V0, A, r, l), kin.cylinder_volume_rate(th, 60.0, A, r, l)])
    for t in (0.3, 2.0, 5.5):
        v, dv = f(t)
        assert abs(float(v) - kin.cylinder_volume(t, V0, A, r, l)) < 1e-18
        assert abs(float(dv) - kin.cylinder_volume_rate(t, 60.0, A, r, l)) < 1e-15
