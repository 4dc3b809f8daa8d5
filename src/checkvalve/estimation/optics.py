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

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from checkvalve import units
from checkvalve.errors import DatasetError
from checkvalve.estimation.optics_result import (
    LtsCalibration,
    LtsInput,
    LtsRecord,
    MonteCarloRecord,
    RefractiveRecord,
    budgets,
)
from checkvalve.io.uncertain_toml import read_toml_document, table, uncertain_entry
from checkvalve.physics import optics
from checkvalve.schemas import Recorded
from checkvalve.uncertainty import UncertainInput, UncertainValue, propagate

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

_MM = "mm"
_SENSOR_KEYS = (("C1", "C1"), ("C2", "C2"), ("standoff", "L_s"))


# ----------------------------------------------------------------------------------------------
# refractive indices
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class MaterialSample:
    name: str
    inputs: tuple[UncertainInput, ...]  # C1, C2, L_s, n_a, t_a, t_m
    literature_n: float | None = None
    paper: dict = field(default_factory=dict)


def _sensor_inputs(doc, where, with_n_air=True) -> list[UncertainInput]:
    sensor = table(doc, "sensor", where)
    out = [uncertain_entry(sensor, k, f"sensor.{k}", where, "m", label) for k, label in _SENSOR_KEYS]
    if with_n_air:
        out.append(uncertain_entry(sensor, "n_air", "sensor.n_air", where, "1", "n_a"))
    return out


