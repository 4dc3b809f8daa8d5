"""The cyclic steady state, found directly by Newton-Picard shooting on the one-revolution map.

Why not integrate to steady state: the accumulator and the orifice form a slow mode with a time
constant of about a minute (the one-revolution multiplier of the load pressure is about 0.9985),
so a transient run needs thousands of revolutions. The other states (cylinder pressure, disc
positions and velocities) forget their initial values within one revolution (multipliers below
1e-3). Newton-Picard exploits that split:

- unknowns: the state at top dead centre ``z`` and, when the condition fixes a target mean load
  pressure, ``theta = ln (Cd A)_vo``;
- equations: ``Phi(z, theta) - z = 0`` (the state repeats after one revolution) and
  ``mean P_load - target = 0``;
- the Jacobian is taken exactly (CasADi forward sensitivities of the CVODES solution) along the slow
  directions only, ``m = dPhi/dP_load(0)`` and ``dPhi/dtheta``, and neglected along the fast ones,
  whose columns are below 1e-3. The Newton step then reduces to a 2x2 (or 1x1) solve for the
  change of ``P_load(0)`` and ``theta``, and the fast states follow by Picard iteration:
  ``z_new = Phi + m dP_load + dPhi/dtheta dtheta``. Convergence is linear with the rate of the
  neglected multipliers (about 1e-3 per iteration), so three or four revolutions suffice.

The Jacobian is reused while the residual falls by at least :data:`_REFRESH_RATIO` per iteration
and recomputed otherwise. A nearby problem (a Monte Carlo draw about a nominal solution) may start
from the nominal's Jacobian (``jacobian_guess``): the slow multipliers change little with the
parameters, the same test recomputes it when they do, and the converged state meets the same
tolerances; a sensitivity solve costs about as much as three revolutions.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from checkvalve.errors import ParameterError
from checkvalve.model import STATE_SCALE
from checkvalve.parameters import OperatingCondition, ParameterSet
from checkvalve.physics.kinematics import circle_area, displaced_volume
from checkvalve.simulation.integrate import RevolutionIntegrator

__all__ = ["PeriodicSolution", "cyclic_steady_state", "initial_guess", "slow_jacobian"]

log = logging.getLogger(__name__)

_P_LOAD = 1  # index of the load pressure in the state
_MEAN_P_LOAD = 4  # index of the integral of P_load among the quadratures
_REFRESH_RATIO = 0.2
_MAX_THETA_STEP = 0.5  # largest change of ln (Cd A)_vo in one iteration
_GUESS_EFFICIENCY = 0.8  # volumetric efficiency assumed for the initial guess


@dataclass(frozen=True)
class PeriodicSolution:
    """The periodic state at top dead centre and how it was found."""

    z0: np.ndarray
    vo_area: float
    converged: bool
    iterations: int
    sensitivity_evaluations: int
    #: per iteration, the residual normalised by the tolerances (converged below 1): the larger of
    #: (one-revolution mismatch or target error) / periodic_tol and slow correction / slow_tol
    history: tuple[float, ...]
    #: the last one-revolution mismatch, scaled (1e-6 = 1 Pa, 1 nm, 1 um/s)
    mismatch: float
    #: the last Newton correction of the slow unknowns (P_load(0) in MPa, ln (Cd A)_vo)
    slow_correction: float
    #: mean load pressure over the periodic revolution minus its target [Pa] (None without target)
    load_pressure_error: float | None
    wall_time: float


def initial_guess(pset: ParameterSet, condition: OperatingCondition) -> tuple[np.ndarray, float]:
    """A state at top dead centre and a ``(Cd A)_vo`` to start from.

    The mean delivered flow is taken as 80 % of the displacement times the speed; Eqs. (9)-(10) then
    give the load pressure for a fixed ``(Cd A)_vo``, or the ``(Cd A)_vo`` for a target pressure.
    Both valves start seated and at rest, the cylinder at the load pressure.

    Parameters
    ----------
    pset : ParameterSet
        The parameter set (SI).
    condition : OperatingCondition
        The operating condition; its ``load_pressure_mean`` or ``vo_area`` decides which is derived.

    Returns
    -------
    z0 : numpy.ndarray
        State at top dead centre, shape (6,), SI.
    vo_area : float
        ``(Cd A)_vo`` [m^2].

    Raises
    ------
    ParameterError
        If the target mean load pressure is below what the meter and filter alone give at the expected
        flow.

    References
    ----------
    Eqs. (8)-(10) of the seed paper.
    """
    c = pset.circuit
    rho = pset.fluid.rho
    A_piston = circle_area(pset.pump.d_piston)
    Q = _GUESS_EFFICIENCY * displaced_volume(A_piston, pset.pump.crank_radius) * condition.speed / (2 * math.pi)
    if condition.load_pressure_mean is not None:
        P_load = condition.load_pressure_mean
        resistance = (P_load - c.P_tank) / (Q * Q)  # Eq. (9)
        vo_part = resistance - c.C_meter - c.C_filter
        if not vo_part > 0:
            floor = c.P_tank + (c.C_meter + c.C_filter) * Q * Q
            raise ParameterError(
                f"condition {condition.name!r}: a mean load pressure of {P_load / 1e6:.4g} MPa cannot be "
                f"reached: at the expected flow the meter and filter alone give {floor / 1e6:.4g} MPa"
            )
        vo_area = math.sqrt(rho / (2.0 * vo_part))  # Eq. (8)
    else:
        vo_area = condition.vo_area
        P_load = c.P_tank + (rho / (2 * vo_area**2) + c.C_meter + c.C_filter) * Q * Q  # Eqs. (9)-(10)
    return np.array([P_load, P_load, 0.0, 0.0, 0.0, 0.0]), vo_area


def slow_jacobian(integrator: RevolutionIntegrator, condition: OperatingCondition, p: np.ndarray, z: np.ndarray):
    """The Jacobian :func:`cyclic_steady_state` iterates with: one revolution from ``z`` along ``P_load(0)``
    (and ``ln (Cd A)_vo`` when ``condition`` sets a target load pressure).

    Parameters
    ----------
    integrator : RevolutionIntegrator
        The revolution integrator of the model.
    condition : OperatingCondition
        The operating condition (whether it fixes a target mean load pressure).
    p : numpy.ndarray
        The parameter vector, shape (n_p,), its ``condition.vo_area`` entry the ``(Cd A)_vo`` [m^2] at ``z``.
    z : numpy.ndarray
        State at top dead centre, shape (6,), SI.

    Returns
    -------
    numpy.ndarray
        Shape (12, 1) or (12, 2): see :meth:`RevolutionIntegrator.sensitivity`.
    """
    return integrator.sensitivity(z, p, (_P_LOAD,), condition.load_pressure_mean is not None)


def cyclic_steady_state(
    integrator: RevolutionIntegrator,
    pset: ParameterSet,
    condition: OperatingCondition,
    p: np.ndarray,
    z_guess: np.ndarray | None = None,
    vo_guess: float | None = None,
    progress: Callable[[int, float], None] | None = None,
    jacobian_guess: np.ndarray | None = None,
) -> PeriodicSolution:
    """Solve for the periodic state at top dead centre (and ``(Cd A)_vo`` for a target pressure).

    Parameters
    ----------
    integrator : RevolutionIntegrator
        The revolution integrator of the model.
    pset : ParameterSet
        The parameter set, for the initial guess.
    condition : OperatingCondition
        The operating condition; a ``load_pressure_mean`` makes ``(Cd A)_vo`` an unknown.
    p : numpy.ndarray
        The parameter vector, shape (n_p,) (its ``condition.vo_area`` entry is the start value when
        solving for it).
    z_guess : numpy.ndarray or None, optional
        Start state, shape (6,), SI; default :func:`initial_guess` (pass a nominal solution to
        warm-start a nearby problem).
    vo_guess : float or None, optional
        Start ``(Cd A)_vo`` [m^2]; default :func:`initial_guess`.
    progress : callable or None, optional
        Called as ``progress(iteration, residual)`` after each revolution.
    jacobian_guess : numpy.ndarray or None, optional
        The slow-direction Jacobian of a nearby problem with the same condition (:func:`slow_jacobian`), used until the
        residual stops falling by :data:`_REFRESH_RATIO` per iteration; default: computed at the start.

    Returns
    -------
    PeriodicSolution
        The state at top dead centre and the iteration's record, with ``converged=False`` if
        ``max_newton_iterations`` ran out.

    Raises
    ------
    SolverError
        If CVODES fails on a revolution.
    ParameterError
        If the initial guess cannot reach the target load pressure.
    """
    settings = integrator.settings
    start = time.perf_counter()
    target = condition.load_pressure_mean
    guess_z, guess_vo = initial_guess(pset, condition)
    z = np.array(z_guess if z_guess is not None else guess_z, dtype=float)
    theta = math.log(vo_guess if vo_guess is not None else guess_vo)
    period = condition.period
    vo_index = integrator.model.parameter_names.index("condition.vo_area")

    def params(th: float) -> np.ndarray:
        q = p.copy()
        q[vo_index] = math.exp(th)
        return q

    history: list[float] = []
    jac = jacobian_guess
    columns = 1 + int(target is not None)
    if jac is not None and np.shape(jac) != (12, columns):
        raise ValueError(f"jacobian_guess has shape {np.shape(jac)}; this condition needs (12, {columns})")
    n_sens = 0
    converged = False
    g = None
    for _ in range(settings.max_newton_iterations):
        zf, q = integrator.end_state(z, params(theta))
        r = (zf - z) / STATE_SCALE
        g = (q[_MEAN_P_LOAD] / period - target) / 1e6 if target is not None else 0.0
        if jac is None or (len(history) > 1 and history[-1] > _REFRESH_RATIO * history[-2] and history[-1] > 1.0):
            jac = slow_jacobian(integrator, condition, params(theta), z)
            n_sens += 1
        m = jac[:6, 0]
        if target is None:
            d_pload, d_theta = r[_P_LOAD] / (1.0 - m[_P_LOAD]), 0.0
            step = m * d_pload
        else:
            phi_theta = jac[:6, 1]
            g_p, g_theta = jac[6 + _MEAN_P_LOAD, :] / period / 1e6
            A = np.array([[1.0 - m[_P_LOAD], -phi_theta[_P_LOAD]], [g_p, g_theta]])
            d_pload, d_theta = np.linalg.solve(A, [r[_P_LOAD], -g])
            d_theta = float(np.clip(d_theta, -_MAX_THETA_STEP, _MAX_THETA_STEP))
            step = m * d_pload + phi_theta * d_theta
        # Converged when the state repeats and the target holds to periodic_tol, and the Newton
        # correction of the slow unknowns (the estimated distance to the periodic solution, which is
        # the one-revolution mismatch amplified by 1 / (1 - m), about 700) is below slow_tol.
        mismatch = float(max(np.max(np.abs(r)), abs(g)))
        slow = float(max(abs(d_pload), abs(d_theta)))
        residual = max(mismatch / settings.periodic_tol, slow / settings.slow_tol)
        history.append(residual)
        if progress is not None:
            progress(len(history), residual)
        log.debug("periodic iteration %d: residual %.3g", len(history), residual)
        if residual < 1.0:
            converged = True
            break
        z = zf + step * STATE_SCALE
        theta += d_theta

    return PeriodicSolution(
        z0=z,
        vo_area=math.exp(theta),
        converged=converged,
        iterations=len(history),
        sensitivity_evaluations=n_sens,
        history=tuple(history),
        mismatch=mismatch,
        slow_correction=slow,
        load_pressure_error=(g * 1e6 if target is not None else None),
        wall_time=time.perf_counter() - start,
    )
