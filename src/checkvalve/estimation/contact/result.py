"""The contact fit's result: one estimate per free parameter (value, errors, profile, verdict) and the fit."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from operator import attrgetter

import numpy as np

from checkvalve.display import DisplayTable, HtmlDisplay, digits_for, figure_method
from checkvalve.estimation.contact.experiment import Experiment
from checkvalve.estimation.contact.settings import FREE_PARAMETERS, LINEAR_UNIT, ContactSettings, value_of
from checkvalve.estimation.profile import crossing
from checkvalve.schemas import Record, Recorded, entry

__all__ = [
    "ParameterEstimate",
    "ContactFit",
    "ContactFitRecord",
    "SeatingRecord",
    "ExperimentRecord",
    "WindowRecord",
    "RejectedRecord",
    "estimate_from_profile",
]


@dataclass(frozen=True)
class ParameterEstimate(Record):
    """One free parameter: value, standard error (Gauss-Newton), profile interval and verdict [SI, ``unit``]."""

    name: str = entry(name=True)
    value: float
    unit: str
    stderr: float
    ci95_profile: tuple[float | None, float | None]
    identifiability: str
    bound: float | None
    profile: tuple[tuple[float, float], ...] = ()  # (value, delta chi-square)
    note: str = ""
    #: effective degrees of freedom of the standard error (Welch-Satterthwaite, where a seating term was
    #: estimated from the windows' scatter; its profile threshold is Student's t quantile squared); None: infinite
    dof: float | None = None


@dataclass(frozen=True)
class WindowRecord(Record):
    """Samples ``start..stop`` (inclusive) of a trace in contact with the ``contact`` (seat, stop, switched)."""

    start: int
    stop: int
    contact: str


@dataclass(frozen=True)
class RejectedRecord(Record):
    """``count`` samples of a channel left out of the fit for ``reason``, as inclusive ``[start, stop]`` runs."""

    channel: str
    reason: str
    count: int
    runs: tuple[tuple[int, int], ...]


@dataclass(frozen=True)
class SeatingRecord(Record):
    """The seating term of one contact's windows: its standard deviation and whether the data gave it."""

    contact: str  # "seat", "stop" or "switched"
    seatings: int  # the disc's seatings in these windows (a window split by invalid samples is one seating)
    sigma_um: float  # 0: no seating term in these windows
    estimated: bool  # from the scatter between the seatings (two or more); else the assumed seating_sigma

    def describe(self) -> str:
        """One line: the contact, its seatings, sigma [um] and where it came from (the fit's table and the page)."""
        how = (
            "from the scatter between the seatings"
            if self.estimated
            else "assumed" + (": one seating cannot show its scatter" if self.seatings < 2 else "")
        )
        return f"{self.contact} ({self.seatings} seating(s)): {self.sigma_um:.3g} um, {how}"


@dataclass(frozen=True)
class ExperimentRecord(Record):
    """One trace file of a contact fit as ``contact_fit.json`` keeps it: speed, noise, windows, left-out samples."""

    source: str
    speed_rpm: float
    crank_fit_residual_um: float
    revolutions: int
    phase_averaged: bool
    position_sigma_um: float
    pressure_sigma_kpa: float
    windows: tuple[WindowRecord, ...]
    rejected_samples: tuple[RejectedRecord, ...]

    @classmethod
    def of(cls, e: Experiment) -> ExperimentRecord:
        """The record of a prepared trace file: lengths in um, pressures in kPa, no arrays of samples.

        Parameters
        ----------
        e : Experiment
            A trace file as :func:`~checkvalve.estimation.contact.prepare_experiment` prepares it.

        Returns
        -------
        ExperimentRecord
            Its speed, noise, windows of firm contact and the samples left out of the fit.
        """
        return cls(
            source=e.source,
            speed_rpm=e.crank.rpm,
            crank_fit_residual_um=e.crank.residual_rms * 1e6,
            revolutions=e.revolutions,
            phase_averaged=e.averaged,
            position_sigma_um=e.sigma_x * 1e6,
            pressure_sigma_kpa=e.sigma_dP / 1e3,
            windows=tuple(WindowRecord(w.start, w.stop, w.contact) for w in e.windows),
            rejected_samples=tuple(
                RejectedRecord(r.channel, r.reason, int(r.indices.size), tuple(map(tuple, r.runs))) for r in e.rejected
            ),
        )


