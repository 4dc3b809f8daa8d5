"""Laser triangulation through air, an acrylic (PMMA) window and oil: Eqs. (29)-(30) and (32)-(41).

Legend ("length" is any one consistent length unit: the parameter set uses mm):

=========  ===========================================================  ========
symbol     meaning                                                      unit
=========  ===========================================================  ========
C1, C2     geometric constants of the LTS (C2 is the emitter-detector   length
           baseline, C1 the offset of the reference plane)
L_s        standoff length                                              length
n_a, n_p,  refractive indices of air, PMMA (the window), oil            1
n_o
t_a        air gap between sensor and window (or sample)                length
t_p        window (PMMA) thickness                                      length
t_m        sample thickness (refractive-index experiment, Eq. 30)       length
t_o        oil gap between window and disc at the reference position    length
x_act      actual change of position of the disc (the oil gap grows)    length
x_app      apparent change of position seen by the sensor               length
dV         sensor voltage change from the reference position            V
C_app      apparent (in-air) scale factor of the sensor, Eq. (40)       length/V
C_act      actual scale factor through window and oil, Eq. (41)         length/V
theta_*    ray angles from the sensor axis: a air, p PMMA, o oil;       rad
           1 the reference ray, 2 the ray after the disc moved
=========  ===========================================================  ========

Every function evaluates on floats, numpy arrays (broadcasting) and CasADi symbols. Geometry with no
physical solution gives NaN here (the arcsine of a number above 1, a square root of a negative
number); :func:`optics_problem` names the input that makes it impossible, for error messages.
"""

from __future__ import annotations

from checkvalve.physics import backend as bk

__all__ = [
    "laser_angle",
    "refractive_index",
    "refracted_sine",
    "oil_gap",
    "ray_lateral_offset",
    "displaced_ray_sine",
    "apparent_displacement",
    "apparent_scale_factor_voltage",
    "actual_displacement",
    "actual_position",
    "optics_problem",
    "RAY_NEWTON_STEPS",
]

#: Newton steps for Eq. (38); the map is monotonic and nearly linear, five reach machine precision
RAY_NEWTON_STEPS = 8


def laser_angle(C1, C2, L_s):
    """Laser angle, Eq. (29) (and Eq. 36 for the reference ray): ``theta_a = atan(C2 / (C1 + L_s))``.

    Parameters
    ----------
    C1, C2, L_s : float, numpy.ndarray or casadi.SX/MX/DM
        The LTS geometry (module legend).

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        Angle of the ray from the sensor axis in air, ``theta_a`` [rad].

    References
    ----------
    Eqs. (29) and (36) of the seed paper.
    """
    return bk.atan(C2 / (C1 + L_s))  # Eq. (29)


def refractive_index(C1, C2, L_s, n_a, t_a, t_m):
    """Refractive index of a sample from the measured geometry, Eq. (30).

    ``n_m = n_a sin(theta_a) sqrt([t_m / (C2 - (C1 + t_a) tan(theta_a))]^2 + 1)``: the ray crosses the
    air gap ``t_a`` at ``theta_a`` and the sample of thickness ``t_m`` at the refracted angle whose
    tangent is the remaining lateral offset over ``t_m``; Snell's law gives ``n_m``.

    Parameters
    ----------
    C1, C2, L_s, n_a, t_a, t_m : float, numpy.ndarray or casadi.SX/MX/DM
        The LTS geometry, the index of air, the air gap to the sample and the sample's
        thickness (module legend).

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        Refractive index of the sample ``n_m`` [1]; NaN where the geometry has no solution
        (see :func:`optics_problem`).

    References
    ----------
    Eq. (30) of the seed paper.
    """
    theta = laser_angle(C1, C2, L_s)
    remaining = C2 - (C1 + t_a) * bk.tan(theta)
    return n_a * bk.sin(theta) * bk.sqrt((t_m / remaining) ** 2 + 1.0)  # Eq. (30)


