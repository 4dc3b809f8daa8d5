"""The contact fit's one NLP: its configurations, the null-space covariance, the scale-factor sensitivity.

Each is checked against what it stands for: the KKT matrix inverted whole, the NLP built without the
term, the derivative of whole fits on rescaled positions. SYNTHETIC traces from the packaged model (tests/unit/estimation/
test_contact.py ``synthetic``; the seeds below).
"""

from dataclasses import replace

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from checkvalve.estimation.contact import ContactSettings, fit_contact, prepare_experiment
from checkvalve.estimation.contact.experiment import with_seating_errors
from checkvalve.estimation.contact.transcription import build_problem, covariance

from .test_contact import synthetic

FREE = ("k_seat", "c_seat", "k_stop", "c_stop")


@pytest.fixture(scope="module")
def scattered(simulator, pset):
    """Four delivery seat windows (five revolutions, 3 um / 3 kPa noise, seed 21), each seating off by a
    load-proportional error of 2 um sd (seed 22)."""
    e = prepare_experiment(
        synthetic(simulator, revolutions=5, noise_x=3e-6, noise_p=3e3, seed=21),
        "delivery",
        pset,
        ContactSettings(),
        "5",
    )
    return with_seating_errors(e, pset, "delivery", np.random.default_rng(22).normal(0.0, 2e-6, len(e.windows)))


def kkt_inverse(problem, w):
    """The parameter block of the inverse of the whole KKT matrix [[H/2, A^T], [A, 0]]."""
    A = sp.csc_matrix(problem.jac_g(w).sparse())
    held = (problem.lbx == problem.ubx) & (np.arange(w.size) >= problem.n_theta)  # seating errors held at zero
    keep = np.flatnonzero(~held)
    A, H = A[:, keep], problem.hessian[keep][:, keep]
    K = sp.bmat([[H / 2.0, A.T], [A, None]], format="csc")
    rhs = np.zeros((K.shape[0], problem.n_theta))
    rhs[np.arange(problem.n_theta), np.arange(problem.n_theta)] = 1.0
    return spla.splu(K).solve(rhs)[: problem.n_theta]


def test_the_null_space_covariance_is_the_inverse_kkt_matrix(scattered, pset):
    settings = ContactSettings()
    problem = build_problem([scattered], pset, "delivery", FREE, settings)
    assert problem.seating_index  # the seating errors are unknowns of their own
    w = problem.w0_builder(problem.theta_prior)
    cov, whole = covariance(problem, w), kkt_inverse(problem, w)
    sd = np.sqrt(np.diag(whole))
    np.testing.assert_allclose(cov / np.outer(sd, sd), whole / np.outer(sd, sd), rtol=0, atol=1e-9)
    # with the seating term held at zero: the same as the NLP built without it
    held = problem.configured({"seat": 0.0})
    without = build_problem([scattered], pset, "delivery", FREE, settings, {"seat": 0.0, "stop": 2e-6})
    seat_errors = [j for k, j in problem.seating_index.items() if k[1] == "seat"]
    reference = kkt_inverse(without, np.delete(w, seat_errors))
    np.testing.assert_allclose(covariance(held, w), reference, rtol=1e-9)
    np.testing.assert_allclose(covariance(problem, w, fixed=seat_errors), reference, rtol=1e-9)
    assert not np.allclose(cov, reference, rtol=1e-3)  # the term does widen it: the check above can fail


def test_a_seating_term_held_at_zero_fits_as_the_nlp_built_without_it(scattered, pset):
    settings = ContactSettings()
    held = build_problem([scattered], pset, "delivery", FREE, settings).configured({"seat": 0.0})
    without = build_problem([scattered], pset, "delivery", FREE, settings, {"seat": 0.0, "stop": 2e-6})
    _, w_held, status, _ = held.solve(held.w0_builder(held.theta_prior))
    _, w_without, status_without, _ = without.solve(without.w0_builder(without.theta_prior))
    assert status == status_without == "Solve_Succeeded"
    assert all(w_held[j] == 0.0 for k, j in held.seating_index.items() if k[1] == "seat")
    np.testing.assert_allclose(w_held[: len(FREE)], w_without[: len(FREE)], rtol=0, atol=1e-7)  # decades
    without.configured({"stop": 0.0, "seat": 0.0}).configured({"stop": 1e-6})  # fine: the stop is in its NLP
    with pytest.raises(ValueError, match="no seating errors for the stop contact"):
        build_problem([scattered], pset, "delivery", FREE, settings, {"seat": 2e-6}).configured({"stop": 1e-6})