@dataclass(frozen=True)
class ContactFitRecord(Record):
    """A contact fit as ``contact_fit.json`` keeps it (the loaded form of :class:`ContactFit`)."""

    valve: str
    parameters: tuple[ParameterEstimate, ...]  # in the file: an object keyed by parameter name
    correlation: tuple[tuple[float, ...], ...]
    parameter_order: tuple[str, ...]
    correlated_pairs: tuple[tuple[str, str, float], ...]
    rms_residual_um: float
    chi2_reduced: float
    success: bool
    status: str
    iterations: int
    n_samples: int
    n_windows: int
    wall_time_s: float
    experiments: tuple[ExperimentRecord, ...]
    seating: tuple[SeatingRecord, ...] = ()

    def estimate(self, name: str) -> ParameterEstimate:
        """The estimate of the free parameter ``name`` as the file keeps it.

        Parameters
        ----------
        name : str
            A free parameter's name (a key of ``parameter_order``).

        Returns
        -------
        ParameterEstimate
            Its value, errors, profile and verdict [SI, ``unit``].

        Raises
        ------
        StopIteration
            ``name`` is not a fitted parameter.
        """
        return next(p for p in self.parameters if p.name == name)


@dataclass(frozen=True)
class ContactFit(HtmlDisplay, Recorded):
    """The result of :func:`fit_contact`: its ``record`` (what ``contact_fit.json`` keeps, ``to_record()``)
    and what the file does not keep.

    The record's ``valve``, ``parameters``, ``correlated_pairs``, ``chi2_reduced``, ``success``,
    ``status``, ``iterations``, ``n_samples`` and ``n_windows`` read as attributes of the fit too, and
    ``rms_residual`` [m] and ``wall_time`` [s] as its ``rms_residual_um`` and ``wall_time_s`` in SI;
    ``correlation`` is the record's correlation matrix as an array; ``scale_sensitivity`` how each estimate
    moves with the LTS scale factor, ``d ln p / d ln s`` (offset, delay: ``d p / d ln s`` [SI];
    ``fit_contact(scale_sensitivity=True)``, None without it).
    """

    record_type = ContactFitRecord

    record: ContactFitRecord
    correlation: np.ndarray
    experiments: tuple[Experiment, ...]
    fitted_positions: tuple[np.ndarray, ...]  # per experiment: model position at the fitted samples, NaN elsewhere
    settings: ContactSettings = field(default_factory=ContactSettings)
    scale_sensitivity: dict[str, float] | None = None  # fit_contact(scale_sensitivity=True): d ln p / d ln s

    @property
    def rms_residual(self) -> float:
        """Root mean square of the position residuals over the fitted samples [m]."""
        return self.record.rms_residual_um / 1e6

    @property
    def wall_time(self) -> float:
        """How long the fit took [s]."""
        return self.record.wall_time_s

    def estimate(self, name: str) -> ParameterEstimate:
        """The estimate of the free parameter ``name`` (:meth:`ContactFitRecord.estimate` of ``record``).

        Parameters
        ----------
        name : str
            A free parameter's name, e.g. ``"k_seat"``.

        Returns
        -------
        ParameterEstimate
            The entry of ``parameters`` with that name.

        Raises
        ------
        StopIteration
            No parameter of that name was fitted.
        """
        return self.record.estimate(name)

    def summary(self) -> str:
        """The fit as a short table: files, windows, each parameter with its interval and verdict [SI]."""
        out: list[str] = []
        out.append(
            f"{self.valve} valve contact fit: {len(self.experiments)} file(s), "
            f"{self.n_windows} window(s) of firm contact, "
            f"{self.n_samples} samples, IPOPT {self.status} in {self.iterations} iterations, {self.wall_time:.1f} s"
        )
        for e in self.experiments:
            out.append(
                f"  {e.source}: {e.crank.rpm:.2f} rpm (crank fit residual {e.crank.residual_rms * 1e6:.2f} um), "
                f"{e.revolutions} revolution(s){' averaged' if e.averaged else ''}, noise {e.sigma_x * 1e6:.2f} um / "
                f"{e.sigma_dP / 1e3:.2f} kPa, windows: "
                + ", ".join(f"{w.contact} {w.intervals + 1}" for w in e.windows)
            )
            for r in e.rejected:
                runs = r.runs
                where = ", ".join(f"{a}" if a == b else f"{a}-{b}" for a, b in runs[:8]) + (
                    " ..." if len(runs) > 8 else ""
                )
                out.append(f"    left out of the fit: {r.channel} {r.indices.size} {r.reason} sample(s) at {where}")
        out.append(f"\n  {'parameter':10s}{'value':>13s}{'std. error':>12s}{'95% profile interval':>31s}  verdict")
        for p in self.parameters:
            lo, hi = p.ci95_profile
            n = digits_for(p.value, p.stderr, 5)  # enough digits to tell the interval's ends apart
            ci = f"[{'-' if lo is None else f'{lo:.{n}g}'}, {'-' if hi is None else f'{hi:.{n}g}'}]"
            out.append(
                f"  {p.name:10s}{p.value:13.{n}g}{p.stderr:12.3g}{ci:>31s}  {p.identifiability}"
                + (f" (bound {p.bound:.4g})" if p.bound is not None else "")
                + f"  [{p.unit}]"
            )
            if p.note:
                out.append(f"  {'':10s}{p.note}")
        out.append(f"\n  rms residual {self.record.rms_residual_um:.2f} um, reduced chi-square {self.chi2_reduced:.3f}")
        for t in self.record.seating:
            out.append(f"  seating repeatability, {t.describe()}")
        for a, b, r in self.correlated_pairs:
            out.append(f"  strongly correlated: {a} and {b} ({r:+.3f})")
        return "\n".join(out)

    def to_record(self) -> ContactFitRecord:
        """The record ``contact_fit.json`` keeps: lengths in um, pressures in kPa, no arrays of samples."""
        return self.record

    def _display_table(self) -> DisplayTable:
        """The notebook's table (:class:`checkvalve.display.HtmlDisplay`): each parameter with its verdict."""
        return DisplayTable(
            self.summary().splitlines()[0],
            ("parameter", "value", "std. error", "95 % profile low", "95 % profile high", "verdict", "unit"),
            tuple((p.name, p.value, p.stderr, *p.ci95_profile, p.identifiability, p.unit) for p in self.parameters),
            (f"rms residual {self.record.rms_residual_um:.3g} um, reduced chi-square {self.chi2_reduced:.3g}",),
        )

    plot = figure_method(
        "checkvalve.report.contact",
        {
            "positions": "contact_positions_figure",
            "residuals": "contact_residuals_figure",
            "profiles": "profiles_figure",
        },
    )


