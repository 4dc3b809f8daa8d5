"""Valve events located on the integrator between grid samples, and closing angles continuous in the parameters."""

import math
from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest

from checkvalve.model import STATE_NAMES, STATE_SCALE, VALVES
from checkvalve.parameters import load_condition, load_parameters
from checkvalve.simulation import PumpSimulator, Revolution
from checkvalve.simulation.integrate import RevolutionIntegrator
from checkvalve.simulation.metrics import event_locator, valve_timing

EVENTS = ("opens", "reaches_stop", "leaves_stop", "closes")


class _Impact:
    """An analytic disc: free flight at -0.14 m/s onto the seat at ``t_c``, then stopped exponentially.

    ``x = v (t - t_c)`` before, ``x = v tau_c (1 - exp(-(t - t_c) / tau_c))`` after: the lift is kinked at
    the impact as a seat impact is (tau_c a hundredth of a grid interval), so linear interpolation on
    the grid is late, whatever the true angle.
    """

    v, speed = -0.14, 2.0 * math.pi * 10.0  # m/s; rad/s (10 rev/s)

    def __init__(self, angle_c: float):
        self.period = 2.0 * math.pi / self.speed
        self.t_c = angle_c / 360.0 * self.period
        self.tau_c = 1e-3 / 360.0 * self.period
        self.model = SimpleNamespace(parameter_names=("condition.speed",))
        self.calls = 0

    def state(self, tau: float) -> np.ndarray:
        s = tau * self.period - self.t_c
        if s < 0:
            x, xdot = self.v * s, self.v
        else:
            x, xdot = self.v * self.tau_c * (1.0 - math.exp(-s / self.tau_c)), self.v * math.exp(-s / self.tau_c)
        return np.array([0.0, 0.0, x, xdot, 0.0, 0.0])

    def advance(self, z0, tau0, p, duration):  # the RevolutionIntegrator.advance interface
        self.calls += 1
        return self.state(tau0 + duration)

    def revolution(self, n: int = 3600) -> Revolution:
        tau = np.linspace(0.0, 1.0, n + 1)
        return Revolution(tau=tau, z=np.array([self.state(t) for t in tau]), q=np.zeros((n + 1, 6)))


@pytest.mark.parametrize("angle_c", [20.2253, 201.45568, 100.00003, 359.95])
def test_a_kinked_impact_is_located_exactly_where_interpolation_is_late(angle_c):
    disc = _Impact(angle_c)
    rev = disc.revolution()
    k = int(np.nonzero((rev.z[:-1, 2] > 0) & (rev.z[1:, 2] <= 0))[0][0])
    located = event_locator(disc, rev, np.array([disc.speed]), state=2)(k, 0.0)
    # tolerance: the locator's 1e-5 degree (on free flight its Newton steps are exact after one)
    assert located == pytest.approx(angle_c, abs=1e-5)
    assert disc.calls <= 2  # cost: a seat impact takes one or two integrations
    a, x = rev.tau[k : k + 2] * 360.0, rev.z[k : k + 2, 2]
    linear = a[0] + x[0] / (x[0] - x[1]) * (a[1] - a[0])
    assert linear - angle_c > 1e-3  # the interpolation is late (here by 0.003-0.07 degree)


def test_located_events_agree_with_a_100x_finer_grid_and_with_one_run_to_them(simulator, baseline):
    c = baseline.condition
    p = simulator.parameter_vector(c, baseline.periodic.vo_area)
    fine = simulator.integrator.revolution(baseline.periodic.z0, p, 100 * simulator.settings.points_per_revolution)
    events = []
    for v in VALVES:
        i = STATE_NAMES.index(f"x_{v}")
        x_stop = simulator.parameters.valve(v).x_stop
        located, on_fine = baseline.metrics["valve_timing"][v], valve_timing(fine.tau * 360, fine.z[:, i], x_stop)
        for e in EVENTS:
            # tolerance: the brief's 1e-4 degree; the 0.001-degree grid's own interpolation, across the
            # impact's kink and for a disc creeping off its stop, is good to about 7e-5 degree
            assert getattr(located, e) == pytest.approx(getattr(on_fine, e), abs=1e-4), (v, e)
            events.append((getattr(located, e) / 360.0, i, x_stop if "stop" in e else 0.0))
    # independent of every grid: integrated in one run from top dead centre to the located instants, the
    # disc is at the level: where it moves (faster than 1 mm/s) within the distance it travels in 1e-5
    # degree (found <= 3e-6 degree), where it creeps (off the inlet seat at 5 um/s, off a stop at
    # 0.03-0.1 um/s) within 1 pm (found 3e-16 m; the integrator's absolute tolerance is 1e-13 m)
    events.sort()
    s = simulator.settings
    opts = {"reltol": s.reltol, "abstol": s.abstol, "max_num_steps": s.max_num_steps}
    F = ca.integrator("at", "cvodes", simulator.integrator.dae, 0.0, [e[0] for e in events], opts)
    xs = np.asarray(F(x0=np.append(baseline.periodic.z0 / STATE_SCALE, 0.0), p=p)["xf"])[:6].T * STATE_SCALE
    for (_, i, level), z in zip(events, xs, strict=True):
        if abs(z[i + 1]) > 1e-3:
            assert abs(z[i] - level) / abs(z[i + 1]) < 1e-5 / 360.0 * c.period
        else:
            assert abs(z[i] - level) < 1e-12