def refracted_sine(sin_in, n_in, n_out):
    """Snell's law, Eqs. (32)-(35): ``sin(theta_out) = n_in / n_out sin(theta_in)``.

    Parameters
    ----------
    sin_in : float, numpy.ndarray or casadi.SX/MX/DM
        Sine of the angle of incidence [1].
    n_in : float, numpy.ndarray or casadi.SX/MX/DM
        Refractive index of the medium the ray leaves [1].
    n_out : float, numpy.ndarray or casadi.SX/MX/DM
        Refractive index of the medium the ray enters [1].

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        Sine of the refracted angle [1]; above 1 means total internal reflection.

    References
    ----------
    Eqs. (32)-(35) of the seed paper.
    """
    return n_in / n_out * sin_in  # Eqs. (32)-(35)


def _tan_from_sine(s):
    return s / bk.sqrt(1.0 - s * s)


def ray_lateral_offset(sin_a, C1, t_a, t_p, oil, n_a, n_p, n_o):
    """Lateral travel of a ray through air, PMMA and ``oil`` thickness of oil, Eqs. (37)-(38) left side.

    ``(C1 + t_a) tan(theta_a) + t_p tan(theta_p) + oil tan(theta_o)`` with the angles from Snell's law.

    Parameters
    ----------
    sin_a : float, numpy.ndarray or casadi.SX/MX/DM
        Sine of the ray's angle in air [1].
    C1, t_a, t_p : float, numpy.ndarray or casadi.SX/MX/DM
        The LTS offset, the air gap and the window thickness (module legend).
    oil : float, numpy.ndarray or casadi.SX/MX/DM
        Oil thickness crossed by the ray [length].
    n_a, n_p, n_o : float, numpy.ndarray or casadi.SX/MX/DM
        The refractive indices (module legend).

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        Lateral offset of the ray where it meets the disc [length]. All lengths are in one consistent
        unit (the parameter set uses mm); arrays broadcast.

    References
    ----------
    Eqs. (32)-(35), (37) and (38) of the seed paper.
    """
    sin_p = refracted_sine(sin_a, n_a, n_p)  # Eq. (32) / (34)
    sin_o = refracted_sine(sin_p, n_p, n_o)  # Eq. (33) / (35)
    return (C1 + t_a) * _tan_from_sine(sin_a) + t_p * _tan_from_sine(sin_p) + oil * _tan_from_sine(sin_o)


def oil_gap(C1, C2, L_s, n_a, n_p, n_o, t_a, t_p):
    """Oil gap ``t_o`` at the reference position, from Eq. (37) for the reference ray (Eq. 36).

    ``t_o = (C2 - (C1 + t_a) tan(theta_a1) - t_p tan(theta_p1)) / tan(theta_o1)``.

    Parameters
    ----------
    C1, C2, L_s, n_a, n_p, n_o, t_a, t_p : float, numpy.ndarray or casadi.SX/MX/DM
        The LTS geometry and the refractive indices (module legend).

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        Reference oil gap ``t_o`` [length]; not positive where the ray never reaches the oil.

    References
    ----------
    Eqs. (32), (33), (36) and (37) of the seed paper.
    """
    sin_a1 = bk.sin(laser_angle(C1, C2, L_s))  # Eq. (36)
    sin_p1 = refracted_sine(sin_a1, n_a, n_p)  # Eq. (32)
    sin_o1 = refracted_sine(sin_p1, n_p, n_o)  # Eq. (33)
    dry = (C1 + t_a) * _tan_from_sine(sin_a1) + t_p * _tan_from_sine(sin_p1)
    return (C2 - dry) / _tan_from_sine(sin_o1)  # Eq. (37)


