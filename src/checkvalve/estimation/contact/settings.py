"""Settings of the contact fit and its free parameters (their scales, keys, units and search bounds)."""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["FREE_PARAMETERS", "DEFAULT_FREE", "PHASES", "LINEAR_UNIT", "ContactSettings", "theta_of", "value_of"]

#: free parameters: (scale, parameter-set key ({v}: the valve) or None, SI unit, lower, upper bound)
FREE_PARAMETERS: dict[str, tuple[str, str | None, str, float, float]] = {
    "k_seat": ("log", "valve.{v}.k_seat", "N/m", 1e3, 1e12),
    "c_seat": ("log", "valve.{v}.c_seat", "N*s/m", 1e-1, 1e6),
    "k_stop": ("log", "valve.{v}.k_stop", "N/m", 1e3, 1e12),
    "c_stop": ("log", "valve.{v}.c_stop", "N*s/m", 1e-1, 1e6),
    "x_preload": ("log", "valve.x_preload", "m", 1e-4, 5e-2),
    "mass": ("log", "valve.mass", "kg", 1e-4, 1e-1),
    "offset": ("linear", None, "m", -2e-4, 2e-4),
    "delay": ("linear", None, "s", -2e-4, 2e-4),
}
DEFAULT_FREE = ("k_seat", "c_seat", "k_stop", "c_stop")
LINEAR_UNIT = 1e-6  # offset in um, delay in us inside the NLP


@dataclass(frozen=True)
class ContactSettings:
    """Settings of the contact fit (see the package docstring of :mod:`checkvalve.estimation.contact`)."""

    #: which samples are fitted: ``"firm"`` (default) windows of firm contact; ``"position"`` windows
    #: where the disc is measured at the seat or stop, whatever pushes it (transitions included);
    #: ``"all"`` the whole record with Eq. (15)'s switches smoothed over ``contact_width`` (the plain fit)
    phases: str = "firm"
    contact_width: float = 1e-7  # m, the C1 blend of the contact switch for phases="all"
    substeps: int = 2
    margin_sigmas: float = 3.0
    position_sigma: float | None = None  # m; default estimated from the data
    seating_sigma: float = 2e-6  # m: repeatability of the seated position under load (docstring); 0: none
    pressure_sigma: float | None = None  # Pa, of the pressure difference; default estimated
    prior_decades: float = 3.0
    max_iter: int = 500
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

    def bounds_of(self, name: str) -> tuple[float, float]:
        """The search bounds of free parameter ``name`` [SI]."""
        given = {n: (lo, hi) for n, lo, hi in self.bounds}
        return given.get(name, FREE_PARAMETERS[name][3:5])


PHASES = ("firm", "position", "all")


def theta_of(name: str, value: float) -> float:
    """The NLP coordinate of free parameter ``name`` at ``value`` [SI]: decades or um / us."""
    scale = FREE_PARAMETERS[name][0]
    return math.log10(value) if scale == "log" else value / LINEAR_UNIT


def value_of(name: str, theta):
    """The value [SI] of free parameter ``name`` at NLP coordinate ``theta`` (inverse of :func:`theta_of`)."""
    scale = FREE_PARAMETERS[name][0]
    return 10.0**theta if scale == "log" else theta * LINEAR_UNIT
