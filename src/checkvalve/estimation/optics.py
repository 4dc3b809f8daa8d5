"""Optics calibrations: refractive indices (Eq. 30) and the LTS actual scale factor (Eqs. 32-41).

Both propagate the geometry's and the indices' uncertainty with the three methods of
:mod:`checkvalve.uncertainty` (the paper's Eq. 31, GUM, JCGM 101 Monte Carlo). All lengths are SI
inside; the files use millimetres.

Refractive index (paper 4.1): per material, Eq. (30) from C1, C2, the standoff, n_air, the air gap and
the sample thickness.

Scale factor (paper 4.2): per manifold, the oil gap from Eq. (37), then for each actual displacement
of the calibration grid ``theta_a2`` from Eq. (38), the apparent displacement (Eq. 39) and the voltage
(Eq. 40); the actual scale factor is the slope of the least-squares line of displacement against
voltage (with intercept, as the paper's Figure 9), and the linearity the largest deviation of the
points from that line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from checkvalve.errors import DatasetError
from checkvalve.estimation.optics_inputs import (
    LtsManifold,
    MaterialSample,
    load_lts_geometry,
    load_refractive_experiment,
)
from checkvalve.estimation.optics_result import (
    LtsCalibration,
    LtsInput,
    LtsRecord,
    MonteCarloRecord,
    RefractiveRecord,
    budgets,
)
from checkvalve.physics import backend as bk
from checkvalve.physics import optics
from checkvalve.schemas import Recorded
from checkvalve.uncertainty import UncertainValue, propagate

__all__ = [
    "MaterialSample",
    "RefractiveResult",
    "LtsManifold",
    "LtsResult",
    "load_refractive_experiment",
    "calibrate_refractive_indices",
    "load_lts_geometry",
    "calibrate_lts",
    "lts_scale_factor",
    "lts_voltages",
]


# ----------------------------------------------------------------------------------------------
# refractive indices
# ----------------------------------------------------------------------------------------------


def _index(C1, C2, L_s, n_a, t_a, t_m):
    """Eq. (30), NaN where the ray crosses its whole lateral offset in air (Eq. 30 has no solution there)."""
    reaches = C2 - (C1 + t_a) * C2 / (C1 + L_s) > 0  # the remaining offset of Eq. (30), tan(theta_a) by Eq. (29)
    return bk.if_else(reaches, optics.refractive_index(C1, C2, L_s, n_a, t_a, t_m), np.nan)  # Eq. (30)


@dataclass(frozen=True)
class RefractiveResult(Recorded):
    """A material's refractive index (Eq. 30) three ways; ``to_record()`` is its entry in ``refractive.json``."""

    record_type = RefractiveRecord

    sample: MaterialSample
    eq31: UncertainValue
    gum: UncertainValue
    monte_carlo: UncertainValue

    @property
    def n(self) -> float:
        return float(self.gum.value)

    @property
    def error_percent(self) -> float | None:
        """``|n - n_literature| / n_literature`` in percent, as the paper's Table 3."""
        lit = self.sample.literature_n
        return None if lit is None else 100.0 * abs(self.n - lit) / lit

    def to_record(self) -> RefractiveRecord:
        """The material's entry in ``refractive.json``: n, its three uncertainties [-] and budgets."""
        return RefractiveRecord(
            n=self.n,
            u_eq31=float(self.eq31.uncertainty),
            u_eq31_percent=100.0 * float(self.eq31.relative),
            u_gum=float(self.gum.uncertainty),
            u_gum_percent=100.0 * float(self.gum.relative),
            monte_carlo=MonteCarloRecord.of(self.monte_carlo),
            budget=budgets(self.eq31, self.gum, self.monte_carlo),
            literature_n=self.sample.literature_n,
            error_percent=self.error_percent,
            paper=self.sample.paper,
        )


