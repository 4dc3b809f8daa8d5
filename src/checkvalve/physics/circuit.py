"""Load circuit: gas accumulator, variable orifice, flow meter and filter, Eqs. (5)-(10).

Legend (SI units):

=============  ====================================================  ==========
symbol         meaning                                                unit
=============  ====================================================  ==========
P_load         pressure in the load line and accumulator              Pa
P_tank         tank pressure                                          Pa
P_charge       accumulator charge (pre-fill) pressure                 Pa
V_charge       accumulator gas volume at the charge pressure          m^3
V_acc          instantaneous gas volume                               m^3
gamma          ratio of specific heats of nitrogen                    1
V_line         oil volume of the load line (not in the paper)         m^3
CdA_vo         (Cd A_o) of the variable orifice                       m^2
rho            oil density                                            kg/m^3
C_meter,       pressure-drop coefficients of Eq. (7)                  Pa s^2/m^6
C_filter
Q_vo           flow through the VO, meter and filter                  m^3/s
=============  ====================================================  ==========

Below the charge pressure the gas occupies the whole accumulator (``V_acc = V_charge``) and only
the oil in the load line is compliant; above it the gas compresses isentropically (Eq. 5). With the
load pressure as the state, Eqs. (5)-(6) become ``dP_load/dt = (Q_delivery - Q_vo) / C_load`` with
the compliance :func:`load_line_compliance`.
"""

from __future__ import annotations

from checkvalve.physics import backend as bk

__all__ = [
    "accumulator_pressure",
    "accumulator_gas_volume",
    "accumulator_gas_volume_rate",
    "load_line_compliance",
    "component_pressure_drop",
    "vo_pressure_drop",
    "load_pressure_drop",
    "vo_flow",
]


def accumulator_pressure(V_acc, P_charge, V_charge, gamma):
    """Isentropic gas accumulator, Eq. (5): ``P_load = P_charge (V_charge / V_acc)^gamma`` [Pa].

    Parameters
    ----------
    V_acc : float, numpy.ndarray or casadi.SX/MX/DM
        Instantaneous gas volume [m^3].
    P_charge, V_charge, gamma : float
        The accumulator charge and the gas's ratio of specific heats (module legend).

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        Load-line pressure [Pa], shape of ``V_acc``.

    References
    ----------
    Eq. (5) of the seed paper.
    """
    return P_charge * (V_charge / V_acc) ** gamma  # Eq. (5)


def accumulator_gas_volume(P_load, P_charge, V_charge, gamma):
    """Gas volume at load pressure ``P_load``: Eq. (5) inverted, ``V_charge`` below the charge pressure.

    Parameters
    ----------
    P_load : float, numpy.ndarray or casadi.SX/MX/DM
        Load-line pressure [Pa].
    P_charge, V_charge, gamma : float
        The accumulator charge and the gas's ratio of specific heats (module legend).

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        Gas volume ``V_acc`` [m^3], shape of ``P_load``; at most ``V_charge``.

    References
    ----------
    Eq. (5) of the seed paper.
    """
    return V_charge * (P_charge / bk.fmax(P_load, P_charge)) ** (1.0 / gamma)  # Eq. (5)


def accumulator_gas_volume_rate(Q_vo, Q_delivery):
    """Load-line mass balance, Eq. (6): ``dV_acc/dt = Q_vo - Q_delivery`` [m^3/s].

    Parameters
    ----------
    Q_vo : float, numpy.ndarray or casadi.SX/MX/DM
        Flow out through the variable orifice [m^3/s].
    Q_delivery : float, numpy.ndarray or casadi.SX/MX/DM
        Flow in through the delivery valve [m^3/s].

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        Rate of change of the gas volume [m^3/s].

    References
    ----------
    Eq. (6) of the seed paper.
    """
    return Q_vo - Q_delivery  # Eq. (6)


