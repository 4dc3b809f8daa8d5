"""Settings of the contact fit and its free parameters (their scales, keys, units and search bounds)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from checkvalve.choices import PHASES
from checkvalve.errors import ParameterError

__all__ = [
    "FreeParameter",
    "FREE_PARAMETERS",
    "DEFAULT_FREE",
    "PHASES",
    "LINEAR_UNIT",
    "ContactSettings",
    "theta_of",
    "value_of",
]


class FreeParameter(NamedTuple):
    """A free parameter of the contact fit.

    Parameters
    ----------
    scale : str
        ``"log"`` (searched in decades) or ``"linear"`` (in um / us, see :data:`LINEAR_UNIT`).
    key : str or None
        Its key in the parameter set (``{v}``: the valve), or None if it is not a parameter of the set.
    unit : str
        Its SI unit.
    lower, upper : float
        The default search bounds [SI].
    """

    scale: str
    key: str | None
    unit: str
    lower: float
    upper: float


#: the free parameters of the contact fit, by name
FREE_PARAMETERS: dict[str, FreeParameter] = {
    "k_seat": FreeParameter("log", "valve.{v}.k_seat", "N/m", 1e3, 1e12),
    "c_seat": FreeParameter("log", "valve.{v}.c_seat", "N*s/m", 1e-1, 1e6),
    "k_stop": FreeParameter("log", "valve.{v}.k_stop", "N/m", 1e3, 1e12),
    "c_stop": FreeParameter("log", "valve.{v}.c_stop", "N*s/m", 1e-1, 1e6),
    "x_preload": FreeParameter("log", "valve.x_preload", "m", 1e-4, 5e-2),
    "mass": FreeParameter("log", "valve.mass", "kg", 1e-4, 1e-1),
    "offset": FreeParameter("linear", None, "m", -2e-4, 2e-4),
    "delay": FreeParameter("linear", None, "s", -2e-4, 2e-4),
}
DEFAULT_FREE = ("k_seat", "c_seat", "k_stop", "c_stop")
LINEAR_UNIT = 1e-6  # offset in um, delay in us inside the NLP


@dataclass(frozen=True)
class ContactSettings:
    """Settings of the contact fit (see the package docstring of :mod:`checkvalve.estimation.contact`).

    Parameters
    ----------
    phases : str, optional
        Which samples are fitted: ``"firm"`` (default) windows of firm contact; ``"position"`` windows
        where the disc is measured at the seat or stop, whatever pushes it; ``"all"`` the whole record
        with Eq. (15)'s switches smoothed over ``contact_width``.
    contact_width : float, optional
        Width of the C1 blend of the contact switch for ``phases="all"`` [m].
    substeps : int, optional
        Radau IIA substeps per sample interval.
    margin_sigmas : float, optional
        A sample is in firm contact when pressure and spring push the disc in by more than this many
        standard deviations of the noise force (``sigma_dP`` times the valve area).
    position_sigma : float or None, optional
        Standard uncertainty of the measured position [m]; None: estimated from the data
        (:func:`~checkvalve.estimation.screening.noise_std`, at least 0.1 um).
    seating_sigma : float, optional
        Standard deviation of the per-window, load-proportional seating error [m] assumed where the data
        cannot measure it (a contact with one window, or ``seating_estimate`` false); 0: no seating term.
    seating_estimate : bool, optional
        For a contact with two or more windows, estimate the seating repeatability from the scatter of
        the windows instead of assuming ``seating_sigma``.
    pressure_sigma : float or None, optional
        Standard uncertainty of the pressure difference [Pa]; None: estimated from the data (at least
        300 Pa).
    velocity_sigma : float, optional
        Standard deviation of the prior on each window's first state [m/s]: on the disc's speed and on its
        distance from rest times the contact's angular frequency (package docstring, "The window's first
        state"); ``inf``: none (the start free, as before this prior).
    prior_decades : float, optional
        Standard deviation of the Gaussian prior on each log-scale free parameter [decades], centred on
        the parameter set.
    max_iter : int, optional
        IPOPT's iteration limit.
    warm_max_iter : int, optional
        IPOPT's iteration limit from a warm start (a profile point from its neighbour's solution and
        multipliers); a point not solved by then is solved again from a cold start (a forward simulation),
        which does better where the neighbour's solution lies in another basin
        (``benchmarks/bench_contact_ipopt.py``).
    warm_mu_init : float, optional
        IPOPT's initial barrier parameter from a warm start (a start near its solution needs no large one;
        1e-2, IPOPT's cold-start choice here, can lead a warm start away from it).
    ipopt_options : tuple of (str, object), optional
        Further IPOPT options for every solve, ``(name, value)`` without CasADi's ``ipopt.`` prefix (e.g.
        ``("linear_solver", "ma57")`` where HSL is installed); default MUMPS's QAMD fill-reducing ordering,
        which factors these block-banded KKT systems faster than its automatic choice
        (``benchmarks/bench_contact_ipopt.py``). ``max_iter``, ``tol``, ``mu_init`` and the output options
        are the fit's own (a :class:`~checkvalve.errors.ParameterError` here). A name IPOPT does not know, or a
        value it refuses, is a :class:`~checkvalve.errors.ParameterError` when the fit builds its solver.
    tol : float, optional
        IPOPT's convergence tolerance.
    revolutions : tuple of int or None, optional
        The complete revolutions used, 0-based; None: all.
    phase_average : bool, optional
        Average the revolutions at equal crank angle before fitting.
    min_window : int, optional
        The fewest samples a window of contact must have to be fitted.
    profile_step : float, optional
        Nominal step of the profile likelihoods [decades for log parameters, um / us for linear ones].
    profile_max_steps : int, optional
        The most profile points per side.
    level : float, optional
        Confidence level of the profile intervals (the threshold is the chi-square quantile with one
        degree of freedom, or Student's t quantile squared at an estimate's finite dof, scaled by the reduced
        chi-square if above one).
    mask_invalid : bool, optional
        Leave invalid samples (NaN: dropouts, saturation, DAQ gaps) and positions beyond the valve's
        travel out of the fit (a window ends at them); false: such a sample is an error.
    reject_outliers : bool, optional
        Leave isolated outliers (spikes) of the pressures and positions out of the fit.
    outlier_sigmas : float, optional
        Spike threshold in robust standard deviations
        (:func:`checkvalve.estimation.screening.isolated_spikes`).
    bounds : tuple of (str, float, float), optional
        ``(name, lower, upper)`` in SI: search bounds that replace the defaults of :data:`FREE_PARAMETERS`.
    """

    #: which samples are fitted: ``"firm"`` (default) windows of firm contact; ``"position"`` windows
    #: where the disc is measured at the seat or stop, whatever pushes it (transitions included);
    #: ``"all"`` the whole record with Eq. (15)'s switches smoothed over ``contact_width`` (the plain fit)
    phases: str = "firm"
    contact_width: float = 1e-7  # m, the C1 blend of the contact switch for phases="all"
    substeps: int = 2
    margin_sigmas: float = 3.0
    position_sigma: float | None = None  # m; default estimated from the data
    seating_sigma: float = 2e-6  # m: repeatability of the seated position under load (docstring); 0: none
    seating_estimate: bool = True  # from the windows' scatter where a contact has two or more windows
    pressure_sigma: float | None = None  # Pa, of the pressure difference; default estimated
    velocity_sigma: float = 0.1  # m/s: the prior on the disc's speed at a window's first sample
    prior_decades: float = 3.0
    max_iter: int = 500
    warm_max_iter: int = 50
    warm_mu_init: float = 1e-6
    ipopt_options: tuple[tuple[str, str | int | float], ...] = (("mumps_pivot_order", 6),)
    tol: float = 1e-8
    revolutions: tuple[int, ...] | None = None  # 0-based complete revolutions; default all
    phase_average: bool = False
    min_window: int = 4
    profile_step: float = 0.25  # decades (log parameters) or um / us (linear ones)
    profile_max_steps: int = 24
    level: float = 0.95
    #: leave invalid samples (NaN: dropouts, saturation, DAQ gaps) and positions beyond the valve's
    #: travel out of the fit (a window ends at them); false: such a sample is an error
    mask_invalid: bool = False
    #: leave isolated outliers (spikes) of the pressures and positions out of the fit
    reject_outliers: bool = True
    outlier_sigmas: float = 8.0  # robust standard deviations (checkvalve.estimation.screening.isolated_spikes)
    #: (name, lower, upper) in SI: bounds that replace the defaults of :data:`FREE_PARAMETERS`
    bounds: tuple[tuple[str, float, float], ...] = ()

    def __post_init__(self):
        """The IPOPT settings checked here, before any fit: a bad one would only fail inside CasADi (with IPOPT's
        option listing on stdout) at the first profile point, minutes into a fit."""
        if not (isinstance(self.warm_max_iter, int) and self.warm_max_iter >= 1):
            raise ParameterError(f"ContactSettings.warm_max_iter: {self.warm_max_iter!r}; expected a whole number >= 1")
        if not (isinstance(self.velocity_sigma, (int, float)) and self.velocity_sigma > 0):
            raise ParameterError(
                f"ContactSettings.velocity_sigma: {self.velocity_sigma!r}; expected a number > 0 [m/s] (inf: no prior)"
            )
        if not (isinstance(self.warm_mu_init, (int, float)) and self.warm_mu_init > 0):
            raise ParameterError(f"ContactSettings.warm_mu_init: {self.warm_mu_init!r}; expected a number > 0")
        pairs = self.ipopt_options
        if not (isinstance(pairs, tuple) and all(isinstance(o, tuple) and len(o) == 2 for o in pairs)):
            raise ParameterError(
                f"ContactSettings.ipopt_options: {pairs!r}; expected a tuple of (name, value) pairs, e.g. "
                "(('mumps_pivot_order', 6),)"
            )
        taken = sorted({str(n) for n, _ in pairs} & {"max_iter", "tol", "mu_init", "print_level", "sb"})
        if taken:
            raise ParameterError(
                f"ContactSettings.ipopt_options: {', '.join(taken)} set by other settings (max_iter, tol, "
                "warm_max_iter, warm_mu_init) or by the fit itself; give them there"
            )

    def bounds_of(self, name: str) -> tuple[float, float]:
        """The search bounds of free parameter ``name`` [SI].

        Parameters
        ----------
        name : str
            A key of :data:`FREE_PARAMETERS`.

        Returns
        -------
        tuple of float
            ``(lower, upper)`` [SI unit of the parameter]: from ``bounds`` if given there, else the defaults.

        Raises
        ------
        KeyError
            If ``name`` is not a free parameter.
        """
        given = {n: (lo, hi) for n, lo, hi in self.bounds}
        default = FREE_PARAMETERS[name]
        return given.get(name, (default.lower, default.upper))


def theta_of(name: str, value: float) -> float:
    """The NLP coordinate of free parameter ``name`` at ``value`` [SI]: decades or um / us.

    Parameters
    ----------
    name : str
        A key of :data:`FREE_PARAMETERS`.
    value : float
        The parameter's value [SI unit of the parameter]; positive for a log-scale parameter.

    Returns
    -------
    float
        ``log10(value)`` for a log-scale parameter, ``value / LINEAR_UNIT`` (um or us) for a linear one.

    Raises
    ------
    KeyError
        If ``name`` is not a free parameter.
    ValueError
        If ``value`` is not positive for a log-scale parameter.
    """
    scale = FREE_PARAMETERS[name].scale
    return math.log10(value) if scale == "log" else value / LINEAR_UNIT


def value_of(name: str, theta):
    """The value [SI] of free parameter ``name`` at NLP coordinate ``theta`` (inverse of :func:`theta_of`).

    Parameters
    ----------
    name : str
        A key of :data:`FREE_PARAMETERS`.
    theta : float or numpy.ndarray
        The NLP coordinate [decades, or um / us].

    Returns
    -------
    float or numpy.ndarray
        ``10**theta`` or ``theta * LINEAR_UNIT`` [SI unit of the parameter], of the shape of ``theta``.

    Raises
    ------
    KeyError
        If ``name`` is not a free parameter.
    """
    scale = FREE_PARAMETERS[name].scale
    return 10.0**theta if scale == "log" else theta * LINEAR_UNIT
