"""Orifice flow with a Reynolds-dependent discharge coefficient, Eqs. (21), (25)-(28).

Legend (SI units):

==========  ========================================================  ======
symbol      meaning                                                    unit
==========  ========================================================  ======
Q_o         orifice (valve) flow, positive in the direction of dP      m^3/s
dP          pressure drop across the orifice                           Pa
A_o         orifice area (for a disc valve the curtain area, Eq. 22)   m^2
Cd          discharge coefficient                                      1
Re          Reynolds number on the hydraulic diameter, Eq. (26)        1
rho, mu     oil density and dynamic viscosity                          kg/m^3, Pa s
d_port      valve port diameter                                        m
Cd_inf,     Wu et al. coefficients of Eq. (27) (called ``wu_A``,       1
A, B, C     ``wu_B``, ``wu_C`` in the parameter set: C is also the
            stiction coefficient of Eq. 16)
==========  ========================================================  ======

The implicit valve flow
-----------------------
With ``s = sqrt(Re)``, ``Re = k_Re |Q_o|`` (Eq. 26, ``k_Re = 4 rho / (mu 2 pi d_port)``) and
``K = k_Re A_o sqrt(2 |dP| / rho)``, Eqs. (21) and (27) together say ``s^2 = K Cd(s)``. Because
``Cd(0) = 0`` and ``s^2 / Cd(s)`` increases strictly with ``s``, the positive root is unique. Writing
``s = K w`` turns it into ``w = phi(K w)`` with ``phi(s) = Cd(s)/s``, finite at ``s = 0``
(``phi(0) = c1 = dCd/ds(0)``), so ``K = 0`` (closed valve or no pressure drop) is an ordinary point.
Newton's method on ``ln w`` converges in six steps from ``w0 = c1 / sqrt(1 + c1^2 K / Cd_inf)``
for every ``K`` (the derivative of the log residual, ``2 - dln Cd/dln s``, stays above 0.48 for the
coefficients of Eq. 28), so a fixed number of unrolled steps is used: CasADi differentiates through
them exactly. The flow is then ``Q_o = k_Re A_o^2 (2 dP / rho) w^2``, which is linear in ``dP`` at
low Reynolds number: no square-root singularity at ``dP = 0``.
"""

from __future__ import annotations

import math

import numpy as np

from checkvalve.physics import backend as bk

__all__ = [
    "orifice_flow",
    "measured_discharge_coefficient",
    "wu_reynolds_elasticity",
    "reynolds_coefficient",
    "reynolds_number",
    "wu_discharge_coefficient",
    "wu_low_reynolds_slope",
    "wu_orifice_flow",
    "wu_flow_residual",
    "FLOW_NEWTON_STEPS",
]

#: Unrolled Newton steps in :func:`wu_orifice_flow`; six reach machine precision for Eq. (28),
#: the seventh is margin for fitted coefficients (checked by :func:`wu_flow_residual`).
FLOW_NEWTON_STEPS = 7


def orifice_flow(Cd, A_o, dP, rho):
    """Steady orifice equation, Eq. (21): ``Q_o = Cd A_o sqrt(2|dP|/rho) sign(dP)`` [m^3/s].

    Used where ``Cd`` is known (e.g. computing Cd from bench data). The pump model uses
    :func:`wu_orifice_flow`, which solves this together with Eq. (27).

    Parameters
    ----------
    Cd : float, numpy.ndarray or casadi.SX/MX/DM
        Discharge coefficient [1].
    A_o : float, numpy.ndarray or casadi.SX/MX/DM
        Orifice area [m^2].
    dP : float, numpy.ndarray or casadi.SX/MX/DM
        Pressure drop across the orifice [Pa], signed.
    rho : float
        Oil density [kg/m^3].

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        Orifice flow ``Q_o`` [m^3/s], with the sign of ``dP``; arrays broadcast.

    References
    ----------
    Eq. (21) of the seed paper.
    """
    return Cd * A_o * bk.sqrt(2.0 * bk.fabs(dP) / rho) * bk.if_else(dP >= 0, 1.0, -1.0)  # Eq. (21)


def measured_discharge_coefficient(Q_o, A_o, dP, rho):
    """Discharge coefficient from a flow-bench point, Eq. (25): ``Cd = Q_o / (A_o sqrt(2 dP / rho))``.

    Parameters
    ----------
    Q_o : float, numpy.ndarray or casadi.SX/MX/DM
        Measured flow [m^3/s].
    A_o : float, numpy.ndarray or casadi.SX/MX/DM
        Orifice (curtain) area at the measured lift [m^2].
    dP : float, numpy.ndarray or casadi.SX/MX/DM
        Measured pressure drop [Pa]; positive.
    rho : float
        Oil density [kg/m^3].

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        Discharge coefficient [1], one per bench point (arrays broadcast).

    References
    ----------
    Eq. (25) of the seed paper.
    """
    return Q_o / (A_o * bk.sqrt(2.0 * dP / rho))  # Eq. (25)


