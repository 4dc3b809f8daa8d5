import numpy as np
import pytest

from checkvalve.physics import circuit


def test_eq10_inverts_eq9(pset):
    c, rho = pset.circuit, pset.fluid.rho
    for P_load in (0.5e6, 2.775e6, 3.8e6):
        Q = circuit.vo_flow(P_load, c.P_tank, 2.2e-7, rho, c.C_meter, c.C_filter, dp_width=1e-9)
        drop = circuit.load_pressure_drop(Q, 2.2e-7, rho, c.C_meter, c.C_filter)
        assert drop == pytest.approx(P_load - c.P_tank, rel=1e-12)


def test_vo_flow_reverses_and_is_finite_at_zero(pset):
    c, rho = pset.circuit, pset.fluid.rho
    args = (c.P_tank, 2.2e-7, rho, c.C_meter, c.C_filter, 1.0)
    assert circuit.vo_flow(c.P_tank, *args) == 0.0
    assert circuit.vo_flow(c.P_tank - 1e4, *args) == -circuit.vo_flow(c.P_tank + 1e4, *args)


def test_accumulator_eq5_and_its_inverse(pset):
    c = pset.circuit
    V = circuit.accumulator_gas_volume(3e6, 2.71e6, c.V_charge, 1.4)
    assert circuit.accumulator_pressure(V, 2.71e6, c.V_charge, 1.4) == pytest.approx(3e6, rel=1e-13)
    assert circuit.accumulator_gas_volume(1e6, 2.71e6, c.V_charge, 1.4) == c.V_charge  # below charge: empty


def test_compliance_is_the_gas_derivative_above_charge_and_the_oil_below(pset):
    c = pset.circuit
    P, h = 2.9e6, 1.0
    dV = (
        circuit.accumulator_gas_volume(P - h, 2.71e6, c.V_charge, 1.4)
        - circuit.accumulator_gas_volume(P + h, 2.71e6, c.V_charge, 1.4)
    ) / (2 * h)
    C = circuit.load_line_compliance(P, 2.71e6, c.V_charge, 1.4, c.V_line, 1.8e9)
    assert C == pytest.approx(dV + c.V_line / 1.8e9, rel=1e-6)
    assert circuit.load_line_compliance(1e6, 2.71e6, c.V_charge, 1.4, c.V_line, 1.8e9) == c.V_line / 1.8e9
    assert np.isclose(circuit.accumulator_gas_volume_rate(2.0, 3.0), -1.0)