def displaced_ray_sine(x_act, C1, C2, L_s, n_a, n_p, n_o, t_a, t_p, steps=RAY_NEWTON_STEPS):
    """``sin(theta_a2)`` of the ray that meets the disc moved by ``x_act``: Eq. (38) solved by Newton.

    The oil gap ``t_o`` is re-solved from Eq. (37) for the given inputs. The lateral offset increases
    strictly with the angle, so Newton's method from the reference ray converges monotonically.

    Parameters
    ----------
    x_act : float, numpy.ndarray or casadi.SX/MX/DM
        Actual displacement of the disc from the reference position [length], any shape.
    C1, C2, L_s, n_a, n_p, n_o, t_a, t_p : float, numpy.ndarray or casadi.SX/MX/DM
        The LTS geometry and the refractive indices (module legend).
    steps : int, optional
        Number of unrolled Newton steps (default :data:`RAY_NEWTON_STEPS`).

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        ``sin(theta_a2)`` [1], shape of ``x_act`` broadcast with the geometry.

    References
    ----------
    Eqs. (37) and (38) of the seed paper.
    """
    t_o = oil_gap(C1, C2, L_s, n_a, n_p, n_o, t_a, t_p)
    s = bk.sin(laser_angle(C1, C2, L_s)) + 0.0 * x_act
    k_p, k_o = n_a / n_p, n_a / n_o
    oil = t_o + x_act
    for _ in range(steps):
        g = ray_lateral_offset(s, C1, t_a, t_p, oil, n_a, n_p, n_o) - C2  # Eq. (38)
        sp, so = k_p * s, k_o * s
        dg = (C1 + t_a) / (1 - s * s) ** 1.5 + t_p * k_p / (1 - sp * sp) ** 1.5 + oil * k_o / (1 - so * so) ** 1.5
        s = s - g / dg
    return s


def apparent_displacement(sin_a2, C1, C2, L_s):
    """Apparent change of position seen by the sensor, Eq. (39): ``C2 (1/tan(theta_a2) - 1/tan(theta_a1))``.

    Parameters
    ----------
    sin_a2 : float, numpy.ndarray or casadi.SX/MX/DM
        Sine of the displaced ray's angle in air [1] (:func:`displaced_ray_sine`).
    C1, C2, L_s : float, numpy.ndarray or casadi.SX/MX/DM
        The LTS geometry (module legend).

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        Apparent displacement ``x_app`` [length].

    References
    ----------
    Eqs. (36) and (39) of the seed paper.
    """
    tan_a1 = C2 / (C1 + L_s)  # Eq. (36)
    return C2 * (1.0 / _tan_from_sine(sin_a2) - 1.0 / tan_a1)  # Eq. (39)


def apparent_scale_factor_voltage(x_app, C_app):
    """Sensor voltage change from the apparent displacement, Eq. (40): ``dV = x_app / C_app``.

    Parameters
    ----------
    x_app : float, numpy.ndarray or casadi.SX/MX/DM
        Apparent displacement [length].
    C_app : float, numpy.ndarray or casadi.SX/MX/DM
        Apparent (in-air) scale factor of the sensor [length/V].

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        Voltage change ``dV`` [V].

    References
    ----------
    Eq. (40) of the seed paper.
    """
    return x_app / C_app  # Eq. (40)


def actual_displacement(dV, C1, C2, L_s, n_a, n_p, n_o, t_a, t_p, C_app):
    """The exact inverse of Eqs. (38)-(40): the actual displacement for a voltage change ``dV``.

    ``x_app = C_app dV`` (Eq. 40) gives ``tan(theta_a2)`` (Eq. 39), Snell's law the other angles, and
    Eq. (38) the oil gap, minus the reference gap ``t_o`` (Eq. 37). Closed form, no iteration.

    Parameters
    ----------
    dV : float, numpy.ndarray or casadi.SX/MX/DM
        Sensor voltage change from the reference position [V], any shape.
    C1, C2, L_s, n_a, n_p, n_o, t_a, t_p, C_app : float, numpy.ndarray or casadi.SX/MX/DM
        The LTS geometry, the refractive indices and the apparent scale factor (module
        legend).

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        Actual disc displacement ``x_act`` [length], shape of ``dV`` broadcast with the geometry.

    References
    ----------
    Eqs. (34), (35) and (37)-(40) of the seed paper.
    """
    tan_a1 = C2 / (C1 + L_s)
    tan_a2 = 1.0 / (C_app * dV / C2 + 1.0 / tan_a1)  # Eqs. (39)-(40)
    sin_a2 = tan_a2 / bk.sqrt(1.0 + tan_a2 * tan_a2)
    sin_p2 = refracted_sine(sin_a2, n_a, n_p)  # Eq. (34)
    sin_o2 = refracted_sine(sin_p2, n_p, n_o)  # Eq. (35)
    oil = (C2 - (C1 + t_a) * tan_a2 - t_p * _tan_from_sine(sin_p2)) / _tan_from_sine(sin_o2)  # Eq. (38)
    return oil - oil_gap(C1, C2, L_s, n_a, n_p, n_o, t_a, t_p)


