"""Crank-slider kinematics of the piston, Eqs. (3)-(4).

Legend (SI units):

=========  ===========================================  ======
symbol     meaning                                       unit
=========  ===========================================  ======
theta      crank angle from top dead centre              rad
omega      crank speed                                   rad/s
r          crank radius                                  m
l          connecting-rod length                         m
A_piston   piston area, pi/4 d_piston^2                  m^2
V_tdc      cylinder volume at top dead centre            m^3
=========  ===========================================  ======
"""

from __future__ import annotations

import math

from checkvalve.physics import backend as bk

__all__ = [
    "circle_area",
    "piston_displacement",
    "cylinder_volume",
    "cylinder_volume_rate",
    "displaced_volume",
]


def circle_area(d):
    """Area of a circle of diameter ``d`` [m], ``pi/4 d^2`` [m^2] (piston, disc face, port).

    Parameters
    ----------
    d : float, numpy.ndarray or casadi.SX/MX/DM
        Diameter [m].

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        Area [m^2], same shape as ``d``.
    """
    return math.pi / 4.0 * d * d


def piston_displacement(theta, r, l):
    """Piston travel from top dead centre [m]: the bracket of Eq. (3).

    ``s = r (1 - cos theta) + l - sqrt(l^2 - r^2 sin^2 theta)``; zero at TDC, ``2 r`` at BDC.
    This is what the LVDT on the piston measures.

    Parameters
    ----------
    theta : float, numpy.ndarray or casadi.SX/MX/DM
        Crank angle from top dead centre [rad], any shape.
    r : float
        Crank radius [m].
    l : float
        Connecting-rod length [m]; must exceed ``r``.

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        Piston displacement ``s`` [m], same shape as ``theta``, in ``[0, 2 r]``.

    References
    ----------
    Eq. (3) of the seed paper.
    """
    sin_t = bk.sin(theta)
    return r * (1.0 - bk.cos(theta)) + l - bk.sqrt(l * l - r * r * sin_t * sin_t)  # Eq. (3)


def cylinder_volume(theta, V_tdc, A_piston, r, l):
    """Instantaneous cylinder volume, Eq. (3): ``V_cyl = V_tdc + A_piston * s(theta)`` [m^3].

    Parameters
    ----------
    theta : float, numpy.ndarray or casadi.SX/MX/DM
        Crank angle from top dead centre [rad], any shape.
    V_tdc : float
        Cylinder (dead) volume at top dead centre [m^3].
    A_piston, r, l : float
        Piston area, crank radius and connecting-rod length (module legend).

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        Cylinder volume [m^3], same shape as ``theta``.

    References
    ----------
    Eq. (3) of the seed paper.
    """
    return V_tdc + A_piston * piston_displacement(theta, r, l)  # Eq. (3)


def cylinder_volume_rate(theta, omega, A_piston, r, l):
    """Rate of change of the cylinder volume, Eq. (4) [m^3/s].

    ``dV_cyl/dt = A_piston omega r sin(theta) [1 + r cos(theta) / sqrt(l^2 - r^2 sin^2 theta)]``,
    the time derivative of Eq. (3) at constant ``omega``.

    Parameters
    ----------
    theta : float, numpy.ndarray or casadi.SX/MX/DM
        Crank angle from top dead centre [rad], any shape.
    omega : float or casadi.SX/MX
        Crank speed [rad/s].
    A_piston, r, l : float
        Piston area, crank radius and connecting-rod length (module legend).

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        ``dV_cyl/dt`` [m^3/s], same shape as ``theta``; positive on the suction stroke
        (``0 < theta < pi``).

    References
    ----------
    Eq. (4) of the seed paper.
    """
    sin_t = bk.sin(theta)
    root = bk.sqrt(l * l - r * r * sin_t * sin_t)
    return A_piston * omega * r * sin_t * (1.0 + r * bk.cos(theta) / root)  # Eq. (4)


def displaced_volume(A_piston, r):
    """Geometric displacement per revolution, ``A_piston * 2 r`` [m^3] (Table 6: 2.217 cc).

    Parameters
    ----------
    A_piston : float
        Piston area [m^2].
    r : float
        Crank radius [m]; the stroke is ``2 r``.

    Returns
    -------
    float
        Swept volume per revolution [m^3].

    References
    ----------
    Table 6 of the seed paper.
    """
    return A_piston * 2.0 * r
