import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid

from checkvalve.errors import ParameterError, SolverError
from checkvalve.model import STATE_SCALE
from checkvalve.parameters import load_condition, load_parameters
from checkvalve.physics.fluid import effective_bulk_modulus
from checkvalve.simulation import PumpSimulator, SolverSettings, initial_guess, rest_state


def test_the_periodic_state_repeats(simulator, baseline):
    p = simulator.parameter_vector(baseline.condition, baseline.periodic.vo_area)
    zf, _ = simulator.integrator.end_state(baseline.periodic.z0, p)
    # converged to periodic_tol (1e-6 scaled: 1 Pa, 1 nm, 1 um/s)
    assert np.all(np.abs(zf - baseline.periodic.z0) / STATE_SCALE < simulator.settings.periodic_tol)
    assert baseline.periodic.converged


def test_mass_balance_over_the_cycle(pset, baseline):
    """Integral of (Q_in - Q_del) dt equals the closed integral of V/beta_eff dP (Eq. 1 over a period).

    The left side comes from the integrator's quadratures; the right from the pressure trajectory as a
    Stieltjes sum, V at the interval midpoints times the exact increment of G(P) = int dP/beta_eff.
    """
    m = baseline.metrics
    lhs = m["intake_m3"] - m["delivery_m3"]
    f = pset.fluid
    grid = np.concatenate([np.linspace(1.0, 1e5, 20001), np.linspace(1e5, 6e6, 60001)[1:]])
    G = cumulative_trapezoid(
        1.0 / effective_bulk_modulus(grid, f.beta, f.P_atm, f.gamma, f.air_fraction), grid, initial=0
    )
    P = baseline.state("P_cyl")
    V = baseline.output("V_cyl")
    rhs = np.sum(0.5 * (V[1:] + V[:-1]) * np.diff(np.interp(P, grid, G)))
    assert lhs > 0.01e-6  # the air makes it about 1 % of the delivery: worth checking
    # tolerance: the Stieltjes sum on the 0.1-degree grid, V varying within an interval (found 1.3e-4)
    assert rhs == pytest.approx(lhs, rel=1e-3)


def test_slow_mode_is_about_a_minute_and_the_sensitivities_are_exact(pset, simulator, baseline):
    p = simulator.parameter_vector(baseline.condition, baseline.periodic.vo_area)
    z0 = baseline.periodic.z0
    h = 1e-3  # 1 kPa: central differences of the accurate map, error ~ (0.03 Pa integration noise) / h
    zp, zm = z0.copy(), z0.copy()
    zp[1] += h * STATE_SCALE[1]
    zm[1] -= h * STATE_SCALE[1]
    fd = (simulator.integrator.end_state(zp, p)[0] - simulator.integrator.end_state(zm, p)[0]) / (2 * h * STATE_SCALE)
    # exact forward sensitivities at the integration tolerance agree with the differences to 1e-5
    exact = PumpSimulator(pset, SolverSettings(sensitivity_reltol=1e-8)).integrator.sensitivity(z0, p, (1,), True)
    assert exact[1, 0] == pytest.approx(fd[1], abs=1e-5)
    assert exact[0, 0] == pytest.approx(fd[0], abs=1e-5)
    # the Newton iteration's cheaper ones (sensitivity_reltol = 1e-5) to 1e-4: 1 - m within 10 %
    newton = simulator.integrator.sensitivity(z0, p, (1,), True)
    assert newton[1, 0] == pytest.approx(fd[1], abs=1e-4)
    tau = -baseline.condition.period / math.log(exact[1, 0])
    assert 30.0 < tau < 200.0  # the accumulator/orifice time constant, "about a minute"


def test_fixed_orifice_reproduces_the_target_run(simulator, baseline):
    cond = load_condition("baseline", [f"condition.vo_area={baseline.periodic.vo_area!r}"])
    fixed = simulator.steady_state(cond)
    assert fixed.periodic.converged
    # along the slow mode the periodic state is defined to slow_tol (1e-4 MPa = 100 Pa)
    assert fixed.metrics["load_pressure_pa"]["mean"] == pytest.approx(2.775e6, abs=simulator.settings.slow_tol * 1e6)
    assert fixed.metrics["delivery_m3"] == pytest.approx(baseline.metrics["delivery_m3"], rel=1e-6)


