"""The uncertainty engine on cases with known answers."""

import math

import numpy as np
import pytest
from scipy import signal

from checkvalve.physics.optics import refractive_index
from checkvalve.uncertainty import UncertainInput, numerical_tolerance, propagate


def test_numerical_tolerance_is_jcgm_101_7_9_2():
    assert numerical_tolerance(0.025, 2) == 0.0005  # u = 25 x 10^-3 -> delta = 1/2 x 10^-3
    assert numerical_tolerance(2.0, 2) == 0.05
    assert numerical_tolerance(1.8, 1) == 0.5


def test_linear_function_gum_exact_and_monte_carlo_agrees():
    inputs = [UncertainInput("a", 1.0, std=0.1), UncertainInput("b", 2.0, std=0.2), UncertainInput("c", -1.0, std=0.05)]

    def f(a, b, c):
        return 2 * a - 3 * b + c

    u = math.sqrt((2 * 0.1) ** 2 + (3 * 0.2) ** 2 + 0.05**2)
    gum = propagate(f, inputs, "gum")
    assert gum.uncertainty == pytest.approx(u, rel=1e-12)
    assert [e.sensitivity for e in gum.budget] == pytest.approx([2.0, -3.0, 1.0], rel=1e-12)
    assert sum(e.share for e in gum.budget) == pytest.approx(1.0)
    mc = propagate(f, inputs, "monte_carlo", seed=1)
    assert mc.converged and abs(mc.uncertainty - u) <= mc.numerical_tolerance
    assert mc.gum_validation["validated"]  # normal inputs, linear model: GUM is exact


def test_product_with_correlated_inputs():
    m1, m2, s1, s2, r = 3.0, -2.0, 0.3, 0.4, 0.6
    inputs = [UncertainInput("x1", m1, std=s1), UncertainInput("x2", m2, std=s2)]
    R = np.array([[1.0, r], [r, 1.0]])
    gum = propagate(lambda x1, x2: x1 * x2, inputs, "gum", correlation=R)
    first_order = math.sqrt(m2**2 * s1**2 + m1**2 * s2**2 + 2 * m1 * m2 * r * s1 * s2)  # GUM 5.2.2
    assert gum.uncertainty == pytest.approx(first_order, rel=1e-12)
    mc = propagate(lambda x1, x2: x1 * x2, inputs, "monte_carlo", correlation=R, trials=2_000_000, seed=3)
    # the exact moments of a product of correlated normals
    var = m1**2 * s2**2 + m2**2 * s1**2 + 2 * r * m1 * m2 * s1 * s2 + s1**2 * s2**2 * (1 + r**2)
    assert mc.value == pytest.approx(m1 * m2 + r * s1 * s2, abs=3e-3)
    assert mc.uncertainty == pytest.approx(math.sqrt(var), rel=2e-3)


def test_jcgm101_9_2_2_normal_inputs():
    inputs = [UncertainInput(f"x{i}", 0.0, std=1.0) for i in range(4)]
    mc = propagate(lambda x0, x1, x2, x3: x0 + x1 + x2 + x3, inputs, "monte_carlo", seed=4)
    assert mc.uncertainty == pytest.approx(2.0, abs=mc.numerical_tolerance)
    assert mc.interval[1] == pytest.approx(3.92, abs=0.05) and mc.gum_validation["validated"]


def test_jcgm101_9_2_3_rectangular_inputs_against_the_exact_distribution():
    # sum of four rectangular inputs of unit standard deviation (half-width sqrt 3): a scaled Irwin-Hall
    # distribution; its 97.5 % quantile solves 1 - (4 - q)^4 / 24 = 0.975
    inputs = [UncertainInput(f"x{i}", 0.0, tolerance=math.sqrt(3.0)) for i in range(4)]
    # 10^6 trials as in JCGM 101 9.2.3: the check sits 0.01 inside its tolerance there, closer than
    # the adaptive scheme's interval-end noise
    mc = propagate(lambda x0, x1, x2, x3: x0 + x1 + x2 + x3, inputs, "monte_carlo", trials=1_000_000, seed=5)
    q = 4 - (0.6) ** 0.25
    exact = 2 * math.sqrt(3) * q - 4 * math.sqrt(3)  # 3.879
    assert mc.interval[1] == pytest.approx(exact, abs=mc.numerical_tolerance)
    assert mc.interval[0] == pytest.approx(-exact, abs=mc.numerical_tolerance)
    assert mc.gum_validation["validated"]  # JCGM 101 9.2.3: +-3.92 against +-3.88 passes at 2 digits


def test_jcgm101_9_2_4_a_dominant_rectangular_input_fails_the_gum_check():
    inputs = [UncertainInput(f"x{i}", 0.0, std=1.0) for i in range(3)] + [
        UncertainInput("x3", 0.0, tolerance=10 * math.sqrt(3))
    ]
    mc = propagate(lambda x0, x1, x2, x3: x0 + x1 + x2 + x3, inputs, "monte_carlo", seed=6)
    assert not mc.gum_validation["validated"]
    assert mc.interval[1] < mc.gum.interval[1]  # the rectangular dominates: the true interval is narrower


