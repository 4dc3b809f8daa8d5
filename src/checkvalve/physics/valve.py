"""Disc check valve: motion, forces and flow, Eqs. (11)-(20) and (22)-(24).

Legend (SI units). The valve coordinate ``x`` is the disc lift, positive away from the seat; ``x < 0``
is compression of the seat, ``x > x_stop`` compression of the stop.

============  ==========================================================  ========
symbol        meaning                                                      unit
============  ==========================================================  ========
x, v          disc position and velocity                                   m, m/s
m             disc mass                                                    kg
dP            pressure drop across the valve in its opening direction      Pa
              (inlet: P_tank - P_cyl; delivery: P_cyl - P_load)
A_valve       disc face area, pi/4 d_valve^2                               m^2
A_port        port area, pi/4 d_port^2                                     m^2
k_spring      valve spring stiffness                                       N/m
x_preload     spring preload compression at x = 0                          m
k_seat,       seat stiffness and damping                                   N/m, N s/m
c_seat
k_stop,       stop stiffness and damping                                   N/m, N s/m
c_stop
x_stop        maximum opening (position of the stop)                       m
C_stiction    stiction coefficient of Eq. (17) (negative)                  N m^2 s
h             minimum oil-film thickness of Eq. (16)                       m
L             damping length of Eq. (19)                                   m
Q             valve flow of Eqs. (23)-(24), orifice plus displacement       m^3/s
============  ==========================================================  ========
"""

from __future__ import annotations

import math

from checkvalve.physics import backend as bk

__all__ = [
    "CONTACT_LAWS",
    "valve_motion",
    "pressure_force",
    "spring_force",
    "contact_force",
    "seat_contact_force",
    "stop_contact_force",
    "stiction_force",
    "stiction_coefficient",
    "steady_flow_force",
    "transient_flow_force",
    "net_force",
    "curtain_area",
    "valve_flow",
]

#: Contact laws for :func:`contact_force`: ``kelvin_voigt`` is Eq. (15) as printed (spring and
#: damper in parallel, the damper may pull the disc), ``unilateral`` clips the same force so that
#: the seat can only push the disc open and the stop can only push it closed.
CONTACT_LAWS = ("kelvin_voigt", "unilateral")


def valve_motion(v, F, m):
    """Newton's second law for the disc as two first-order equations, Eqs. (11)-(12).

    Returns ``(dx/dt, dv/dt) = (v, F/m)``.

    Parameters
    ----------
    v : float, numpy.ndarray or casadi.SX/MX/DM
        Disc velocity [m/s].
    F : float, numpy.ndarray or casadi.SX/MX/DM
        Net force on the disc [N] (:func:`net_force`).
    m : float
        Disc mass [kg].

    Returns
    -------
    dxdt : float, numpy.ndarray or casadi.SX/MX/DM
        Rate of the disc position, ``v`` [m/s].
    dvdt : float, numpy.ndarray or casadi.SX/MX/DM
        Disc acceleration ``F / m`` [m/s^2].

    References
    ----------
    Eqs. (11)-(12) of the seed paper.
    """
    return v, F / m  # Eqs. (11), (12)


def pressure_force(dP, A_valve):
    """Pressure force on the disc, Eq. (13): ``F = dP A_valve`` [N], with ``A_valve = pi/4 d_valve^2``.

    Parameters
    ----------
    dP : float, numpy.ndarray or casadi.SX/MX/DM
        Pressure drop across the valve in its opening direction [Pa].
    A_valve : float
        Disc face area [m^2].

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        Pressure force [N], positive opening.

    References
    ----------
    Eq. (13) of the seed paper.
    """
    return dP * A_valve  # Eq. (13)


def spring_force(x, k_spring, x_preload):
    """Spring force, Eq. (14): ``F = -k_spring (x + x_preload)`` [N].

    Parameters
    ----------
    x : float, numpy.ndarray or casadi.SX/MX/DM
        Disc lift [m].
    k_spring : float or casadi.SX/MX
        Spring stiffness [N/m].
    x_preload : float or casadi.SX/MX
        Spring compression at ``x = 0`` [m].

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        Spring force [N], negative (closing) for ``x > -x_preload``.

    References
    ----------
    Eq. (14) of the seed paper.
    """
    return -k_spring * (x + x_preload)  # Eq. (14)


