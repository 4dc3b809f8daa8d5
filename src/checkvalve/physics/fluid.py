"""Oil compressibility: the pressure-rate equation of a compliant volume and the effective bulk modulus.

Legend (SI units throughout):

=========  ======================================================  ========
symbol     meaning                                                  unit
=========  ======================================================  ========
P          absolute pressure of the oil                             Pa
P_o        atmospheric pressure                                     Pa
beta       bulk modulus of air-free oil                             Pa
gamma      ratio of specific heats of the entrained air             1
R          volume fraction of air at atmospheric pressure           1
V          volume of the oil-filled chamber                         m^3
Q_in       volumetric flow into the chamber                         m^3/s
Q_out      volumetric flow out of the chamber                       m^3/s
dVdt       rate of change of the chamber volume                     m^3/s
=========  ======================================================  ========
"""

from __future__ import annotations

from checkvalve.physics import backend as bk

__all__ = ["effective_bulk_modulus", "chamber_pressure_rate", "P_FLOOR"]

#: Pressure floor [Pa] used to guard Eq. 2 against a solver stepping to P <= 0. Eq. 2 makes
#: beta_eff -> gamma*P as P -> 0, so the pressure cannot physically reach zero; the floor only keeps
#: the expression finite if an integrator tries a trial step there.
P_FLOOR = 1.0


def effective_bulk_modulus(P, beta, P_o, gamma, R):
    """Effective bulk modulus of oil with entrained air, Eq. (2) (Cho et al. 2002).

    ``beta_eff = beta * [(P/P_o)^(1/gamma) e^((P_o-P)/beta) + R]
    / [R/gamma * beta/P + (P/P_o)^(1/gamma) e^((P_o-P)/beta)]``

    Parameters
    ----------
    P : float, numpy.ndarray or casadi.SX/MX/DM
        Absolute pressure [Pa], any shape; values below :data:`P_FLOOR` are evaluated at the floor.
    beta : float
        Bulk modulus of air-free oil [Pa].
    P_o : float
        Atmospheric pressure [Pa].
    gamma : float
        Ratio of specific heats of air [1].
    R : float
        Air volume fraction at atmospheric pressure [1] (a fraction, 0.01 in Table 1, not a percentage).

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        ``beta_eff`` [Pa], same shape as ``P``. Tends to ``beta`` at high pressure and to
        ``gamma * P`` as ``P -> 0``.

    References
    ----------
    Eq. (2) of the seed paper.
    Cho, B.H., Lee, H.W. and Oh, J.S., 2002. Estimation technique of air content in automatic transmission
    fluid by measuring effective bulk modulus. International Journal of Automotive Technology, 3 (2), 57-61.
    """
    P = bk.fmax(P, P_FLOOR)
    a = bk.exp(bk.log(P / P_o) / gamma + (P_o - P) / beta)  # (P/P_o)^(1/gamma) e^((P_o-P)/beta)
    return beta * (a + R) / (R / gamma * beta / P + a)  # Eq. (2)


def chamber_pressure_rate(beta_eff, V, Q_in, Q_out, dVdt):
    """Pressure rate of a lumped oil volume, Eq. (1).

    ``dP/dt = beta_eff / V * (Q_in - Q_out - dV/dt)``

    For the pump cylinder, ``Q_in = Q_inlet`` (Eq. 23), ``Q_out = Q_delivery`` (Eq. 24) and
    ``dVdt`` is Eq. (4). Leakage is neglected, as in the paper.

    Parameters
    ----------
    beta_eff : float, numpy.ndarray or casadi.SX/MX/DM
        Effective bulk modulus of the oil in the volume [Pa] (:func:`effective_bulk_modulus`).
    V : float, numpy.ndarray or casadi.SX/MX/DM
        Volume of the chamber [m^3].
    Q_in : float, numpy.ndarray or casadi.SX/MX/DM
        Volumetric flow into the chamber [m^3/s].
    Q_out : float, numpy.ndarray or casadi.SX/MX/DM
        Volumetric flow out of the chamber [m^3/s].
    dVdt : float, numpy.ndarray or casadi.SX/MX/DM
        Rate of change of the chamber volume [m^3/s].

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        ``dP/dt`` [Pa/s], broadcast over the arguments.

    References
    ----------
    Eq. (1) of the seed paper.
    """
    return beta_eff / V * (Q_in - Q_out - dVdt)  # Eq. (1)
