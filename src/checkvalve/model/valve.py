"""The disc valve assembled from :mod:`checkvalve.physics`: orifice flow, forces and acceleration.

Used by the pump model and by the valve-only model, so that both integrate the same equations.
"""

from __future__ import annotations

import casadi as ca

from checkvalve.choices import VALVES
from checkvalve.model.layout import ParameterView
from checkvalve.parameters.schema import ModelOptions
from checkvalve.physics import orifice, valve
from checkvalve.physics.kinematics import circle_area

__all__ = ["VALVES", "FORCE_TERMS", "ACTIVE_CONTACTS", "orifice_flow", "disc_dynamics", "valve_only_model"]

#: The force terms of Eq. (20) (with the steady flow force), as reported in the force budget.
FORCE_TERMS = ("pressure", "spring", "contact", "stiction", "steady_flow", "transient_flow")


def orifice_flow(x, dP, par: ParameterView, options: ModelOptions):
    """Orifice flow through the valve curtain, Eqs. (21), (22 corrected), (26), (27) [m^3/s].

    Parameters
    ----------
    x : casadi.SX or float
        Disc lift [m].
    dP : casadi.SX or float
        Pressure drop in the valve's opening direction [Pa].
    par : ParameterView
        The parameter vector by name (``valve.d_port``, ``fluid.*``, ``discharge.*`` are used).
    options : ModelOptions
        Build-time options; ``dp_width`` [Pa] regularises ``|dP|``.

    Returns
    -------
    casadi.SX or float
        Orifice flow ``Q_o`` [m^3/s], positive forward.

    References
    ----------
    Eqs. (21), (22) (corrected to the curtain area), (26) and (27) of the seed paper.
    """
    A_o = valve.curtain_area(x, par["valve.d_port"])  # Eq. (22), corrected
    return orifice.wu_orifice_flow(
        A_o,
        dP,
        par["fluid.rho"],
        par["fluid.mu"],
        par["valve.d_port"],
        par["discharge.Cd_inf"],
        par["discharge.wu_A"],
        par["discharge.wu_B"],
        par["discharge.wu_C"],
        options.dp_width,
    )


#: contacts that can be held active throughout (for fits in windows of firm contact)
ACTIVE_CONTACTS = ("seat", "stop")


def disc_dynamics(
    x, v, dP, Q, dQo_dt, par: ParameterView, which: str, options: ModelOptions, active_contact: str | None = None
) -> dict:
    """Forces on one disc and its acceleration, Eqs. (11)-(20) and (23)-(24).

    Parameters
    ----------
    x : casadi.SX
        Disc position [m].
    v : casadi.SX
        Disc velocity [m/s].
    dP : casadi.SX
        Pressure drop in the valve's opening direction [Pa].
    Q : casadi.SX
        Valve flow [m^3/s], Eqs. (23)-(24): the orifice flow of :func:`orifice_flow` plus ``A_valve v``.
    dQo_dt : casadi.SX
        The time derivative of the orifice flow along the trajectory [m^3/s^2] (for Eq. 19).
    par : ParameterView
        The parameter vector by name.
    which : {"inlet", "delivery"}
        The valve whose contact block (``valve.<which>.*``) is used.
    options : ModelOptions
        Build-time options: which force terms act, the contact law and its smoothing width.
    active_contact : {None, "seat", "stop"}, optional
        None for Eq. (15) with its switches, or ``"seat"`` / ``"stop"`` for that branch of Eq. (15)
        acting throughout (the disc is known to stay in that contact: no switch, so the dynamics are
        smooth, which a Newton-based fit of a window of firm contact needs).

    Returns
    -------
    dict of str to casadi.SX
        ``F_<term>`` [N] for every term of :data:`FORCE_TERMS` (each computed whether or not it is
        switched on, for the force budget), ``F`` (the net force that acts) [N] and ``accel``
        (dv/dt) [m/s^2].

    Raises
    ------
    ValueError
        If ``active_contact`` is not None, ``"seat"`` or ``"stop"``, or the contact law is unknown.

    Notes
    -----
    With the transient flow force on, ``-rho L dQ/dt`` with ``dQ/dt = dQ_o/dt + A_valve dv/dt`` is
    partly an added mass ``rho L A_valve``: ``dv/dt = (F_rest - rho L dQ_o/dt) / (m + rho L A_valve)``.

    References
    ----------
    Eqs. (11)-(20) and (23)-(24) of the seed paper.
    """
    rho = par["fluid.rho"]
    m = par["valve.mass"]
    A_valve = circle_area(par["valve.d_valve"])
    L = par["valve.damping_length"]
    F = {
        "pressure": valve.pressure_force(dP, A_valve),  # Eq. (13)
        "spring": valve.spring_force(x, par["valve.k_spring"], par["valve.x_preload"]),  # Eq. (14)
        "contact": _contact(x, v, par, which, options, active_contact),  # Eq. (15)
        "stiction": valve.stiction_force(  # Eqs. (16), (17)
            x,
            v,
            valve.stiction_coefficient(par["fluid.mu"], par["valve.d_port"], par["valve.d_valve"]),
            par["valve.film_thickness"],
        ),
        "steady_flow": valve.steady_flow_force(Q, rho, circle_area(par["valve.d_port"])),  # Eq. (18)
    }
    acting = F["pressure"] + F["spring"] + F["contact"]
    if options.stiction:
        acting = acting + F["stiction"]
    if options.steady_flow_force:
        acting = acting + F["steady_flow"]
    if options.transient_flow_force:
        added_mass = rho * L * A_valve
        _, accel = valve.valve_motion(v, acting - rho * L * dQo_dt, m + added_mass)  # Eqs. (12), (19)
    else:
        _, accel = valve.valve_motion(v, acting, m)  # Eq. (12)
    F["transient_flow"] = valve.transient_flow_force(dQo_dt + A_valve * accel, rho, L)  # Eq. (19)
    on = {
        "pressure": True,
        "spring": True,
        "contact": True,
        "stiction": options.stiction,
        "steady_flow": options.steady_flow_force,
        "transient_flow": options.transient_flow_force,
    }
    net = valve.net_force(*(F[t] if on[t] else 0.0 for t in FORCE_TERMS))  # Eq. (20)
    out = {f"F_{t}": F[t] for t in FORCE_TERMS}
    out.update(F=net, accel=accel)
    return out