def _three_ways(f, inputs, trials, seed, where: str) -> tuple[UncertainValue, UncertainValue, UncertainValue]:
    """Eq. (31), GUM and Monte Carlo; inputs whose tolerances reach a geometry without a solution are an error."""
    try:
        monte_carlo = propagate(f, inputs, "monte_carlo", trials=trials, seed=seed)
    except ValueError as exc:  # trials outside the domain of the optics (the message counts them)
        raise DatasetError(f"{where}: {exc}: {_NO_SOLUTION}") from None
    out = (propagate(f, inputs, "eq31"), propagate(f, inputs, "gum"), monte_carlo)
    for r in out:
        if not (math.isfinite(float(r.value)) and math.isfinite(float(r.uncertainty))):
            raise DatasetError(f"{where}: the {r.method} uncertainty is not defined: {_NO_SOLUTION}")
    return out


def _where(source: str, key: str) -> str:
    return f"{source}: {key}" if source else key


#: why an uncertainty cannot be evaluated
_NO_SOLUTION = (
    "the inputs moved within their tolerances reach a geometry with no physical solution (total internal "
    "reflection, or no oil gap): check the tolerances"
)


def calibrate_refractive_indices(
    samples: list[MaterialSample], trials: int | None = None, seed: int = 0
) -> list[RefractiveResult]:
    """Eq. (30) per material with its Eq. (31), GUM and Monte Carlo uncertainties.

    Parameters
    ----------
    samples : list of MaterialSample
        The materials, as :func:`load_refractive_experiment` reads them.
    trials : int, optional
        Monte Carlo trials; by default adaptive (JCGM 101 7.9).
    seed : int
        Seed of the Monte Carlo random generator (the same for every material).

    Returns
    -------
    list of RefractiveResult
        One per sample, in order: the index [-] by the Eq. (31) bound, GUM and Monte Carlo.

    References
    ----------
    Eqs. (29)-(31) of the seed paper.
    """
    return [
        RefractiveResult(s, *_three_ways(_index, s.inputs, trials, seed, _where(s.source, f"materials.{s.name}")))
        for s in samples
    ]


# ----------------------------------------------------------------------------------------------
# LTS scale factor
# ----------------------------------------------------------------------------------------------


def lts_voltages(x_act, C1, C2, L_s, n_a, n_o, n_p, t_a, t_p, C_app):
    """Sensor voltage for actual displacements ``x_act``: Eqs. (36)-(40), with t_o from Eq. (37).

    Inputs broadcast: scalars, or arrays of trials (then the result has shape ``trials x len(x_act)``).

    Parameters
    ----------
    x_act : array_like
        Actual displacements of the disc from the reference position [m].
    C1, C2, L_s : float or numpy.ndarray
        Geometric constants and standoff of the LTS [m].
    n_a, n_o, n_p : float or numpy.ndarray
        Refractive indices of air, oil and PMMA [-].
    t_a, t_p : float or numpy.ndarray
        Air gap and PMMA window thickness [m].
    C_app : float or numpy.ndarray
        Apparent (in-air) scale factor of the sensor [m/V].

    Returns
    -------
    numpy.ndarray
        Voltage changes [V], shape ``(len(x_act),)`` or ``(trials, len(x_act))``; NaN where the disc would
        be at or inside the window (the oil gap of Eq. 37 plus ``x_act`` not positive: no solution).

    References
    ----------
    Eqs. (36)-(40) of the seed paper.
    """
    args = [np.asarray(a)[..., None] for a in (C1, C2, L_s, n_a, n_p, n_o, t_a, t_p)]
    s2 = optics.displaced_ray_sine(np.asarray(x_act), *args)  # Eq. (38)
    x_app = optics.apparent_displacement(s2, args[0], args[1], args[2])  # Eq. (39)
    V = optics.apparent_scale_factor_voltage(x_app, np.asarray(C_app)[..., None])  # Eq. (40)
    return np.where(optics.oil_gap(*args) + np.asarray(x_act) > 0, V, np.nan)  # no oil left: no solution


def _line(V, x):
    """Least-squares line ``x = a + b V`` along the last axis: slope, intercept."""
    Vm = np.mean(V, axis=-1, keepdims=True)
    xm = np.mean(x)
    slope = np.sum((V - Vm) * (x - xm), axis=-1) / np.sum((V - Vm) ** 2, axis=-1)
    return slope, xm - slope * Vm[..., 0]


