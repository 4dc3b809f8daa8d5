import casadi as ca

from checkvalve.physics import backend as bk


def test_smooth_abs_and_step():
    assert bk.smooth_abs(0.0, 2.0) == 2.0 and abs(bk.smooth_abs(-1e3, 1.0) - 1e3) < 1e-3
    assert bk.smooth_step(0.0, 1e-9) == 0.5 and bk.smooth_step(1e-7, 1e-9) == 1.0


def test_dispatch_keeps_numpy_and_casadi_results_equal():
    x = ca.SX.sym("x")
    for fun in (bk.sqrt, bk.exp, bk.log, bk.tanh, bk.fabs):
        f = ca.Function("f", [x], [fun(x)])
        assert abs(float(f(0.7)) - float(fun(0.7))) < 1e-15
    f = ca.Function("f", [x], [bk.if_else(x > 0, x, -2 * x) + bk.fmax(x, 0.1) + bk.fmin(x, 0.1)])
    for v in (-1.0, 0.05, 3.0):
        assert abs(float(f(v)) - float(bk.if_else(v > 0, v, -2 * v) + bk.fmax(v, 0.1) + bk.fmin(v, 0.1))) < 1e-15