def _contact(x, v, par: ParameterView, which: str, options: ModelOptions, active_contact: str | None):
    k_seat, c_seat = par.valve(which, "k_seat"), par.valve(which, "c_seat")
    k_stop, c_stop, x_stop = par.valve(which, "k_stop"), par.valve(which, "c_stop"), par.valve(which, "x_stop")
    law = options.contact_law
    if active_contact is None:
        return valve.contact_force(x, v, k_seat, c_seat, k_stop, c_stop, x_stop, law, options.contact_width)
    if active_contact == "seat":
        return valve.seat_contact_force(x, v, k_seat, c_seat, law)
    if active_contact == "stop":
        return valve.stop_contact_force(x, v, k_stop, c_stop, x_stop, law)
    raise ValueError(f"active_contact must be None or one of {ACTIVE_CONTACTS}, not {active_contact!r}")


def valve_only_model(
    names: tuple[str, ...], options: ModelOptions, which: str, active_contact: str | None = None
) -> ca.Function:
    """The valve-only ODE driven by a given pressure drop: ``valve_ode(z, u, p) -> zdot``.

    ``z = [x, v]`` of the chosen valve, ``u = [dP, dP_rate]`` (the pressure drop in the valve's
    opening direction [Pa] and its time derivative [Pa/s], which only the transient flow force
    uses), ``p`` the parameter vector of :func:`checkvalve.model.layout.parameter_names`.
    Outputs: ``zdot``, ``Q`` (valve flow) and ``F`` (net force). ``active_contact`` as in
    :func:`disc_dynamics`.

    Parameters
    ----------
    names : tuple of str
        The parameter layout, :func:`checkvalve.model.layout.parameter_names`.
    options : ModelOptions
        Build-time options of the model.
    which : {"inlet", "delivery"}
        The valve.
    active_contact : {None, "seat", "stop"}, optional
        A contact branch held active throughout, as in :func:`disc_dynamics`.

    Returns
    -------
    casadi.Function
        ``valve_ode_<which>[_<contact>]`` with inputs ``z`` (2,), ``u`` (2,), ``p`` (``len(names)``,) and
        outputs ``zdot`` (2,) [m/s, m/s^2], ``Q`` [m^3/s] and ``F`` [N].

    Raises
    ------
    ValueError
        If ``which`` is not a valve of :data:`VALVES`, or ``active_contact`` is not allowed.

    References
    ----------
    Eqs. (11)-(24) and (26)-(27) of the seed paper.
    """
    if which not in VALVES:
        raise ValueError(f"valve must be one of {VALVES}, not {which!r}")
    z = ca.SX.sym("z", 2)
    u = ca.SX.sym("u", 2)
    p = ca.SX.sym("p", len(names))
    par = ParameterView(p, names)
    x, v = z[0], z[1]
    dP, dP_rate = u[0], u[1]
    Q_o = orifice_flow(x, dP, par, options)
    Q = valve.valve_flow(Q_o, v, circle_area(par["valve.d_valve"]))  # Eqs. (23), (24)
    dQo_dt = ca.jacobian(Q_o, x) * v + ca.jacobian(Q_o, dP) * dP_rate
    d = disc_dynamics(x, v, dP, Q, dQo_dt, par, which, options, active_contact)
    zdot = ca.vertcat(v, d["accel"])  # Eqs. (11)-(12)
    suffix = f"_{active_contact}" if active_contact else ""
    return ca.Function(f"valve_ode_{which}{suffix}", [z, u, p], [zdot, Q, d["F"]], ["z", "u", "p"], ["zdot", "Q", "F"])