def lts_scale_factor(x_act: np.ndarray):
    """``f(C1, C2, L_s, n_a, n_o, n_p, t_a, t_p, C_app) -> C_act`` [m/V] for the calibration grid ``x_act``.

    Parameters
    ----------
    x_act : numpy.ndarray
        The calibration grid of actual displacements [m].

    Returns
    -------
    callable
        ``scale_factor(C1, C2, L_s, n_a, n_o, n_p, t_a, t_p, C_app)``: the slope [m/V] of the
        least-squares line of ``x_act`` against the voltages of :func:`lts_voltages`, for
        :func:`checkvalve.uncertainty.propagate` (inputs may be arrays of trials).

    References
    ----------
    Eq. (41) of the seed paper.
    """

    def scale_factor(C1, C2, L_s, n_a, n_o, n_p, t_a, t_p, C_app):
        V = lts_voltages(x_act, C1, C2, L_s, n_a, n_o, n_p, t_a, t_p, C_app)
        return _line(V, x_act)[0]

    return scale_factor


@dataclass(frozen=True)
class LtsResult(Recorded):
    """A manifold's actual scale factor (Eqs. 32-41) [m/V]; ``to_record()`` is its entry in ``lts.json``."""

    record_type = LtsRecord

    manifold: LtsManifold
    displacements: np.ndarray
    voltages: np.ndarray
    scale_factor: float
    intercept: float
    oil_gap: float
    eq31: UncertainValue
    gum: UncertainValue
    monte_carlo: UncertainValue

    @property
    def linearity(self) -> float:
        """Largest deviation of the calibration points from the fitted line [m]."""
        return float(np.max(np.abs(self.displacements - (self.intercept + self.scale_factor * self.voltages))))

    def to_record(self) -> LtsRecord:
        """The manifold's entry in ``lts.json``: lengths in mm, scale factors in mm/V, linearity in um."""
        mm = 1e3  # m/V -> mm/V
        return LtsRecord(
            scale_factor_mm_per_v=self.scale_factor * mm,
            intercept_mm=self.intercept * mm,
            u_eq31_mm_per_v=float(self.eq31.uncertainty) * mm,
            u_eq31_percent=100.0 * float(self.eq31.relative),
            u_gum_mm_per_v=float(self.gum.uncertainty) * mm,
            u_gum_percent=100.0 * float(self.gum.relative),
            monte_carlo=MonteCarloRecord.of(self.monte_carlo, mm),
            linearity_um=self.linearity * 1e6,
            oil_gap_mm=self.oil_gap * mm,
            calibration=LtsCalibration(tuple((self.displacements * mm).tolist()), tuple(self.voltages.tolist())),
            budget=budgets(self.eq31, self.gum, self.monte_carlo),
            inputs={i.name: LtsInput(i.value, i.tolerance, i.standard_uncertainty) for i in self.manifold.inputs},
            paper=self.manifold.paper,
        )


def calibrate_lts(
    manifolds: list[LtsManifold], x_act: np.ndarray, trials: int | None = None, seed: int = 0
) -> list[LtsResult]:
    """The actual scale factor per manifold with its Eq. (31), GUM and Monte Carlo uncertainties.

    Parameters
    ----------
    manifolds : list of LtsManifold
        The manifolds, as :func:`load_lts_geometry` reads them.
    x_act : numpy.ndarray
        The calibration grid of actual displacements [m].
    trials : int, optional
        Monte Carlo trials; adaptive (JCGM 101 7.9) when None.
    seed : int
        Monte Carlo seed, shared by the manifolds.

    Returns
    -------
    list of LtsResult
        Per manifold: the nominal voltages [V], slope [m/V] and intercept [m] of the line, oil gap [m]
        and the scale factor's three uncertainties [m/V].

    References
    ----------
    Eqs. (29)-(41) of the seed paper.
    """
    f = lts_scale_factor(x_act)
    out = []
    for m in manifolds:
        v = m.nominal()
        V = lts_voltages(x_act, **v)
        slope, intercept = _line(V, x_act)
        t_o = optics.oil_gap(v["C1"], v["C2"], v["L_s"], v["n_a"], v["n_p"], v["n_o"], v["t_a"], v["t_p"])
        ways = _three_ways(f, m.inputs, trials, seed, _where(m.source, f"manifolds.{m.name}"))
        out.append(LtsResult(m, x_act, V, float(slope), float(intercept), float(t_o), *ways))
    return out