def _penetration(depth, width):
    """``max(depth, 0)`` and the contact indicator, exact for ``width == 0``.

    With ``width > 0`` both are blended over the first ``width`` of penetration so that the force is
    continuously differentiable (C1): the penetration is ``depth^2 / (2 width)`` and the indicator
    ``s^2 (3 - 2 s)`` with ``s = depth / width`` there, and exact (``depth - width/2`` and 1) beyond.
    Outside contact (``depth <= 0``) both are exactly zero, so no force acts on a free disc.
    """
    if width == 0.0:
        return bk.fmax(depth, 0.0), bk.if_else(depth > 0, 1.0, 0.0)
    s = bk.fmin(bk.fmax(depth / width, 0.0), 1.0)
    pen = bk.if_else(depth >= width, depth - 0.5 * width, 0.5 * width * s * s)
    return pen, s * s * (3.0 - 2.0 * s)


def seat_contact_force(x, v, k_seat, c_seat, law="kelvin_voigt"):
    """The seat branch of Eq. (15), ``-k_seat x - c_seat v``, as if the disc were on the seat.

    ``law = "unilateral"`` clips it at zero from below (the seat can only push the disc open).

    Parameters
    ----------
    x, v : float, numpy.ndarray or casadi.SX/MX/DM
        Disc lift and velocity (module legend).
    k_seat, c_seat : float or casadi.SX/MX
        Seat stiffness and damping (module legend).
    law : {"kelvin_voigt", "unilateral"}, optional
        Contact law (see :data:`CONTACT_LAWS`).

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        Seat force [N], positive opening; not switched by contact (:func:`contact_force` does that).

    References
    ----------
    Eq. (15) of the seed paper.
    """
    F = -k_seat * x - c_seat * v  # Eq. (15), x < 0
    return bk.fmax(F, 0.0) if law == "unilateral" else F


def stop_contact_force(x, v, k_stop, c_stop, x_stop, law="kelvin_voigt"):
    """The stop branch of Eq. (15), ``-k_stop (x - x_stop) - c_stop v``, as if the disc were on the stop.

    ``law = "unilateral"`` clips it at zero from above (the stop can only push the disc closed).

    Parameters
    ----------
    x, v, law
        As :func:`seat_contact_force`.
    k_stop, c_stop, x_stop : float or casadi.SX/MX
        Stop stiffness and damping, and the position of the stop (module legend).

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        Stop force [N], negative closing; like the seat force, not switched by contact.
    """
    F = -k_stop * (x - x_stop) - c_stop * v  # Eq. (15), x > x_stop
    return bk.fmin(F, 0.0) if law == "unilateral" else F