def load_line_compliance(P_load, P_charge, V_charge, gamma, V_line, beta_eff):
    """Compliance ``-dV_oil/dP`` of the load line [m^3/Pa].

    The gas term ``V_acc / (gamma P_load)`` is the derivative of Eq. (5) and applies above the charge
    pressure only; the oil term ``V_line / beta_eff`` is an addition to Eq. (6), which neglects the
    oil's compressibility. Above the charge pressure it is four orders of magnitude smaller than the
    gas term; below it, it is what lets a run start from atmospheric pressure.

    Parameters
    ----------
    P_load : float, numpy.ndarray or casadi.SX/MX/DM
        Load-line pressure [Pa].
    P_charge, V_charge, gamma, V_line : float
        The accumulator charge, the gas's ratio of specific heats and the oil volume of the load line
        (module legend; ``V_line`` is not in the paper, an assumed value).
    beta_eff : float, numpy.ndarray or casadi.SX/MX/DM
        Effective bulk modulus of the oil at ``P_load`` [Pa].

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        Compliance ``C_load`` [m^3/Pa], so that ``dP_load/dt = (Q_delivery - Q_vo) / C_load``.

    References
    ----------
    Eqs. (5)-(6) of the seed paper.
    """
    gas = accumulator_gas_volume(P_load, P_charge, V_charge, gamma) / (gamma * P_load)
    return bk.if_else(P_load > P_charge, gas, 0.0) + V_line / beta_eff


def component_pressure_drop(C_comp, Q):
    """Quadratic pressure drop of the flow meter or filter, Eq. (7): ``dP = C_comp Q^2`` [Pa].

    Parameters
    ----------
    C_comp : float
        Pressure-drop coefficient of the component [Pa s^2/m^6].
    Q : float, numpy.ndarray or casadi.SX/MX/DM
        Flow through the component [m^3/s].

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        Pressure drop [Pa], shape of ``Q``.

    References
    ----------
    Eq. (7) of the seed paper.
    """
    return C_comp * Q * Q  # Eq. (7)


def vo_pressure_drop(Q_vo, CdA_vo, rho):
    """Steady-orifice pressure drop across the VO, Eq. (8): ``rho Q^2 / (2 (Cd A)^2)`` [Pa].

    Parameters
    ----------
    Q_vo : float, numpy.ndarray or casadi.SX/MX/DM
        Flow through the variable orifice [m^3/s].
    CdA_vo : float or casadi.SX/MX
        Effective area ``(Cd A_o)`` of the variable orifice [m^2].
    rho : float
        Oil density [kg/m^3].

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        Pressure drop [Pa], shape of ``Q_vo``.

    References
    ----------
    Eq. (8) of the seed paper.
    """
    return rho * Q_vo * Q_vo / (2.0 * CdA_vo * CdA_vo)  # Eq. (8)


def load_pressure_drop(Q_vo, CdA_vo, rho, C_meter, C_filter):
    """Total drop from load to tank, Eq. (9): VO + meter + filter [Pa].

    Parameters
    ----------
    Q_vo : float, numpy.ndarray or casadi.SX/MX/DM
        Flow through the VO, meter and filter in series [m^3/s].
    CdA_vo : float or casadi.SX/MX
        Effective area of the variable orifice [m^2].
    rho, C_meter, C_filter : float
        Oil density and the pressure-drop coefficients of meter and filter (module legend).

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        ``P_load - P_tank`` [Pa] at that flow, shape of ``Q_vo``.

    References
    ----------
    Eqs. (7)-(9) of the seed paper.
    """
    return (
        vo_pressure_drop(Q_vo, CdA_vo, rho)
        + component_pressure_drop(C_meter, Q_vo)
        + component_pressure_drop(C_filter, Q_vo)
    )  # Eq. (9)


def vo_flow(P_load, P_tank, CdA_vo, rho, C_meter, C_filter, dp_width):
    """Flow through the VO, meter and filter in series, Eq. (10) [m^3/s].

    ``Q_vo = sqrt((P_load - P_tank) / (rho / (2 (Cd A)_vo^2) + C_meter + C_filter))``, written as
    ``dP / sqrt(R |dP|)`` with the smooth ``|dP| = sqrt(dP^2 + dp_width^2)``: signed (reverse flow
    at start-up) and with a finite derivative at ``dP = 0``. Exact for ``|dP| >> dp_width``.

    Parameters
    ----------
    P_load : float, numpy.ndarray or casadi.SX/MX/DM
        Load-line pressure [Pa].
    P_tank : float
        Tank pressure [Pa].
    CdA_vo : float or casadi.SX/MX
        Effective area of the variable orifice [m^2].
    rho, C_meter, C_filter : float
        Oil density and the pressure-drop coefficients of meter and filter (module legend).
    dp_width : float
        Regularisation width of ``|dP|`` [Pa].

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        Signed flow to tank ``Q_vo`` [m^3/s], shape of ``P_load``.

    References
    ----------
    Eq. (10) of the seed paper.
    """
    dP = P_load - P_tank
    resistance = rho / (2.0 * CdA_vo * CdA_vo) + C_meter + C_filter
    return dP / bk.sqrt(resistance * bk.smooth_abs(dP, dp_width))  # Eq. (10)