def test_eq31_moves_each_input_by_plus_its_tolerance():
    inputs = [
        UncertainInput("a", 2.0, tolerance=0.1),
        UncertainInput("b", 5.0, tolerance=0.2),
        UncertainInput("c", 1.0),
    ]
    r = propagate(lambda a, b, c: a * b * c, inputs, "eq31")
    assert r.uncertainty == pytest.approx(0.1 * 5.0 + 2.0 * 0.2, rel=1e-12)
    assert [e.share for e in r.budget] == pytest.approx([0.5 / 0.9, 0.4 / 0.9, 0.0])


def test_vector_valued_function():
    inputs = [UncertainInput("a", 1.0, std=0.1), UncertainInput("b", 2.0, std=0.2)]

    def f(a, b):
        return np.stack([a + b, a - b], axis=-1)

    gum = propagate(f, inputs, "gum")
    np.testing.assert_allclose(gum.covariance, [[0.05, -0.03], [-0.03, 0.05]], rtol=1e-12)
    mc = propagate(f, inputs, "monte_carlo", trials=400_000, seed=7)
    np.testing.assert_allclose(mc.covariance, gum.covariance, atol=1e-3)
    assert np.shape(mc.uncertainty) == (2,) and len(mc.budget) == 2


def test_refractive_index_gum_and_monte_carlo():
    """Water (Table 2): GUM and Monte Carlo standard uncertainties agree; the 8 check fails, rightly.

    Two rectangular inputs (t_a +-0.1 mm, t_m +-0.2 mm) dominate, so the output is close to a
    trapezoid whose 95 % interval is narrower than GUM's +-1.96 u. The exact trapezoid (the linearised
    model's sum of rectangular terms, convolved numerically) confirms the Monte Carlo interval.
    """
    inputs = [
        UncertainInput("C1", 8.35, tolerance=0.1),
        UncertainInput("C2", 44.06, tolerance=0.1),
        UncertainInput("L_s", 120.0, tolerance=0.0),
        UncertainInput("n_a", 1.0, tolerance=0.0),
        UncertainInput("t_a", 96.12, tolerance=0.1),
        UncertainInput("t_m", 32.23, tolerance=0.2),
    ]
    gum = propagate(refractive_index, inputs, "gum")
    mc = propagate(refractive_index, inputs, "monte_carlo", trials=1_000_000, seed=8)
    assert abs(mc.uncertainty - gum.uncertainty) <= mc.numerical_tolerance
    # the linearised distribution: a sum of rectangular terms of half-widths |c_i| a_i
    halves = [abs(e.sensitivity) * i.tolerance for e, i in zip(gum.budget, inputs, strict=True) if i.tolerance]
    grid = 1e-7
    density = np.ones(1)
    for h in halves:
        density = signal.fftconvolve(density, np.ones(max(1, int(round(2 * h / grid)))))
    cdf = np.cumsum(density) / density.sum()
    offset = (np.searchsorted(cdf, 0.975) - cdf.size / 2) * grid
    half_width = (mc.interval[1] - mc.interval[0]) / 2  # the curvature shifts both ends alike
    assert half_width == pytest.approx(offset, abs=mc.numerical_tolerance / 2)
    assert not mc.gum_validation["validated"]
    assert gum.expanded - offset > mc.numerical_tolerance  # GUM's interval is too wide by more than the tolerance


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: UncertainInput("a", 1.0, tolerance=-0.1), "tolerance must be zero or positive"),
        (lambda: UncertainInput("a", 1.0, tolerance=0.1, distribution="normal"), "normal distribution needs a std"),
        (lambda: UncertainInput("a", 1.0, std=0.1, distribution="lognormal"), "is not one of"),
        (lambda: propagate(lambda a: a, [UncertainInput("a", 1.0, std=0.1)], "fuzzy"), "method must be one of"),
        (
            lambda: propagate(
                lambda a, b: a + b,
                [UncertainInput("a", 1.0, std=1), UncertainInput("b", 1.0, std=1)],
                "gum",
                correlation=[[1, 2], [2, 1]],
            ),
            "positive semi-definite",
        ),
        (
            lambda: propagate(lambda a: 1.0, [UncertainInput("a", 1.0, std=0.1)], "monte_carlo", trials=100),
            "must be vectorised",
        ),
        (
            lambda: propagate(lambda a: np.log(a), [UncertainInput("a", 0.05, std=0.1)], "monte_carlo", trials=1000),
            "outside the function's domain",
        ),
    ],
)
def test_errors(make, message):
    with pytest.raises(ValueError, match=message):
        make()


def test_not_vectorised_functions_can_be_looped():
    r = propagate(
        lambda a: float(a) ** 2, [UncertainInput("a", 2.0, std=0.01)], "monte_carlo", trials=2000, vectorized=False
    )
    assert r.uncertainty == pytest.approx(0.04, rel=0.1)