def contact_force(x, v, k_seat, c_seat, k_stop, c_stop, x_stop, law="kelvin_voigt", width=0.0):
    """Seat and stop contact force, Eq. (15) [N].

    ``-k_seat x - c_seat v`` for ``x < 0``, zero in between, ``-k_stop (x - x_stop) - c_stop v`` for
    ``x > x_stop``. The elastic parts are written ``-k_seat min(x, 0)`` and
    ``-k_stop max(x - x_stop, 0)``, which are continuous; the damping parts switch on at contact and
    are the only discontinuity of Eq. (15). ``width`` [m] > 0 blends both over the first ``width`` of
    penetration into a continuously differentiable force (exact beyond it, zero outside contact; see
    :func:`_penetration`), which Newton-based estimators need; ``0`` keeps Eq. (15) as printed. It is a
    build-time option, not a parameter.

    ``law = "kelvin_voigt"`` is Eq. (15) as printed: while the disc leaves a soft seat the damper
    pulls it back. ``law = "unilateral"`` clips the seat force at zero from below and the stop force
    at zero from above, so contact can only push.

    Parameters
    ----------
    x, v : float, numpy.ndarray or casadi.SX/MX/DM
        Disc lift and velocity (module legend).
    k_seat, c_seat, k_stop, c_stop, x_stop : float or casadi.SX/MX
        Seat and stop stiffness and damping, and the position of the stop (module
        legend).
    law : {"kelvin_voigt", "unilateral"}, optional
        Contact law (see :data:`CONTACT_LAWS`).
    width : float, optional
        Smoothing width of the penetration [m]; a Python float, 0 (the default) for Eq. (15) as printed.

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        Contact force [N], shape of ``x``; exactly zero for ``0 <= x <= x_stop``.

    Raises
    ------
    ValueError
        If ``law`` is not one of :data:`CONTACT_LAWS`.

    References
    ----------
    Eq. (15) of the seed paper.
    """
    if law not in CONTACT_LAWS:
        raise ValueError(f"contact law {law!r} is not one of {', '.join(CONTACT_LAWS)}")
    seat_pen, seat_on = _penetration(-x, width)
    stop_pen, stop_on = _penetration(x - x_stop, width)
    # each branch with the (smoothed) penetration and the velocity switched on at contact
    seat = seat_contact_force(-seat_pen, v * seat_on, k_seat, c_seat, law)  # Eq. (15), x < 0
    stop = stop_contact_force(x_stop + stop_pen, v * stop_on, k_stop, c_stop, x_stop, law)  # x > x_stop
    return seat + stop


def stiction_coefficient(mu, d_port, d_valve):
    """Stiction coefficient of a flat disc on a flat annular seat, Eq. (17) [N m^2 s].

    ``C = 3 pi mu / 32 (d_port^4 - d_valve^4) [1 - (d_valve^2 - d_port^2) /
    ((d_valve^2 + d_port^2)(ln d_valve - ln d_port))]``; negative, so the force opposes the motion
    (Table 1: -3.16e-11 N m^2 s).

    Parameters
    ----------
    mu : float or casadi.SX/MX
        Oil dynamic viscosity [Pa s].
    d_port : float or casadi.SX/MX
        Port (inner seat) diameter [m].
    d_valve : float or casadi.SX/MX
        Disc (outer seat) diameter [m]; larger than ``d_port``.

    Returns
    -------
    float or casadi.SX/MX
        ``C_stiction`` [N m^2 s], negative.

    References
    ----------
    Eq. (17) and Table 1 of the seed paper.
    """
    dv2, dp2 = d_valve * d_valve, d_port * d_port
    bracket = 1.0 - (dv2 - dp2) / ((dv2 + dp2) * (bk.log(d_valve) - bk.log(d_port)))
    return 3.0 * math.pi * mu / 32.0 * (dp2 * dp2 - dv2 * dv2) * bracket  # Eq. (17)


def stiction_force(x, v, C_stiction, h):
    """Squeeze-film (stiction) force, Eq. (16): ``F = C v / (x + h)^3`` [N].

    The film thickness is ``max(x, 0) + h``: while the disc presses into the seat (``x < 0``, up to
    0.3 mm for the soft delivery seat) the film is at its minimum ``h``, which keeps Eq. (16) finite.

    Parameters
    ----------
    x, v : float, numpy.ndarray or casadi.SX/MX/DM
        Disc lift and velocity (module legend).
    C_stiction, h : float or casadi.SX/MX
        Stiction coefficient of Eq. (17) (negative) and minimum oil-film thickness (module
        legend); ``h`` is not in the paper, an assumed value.

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        Stiction force [N], opposing ``v``.

    References
    ----------
    Eq. (16) of the seed paper.
    """
    gap = bk.fmax(x, 0.0) + h
    return C_stiction * v / (gap * gap * gap)  # Eq. (16)


def steady_flow_force(Q, rho, A_port):
    """Steady flow force, Eq. (18): ``F = rho Q^2 / A_port`` [N].

    Written ``rho Q |Q| / A_port``: the same as Eq. (18) for forward flow, and reversed (closing)
    for backflow, where the momentum flux through the port reverses.

    Parameters
    ----------
    Q : float, numpy.ndarray or casadi.SX/MX/DM
        Valve flow [m^3/s], positive forward.
    rho : float
        Oil density [kg/m^3].
    A_port : float
        Port area [m^2].

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        Steady flow force [N], with the sign of ``Q``.

    References
    ----------
    Eq. (18) of the seed paper.
    """
    return rho * Q * bk.fabs(Q) / A_port  # Eq. (18)


