"""Crank angle and top dead centre from the piston position (LVDT), by fitting Eq. (3)'s kinematics.

The piston travel ``s(t) = s_0 + r (1 - cos theta) + l - sqrt(l^2 - r^2 sin^2 theta)`` with
``theta = omega t + phi`` is fitted to the measured position for the speed ``omega``, the phase ``phi``
and the LVDT zero ``s_0`` (crank radius and rod length from the parameter set), with the least-squares
engine. The starting speed comes from the file's ``pump_speed_rpm`` (or the spectrum), the phase from
the first minimum of the position; a phase of zero then means top dead centre at ``t = 0``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from checkvalve.errors import DatasetError
from checkvalve.estimation.least_squares import fit_curve
from checkvalve.physics.kinematics import cylinder_volume_rate, piston_displacement

__all__ = ["CrankFit", "fit_crank"]


@dataclass(frozen=True)
class CrankFit:
    """Speed, phase and residual of the crank fit; ``angle(t)`` gives the crank angle from TDC.

    Parameters
    ----------
    omega : float
        Crank speed [rad/s].
    phase : float
        Crank angle at ``t = 0`` [rad], in ``[0, 2 pi)``.
    offset : float
        LVDT reading at top dead centre [m] (``s_0``).
    residual_rms : float
        Root mean square of the fit's residuals [m].
    omega_stderr : float
        Standard error of ``omega`` [rad/s].
    """

    omega: float  # rad/s
    phase: float  # rad, crank angle at t = 0, in [0, 2 pi)
    offset: float  # m, LVDT reading at TDC
    residual_rms: float  # m
    omega_stderr: float

    @property
    def rpm(self) -> float:
        """Crank speed [rpm], ``60 omega / (2 pi)``."""
        return self.omega * 60.0 / (2.0 * math.pi)

    @property
    def period(self) -> float:
        """One revolution [s], ``2 pi / omega``."""
        return 2.0 * math.pi / self.omega

    def angle(self, t) -> np.ndarray:
        """Crank angle from top dead centre [rad], unwrapped (grows by 2 pi per revolution).

        Parameters
        ----------
        t : float or array_like
            Times [s], on the record's time axis.

        Returns
        -------
        numpy.ndarray
            ``omega t + phase`` [rad], of the shape of ``t``.
        """
        return self.omega * np.asarray(t) + self.phase

    def tdc_times(self, t0: float, t1: float) -> np.ndarray:
        """Times of top dead centre within [t0, t1].

        Parameters
        ----------
        t0, t1 : float
            The interval [s], ``t0 <= t1``.

        Returns
        -------
        numpy.ndarray
            The times [s] where the crank angle is a whole number of revolutions, increasing (empty if
            none lies in the interval).
        """
        k0 = math.ceil((self.omega * t0 + self.phase) / (2 * math.pi) - 1e-12)
        k1 = math.floor((self.omega * t1 + self.phase) / (2 * math.pi) + 1e-12)
        return (2 * math.pi * np.arange(k0, k1 + 1) - self.phase) / self.omega


def fit_crank(time: np.ndarray, piston: np.ndarray, r: float, l: float, rpm_hint: float | None, where: str) -> CrankFit:
    """Fit the crank kinematics to a piston-position record (see the module docstring).

    Parameters
    ----------
    time : numpy.ndarray
        Sample times [s], shape ``(n,)``, evenly sampled if ``rpm_hint`` is not given (the spectrum).
    piston : numpy.ndarray
        Piston position [m] (LVDT), shape ``(n,)``, finite.
    r : float
        Crank radius [m].
    l : float
        Connecting-rod length [m].
    rpm_hint : float or None
        Starting speed [rpm] (the file's ``pump_speed_rpm``); None or not positive: the dominant
        frequency of the record.
    where : str
        The file, for messages.

    Returns
    -------
    CrankFit
        Speed [rad/s], phase at ``t = 0`` [rad], LVDT zero [m], residual RMS [m] and the speed's
        standard error.

    Raises
    ------
    checkvalve.errors.DatasetError
        If the record spans less than the crank radius (not a piston stroke), or the fit does not
        converge.

    References
    ----------
    Eq. (3) of the seed paper: the piston travel ``s(theta)`` fitted.
    """
    t = np.asarray(time, dtype=float)
    s = np.asarray(piston, dtype=float)
    if np.ptp(s) < r:  # the stroke is 2 r
        raise DatasetError(
            f"{where}: piston_position spans {np.ptp(s) * 1e3:.3g} mm, less than the crank radius "
            f"{r * 1e3:.3g} mm: it is not a piston stroke (check the channel and its units)"
        )
    if rpm_hint is not None and math.isfinite(rpm_hint) and rpm_hint > 0:
        omega0 = rpm_hint * 2 * math.pi / 60.0
    else:  # dominant frequency of the record
        spectrum = np.abs(np.fft.rfft(s - s.mean()))
        freqs = np.fft.rfftfreq(s.size, t[1] - t[0])
        omega0 = 2 * math.pi * freqs[1 + np.argmax(spectrum[1:])]
    first = t < t[0] + 2 * math.pi / omega0
    t_min = t[first][np.argmin(s[first])]
    phi0 = (-omega0 * t_min) % (2 * math.pi)
    t_ref = t[0]

    def model(tt, p):
        return p[2] + piston_displacement(p[0] * (tt - t_ref) + p[1], r, l)

    def jacobian(tt, p):  # ds/dtheta is Eq. (4)'s volume rate per unit piston area and speed
        slope = cylinder_volume_rate(p[0] * (tt - t_ref) + p[1], 1.0, 1.0, r, l)
        return np.column_stack([slope * (tt - t_ref), slope, np.ones_like(tt)])

    fit = fit_curve(
        model,
        t,
        s,
        [omega0, (phi0 + omega0 * t_ref) % (2 * math.pi), s.min()],
        names=("omega", "phase", "offset"),
        model_jacobian=jacobian,
    )
    if not fit.success:
        raise DatasetError(f"{where}: the crank kinematics could not be fitted to piston_position ({fit.message})")
    omega, phase, offset = fit.values
    phase_at_zero = (phase - omega * t_ref) % (2 * math.pi)
    rms = float(np.sqrt(np.mean(fit.residuals**2)))
    return CrankFit(float(omega), float(phase_at_zero), float(offset), rms, float(fit.stderr[0]))
