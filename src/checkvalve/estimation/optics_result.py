"""What the optics files keep of a calibration: ``refractive.json`` per material, ``lts.json`` per manifold
(:class:`checkvalve.estimation.optics.RefractiveResult`, :class:`checkvalve.estimation.optics.LtsResult`)."""

from __future__ import annotations

from dataclasses import dataclass

from checkvalve.schemas import Record, entry
from checkvalve.uncertainty import UncertainValue

__all__ = [
    "BudgetEntry",
    "MonteCarloRecord",
    "RefractiveRecord",
    "LtsCalibration",
    "LtsInput",
    "LtsRecord",
    "budgets",
    "MeasuredIndex",
    "RefractiveIndices",
    "ScaleFactorSpread",
    "LtsGeometry",
    "LtsFile",
]


@dataclass(frozen=True)
class BudgetEntry(Record):
    """One input's part in an uncertainty: sensitivity coefficient, contribution and share of the variance."""

    sensitivity: float
    contribution: float
    share: float


def budgets(*results: UncertainValue) -> dict[str, dict[str, BudgetEntry]]:
    """The budget of each method (``eq31``, ``gum``, ``monte_carlo``) by input name.

    Parameters
    ----------
    *results : UncertainValue
        One uncertainty per method, each with its ``method`` and ``budget``.

    Returns
    -------
    dict of str to dict of str to BudgetEntry
        ``{method: {input name: entry}}``: sensitivity [output unit per input unit], contribution
        [output unit] and share of the variance [-].
    """
    return {
        r.method: {e.name: BudgetEntry(float(e.sensitivity), float(e.contribution), float(e.share)) for e in r.budget}
        for r in results
    }


def dominant(budget: dict[str, dict[str, BudgetEntry]]) -> str:
    """The input with the largest share of the GUM variance."""
    return max(budget["gum"].items(), key=lambda kv: kv[1].share)[0]


@dataclass(frozen=True)
class MonteCarloRecord(Record):
    """A JCGM 101 Monte Carlo result: mean, standard deviation, 95 % interval, trials, the check of the GUM."""

    mean: float
    std: float
    std_percent: float
    ci95: tuple[float, float]
    trials: int
    adaptive_converged: bool
    gum_validated: bool
    gum_validation: dict

    @classmethod
    def of(cls, mc: UncertainValue, scale: float = 1.0) -> MonteCarloRecord:
        """The record of ``mc``, its values multiplied by ``scale`` (a unit change).

        Parameters
        ----------
        mc : UncertainValue
            A Monte Carlo result (JCGM 101), with its trials, interval and GUM validation.
        scale : float
            Factor applied to the mean, standard deviation and interval [file unit per unit of ``mc``],
            e.g. 1e3 for m to mm; the relative uncertainty is unchanged.

        Returns
        -------
        MonteCarloRecord
            The record, numbers as plain floats.
        """
        return cls(
            mean=float(mc.value) * scale,
            std=float(mc.uncertainty) * scale,
            std_percent=100.0 * float(mc.relative),
            ci95=(float(mc.interval[0]) * scale, float(mc.interval[1]) * scale),
            trials=mc.trials,
            adaptive_converged=mc.converged,
            gum_validated=mc.gum_validation["validated"],
            gum_validation={k: float(v) if isinstance(v, float) else v for k, v in mc.gum_validation.items()},
        )


@dataclass(frozen=True)
class RefractiveRecord(Record):
    """A material's refractive index (Eq. 30) with its Eq. 31 bound, GUM and Monte Carlo uncertainties [-]."""

    n: float
    u_eq31: float
    u_eq31_percent: float
    u_gum: float
    u_gum_percent: float
    monte_carlo: MonteCarloRecord
    budget: dict[str, dict[str, BudgetEntry]]
    literature_n: float | None
    error_percent: float | None
    paper: dict

    def dominant(self) -> str:
        """The input with the largest share of the GUM variance."""
        return dominant(self.budget)


@dataclass(frozen=True)
class LtsCalibration(Record):
    """The calibration points: actual displacements [mm] and the voltages [V] of Eq. 40."""

    displacement_mm: tuple[float, ...]
    voltage_v: tuple[float, ...]


@dataclass(frozen=True)
class LtsInput(Record):
    """A geometry input of the scale factor [SI]: value, tolerance (Eq. 31) and standard uncertainty."""

    value: float
    tolerance: float | None
    std: float


@dataclass(frozen=True)
class LtsRecord(Record):
    """A manifold's actual LTS scale factor (Eqs. 32-41) [mm/V] with its uncertainties, linearity and inputs."""

    scale_factor_mm_per_v: float
    intercept_mm: float
    u_eq31_mm_per_v: float
    u_eq31_percent: float
    u_gum_mm_per_v: float
    u_gum_percent: float
    monte_carlo: MonteCarloRecord
    linearity_um: float
    oil_gap_mm: float
    calibration: LtsCalibration
    budget: dict[str, dict[str, BudgetEntry]]
    inputs: dict[str, LtsInput]
    paper: dict

    def dominant(self) -> str:
        """The geometry input with the largest share of the GUM variance of the scale factor."""
        return dominant(self.budget)


# what the other calibrations read of these files when they are given as inputs (the rest is not needed)


@dataclass(frozen=True)
class MeasuredIndex(Record):
    """A material of ``refractive.json`` as ``calibrate lts --indices`` reads it: n, its Eq. 31 bound, GUM std [-]."""

    n: float
    u_eq31: float
    u_gum: float


@dataclass(frozen=True)
class RefractiveIndices(Record):
    """``refractive.json`` as ``calibrate lts --indices`` reads it: the materials' indices by name."""

    materials: dict[str, MeasuredIndex]


@dataclass(frozen=True)
class ScaleFactorSpread(Record):
    """The Monte Carlo result of a scale factor as a contact fit reads it: its relative standard deviation [%]."""

    std_percent: float


@dataclass(frozen=True)
class LtsGeometry(Record):
    """A manifold of ``lts.json`` as ``calibrate contact --lts`` reads it: its geometry inputs and their spread."""

    inputs: dict[str, LtsInput]
    monte_carlo: ScaleFactorSpread | None = entry(optional=True)


@dataclass(frozen=True)
class LtsFile(Record):
    """``lts.json`` as ``calibrate contact --lts`` reads it: the manifolds by name."""

    manifolds: dict[str, LtsGeometry]