#: the fields of :class:`ContactFitRecord` that read as attributes of the :class:`ContactFit` holding it
_RECORD_ATTRIBUTES = (
    "valve",
    "parameters",
    "correlated_pairs",
    "chi2_reduced",
    "success",
    "status",
    "iterations",
    "n_samples",
    "n_windows",
)
for _name in _RECORD_ATTRIBUTES:
    setattr(ContactFit, _name, property(attrgetter(f"record.{_name}"), doc=f"``record.{_name}``."))


def estimate_from_profile(name, theta_j, var_j, profile, threshold, free=(), dof=math.inf) -> ParameterEstimate:
    """The estimate of ``name`` from its NLP coordinate, its Gauss-Newton variance and its profile (verdict).

    Parameters
    ----------
    name : str
        A key of :data:`FREE_PARAMETERS`.
    theta_j : float
        The optimum in the NLP coordinate: ``log10(value)`` for a log-scale parameter, ``value /
        LINEAR_UNIT`` [um or us] for a linear one.
    var_j : float
        Gauss-Newton variance of ``theta_j`` [theta scale squared]; negative or non-finite gives an
        infinite standard error.
    profile : sequence of (float, float, tuple of int)
        The profile ``(theta_j, delta chi-square, pinned)`` as
        :func:`checkvalve.estimation.profile.profile_likelihood` returns it; empty if not profiled.
    threshold : float
        The delta chi-square [-] whose crossings bound the 95 % profile interval.
    free : sequence of str
        Names of the free parameters, in NLP order (to name the ones pinned at a search bound).
    dof : float, optional
        Effective degrees of freedom of the standard error (infinite: a known variance).

    Returns
    -------
    ParameterEstimate
        Value and standard error [SI], the profile interval (an end is None where the profile does not
        cross, or crosses only through a search bound), the verdict (``identifiable``,
        ``lower_bound_only``, ``upper_bound_only``, ``not_identifiable`` or ``not_profiled``) and the
        profile points as ``(value [SI], delta chi-square)``.
    """
    value = float(value_of(name, theta_j))
    unit = FREE_PARAMETERS[name].unit
    sd_theta = math.sqrt(var_j) if var_j >= 0 and math.isfinite(var_j) else math.inf
    stderr = value * math.log(10.0) * sd_theta if FREE_PARAMETERS[name].scale == "log" else sd_theta * LINEAR_UNIT
    nu = float(dof) if math.isfinite(dof) else None
    if not profile:
        return ParameterEstimate(name, value, unit, stderr, (None, None), "not_profiled", None, dof=nu)
    (lo, pinned_lo), (hi, pinned_hi) = crossing(profile, threshold, -1), crossing(profile, threshold, +1)
    voided = [
        f"the profile rises {side} only with {', '.join(free[k] for k in pinned)} at its search bound: "
        "that is the bound's doing, not the data's, so it is no interval end"
        for side, pinned in (("below", pinned_lo), ("above", pinned_hi))
        if pinned
    ]
    ci = (None if lo is None else float(value_of(name, lo)), None if hi is None else float(value_of(name, hi)))
    if lo is not None and hi is not None:
        verdict, bound = "identifiable", None
    elif lo is not None:
        verdict, bound = "lower_bound_only", ci[0]
    elif hi is not None:
        verdict, bound = "upper_bound_only", ci[1]
    else:
        verdict, bound = "not_identifiable", None
    pts = tuple((float(value_of(name, t)), float(d)) for t, d, _ in profile)
    return ParameterEstimate(name, value, unit, stderr, ci, verdict, bound, pts, "; ".join(voided), nu)
