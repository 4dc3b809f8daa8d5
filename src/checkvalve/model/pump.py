"""The six-state pump ODE (paper section 2 with the valves of section 3) as CasADi Functions.

State ``z = [P_cyl, P_load, x_inlet, v_inlet, x_delivery, v_delivery]`` (SI), time ``t`` [s] with
``t = 0`` at top dead centre, parameter vector ``p`` as in :mod:`checkvalve.model.layout`.

- ``dP_cyl/dt``: Eq. (1) with Eq. (2), the cylinder volume and its rate from Eqs. (3)-(4) at
  ``theta = omega t``, and the valve flows of Eqs. (23)-(24).
- ``dP_load/dt = (Q_delivery - Q_vo) / C_load``: Eqs. (5)-(6) with the load pressure as the state
  (see :func:`checkvalve.physics.circuit.load_line_compliance`) and ``Q_vo`` from Eq. (10).
- ``x``, ``v`` of each disc: Eqs. (11)-(20) (:func:`checkvalve.model.valve.disc_dynamics`).

The inlet valve opens for ``P_tank > P_cyl``, the delivery valve for ``P_cyl > P_load``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import casadi as ca

from checkvalve.model.layout import STATE_NAMES, ParameterView
from checkvalve.model.valve import FORCE_TERMS, VALVES, disc_dynamics, orifice_flow
from checkvalve.parameters.schema import ModelOptions
from checkvalve.physics import circuit, fluid, kinematics
from checkvalve.physics.orifice import reynolds_number
from checkvalve.physics.valve import valve_flow

__all__ = ["PumpModel", "build_pump_model", "QUADRATURE_NAMES", "OUTPUT_NAMES"]

#: Integrands accumulated over a run (``backflow_*`` are the negative parts of the valve flows).
QUADRATURE_NAMES = ("Q_inlet", "Q_delivery", "backflow_inlet", "backflow_delivery", "P_load", "Q_vo")

_VALVE_OUTPUTS = ("dP", "Q_orifice", "Q", "Re", "accel", *(f"F_{t}" for t in FORCE_TERMS))
#: Algebraic outputs along a trajectory, for metrics, traces and plots.
OUTPUT_NAMES = (
    "theta",
    "piston_position",
    "V_cyl",
    "dV_cyl_dt",
    "beta_eff",
    "Q_vo",
    "dP_cyl_dt",
    "dP_load_dt",
    *(f"{v}_{o}" for v in VALVES for o in _VALVE_OUTPUTS),
)


@dataclass(frozen=True)
class PumpModel:
    """CasADi Functions of the pump model for one set of build-time options.

    ``ode(z, t, p) -> zdot``, ``quadrature(z, t, p) -> q`` (:data:`QUADRATURE_NAMES`) and
    ``outputs(z, t, p) -> y`` (:data:`OUTPUT_NAMES`), all SX-based, and the symbols they were built
    from (``z``, ``t``, ``p``, ``zdot``, ``q``) for building integrators.
    """

    options: ModelOptions
    parameter_names: tuple[str, ...]
    ode: ca.Function
    quadrature: ca.Function
    outputs: ca.Function
    symbols: dict

    state_names = STATE_NAMES
    quadrature_names = QUADRATURE_NAMES
    output_names = OUTPUT_NAMES


@functools.cache
def build_pump_model(parameter_names: tuple[str, ...], options: ModelOptions) -> PumpModel:
    """Assemble the pump ODE for the given parameter layout and options (cached).

    Parameters
    ----------
    parameter_names : tuple of str
        The parameter layout of :func:`checkvalve.model.layout.parameter_names` (hashable: the cache key).
    options : ModelOptions
        Build-time options (force terms, contact law, smoothing widths).

    Returns
    -------
    PumpModel
        The ODE, quadrature and output Functions of the six-state model and their symbols; the same
        object for the same arguments.

    References
    ----------
    Eqs. (1)-(24) and (26)-(27) of the seed paper.
    """
    z = ca.SX.sym("z", len(STATE_NAMES))
    t = ca.SX.sym("t")
    p = ca.SX.sym("p", len(parameter_names))
    par = ParameterView(p, parameter_names)
    P_cyl, P_load = z[0], z[1]
    xv = {"inlet": (z[2], z[3]), "delivery": (z[4], z[5])}

    omega = par["condition.speed"]
    theta = omega * t
    A_piston = kinematics.circle_area(par["pump.d_piston"])
    r, l = par["pump.crank_radius"], par["pump.rod_length"]
    V_cyl = kinematics.cylinder_volume(theta, par["pump.V_tdc"], A_piston, r, l)  # Eq. (3)
    dV_dt = kinematics.cylinder_volume_rate(theta, omega, A_piston, r, l)  # Eq. (4)

    dP = {"inlet": par["circuit.P_tank"] - P_cyl, "delivery": P_cyl - P_load}
    Q_o = {v: orifice_flow(xv[v][0], dP[v], par, options) for v in VALVES}
    A_valve = kinematics.circle_area(par["valve.d_valve"])
    Q = {v: valve_flow(Q_o[v], xv[v][1], A_valve) for v in VALVES}  # Eqs. (23)-(24)

    beta_cyl = fluid.effective_bulk_modulus(  # Eq. (2)
        P_cyl, par["fluid.beta"], par["fluid.P_atm"], par["fluid.gamma"], par["fluid.air_fraction"]
    )
    dP_cyl = fluid.chamber_pressure_rate(beta_cyl, V_cyl, Q["inlet"], Q["delivery"], dV_dt)  # Eq. (1)

    rho = par["fluid.rho"]
    Q_vo = circuit.vo_flow(  # Eq. (10)
        P_load,
        par["circuit.P_tank"],
        par["condition.vo_area"],
        rho,
        par["circuit.C_meter"],
        par["circuit.C_filter"],
        options.dp_width,
    )
    beta_load = fluid.effective_bulk_modulus(
        P_load, par["fluid.beta"], par["fluid.P_atm"], par["fluid.gamma"], par["fluid.air_fraction"]
    )
    compliance = circuit.load_line_compliance(
        P_load,
        par["condition.charge_pressure"],
        par["circuit.V_charge"],
        par["fluid.gamma"],
        par["circuit.V_line"],
        beta_load,
    )
    dP_load = -circuit.accumulator_gas_volume_rate(Q_vo, Q["delivery"]) / compliance  # Eqs. (5)-(6)

    # d(Q_o)/dt along the trajectory for Eq. (19): Q_o depends on x and the pressures, not on v.
    z_rate = ca.vertcat(dP_cyl, dP_load, xv["inlet"][1], 0, xv["delivery"][1], 0)
    dyn = {}
    for v in VALVES:
        dQo_dt = ca.jtimes(Q_o[v], z, z_rate)
        dyn[v] = disc_dynamics(xv[v][0], xv[v][1], dP[v], Q[v], dQo_dt, par, v, options)

    zdot = ca.vertcat(
        dP_cyl,
        dP_load,
        xv["inlet"][1],  # Eq. (11)
        dyn["inlet"]["accel"],  # Eq. (12)
        xv["delivery"][1],
        dyn["delivery"]["accel"],
    )
    quad = ca.vertcat(Q["inlet"], Q["delivery"], ca.fmin(Q["inlet"], 0), ca.fmin(Q["delivery"], 0), P_load, Q_vo)

    out = {
        "theta": theta,
        "piston_position": kinematics.piston_displacement(theta, r, l),
        "V_cyl": V_cyl,
        "dV_cyl_dt": dV_dt,
        "beta_eff": beta_cyl,
        "Q_vo": Q_vo,
        "dP_cyl_dt": dP_cyl,
        "dP_load_dt": dP_load,
    }
    for v in VALVES:
        out[f"{v}_dP"] = dP[v]
        out[f"{v}_Q_orifice"] = Q_o[v]
        out[f"{v}_Q"] = Q[v]
        out[f"{v}_Re"] = reynolds_number(Q_o[v], rho, par["fluid.mu"], par["valve.d_port"])  # Eq. (26)
        out[f"{v}_accel"] = dyn[v]["accel"]
        for term in FORCE_TERMS:
            out[f"{v}_F_{term}"] = dyn[v][f"F_{term}"]
    y = ca.vertcat(*(out[name] for name in OUTPUT_NAMES))

    args, names = [z, t, p], ["z", "t", "p"]
    return PumpModel(
        options=options,
        parameter_names=parameter_names,
        ode=ca.Function("pump_ode", args, [zdot], names, ["zdot"]),
        quadrature=ca.Function("pump_quadrature", args, [quad], names, ["q"]),
        outputs=ca.Function("pump_outputs", args, [y], names, ["y"]),
        symbols={"z": z, "t": t, "p": p, "zdot": zdot, "q": quad},
    )