def test_the_scale_sensitivity_is_the_derivative_of_the_optimum_with_the_positions_scale(simulator, pset):
    """One revolution (noise 3 um / 3 kPa, seed 5), the seating term assumed (2 um), the offset free too: the
    implicit-function derivative d ln p / d ln s is the central difference of the same NLP re-solved at
    scale 1 +- h (to 1e-3 of its difference from what a pure rescaling gives: -1 for k and c, a deflection
    measured s times larger for the same force, and the offset itself), and, to 2e-5, that of whole fits
    to positions, noise and seating sigma x (1 +- h), which also redo the seating errors' load shapes."""
    settings = ContactSettings(seating_estimate=False)
    e = prepare_experiment(synthetic(simulator, noise_x=3e-6, noise_p=3e3, seed=5), "delivery", pset, settings, "1")
    free = ("k_seat", "c_seat", "offset")
    r = fit_contact([e], pset, "delivery", free, settings, profiles=False, scale_sensitivity=True)
    units = np.array([np.log(10.0), np.log(10.0), 1e-6])  # d ln p per decade; m per um
    problem = build_problem([e], pset, "delivery", free, settings)
    _, w, status, _ = problem.solve(problem.w0_builder(problem.theta_prior))
    h = 1e-3
    ends = []
    for s in (1.0 - h, 1.0 + h):
        start = w.copy()
        start[2:] *= s  # the offset, the states and the seating errors in the scaled frame
        _, w_s, status_s, _ = problem.configured(scale=s).solve(start)
        assert status == status_s == "Solve_Succeeded"
        ends.append(w_s[:3])
    fd = (ends[1] - ends[0]) / (np.log1p(h) - np.log1p(-h)) * units
    sens = np.array([r.scale_sensitivity[n] for n in free])
    trivial = np.array([-1.0, -1.0, r.estimate("offset").value])
    for k in range(3):
        assert abs(sens[k] - fd[k]) <= 1e-3 * abs(fd[k] - trivial[k]), free[k]
    h = 1e-2
    whole = []
    for s in (1.0 - h, 1.0 + h):
        moved = replace(e, position=e.position * s, sigma_x=e.sigma_x * s)
        again = replace(settings, seating_sigma=settings.seating_sigma * s)
        whole.append(fit_contact([moved], pset, "delivery", free, again, profiles=False))
    for k, name in enumerate(free[:2]):
        lo, hi = (f.estimate(name).value for f in whole)
        assert sens[k] == pytest.approx(np.log(hi / lo) / (np.log1p(h) - np.log1p(-h)), abs=2e-5), name
    without = fit_contact([e], pset, "delivery", free, settings, profiles=False)
    assert without.scale_sensitivity is None and without.estimate("k_seat").value == r.estimate("k_seat").value


def test_a_parameter_with_equal_search_bounds_keeps_its_covariance(scattered, pset):
    """The covariance is the data's: a search that allows one value of c_seat does not make it known."""
    c = pset.delivery.c_seat
    settings = ContactSettings(bounds=(("c_seat", c, c),))
    problem = build_problem([scattered], pset, "delivery", FREE, settings)
    w = problem.w0_builder(problem.theta_prior)
    np.testing.assert_allclose(covariance(problem, w), kkt_inverse(problem, w), rtol=1e-8)
    with pytest.raises(ValueError, match="not parameters"):
        covariance(problem, w, fixed=[1])


def test_a_profile_side_the_solver_ended_before_a_crossing_says_so():
    from checkvalve.estimation.contact.fit import _solver_ended
    from checkvalve.estimation.contact.result import estimate_from_profile

    # ln-decade coordinate of c_seat; crosses 3.84 below the optimum, flat above it
    theta = 3.0
    points = tuple((theta + d, 10.0 * d * d if d < 0 else 0.001, ()) for d in (-1.0, -0.5, 0.0, 0.5, 1.0))
    points = tuple((t, 0.0 if t == theta else dl, p) for t, dl, p in points)
    est = estimate_from_profile("c_seat", theta, 0.01, points, 3.84)
    assert est.ci95_profile[0] is not None and est.ci95_profile[1] is None
    noted = _solver_ended(est, {1: theta + 1.5})
    assert "upper side ends at 3.162e+04 N*s/m, where IPOPT solved no point" in noted.note
    assert _solver_ended(est, {-1: theta - 1.5}) == est  # that side crossed first: the data bound it
    assert _solver_ended(est, {}) == est
