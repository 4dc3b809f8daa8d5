"""The paper's Table 6 at its three operating conditions (Table 5), with Table 1's parameters."""

import pytest

from checkvalve.parameters import vo_area_plausible_range

from ..conftest import CONDITIONS

PAPER_MODELLED_CC = {"baseline": 1.722, "high_pressure": 1.715, "high_speed": 1.727}


@pytest.mark.parametrize("name", CONDITIONS)
def test_delivery_within_3_percent_of_the_paper_model(steady_states, name):
    d = steady_states[name].to_dict()
    assert d["converged"]
    # the issue's acceptance band: 3 % of Table 6's modelled delivery
    assert d["delivery_cc_per_rev"] == pytest.approx(PAPER_MODELLED_CC[name], rel=0.03)
    assert d["paper_table6_cc_per_rev"]["modelled"] == PAPER_MODELLED_CC[name]


@pytest.mark.parametrize("name", CONDITIONS)
def test_solved_orifice_is_plausible_and_the_mean_load_pressure_on_target(steady_states, name):
    r = steady_states[name]
    lo, hi = vo_area_plausible_range()
    assert lo <= r.periodic.vo_area <= hi
    assert not r.warnings
    # the mean load pressure is one of the Newton equations, solved to periodic_tol (1e-6 MPa)
    assert r.metrics["load_pressure_pa"]["mean"] == pytest.approx(r.condition.load_pressure_mean, abs=1.0)


def test_load_pressure_ripple_is_a_few_kpa(steady_states):
    # Table 5's 90-170 kPa ranges are between experiments; within a revolution the 0.95 L accumulator
    # leaves a ripple of a few kPa
    for r in steady_states.values():
        lp = r.metrics["load_pressure_pa"]
        assert 1e3 < lp["max"] - lp["min"] < 2e4