def reynolds_coefficient(rho, mu, d_port):
    """``k_Re = Re / |Q_o| = 4 rho / (mu P)`` with the perimeter ``P = 2 pi d_port`` [s/m^3], Eq. (26).

    Parameters
    ----------
    rho, mu, d_port : float, numpy.ndarray or casadi.SX/MX/DM
        Oil density and dynamic viscosity, and the valve port diameter (module legend).

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        ``k_Re`` [s/m^3], the Reynolds number per unit flow.

    References
    ----------
    Eq. (26) of the seed paper.
    """
    return 4.0 * rho / (mu * 2.0 * math.pi * d_port)  # Eq. (26)


def reynolds_number(Q_o, rho, mu, d_port):
    """Reynolds number of the valve flow, Eq. (26): ``Re = 4 rho |Q_o| / (mu P)``, ``P = 2 pi d_port``.

    The perimeter is twice the port circumference; with the curtain area ``pi d_port x`` the
    hydraulic diameter ``4 A_o / P`` is the parallel-plate value ``2 x``.

    Parameters
    ----------
    Q_o : float, numpy.ndarray or casadi.SX/MX/DM
        Valve flow [m^3/s], signed (its magnitude is used).
    rho, mu, d_port : float, numpy.ndarray or casadi.SX/MX/DM
        Oil density and dynamic viscosity, and the valve port diameter (module legend).

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        Reynolds number [1], non-negative, shape of ``Q_o``.

    References
    ----------
    Eq. (26) of the seed paper.
    """
    return reynolds_coefficient(rho, mu, d_port) * bk.fabs(Q_o)  # Eq. (26)


def wu_discharge_coefficient(Re, Cd_inf, A, B, C):
    """Wu et al. discharge coefficient, Eq. (27).

    ``Cd = Cd_inf + A e^(-B sqrt(Re)) - (Cd_inf + A) e^(-C sqrt(Re))``, evaluated as
    ``A expm1(-B s) - (Cd_inf + A) expm1(-C s)`` with ``s = sqrt(Re)``, which is the same expression
    but makes ``Cd(0) = 0`` exact (Eq. 28's constants sum to zero by construction of the form).
    Eq. (28) is the paper's fit: ``Cd_inf = 0.7864, A = -0.8738, B = 0.1058, C = 0.9505``.

    Parameters
    ----------
    Re : float, numpy.ndarray or casadi.SX/MX/DM
        Reynolds number [1]; negative values are treated as 0.
    Cd_inf, A, B, C : float or casadi.SX/MX
        Coefficients of Eq. (27) (module legend); Eq. (28) gives the paper's values.

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        Discharge coefficient [1], shape of ``Re``.

    References
    ----------
    Eqs. (27)-(28) of the seed paper.
    Wu, D., Burton, R. and Schoenau, G., 2002. An empirical discharge coefficient model for orifice flow.
    International Journal of Fluid Power, 3 (3), 13-19.
    """
    s = bk.sqrt(bk.fmax(Re, 0.0))
    return A * bk.expm1(-B * s) - (Cd_inf + A) * bk.expm1(-C * s)  # Eq. (27)


_S_FLOOR = 1e-12  # sqrt(Re) below which phi(s) = Cd(s)/s is evaluated at the floor (error ~1e-11)


def wu_reynolds_elasticity(Re, Cd_inf, A, B, C):
    """``Re dCd/dRe`` of Eq. (27): ``s/2 dCd/ds`` with ``s = sqrt(Re)``, finite at ``Re = 0`` (where it is 0).

    Used to propagate a flow-rate error, which moves both Cd (Eq. 25) and Re (Eq. 26), into the
    residual of a Cd fit.

    Parameters
    ----------
    Re : float, numpy.ndarray or casadi.SX/MX/DM
        Reynolds number [1], as for :func:`wu_discharge_coefficient`.
    Cd_inf, A, B, C : float or casadi.SX/MX
        Coefficients of Eq. (27) (module legend); Eq. (28) gives the paper's values.

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        The elasticity ``Re dCd/dRe`` [1], shape of ``Re``.

    References
    ----------
    Eqs. (25)-(27) of the seed paper.
    """
    s = bk.sqrt(bk.fmax(Re, 0.0))
    return 0.5 * s * (-A * B * bk.exp(-B * s) + (Cd_inf + A) * C * bk.exp(-C * s))


def wu_low_reynolds_slope(Cd_inf, A, B, C):
    """``c1 = dCd/d sqrt(Re)`` at ``Re = 0`` for Eq. (27): ``-A B + (Cd_inf + A) C``.

    Must be positive for the valve flow to be defined (Cd rises from zero).

    Parameters
    ----------
    Cd_inf, A, B, C : float or casadi.SX/MX
        Coefficients of Eq. (27) (module legend); Eq. (28) gives the paper's values.

    Returns
    -------
    float or casadi.SX/MX
        The slope ``c1`` [1].

    References
    ----------
    Eq. (27) of the seed paper.
    """
    return -A * B + (Cd_inf + A) * C


