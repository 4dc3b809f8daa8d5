"""The convex design problems of checkvalve.design.optimal against closed forms of polynomial regression.

Truths (regression on [-1, 1], candidates a grid that contains -1, 0 and 1):
- straight line: D-, A- and I-optimal (uniform prediction range) designs put half the weight at each end;
  the c-optimal design for the extrapolation to x0 = 2 puts weights proportional to the Lagrange
  polynomials |l_-1(x0)| = 1/2 and |l_1(x0)| = 3/2 at the ends, variance (sum |l_i|)^2 = 4 (Elfving);
- quadratic: D-optimal a third at -1, 0, 1 (de la Garza / Kiefer); A- and I-optimal (uniform range)
  1/4, 1/2, 1/4 (minimise 2/(u(1-u)) and (8/15)/(u(1-u)) over the end weight u/2);
- the Kiefer-Wolfowitz equivalence theorem: at the D-optimum max_i trace(M^-1 F_i) = p.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from checkvalve.design.optimal import approximate_design, criterion_value, exact_design
from checkvalve.errors import EstimationError, ParameterError

X = np.linspace(-1.0, 1.0, 21)


def _poly(x, degree):
    f = np.vander(np.atleast_1d(x), degree + 1, increasing=True)
    return np.einsum("ij,ik->ijk", f, f), f


def _uniform_rows(degree):
    """Rows whose plain mean of g g^T is the uniform moment matrix on [-1, 1] (Gauss-Legendre, exact)."""
    nodes, weights = np.polynomial.legendre.leggauss(degree + 1)
    _, f = _poly(nodes, degree)
    return f * np.sqrt(weights * nodes.size / 2.0)[:, None]


def _support(design, tol=1e-3):
    keep = design.weights > tol
    return X[keep], design.weights[keep]


@pytest.mark.parametrize(
    ("degree", "criterion", "points", "weights"),
    [
        (1, "D", [-1, 1], [0.5, 0.5]),
        (1, "A", [-1, 1], [0.5, 0.5]),
        (1, "I", [-1, 1], [0.5, 0.5]),
        (2, "D", [-1, 0, 1], [1 / 3, 1 / 3, 1 / 3]),
        (2, "A", [-1, 0, 1], [0.25, 0.5, 0.25]),
        (2, "I", [-1, 0, 1], [0.25, 0.5, 0.25]),
    ],
)
def test_polynomial_designs_match_closed_forms(degree, criterion, points, weights):
    F, _ = _poly(X, degree)
    d = approximate_design(F, criterion, predict=_uniform_rows(degree))
    x, w = _support(d)
    assert d.status == "optimal"
    np.testing.assert_allclose(x, points)
    np.testing.assert_allclose(w, weights, atol=2e-4)


def test_c_optimal_extrapolation_follows_elfving():
    F, _ = _poly(X, 1)
    d = approximate_design(F, "A", target=[1.0, 2.0])
    x, w = _support(d)
    np.testing.assert_allclose(x, [-1, 1])
    np.testing.assert_allclose(w, [0.25, 0.75], atol=2e-4)
    assert d.value == pytest.approx(4.0, rel=1e-4)


def test_d_optimum_satisfies_the_equivalence_theorem_on_a_nonlinear_model():
    # exponential decay y = a exp(-b t) at a = 1, b = 2: information of (a, b) on t in [0, 3]
    t = np.linspace(0.0, 3.0, 61)
    g = np.column_stack([np.exp(-2 * t), -t * np.exp(-2 * t)])
    F = np.einsum("ij,ik->ijk", g, g)
    d = approximate_design(F, "D")
    M = np.tensordot(d.weights, F, axes=1)
    variance = np.einsum("ij,mji->m", np.linalg.inv(M), F)
    assert variance.max() == pytest.approx(2.0, rel=1e-3)
    np.testing.assert_allclose(variance[d.weights > 1e-3], 2.0, rtol=1e-3)
    # the known optimum: half at t = 0, half at t = 1/b
    np.testing.assert_allclose(t[d.weights > 1e-3], [0.0, 0.5])


def test_i_criterion_is_the_mean_prediction_variance_whatever_the_number_of_rows():
    rng = np.random.default_rng(7)
    G = rng.normal(size=(64, 3))
    A = rng.normal(size=(3, 3))
    M = A @ A.T + np.eye(3)
    mean_variance = np.mean(np.einsum("ji,ik,jk->j", G, np.linalg.inv(M), G))
    assert criterion_value(M, "I", predict=G) == pytest.approx(mean_variance, rel=1e-12)


def test_prior_information_moves_the_new_runs_to_what_it_lacks():
    F, _ = _poly(X, 1)
    held = 10 * F[0]  # ten runs already made at x = -1
    d = approximate_design(F, "D", budget=10, prior=held)
    x, w = _support(d)
    np.testing.assert_allclose(x, [1.0])
    np.testing.assert_allclose(w, [1.0], atol=1e-4)


@pytest.mark.parametrize("criterion", ["D", "A"])
def test_exact_design_is_the_best_integer_design(criterion):
    x = np.linspace(-1, 1, 5)
    F, _ = _poly(x, 2)
    n = 5
    e = exact_design(F, n, criterion)
    sign = 1 if criterion == "D" else -1
    best = max(
        sign * criterion_value(np.tensordot(np.array(c), F, axes=1), criterion)
        for c in itertools.product(range(n + 1), repeat=x.size)
        if sum(c) == n
    )
    assert e.counts.sum() == n
    assert sign * e.value == pytest.approx(best, rel=1e-12)


def test_exact_design_of_four_quadratic_runs():
    F, _ = _poly(X, 2)
    e = exact_design(F, 4, "D")
    assert e.counts.sum() == 4
    np.testing.assert_allclose(X[e.counts > 0], [-1, 0, 1])
    assert np.prod(e.counts[e.counts > 0]) == 2  # det of the 4-run design is proportional to n_-1 n_0 n_1


def test_candidates_that_cannot_determine_the_parameters_are_an_error():
    F, _ = _poly(np.zeros(4), 1)  # every run at x = 0: the slope is not determined
    with pytest.raises(EstimationError, match="singular"):
        approximate_design(F, "D")


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"criterion": "E"}, "criterion"),
        ({"criterion": "I"}, "prediction gradients"),
        ({"criterion": "A", "target": [1.0, 2.0, 3.0]}, "target"),
        ({"budget": 0.0}, "budget"),
    ],
)
def test_bad_arguments_are_parameter_errors(kwargs, match):
    F, _ = _poly(X, 1)
    with pytest.raises(ParameterError, match=match):
        approximate_design(F, **kwargs)


def test_exact_design_needs_a_positive_integer_budget():
    F, _ = _poly(X, 1)
    with pytest.raises(ParameterError, match="positive integer"):
        exact_design(F, 0)
