import casadi as ca
import numpy as np
import pytest

from checkvalve.physics import optics

# Table 4, inlet manifold (mm)
G = dict(C1=8.35, C2=44.06, L_s=120.0, n_a=1.0, n_p=1.509, n_o=1.476, t_a=90.67, t_p=12.14)


def test_eq29_laser_angle():
    assert optics.laser_angle(8.35, 44.06, 120.0) == pytest.approx(np.arctan(44.06 / 128.35), rel=1e-15)


def test_eq30_is_snells_law_for_the_measured_geometry():
    C1, C2, L_s, n_a, t_a, t_m = 8.35, 44.06, 120.0, 1.0, 96.12, 32.23
    n = optics.refractive_index(C1, C2, L_s, n_a, t_a, t_m)
    th_a = optics.laser_angle(C1, C2, L_s)
    th_m = np.arctan((C2 - (C1 + t_a) * np.tan(th_a)) / t_m)
    assert n_a * np.sin(th_a) == pytest.approx(n * np.sin(th_m), rel=1e-14)


def test_eq38_is_solved_and_the_inverse_is_exact():
    x = np.linspace(0.0, 1.2, 13)
    s = optics.displaced_ray_sine(x, **G)
    t_o = optics.oil_gap(**G)
    lateral = optics.ray_lateral_offset(s, G["C1"], G["t_a"], G["t_p"], t_o + x, G["n_a"], G["n_p"], G["n_o"])
    np.testing.assert_allclose(lateral, G["C2"], rtol=1e-14)  # Eq. 38
    dV = optics.apparent_scale_factor_voltage(optics.apparent_displacement(s, G["C1"], G["C2"], G["L_s"]), 2.5)
    assert dV[0] == 0.0
    back = optics.actual_displacement(dV, **G, C_app=2.5)
    np.testing.assert_allclose(back, x, atol=1e-12)
    assert optics.actual_position(0.1, 3.75) == pytest.approx(0.375)


def test_oil_gap_closes_the_reference_ray():
    t_o = optics.oil_gap(**G)
    s1 = np.sin(optics.laser_angle(G["C1"], G["C2"], G["L_s"]))
    lateral = optics.ray_lateral_offset(s1, G["C1"], G["t_a"], G["t_p"], t_o, G["n_a"], G["n_p"], G["n_o"])
    assert lateral == pytest.approx(G["C2"], rel=1e-14)  # Eq. 37
    assert t_o == pytest.approx(32.79, abs=0.01)


def test_casadi_matches_numpy():
    p = ca.SX.sym("p", 6)
    f = ca.Function("n", [p], [optics.refractive_index(p[0], p[1], p[2], p[3], p[4], p[5])])
    args = (8.35, 44.06, 120.0, 1.0, 96.12, 32.23)
    assert float(f(args)) == pytest.approx(optics.refractive_index(*args), rel=1e-15)


def test_impossible_geometries_are_named():
    assert optics.optics_problem(8.35, 44.06, 120.0, 1.0, 90.67, 12.14, 1.509, 1.476) is None
    assert "air gap t_a = 150 is too long" in optics.optics_problem(8.35, 44.06, 120.0, 1.0, 150.0)
    assert "total internal reflection entering the oil" in optics.optics_problem(
        8.35, 44.06, 120.0, 1.0, 90.67, 12.14, 1.509, 0.3
    )
    assert "oil gap solved from Eq. 37 is" in optics.optics_problem(8.35, 44.06, 120.0, 1.0, 90.67, 80.0, 1.509, 1.476)