def transient_flow_force(dQdt, rho, L):
    """Transient flow force, Eq. (19): ``F = -rho L dQ/dt`` [N], ``L`` the damping length.

    Parameters
    ----------
    dQdt : float, numpy.ndarray or casadi.SX/MX/DM
        Rate of change of the valve flow [m^3/s^2].
    rho : float
        Oil density [kg/m^3].
    L : float or casadi.SX/MX
        Damping length [m].

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        Transient flow force [N].

    References
    ----------
    Eq. (19) of the seed paper.
    """
    return -rho * L * dQdt  # Eq. (19)


def net_force(F_pressure, F_spring, F_contact, F_stiction, F_steady, F_transient):
    """Net force on the disc, Eq. (20) with the steady flow force of Eq. (18) added.

    Eq. (20) as printed omits ``F_steady`` although Eq. (18) defines it; the terms that are switched
    off in the model are passed as zero.

    Parameters
    ----------
    F_pressure : float, numpy.ndarray or casadi.SX/MX/DM
        Pressure force, Eq. (13) [N].
    F_spring : float, numpy.ndarray or casadi.SX/MX/DM
        Spring force, Eq. (14) [N].
    F_contact : float, numpy.ndarray or casadi.SX/MX/DM
        Seat and stop contact force, Eq. (15) [N].
    F_stiction : float, numpy.ndarray or casadi.SX/MX/DM
        Stiction force, Eq. (16) [N].
    F_steady : float, numpy.ndarray or casadi.SX/MX/DM
        Steady flow force, Eq. (18) [N].
    F_transient : float, numpy.ndarray or casadi.SX/MX/DM
        Transient flow force, Eq. (19) [N].

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        Net force on the disc [N], positive opening.

    References
    ----------
    Eqs. (18) and (20) of the seed paper.
    """
    return F_pressure + F_spring + F_contact + F_stiction + F_steady + F_transient  # Eq. (20)


def curtain_area(x, d_port):
    """Valve orifice area, Eq. (22) corrected to the curtain area ``A_o = pi d_port max(x, 0)`` [m^2].

    Eq. (22) prints ``pi d_port^2 x``, which is a volume; the curtain (cylinder side) area is what
    gives Eq. (26)'s perimeter ``2 pi d_port`` the hydraulic diameter ``2 x``.

    Parameters
    ----------
    x : float, numpy.ndarray or casadi.SX/MX/DM
        Disc lift [m]; a compressed seat (``x < 0``) gives zero area.
    d_port : float
        Port diameter [m].

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        Orifice area [m^2], shape of ``x``.

    References
    ----------
    Eqs. (22) (corrected) and (26) of the seed paper.
    """
    return math.pi * d_port * bk.fmax(x, 0.0)  # Eq. (22), corrected


def valve_flow(Q_orifice, v, A_valve):
    """Valve flow, Eqs. (23)-(24): orifice flow plus the displacement of the disc, ``Q_o + A_valve v``.

    For the inlet valve the flow into the cylinder is positive, for the delivery valve the flow out
    of it; ``Q_orifice`` comes from :func:`checkvalve.physics.orifice.wu_orifice_flow` with the
    curtain area and the pressure drop in the valve's opening direction.

    Parameters
    ----------
    Q_orifice : float, numpy.ndarray or casadi.SX/MX/DM
        Orifice flow through the curtain area [m^3/s].
    v : float, numpy.ndarray or casadi.SX/MX/DM
        Disc velocity [m/s].
    A_valve : float
        Disc face area [m^2].

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        Valve flow [m^3/s].

    References
    ----------
    Eqs. (23)-(24) of the seed paper.
    """
    return Q_orifice + A_valve * v  # Eqs. (23), (24)