@pytest.mark.slow
def test_tightening_the_tolerances_100x_changes_delivery_by_less_than_0_01_percent(pset, baseline):
    tight = PumpSimulator(pset, SolverSettings().tightened(100.0)).steady_state(baseline.condition)
    assert tight.periodic.converged
    assert abs(tight.metrics["delivery_m3"] / baseline.metrics["delivery_m3"] - 1) < 1e-4


@pytest.mark.parametrize(
    "sets",
    [["model.contact_width=1e-9"], ["model.contact_width=1e-8"], ["model.contact_width=1e-7"], ["model.dp_width=10"]],
)
def test_results_do_not_depend_on_the_regularisation_widths(baseline, sets):
    other = PumpSimulator(load_parameters(sets=sets)).steady_state(baseline.condition)
    # the widths (1-100 nm against a 0.5 um seat deflection; 10 Pa against kPa drops) change the
    # delivery by less than 2e-5 and the valve timing by less than 0.05 degree
    assert other.metrics["delivery_m3"] == pytest.approx(baseline.metrics["delivery_m3"], rel=2e-5)
    for v in ("inlet", "delivery"):
        a, b = baseline.metrics["valve_timing"][v], other.metrics["valve_timing"][v]
        assert a.opens == pytest.approx(b.opens, abs=0.05) and a.closes == pytest.approx(b.closes, abs=0.05)


def test_unilateral_contact_removes_the_burst_but_not_the_delivery(baseline):
    uni = PumpSimulator(load_parameters(sets=["model.contact_law=unilateral"])).steady_state(baseline.condition)
    lit, new = baseline.metrics, uni.metrics
    assert new["cylinder_pressure_pa"]["max"] < lit["cylinder_pressure_pa"]["max"] - 0.5e6  # overshoot gone
    assert new["delivery_m3"] == pytest.approx(lit["delivery_m3"], rel=1e-3)


def test_start_from_rest(simulator, baseline):
    revs = simulator.transient(
        baseline.condition, rest_state(simulator.parameters), 3, vo_area=baseline.periodic.vo_area
    )
    P_load = [r.z[-1, 1] for r in revs]
    assert P_load[0] > simulator.parameters.circuit.P_tank and P_load[2] > P_load[1] > P_load[0]
    assert all(r.q[-1, 1] > 0 for r in revs)  # the pump delivers from the first revolution


def test_unreachable_target_pressure_is_a_parameter_error(pset):
    cond = load_condition("baseline", ["condition.load_pressure_mean=0.102 MPa"])
    with pytest.raises(ParameterError, match="cannot be reached"):
        initial_guess(pset, cond)


def test_solver_failure_names_the_crank_angle(pset, baseline):
    sim = PumpSimulator(pset, dataclasses.replace(SolverSettings(), max_num_steps=2000))
    with pytest.raises(
        SolverError, match=r"step limit .* at crank angle \d+\.\d deg after top dead centre, state P_cyl = "
    ):
        sim.steady_state(baseline.condition)


def test_a_draw_started_from_the_nominals_jacobian_meets_the_same_tolerances_without_a_sensitivity_solve(
    pset, simulator, baseline
):
    """The Monte Carlo draws start from the nominal's slow-direction Jacobian (workflow.prediction): a draw
    near the nominal converges without computing its own, to the state its own Jacobian gives within the
    tolerances (periodic_tol 1e-6 scaled; slow_tol 1e-4 MPa, amplified ~700x: 2e-5 relative on delivery)."""
    from checkvalve.parameters import with_values
    from checkvalve.simulation.periodic import slow_jacobian

    c, nominal = baseline.condition, baseline.periodic
    jac = slow_jacobian(simulator.integrator, c, simulator.parameter_vector(c, nominal.vo_area), nominal.z0)
    draw = PumpSimulator(with_values(pset, {"valve.delivery.k_seat": pset.delivery.k_seat * 1.3}, "a draw"))
    own = draw.steady_state(c, nominal.z0, nominal.vo_area)
    guessed = draw.steady_state(c, nominal.z0, nominal.vo_area, jacobian_guess=jac)
    assert guessed.periodic.converged and guessed.periodic.sensitivity_evaluations == 0
    assert own.periodic.sensitivity_evaluations == 1
    assert guessed.metrics["delivery_m3"] == pytest.approx(own.metrics["delivery_m3"], rel=5e-5)
    assert guessed.metrics["delivery_m3"] != pytest.approx(baseline.metrics["delivery_m3"], rel=1e-3)  # it moved
    with pytest.raises(ValueError, match="needs"):
        draw.steady_state(c, nominal.z0, nominal.vo_area, jacobian_guess=jac[:, :1])