def actual_position(dV, C_act):
    """Disc position from the LTS voltage with the actual scale factor, Eq. (41): ``x_act = C_act dV``.

    Parameters
    ----------
    dV : float, numpy.ndarray or casadi.SX/MX/DM
        Sensor voltage change from the seated position [V].
    C_act : float, numpy.ndarray or casadi.SX/MX/DM
        Actual scale factor through window and oil [length/V].

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        Disc position ``x_act`` [length].

    References
    ----------
    Eq. (41) of the seed paper.
    """
    return C_act * dV  # Eq. (41)


def optics_problem(C1, C2, L_s, n_a, t_a, t_p=0.0, n_p=None, n_o=None, t_m=None) -> str | None:
    """Why this (float) geometry has no physical solution, or None. For error messages.

    Checks, in the order the ray meets them: the laser angle (Eq. 29), the ray reaching the sample
    or window before it has used up its lateral offset C2 (Eq. 30 / 37), total internal reflection
    at each interface (the arcsine argument of Eqs. 32-35 above 1), and a positive oil gap (Eq. 37).

    Parameters
    ----------
    C1, C2, L_s, n_a, t_a : float
        The LTS geometry and the index of air (module legend).
    t_p : float, optional
        Window thickness [length]; 0 for the refractive-index experiment.
    n_p : float or None, optional
        Refractive index of the window; None checks only the Eq. (30) geometry.
    n_o : float or None, optional
        Refractive index of the oil; needed when ``n_p`` is given.
    t_m : float or None, optional
        Sample thickness of the refractive-index experiment [length], checked positive when given.

    Returns
    -------
    str or None
        A sentence naming the offending input and equation, or None when the geometry is feasible.

    References
    ----------
    Eqs. (29), (30), (32)-(35) and (37) of the seed paper.
    """
    if not C1 + L_s > 0 or not C2 > 0:
        return f"C1 + L_s = {C1 + L_s:g} and C2 = {C2:g} must be positive (Eq. 29)"
    tan_a = C2 / (C1 + L_s)
    sin_a = tan_a / (1 + tan_a * tan_a) ** 0.5
    if not C2 - (C1 + t_a) * tan_a > 0:
        return (
            f"the air gap t_a = {t_a:g} is too long: the ray of Eq. 30 crosses its whole lateral offset "
            f"C2 = {C2:g} in air ((C1 + t_a) tan(theta_a) = {(C1 + t_a) * tan_a:g}) and never reaches the sample"
        )
    if t_m is not None and not t_m > 0:
        return f"the sample thickness t_m = {t_m:g} must be positive (Eq. 30)"
    if n_p is None:
        return None
    for name, n_out, n_in_sin in (("PMMA", n_p, n_a * sin_a), ("oil", n_o, n_a * sin_a)):
        if not n_out > n_in_sin:
            return (
                f"total internal reflection entering the {name}: n = {n_out:g} is below n_a sin(theta_a) = "
                f"{n_in_sin:g}, so the arcsine argument of Eqs. 32-35 exceeds 1"
            )
    t_o = oil_gap(C1, C2, L_s, n_a, n_p, n_o, t_a, t_p)
    if not t_o > 0:
        return (
            f"the oil gap solved from Eq. 37 is {t_o:g} <= 0: the air gap t_a = {t_a:g} and the window "
            f"t_p = {t_p:g} use up the ray's lateral offset C2 = {C2:g} before it reaches the oil"
        )
    return None