def _smooth(y: np.ndarray) -> bool:
    """Second differences below a tenth of the median step: true of a smooth function sampled this finely,
    false of a grid-quantised one, whose steps jump by a fraction of the 0.1-degree cell."""
    return bool(np.max(np.abs(np.diff(y, 2))) < 0.1 * np.median(np.abs(np.diff(y))))


def test_closing_angles_are_continuous_in_a_parameter():
    cond = load_condition("baseline")
    start = PumpSimulator(load_parameters()).steady_state(cond)
    located = {v: [] for v in VALVES}
    on_grid = {v: [] for v in VALVES}
    # Cd_inf over 0.25 %: the closing angles move by about 0.15 degree in steps of 0.01 degree
    for cd_inf in np.linspace(0.800, 0.802, 15):
        pset = load_parameters(sets=[f"discharge.Cd_inf={float(cd_inf)!r}"])
        r = PumpSimulator(pset).steady_state(cond, z_guess=start.periodic.z0, vo_guess=start.periodic.vo_area)
        assert r.periodic.converged
        for v in VALVES:
            located[v].append(r.metrics["valve_timing"][v].closes)
            i = STATE_NAMES.index(f"x_{v}")
            on_grid[v].append(valve_timing(r.revolution.tau * 360, r.revolution.z[:, i], pset.valve(v).x_stop).closes)
    for v in VALVES:
        y = np.array(located[v])
        assert np.all(np.diff(y) < 0)  # more Cd, earlier closing
        assert _smooth(y), (v, y)  # found max |second difference| / median step 0.002
        # and the brief's letter: no step more than 10x the median step away from its neighbour
        assert np.max(np.abs(np.diff(y, 2))) < 10 * np.median(np.abs(np.diff(y)))
        cell = (10 * y) % 1.0  # position in the 0.1-degree cell; values pinned next to a grid point sit near 0 or 1
        assert np.mean(np.minimum(cell, 1.0 - cell) > 0.05) > 0.5  # most are not held at a grid point
        # the grid's linear interpolation fails the same test (found 950 (inlet) and 8 (delivery) times
        # the median step): the test can tell
        assert not _smooth(np.array(on_grid[v]))


def test_the_chosen_opening_and_closing_do_not_jump_when_a_bounce_appears():
    angle = np.linspace(0.0, 360.0, 3601)

    def x(bounce: float) -> np.ndarray:
        """An opening 40-200 degrees onto a stop at 1 mm, then a bounce of height ``bounce`` after closing,
        and chatter of the same height before opening."""
        main = np.clip(1e-4 * np.minimum(angle - 40.0, 200.0 - angle), -1e-4, 1e-3)
        after = bounce * np.sin(np.pi * (angle - 202.0) / 6.0) * ((angle > 202.0) & (angle < 208.0))
        before = bounce * np.sin(np.pi * (angle - 30.0) / 6.0) * ((angle > 30.0) & (angle < 36.0))
        return np.where((angle > 202.0) & (angle < 208.0), after - 1e-7, np.where(angle < 38, before - 1e-7, main))

    t0, t1 = valve_timing(angle, x(0.0), 1e-3), valve_timing(angle, x(2e-6), 1e-3)
    assert (t0.openings, t1.openings) == (1, 3)
    assert t1.opens == pytest.approx(t0.opens, abs=1e-9) and t1.closes == pytest.approx(t0.closes, abs=1e-9)
    assert t0.opens == pytest.approx(40.0, abs=1e-6) and t0.closes == pytest.approx(200.0, abs=1e-6)


def test_a_sensitivity_revolution_that_fails_loose_is_repeated_at_the_integrators_tolerances(pset, baseline):
    """CVODES can fail its error test at a contact event at the loose sensitivity tolerance (seen on a
    synthetic bench's Cd fit, seed 5021 of bench_coverage.py's prediction study): the revolution is repeated
    at the integrator's own tolerances, and only a failure at both is an error, which says so."""
    from checkvalve.errors import SolverError

    sim = PumpSimulator(pset)
    integ = RevolutionIntegrator(sim.model, sim.settings)  # its own: simulators of one layout share theirs
    build = integ._sensitivity_function
    failing: list[dict] = [integ._sensitivity_opts]

    def cvodes_fails(*args):
        raise RuntimeError("CVODES: CV_ERR_FAILURE (as CasADi raises it)")

    def some_fail(states, with_vo, opts):
        return cvodes_fails if any(opts is o for o in failing) else build(states, with_vo, opts)

    z0, p = baseline.periodic.z0, sim.parameter_vector(baseline.condition, baseline.periodic.vo_area)
    tight = np.asarray(build((1,), True, integ._opts)(z0 / STATE_SCALE, p, np.zeros(2)))
    integ._sensitivity_function = some_fail
    np.testing.assert_allclose(integ.sensitivity(z0, p, (1,), True), tight, rtol=1e-12, atol=0)
    integ._sensitivity.clear()
    failing.append(integ._opts)
    with pytest.raises(SolverError, match="the sensitivity revolution of the periodic Newton iteration failed"):
        integ.sensitivity(z0, p, (1,), True)