def wu_orifice_flow(A_o, dP, rho, mu, d_port, Cd_inf, A, B, C, dp_width, steps=FLOW_NEWTON_STEPS):
    """Valve orifice flow from Eqs. (21), (26) and (27) solved together for ``Q_o`` [m^3/s].

    See the module docstring for the method. ``|dP|`` inside the Reynolds-number iteration is the
    smooth ``sqrt(dP^2 + dp_width^2)`` so that the derivative with respect to ``dP`` is finite at
    ``dP = 0``; the flow itself carries ``dP`` linearly, so the regularisation changes ``Q_o`` only
    through ``Cd`` and only where ``|dP|`` is comparable to ``dp_width`` [Pa].

    Parameters
    ----------
    A_o : float, numpy.ndarray or casadi.SX/MX/DM
        Orifice area [m^2] (>= 0); for a disc valve the curtain area, Eq. (22).
    dP : float, numpy.ndarray or casadi.SX/MX/DM
        Pressure drop [Pa], positive for flow in the valve's forward direction.
    rho, mu, d_port : float
        Oil density and dynamic viscosity, and the port diameter of Eq. (26)'s perimeter
        (module legend).
    Cd_inf, A, B, C : float or casadi.SX/MX
        Coefficients of Eq. (27) (module legend); Eq. (28) gives the paper's values.
    dp_width : float
        Regularisation width of ``|dP|`` [Pa]; 0 gives the exact ``|dP|``.
    steps : int, optional
        Number of unrolled Newton steps (default :data:`FLOW_NEWTON_STEPS`).

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        Valve flow ``Q_o`` [m^3/s], with the sign of ``dP``; ``A_o`` and ``dP`` broadcast.

    References
    ----------
    Eqs. (21), (26) and (27) of the seed paper.
    """
    k_re = reynolds_coefficient(rho, mu, d_port)
    K = k_re * A_o * bk.sqrt(2.0 * bk.smooth_abs(dP, dp_width) / rho)
    c1 = wu_low_reynolds_slope(Cd_inf, A, B, C)
    u = bk.log(c1 / bk.sqrt(1.0 + c1 * c1 * K / Cd_inf))  # u = ln w, initial guess
    D = Cd_inf + A
    for _ in range(steps):
        s = bk.fmax(K * bk.exp(u), _S_FLOOR)
        em_b, em_c = bk.expm1(-B * s), bk.expm1(-C * s)
        Cd = A * em_b - D * em_c  # Eq. (27)
        dCd = -A * B * (1.0 + em_b) + D * C * (1.0 + em_c)
        # residual u - ln(Cd/s) and its derivative 2 - s Cd'/Cd (above 0.48 for Eq. 28)
        u = u - (u - bk.log(Cd / s)) / (2.0 - s * dCd / Cd)
    w = bk.exp(u)
    return k_re * A_o * A_o * (2.0 * dP / rho) * w * w  # Eqs. (21), (26), (27)


def wu_flow_residual(Cd_inf, A, B, C, K_max=1e7, n=400):
    """Largest relative residual of ``s^2 = K Cd(s)`` after :func:`wu_orifice_flow`'s Newton steps.

    Evaluated on a logarithmic grid of ``K`` from 1e-6 to ``K_max`` with numpy; used to validate a
    coefficient set before it reaches the model (a set for which the fixed number of steps does
    not converge, or Cd is not positive, is rejected). Returns ``inf`` where the iteration breaks down.

    Parameters
    ----------
    Cd_inf, A, B, C : float
        Coefficients of Eq. (27) [1].
    K_max : float, optional
        Upper end of the grid of ``K = k_Re A_o sqrt(2 |dP| / rho)`` [1].
    n : int, optional
        Number of grid points.

    Returns
    -------
    float
        The largest relative residual [1], or ``math.inf`` when the iteration gives a non-finite or
        non-positive flow anywhere on the grid.

    References
    ----------
    Eqs. (21), (26) and (27) of the seed paper.
    """
    K = np.logspace(-6, math.log10(K_max), n)
    rho, mu, d_port = 1.0, 1.0, 4.0 / (2.0 * math.pi)  # makes k_Re = 1, so K = A_o sqrt(2|dP|)
    A_o = K / np.sqrt(2.0)
    with np.errstate(all="ignore"):
        Q = wu_orifice_flow(A_o, 1.0, rho, mu, d_port, Cd_inf, A, B, C, dp_width=0.0)
        s = np.sqrt(Q)
        rel = np.abs(s * s - K * wu_discharge_coefficient(Q, Cd_inf, A, B, C)) / np.maximum(s * s, 1e-300)
    if not np.all(np.isfinite(rel)) or np.any(Q <= 0):
        return math.inf
    return float(np.max(rel))