def _optional_number(node: dict, key: str, full: str, where: str) -> float | None:
    if key not in node:
        return None
    v = node[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise DatasetError(f"{where}: {full} must be a number, not {v!r}")
    return float(v)


def load_refractive_experiment(path: str | Path) -> list[MaterialSample]:
    """Read a refractive-index experiment (the paper's Table 2): ``[sensor]`` and ``[materials.NAME]``.

    Parameters
    ----------
    path : str or pathlib.Path
        The experiment TOML: ``[sensor]`` C1, C2, standoff [length, with units] and n_air [-]; per
        material its ``air_gap`` and ``thickness`` [length], optionally ``literature_n`` [-] and the
        paper's values (``paper_n``, ``paper_u_eq31_percent``, ``paper_error_percent``).

    Returns
    -------
    list of MaterialSample
        One per material, in file order, with the inputs C1, C2, L_s, n_a, t_a, t_m [SI].

    Raises
    ------
    DatasetError
        The file is unreadable, a key is missing or not a number, there is no material, or a
        material's geometry has no physical solution.
    """
    where = str(path)
    doc = read_toml_document(path)
    sensor = _sensor_inputs(doc, where)
    materials = table(doc, "materials", where)
    if not materials:
        raise DatasetError(f"{where}: [materials] has no material")
    out = []
    for name, node in materials.items():
        if not isinstance(node, dict):
            raise DatasetError(f"{where}: materials.{name} must be a table")
        inputs = (
            *sensor,
            uncertain_entry(node, "air_gap", f"materials.{name}.air_gap", where, "m", "t_a"),
            uncertain_entry(node, "thickness", f"materials.{name}.thickness", where, "m", "t_m"),
        )
        values = {i.name: i.value for i in inputs}
        problem = optics.optics_problem(
            values["C1"], values["C2"], values["L_s"], values["n_a"], values["t_a"], t_m=values["t_m"]
        )
        if problem:
            raise DatasetError(f"{where}: materials.{name}: {problem}")
        paper = {
            k: _optional_number(node, k, f"materials.{name}.{k}", where)
            for k in ("paper_n", "paper_u_eq31_percent", "paper_error_percent")
            if k in node
        }
        out.append(
            MaterialSample(
                name, inputs, _optional_number(node, "literature_n", f"materials.{name}.literature_n", where), paper
            )
        )
    return out


def _index(C1, C2, L_s, n_a, t_a, t_m):
    return optics.refractive_index(C1, C2, L_s, n_a, t_a, t_m)  # Eq. (30)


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


def _three_ways(f, inputs, trials, seed) -> tuple[UncertainValue, UncertainValue, UncertainValue]:
    return (
        propagate(f, inputs, "eq31"),
        propagate(f, inputs, "gum"),
        propagate(f, inputs, "monte_carlo", trials=trials, seed=seed),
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
    return [RefractiveResult(s, *_three_ways(_index, s.inputs, trials, seed)) for s in samples]


# ----------------------------------------------------------------------------------------------
# LTS scale factor
# ----------------------------------------------------------------------------------------------

_LTS_NAMES = ("C1", "C2", "L_s", "n_a", "n_o", "n_p", "t_a", "t_p", "C_app")


@dataclass(frozen=True)
class LtsManifold:
    name: str
    inputs: tuple[UncertainInput, ...]  # in the order of _LTS_NAMES
    paper: dict = field(default_factory=dict)

    def nominal(self) -> dict[str, float]:
        """The nominal value of each geometry input [SI] by name (C1, C2, L_s, n_a, n_o, n_p, t_a, t_p, C_app)."""
        return {i.name: i.value for i in self.inputs}


def _indices_from_refractive(path: str | Path, names: dict[str, str], where: str) -> dict[str, UncertainInput]:
    """n_o and n_p from a ``calibrate refractive`` result: value, Eq. (31) bound as the tolerance, GUM std."""
    try:
        data = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise DatasetError(f"{path}: no such file") from None
    except json.JSONDecodeError as exc:
        raise DatasetError(f"{path}: not valid JSON ({exc})") from None
    materials = data.get("materials", {})
    out = {}
    for label, material in names.items():
        if material not in materials:
            raise DatasetError(
                f"{path}: no material {material!r} for {label} (materials: {', '.join(materials) or 'none'})"
            )
        m = materials[material]
        out[label] = UncertainInput(label, float(m["n"]), tolerance=float(m["u_eq31"]), std=float(m["u_gum"]), unit="1")
    return out


def load_lts_geometry(path: str | Path, indices: str | Path | None = None) -> tuple[list[LtsManifold], np.ndarray]:
    """Read an LTS geometry (the paper's Table 4): manifolds and the calibration displacements [m].

    With ``indices`` (a ``refractive.json``), n_oil and n_pmma come from it: by default from its
    ``hydraulic_oil`` and ``acrylic`` materials (``[indices] from_refractive = { n_oil = ..., n_pmma = ... }``
    names others).

    Parameters
    ----------
    path : str or pathlib.Path
        The geometry TOML: ``[sensor]`` (C1, C2, standoff, apparent_scale_factor), ``[indices]``,
        ``[manifolds.NAME]`` (air_gap, window) and ``[calibration.displacement]`` (start, stop, points,
        unit), lengths with their units.
    indices : str or pathlib.Path, optional
        A ``refractive.json`` whose measured n_oil and n_pmma replace the ones of ``[indices]`` (value,
        Eq. (31) bound as tolerance, GUM standard uncertainty).

    Returns
    -------
    manifolds : list of LtsManifold
        One per manifold, inputs in SI (lengths [m], indices [-], C_app [m/V]).
    displacements : numpy.ndarray
        The calibration grid of actual displacements [m], at least 3 points.

    Raises
    ------
    DatasetError
        A key is missing or invalid, the displacement unit is not a length, there is no manifold, a
        material of ``indices`` is absent, or a manifold's geometry has no physical solution.
    """
    where = str(path)
    doc = read_toml_document(path)
    sensor = table(doc, "sensor", where)
    base = _sensor_inputs(doc, where, with_n_air=False)
    c_app = uncertain_entry(sensor, "apparent_scale_factor", "sensor.apparent_scale_factor", where, "m/V", "C_app")
    idx = table(doc, "indices", where)
    n_a = uncertain_entry(idx, "n_air", "indices.n_air", where, "1", "n_a")
    if indices is not None:
        names = {"n_o": "hydraulic_oil", "n_p": "acrylic"}
        chosen = idx.get("from_refractive", {})
        names.update({"n_o": chosen.get("n_oil", names["n_o"]), "n_p": chosen.get("n_pmma", names["n_p"])})
        measured = _indices_from_refractive(indices, names, where)
        n_o, n_p = measured["n_o"], measured["n_p"]
    else:
        n_o = uncertain_entry(idx, "n_oil", "indices.n_oil", where, "1", "n_o")
        n_p = uncertain_entry(idx, "n_pmma", "indices.n_pmma", where, "1", "n_p")
    manifolds = table(doc, "manifolds", where)
    if not manifolds:
        raise DatasetError(f"{where}: [manifolds] has no manifold")
    out = []
    for name, node in manifolds.items():
        if not isinstance(node, dict):
            raise DatasetError(f"{where}: manifolds.{name} must be a table")
        t_a = uncertain_entry(node, "air_gap", f"manifolds.{name}.air_gap", where, "m", "t_a")
        t_p = uncertain_entry(node, "window", f"manifolds.{name}.window", where, "m", "t_p")
        inputs = (*base, n_a, n_o, n_p, t_a, t_p, c_app)
        v = {i.name: i.value for i in inputs}
        problem = optics.optics_problem(v["C1"], v["C2"], v["L_s"], v["n_a"], v["t_a"], v["t_p"], v["n_p"], v["n_o"])
        if problem:
            raise DatasetError(f"{where}: manifolds.{name}: {problem}")
        paper = {
            k: _optional_number(node, k, f"manifolds.{name}.{k}", where)
            for k in ("paper_scale_factor", "paper_u_eq31_percent")
            if k in node
        }
        out.append(LtsManifold(name, inputs, paper))
    return out, _displacements(doc, where)


def _displacements(doc, where) -> np.ndarray:
    cal = table(doc, "calibration", where)
    if "displacement" not in cal or not isinstance(cal["displacement"], dict):
        raise DatasetError(f"{where}: missing key 'calibration.displacement' (a table: start, stop, points, unit)")
    d = cal["displacement"]
    for k in ("start", "stop", "points"):
        if k not in d:
            raise DatasetError(f"{where}: missing key 'calibration.displacement.{k}'")
    unit = d.get("unit", "m")
    try:
        if not units.compatible(unit, "m"):
            raise DatasetError(f"{where}: calibration.displacement is in {unit!r}, which is not a length")
    except units.UnitError:
        raise DatasetError(f"{where}: calibration.displacement has unknown unit {unit!r}") from None
    points = d["points"]
    if not isinstance(points, int) or points < 3:
        raise DatasetError(f"{where}: calibration.displacement.points must be an integer of at least 3, not {points!r}")
    start, stop = units.to_si(float(d["start"]), unit), units.to_si(float(d["stop"]), unit)
    if not stop > start:
        raise DatasetError(f"{where}: calibration.displacement.stop must exceed start")
    return np.linspace(start, stop, points)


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
        Voltage changes [V], shape ``(len(x_act),)`` or ``(trials, len(x_act))``.

    References
    ----------
    Eqs. (36)-(40) of the seed paper.
    """
    args = [np.asarray(a)[..., None] for a in (C1, C2, L_s, n_a, n_p, n_o, t_a, t_p)]
    s2 = optics.displaced_ray_sine(np.asarray(x_act), *args)  # Eq. (38)
    x_app = optics.apparent_displacement(s2, args[0], args[1], args[2])  # Eq. (39)
    return optics.apparent_scale_factor_voltage(x_app, np.asarray(C_app)[..., None])  # Eq. (40)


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
        out.append(
            LtsResult(m, x_act, V, float(slope), float(intercept), float(t_o), *_three_ways(f, m.inputs, trials, seed))
        )
    return out
