import numpy as np
import pytest

from checkvalve.errors import DatasetError
from checkvalve.estimation.cd import BenchData, BenchUncertainty, fit_discharge_coefficient, load_bench_data
from checkvalve.physics.orifice import reynolds_coefficient, wu_discharge_coefficient, wu_reynolds_elasticity
from checkvalve.physics.valve import curtain_area

from ...conftest import REPO

EQ28 = np.array([0.7864, -0.8738, 0.1058, 0.9505])
SHIPPED = REPO / "datasets" / "cd_runs.csv"


def bench(pset, coef=EQ28, openings=(0.25e-3, 0.5e-3, 0.8e-3, 1.2e-3), n=14, scale=None):
    """Noise-free bench points: Re log-spaced 3-70 per opening, dP from Eq. 25 with the true Cd."""
    rho, d = pset.fluid.rho, pset.disc.d_port
    k = reynolds_coefficient(rho, pset.fluid.mu, d)
    x, Q, dP = [], [], []
    for xo in openings:
        re = np.geomspace(3, 70, n)
        cd = wu_discharge_coefficient(re, *coef) * (scale(xo) if scale else 1.0)
        q = re / k
        x += [xo] * n
        Q += list(q)
        dP += list(0.5 * rho * (q / (cd * curtain_area(xo, d))) ** 2)
    x, Q, dP = map(np.array, (x, Q, dP))
    u = BenchUncertainty()
    return BenchData(x, Q, dP, u.flow(Q), u.pressure_drop(dP))


def test_noise_free_data_recover_the_coefficients(pset):
    fit = fit_discharge_coefficient(bench(pset), pset)
    assert fit.fit.success
    np.testing.assert_allclose(fit.coefficients, EQ28, rtol=1e-6)


def test_the_shipped_dataset_recovers_eq28_within_its_intervals(pset):
    fit = fit_discharge_coefficient(load_bench_data(SHIPPED), pset)
    ci = fit.fit.confidence_interval(0.95)
    assert np.all((ci[:, 0] <= EQ28) & (EQ28 <= ci[:, 1]))
    lo, hi = fit.reynolds_range
    re = np.linspace(lo, hi, 400)
    deviation = np.abs(wu_discharge_coefficient(re, *fit.coefficients) / wu_discharge_coefficient(re, *EQ28) - 1)
    assert deviation.max() < 0.01
    assert fit.coefficients[2] < fit.coefficients[3]  # reported with B < C, as Eq. 28
    assert 2.5 < lo < 3.5 and 65 < hi < 75
    assert fit.opening_test["p_value"] > 0.05  # generated without opening dependence


def test_other_units_give_the_same_fit(tmp_path, pset):
    data = load_bench_data(SHIPPED)
    rows_si = ["opening [m],flow_rate [m^3/s],pressure_drop [Pa]"]
    rows_other = ["opening [mm],flow_rate [L/min],pressure_drop [bar]"]
    for x, q, p in zip(data.opening, data.flow_rate, data.pressure_drop, strict=True):
        rows_si.append(f"{x:.17g},{q:.17g},{p:.17g}")
        rows_other.append(f"{x * 1e3:.17g},{q * 6e4:.17g},{p * 1e-5:.17g}")
    (tmp_path / "si.csv").write_text("\n".join(rows_si))
    (tmp_path / "other.csv").write_text("\n".join(rows_other))
    a = fit_discharge_coefficient(load_bench_data(tmp_path / "si.csv"), pset)
    b = fit_discharge_coefficient(load_bench_data(tmp_path / "other.csv"), pset)
    np.testing.assert_allclose(a.coefficients, b.coefficients, rtol=1e-9)
    np.testing.assert_allclose(a.fit.stderr, b.fit.stderr, rtol=1e-9)


def test_an_opening_dependence_is_detected(pset):
    rng = np.random.default_rng(4)
    clean = bench(pset, scale=lambda x: 1 + 60.0 * (x - 0.7e-3))  # Cd 3 % lower at 0.25 mm, 3 % higher at 1.2 mm
    noisy = BenchData(
        clean.opening,
        clean.flow_rate * (1 + 0.002 * rng.normal(size=clean.flow_rate.size)),
        clean.pressure_drop,
        clean.flow_sigma,
        clean.dp_sigma,
    )
    assert fit_discharge_coefficient(noisy, pset).opening_test["p_value"] < 1e-3


def test_flow_error_propagation_matches_a_perturbation(pset):
    """The effective-variance weight: d(Cd_meas - Cd_model(Re))/dQ = (Cd_meas - Re Cd'(Re)) / Q."""
    rho, mu, d = pset.fluid.rho, pset.fluid.mu, pset.disc.d_port
    x, dP, Q = 0.5e-3, 2e4, 4e-5
    k = reynolds_coefficient(rho, mu, d)

    def residual(q):
        cd_meas = q / (curtain_area(x, d) * np.sqrt(2 * dP / rho))
        return cd_meas - wu_discharge_coefficient(k * q, *EQ28)

    h = 1e-9 * Q
    numeric = (residual(Q + h) - residual(Q - h)) / (2 * h)
    cd_meas = residual(Q) + wu_discharge_coefficient(k * Q, *EQ28)
    analytic = (cd_meas - wu_reynolds_elasticity(k * Q, *EQ28)) / Q
    assert analytic == pytest.approx(numeric, rel=1e-6)


def test_data_that_cannot_determine_four_coefficients(pset):
    few = bench(pset, openings=(0.5e-3,), n=5)
    with pytest.raises(DatasetError, match="5 points; fitting the 4 coefficients needs at least 6"):
        fit_discharge_coefficient(few, pset)
    one = bench(pset, openings=(0.5e-3,), n=8)
    flat = BenchData(one.opening, np.full(8, one.flow_rate[3]), one.pressure_drop, one.flow_sigma, one.dp_sigma)
    with pytest.raises(DatasetError, match="all points are at one Reynolds number"):
        fit_discharge_coefficient(flat, pset)
