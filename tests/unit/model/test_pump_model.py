import dataclasses

import casadi as ca
import numpy as np
import pytest

from checkvalve.model import (
    OUTPUT_NAMES,
    STATE_NAMES,
    build_pump_model,
    parameter_names,
    parameter_vector,
    valve_only_model,
)
from checkvalve.parameters import load_condition

STATES = [
    np.array([2.78e6, 2.775e6, -4e-7, 0.0, 5e-4, -0.06]),  # delivery closing at TDC
    np.array([0.9e5, 2.776e6, 6e-4, 0.2, -3.1e-4, 0.0]),  # inlet opening, delivery seated
    np.array([3.0e6, 2.774e6, -5e-7, 0.0, 1.02e-3, 0.01]),  # delivery on its stop
]


@pytest.fixture(scope="module")
def model_and_p(pset):
    names = parameter_names(pset)
    return build_pump_model(names, pset.model), parameter_vector(pset, load_condition("baseline"), 2.2e-7)


def test_layout(pset, model_and_p):
    model, p = model_and_p
    names = parameter_names(pset)
    assert names[-3:] == ("condition.speed", "condition.charge_pressure", "condition.vo_area")
    assert len(p) == len(names) and model.ode.size1_out(0) == len(STATE_NAMES)
    assert model.outputs.size1_out(0) == len(OUTPUT_NAMES)


@pytest.mark.parametrize("z", STATES)
def test_exact_jacobian_matches_finite_differences(model_and_p, z):
    model, p = model_and_p
    zs = ca.SX.sym("z", 6)
    jac = ca.Function("J", [zs], [ca.jacobian(model.ode(zs, 0.013, p), zs)])
    J = np.array(jac(z))
    # central differences with steps small against the curvature (beta_eff at low pressure, the
    # contact kinks at x = 0 and x_stop are more than 1e-10 m away) and large against round-off
    steps = np.maximum(1e-6 * np.abs(z), [1.0, 1.0, 1e-11, 1e-7, 1e-11, 1e-7])
    for i in range(6):
        dz = np.zeros(6)
        dz[i] = steps[i]
        fd = (np.array(model.ode(z + dz, 0.013, p)) - np.array(model.ode(z - dz, 0.013, p))).ravel() / (2 * steps[i])
        np.testing.assert_allclose(J[:, i], fd, rtol=1e-5, atol=1e-7 * np.max(np.abs(J[:, i])) + 1e-30)


def test_valve_only_model_matches_the_pump_model(pset, model_and_p):
    model, p = model_and_p
    names = parameter_names(pset)
    z = STATES[1]
    zdot = np.array(model.ode(z, 0.02, p)).ravel()
    y = dict(zip(OUTPUT_NAMES, np.array(model.outputs(z, 0.02, p)).ravel(), strict=True))
    for i, valve in enumerate(("inlet", "delivery")):
        f = valve_only_model(names, pset.model, valve)
        out = f(z=z[2 + 2 * i : 4 + 2 * i], u=[y[f"{valve}_dP"], 0.0], p=p)
        np.testing.assert_allclose(np.array(out["zdot"]).ravel(), zdot[2 + 2 * i : 4 + 2 * i], rtol=1e-12)
        assert float(out["Q"]) == pytest.approx(y[f"{valve}_Q"], rel=1e-12)


def test_transient_flow_force_acts_as_an_added_mass(pset):
    names = parameter_names(pset)
    on = dataclasses.replace(pset.model, transient_flow_force=True)
    p = parameter_vector(pset, load_condition("baseline"), 2.2e-7)
    off_f = valve_only_model(names, pset.model, "delivery")
    on_f = valve_only_model(names, on, "delivery")
    z, u = [5e-4, 0.0], [5e3, 0.0]  # open disc at rest: dQ_o/dt = 0, so only the added mass differs
    a_off = float(off_f(z=z, u=u, p=p)["zdot"][1])
    a_on = float(on_f(z=z, u=u, p=p)["zdot"][1])
    d = pset.disc
    added = pset.fluid.rho * d.damping_length * np.pi / 4 * d.d_valve**2  # about 1.6 g
    assert added == pytest.approx(1.6e-3, rel=0.02)
    assert a_on == pytest.approx(a_off * d.mass / (d.mass + added), rel=1e-12)


def test_an_active_contact_is_its_branch_of_eq15_without_the_switch(pset, model_and_p):
    _, p = model_and_p
    names = parameter_names(pset)
    seat = valve_only_model(names, pset.model, "delivery", active_contact="seat")
    full = valve_only_model(names, pset.model, "delivery")
    z_in, u = [-2e-4, 0.05], [3e4, 0.0]
    # in contact both agree; out of contact the active seat still acts (it would pull the disc back)
    assert np.array(seat(z=z_in, u=u, p=p)["zdot"]) == pytest.approx(np.array(full(z=z_in, u=u, p=p)["zdot"]))
    z_out = [2e-4, 0.05]
    d = pset.delivery
    extra = -d.k_seat * 2e-4 - d.c_seat * 0.05
    diff = float(seat(z=z_out, u=u, p=p)["zdot"][1] - full(z=z_out, u=u, p=p)["zdot"][1])
    assert diff == pytest.approx(extra / pset.disc.mass, rel=1e-12)
