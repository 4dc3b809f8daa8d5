import numpy as np
import pytest

from checkvalve.simulation.metrics import valve_timing

ANGLE = np.linspace(0.0, 360.0, 3601)


def lift(open_from, open_to, peak=1.2e-3, closed=-1e-4):
    """A trapezoidal lift between two angles (may wrap through 0), clipped at ``peak``."""
    span = (open_to - open_from) % 360
    u = (ANGLE - open_from) % 360
    x = np.where(u < span, np.minimum(peak * 1.5, np.minimum(u, span - u) * 1e-4), closed)
    return np.minimum(x, peak)


def test_opening_within_the_revolution():
    t = valve_timing(ANGLE, lift(40.0, 200.0), 1.19e-3)
    assert t.opens == pytest.approx(40.0, abs=0.2) and t.closes == pytest.approx(200.0, abs=0.2)
    assert t.reaches_stop == pytest.approx(51.9, abs=0.2) and t.leaves_stop == pytest.approx(188.1, abs=0.2)
    assert t.openings == 1


def test_opening_that_wraps_through_tdc():
    t = valve_timing(ANGLE, lift(230.0, 20.0), 1.0e-3)
    assert t.opens == pytest.approx(230.0, abs=0.2) and t.closes == pytest.approx(20.0, abs=0.2)
    assert t.openings == 1


def test_bounce_is_counted_and_the_main_opening_reported():
    x = np.maximum(lift(40.0, 200.0), lift(210.0, 215.0))
    t = valve_timing(ANGLE, x, 1.19e-3)
    assert t.openings == 2 and t.opens == pytest.approx(40.0, abs=0.2)


def test_valve_that_never_opens_or_never_reaches_the_stop():
    t = valve_timing(ANGLE, np.full(ANGLE.size, -1e-4), 1e-3)
    assert (t.opens, t.closes, t.openings) == (None, None, 0)
    t = valve_timing(ANGLE, lift(40.0, 200.0, peak=5e-4), 1e-3)
    assert t.opens is not None and t.reaches_stop is None and t.leaves_stop is None


def test_steady_metrics_are_steady_states_without_the_output_based_ones(simulator, baseline):
    """The Monte Carlo path (no outputs on the grid) solves the same periodic state and reads the same volumes,
    pressures and timing, to the bit: it is the same solve without the outputs."""
    periodic, metrics = simulator.steady_metrics(baseline.condition)
    assert periodic.converged
    np.testing.assert_array_equal(periodic.z0, baseline.periodic.z0)
    output_based = {"max_reynolds", "max_pressure_force_n", "force_budget_n", "force_budget_open_n"}
    assert set(metrics) == set(baseline.metrics) - output_based
    for key, value in metrics.items():
        assert value == baseline.metrics[key], key
