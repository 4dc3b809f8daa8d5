"""The generic profile likelihood on a problem with a known profile: where a side ends, and that ending a
flat side early gives the verdict (and the crossings) that stepping out to the search bound gives."""

from __future__ import annotations

import numpy as np
import pytest

from checkvalve.estimation.profile import crossing, profile_likelihood

THRESHOLD = 3.84


class KnownProfile:
    """The protocol of :func:`profile_likelihood` with the profile given: the misfit is ``shape(theta_0)``,
    a second parameter is free and unseen (it stays at 0.5), and every solve is counted."""

    n_theta = 2

    def __init__(self, shape, lower=-10.0, upper=12.0):
        self.shape = shape
        self.lbx = np.array([lower, -5.0])
        self.ubx = np.array([upper, 5.0])
        self.solves = 0

    def objective_parts(self, w):
        return np.array([self.shape(w[0])]), np.zeros(2)

    def w0_builder(self, theta):
        return np.asarray(theta, dtype=float)

    def solve(self, w0, lbx=None, ubx=None, lam_x0=None, lam_g0=None):
        self.solves += 1
        lbx = self.lbx if lbx is None else lbx
        w = np.array([w0[0] if lbx[0] != (self.ubx if ubx is None else ubx)[0] else lbx[0], 0.5])
        return {"lam_x": np.zeros(2), "lam_g": np.zeros(0)}, w, "Solve_Succeeded", 1


def run(problem, **kwargs):
    w_opt = np.array([0.0, 0.5])
    sol = {"lam_x": np.zeros(2), "lam_g": np.zeros(0)}
    points, _, _ = profile_likelihood(
        problem, sol, w_opt, 0, THRESHOLD, first_step=0.05, step=0.25, max_steps=40, **kwargs
    )
    return points


def ends(points):
    return crossing(points, THRESHOLD, -1)[0], crossing(points, THRESHOLD, +1)[0]


def quadratic_below_flat_above(t):
    # bounded below (crosses 3.84 at t = -0.62), unbounded above: 0.1 % of the threshold per decade
    return 10.0 * t * t if t < 0 else 0.001 * THRESHOLD * t


def test_a_flat_side_ends_early_with_the_verdict_and_crossing_of_the_whole_profile():
    early, whole = KnownProfile(quadratic_below_flat_above), KnownProfile(quadratic_below_flat_above)
    short, full = run(early), run(whole, flat_points=0)
    assert max(t for t, _, _ in full) == 12.0  # without the rule the side goes out to the search bound
    # three points at the full step (1 decade) after the step grew, then one solve at the search bound
    assert sorted(t for t, _, _ in short)[-2:][0] < 6.0 and max(t for t, _, _ in short) == 12.0
    lo, hi = ends(short)
    assert (lo, hi) == ends(full) and hi is None  # lower_bound_only both ways, the same lower end
    assert lo == pytest.approx(-np.sqrt(THRESHOLD / 10.0), rel=1e-12)  # sqrt interpolation: exact for a quadratic
    assert early.solves <= whole.solves - 5


def test_a_slow_steady_rise_is_not_flat_and_still_crosses():
    # 5 % of the threshold per decade: each step rises more than the flat fraction (1 %), so the side goes on
    problem = KnownProfile(lambda t: 10.0 * t * t if t < 0 else 0.05 * THRESHOLD * t, upper=30.0)
    hi = ends(run(problem))[1]
    # crossed at 20 decades; sqrt interpolation of a linear profile over a 1-decade step is off by < 0.01
    assert hi == pytest.approx(20.0, abs=0.01)
    assert hi == ends(run(KnownProfile(problem.shape, upper=30.0), flat_points=0))[1]


def test_a_profile_flat_for_fewer_points_than_the_rule_asks_still_crosses_where_it_rises():
    # flat out to 3 decades (the step reaches 1 decade at about 1.55: two full steps flat), then a steep rise
    def shape(t):
        return 10.0 * t * t if t < 0 else (0.0 if t < 3.6 else 50.0 * (t - 3.6))

    problem = KnownProfile(shape)
    points = run(problem)
    assert ends(points)[1] is not None and ends(points)[1] == ends(run(KnownProfile(shape), flat_points=0))[1]


@pytest.mark.parametrize(
    "shape",
    [
        lambda t: 10.0 * t * t if t < 0 else (0.0 if t < 5.0 else 50.0 * (t - 5.0)),  # flat 3+ decades, then a wall
        lambda t: 10.0 * t * t if t < 0 else (0.9 * THRESHOLD if t < 6.0 else 0.9 * THRESHOLD + 50.0 * (t - 6.0)),
    ],
    ids=["flat-then-wall", "plateau-below-threshold-then-wall"],
)
def test_a_rise_after_the_flat_points_is_found_by_the_solve_at_the_bound(shape):
    """Flat for more than flat_points full steps, then a rise before the search bound: the solve at the bound
    sees it, and the side steps on to the same crossing the whole profile gives (not an open side)."""
    hi = ends(run(KnownProfile(shape)))[1]
    assert hi is not None and hi == ends(run(KnownProfile(shape), flat_points=0))[1]


class FailsAbove(KnownProfile):
    """A solver that solves no point beyond ``limit`` on the upper side, warm or cold (the profile rises there)."""

    def __init__(self, shape, limit):
        super().__init__(shape)
        self.limit = limit

    def solve(self, w0, lbx=None, ubx=None, lam_x0=None, lam_g0=None):
        sol, w, status, iters = super().solve(w0, lbx, ubx, lam_x0, lam_g0)
        return sol, w, ("Infeasible_Problem_Detected" if w[0] > self.limit else status), iters


def test_a_side_the_solver_ends_is_reported_with_where_it_failed():
    problem = FailsAbove(lambda t: 10.0 * t * t if t < 0 else 0.1 * t, limit=1.0)
    w_opt, sol = np.array([0.0, 0.5]), {"lam_x": np.zeros(2), "lam_g": np.zeros(0)}
    points, _, stopped = profile_likelihood(problem, sol, w_opt, 0, THRESHOLD, first_step=0.05, step=0.25, max_steps=40)
    assert list(stopped) == [1] and stopped[1] > 1.0  # the upper side, at the first value past the limit
    assert max(t for t, _, _ in points) <= 1.0 < stopped[1]  # its points stop before it
    assert ends(points) == (pytest.approx(-np.sqrt(THRESHOLD / 10.0), rel=1e-12), None)
    _, _, none = profile_likelihood(
        KnownProfile(problem.shape), sol, w_opt, 0, THRESHOLD, first_step=0.05, step=0.25, max_steps=40
    )
    assert none == {}  # the same profile solved everywhere: no side is the solver's
