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
from checkvalve.io.uncertain_toml import read_toml_document, table, uncertain_entry
from checkvalve.physics import optics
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
    "positions_from_voltages",
    "load_lts_manifolds",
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
    """Read a refractive-index experiment (the paper's Table 2): ``[sensor]`` and ``[materials.NAME]``."""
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
class RefractiveResult:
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

    def to_dict(self) -> dict:
        mc = self.monte_carlo
        return {
            "n": self.n,
            "u_eq31": float(self.eq31.uncertainty),
            "u_eq31_percent": 100.0 * float(self.eq31.relative),
            "u_gum": float(self.gum.uncertainty),
            "u_gum_percent": 100.0 * float(self.gum.relative),
            "monte_carlo": _mc_dict(mc),
            "budget": _budgets(self.eq31, self.gum, mc),
            "literature_n": self.sample.literature_n,
            "error_percent": self.error_percent,
            "paper": self.sample.paper,
        }


def _mc_dict(mc: UncertainValue) -> dict:
    return {
        "mean": float(mc.value),
        "std": float(mc.uncertainty),
        "std_percent": 100.0 * float(mc.relative),
        "ci95": [float(mc.interval[0]), float(mc.interval[1])],
        "trials": mc.trials,
        "adaptive_converged": mc.converged,
        "gum_validated": mc.gum_validation["validated"],
        "gum_validation": {k: float(v) if isinstance(v, float) else v for k, v in mc.gum_validation.items()},
    }


def _budgets(*results: UncertainValue) -> dict:
    return {
        r.method: {
            e.name: {
                "sensitivity": float(e.sensitivity),
                "contribution": float(e.contribution),
                "share": float(e.share),
            }
            for e in r.budget
        }
        for r in results
    }


def _three_ways(f, inputs, trials, seed) -> tuple[UncertainValue, UncertainValue, UncertainValue]:
    return (
        propagate(f, inputs, "eq31"),
        propagate(f, inputs, "gum"),
        propagate(f, inputs, "monte_carlo", trials=trials, seed=seed),
    )


def calibrate_refractive_indices(
    samples: list[MaterialSample], trials: int | None = None, seed: int = 0
) -> list[RefractiveResult]:
    """Eq. (30) per material with its Eq. (31), GUM and Monte Carlo uncertainties."""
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
    """``f(C1, C2, L_s, n_a, n_o, n_p, t_a, t_p, C_app) -> C_act`` [m/V] for the calibration grid ``x_act``."""

    def scale_factor(C1, C2, L_s, n_a, n_o, n_p, t_a, t_p, C_app):
        V = lts_voltages(x_act, C1, C2, L_s, n_a, n_o, n_p, t_a, t_p, C_app)
        return _line(V, x_act)[0]

    return scale_factor


@dataclass(frozen=True)
class LtsResult:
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

    def to_dict(self) -> dict:
        mc = _mc_dict(self.monte_carlo)
        mm = 1e3  # m/V -> mm/V
        return {
            "scale_factor_mm_per_v": self.scale_factor * mm,
            "intercept_mm": self.intercept * mm,
            "u_eq31_mm_per_v": float(self.eq31.uncertainty) * mm,
            "u_eq31_percent": 100.0 * float(self.eq31.relative),
            "u_gum_mm_per_v": float(self.gum.uncertainty) * mm,
            "u_gum_percent": 100.0 * float(self.gum.relative),
            "monte_carlo": {**mc, "mean": mc["mean"] * mm, "std": mc["std"] * mm, "ci95": [v * mm for v in mc["ci95"]]},
            "linearity_um": self.linearity * 1e6,
            "oil_gap_mm": self.oil_gap * mm,
            "calibration": {"displacement_mm": (self.displacements * mm).tolist(), "voltage_v": self.voltages.tolist()},
            "budget": _budgets(self.eq31, self.gum, self.monte_carlo),
            "inputs": {
                i.name: {"value": i.value, "tolerance": i.tolerance, "std": i.standard_uncertainty}
                for i in self.manifold.inputs
            },
            "paper": self.manifold.paper,
        }


def calibrate_lts(
    manifolds: list[LtsManifold], x_act: np.ndarray, trials: int | None = None, seed: int = 0
) -> list[LtsResult]:
    """The actual scale factor per manifold with its Eq. (31), GUM and Monte Carlo uncertainties."""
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


def positions_from_voltages(dV: np.ndarray, manifold: LtsManifold) -> tuple[np.ndarray, np.ndarray]:
    """Disc positions [m] from LTS voltage changes [V] by the exact relation, and their standard uncertainty.

    The position is :func:`checkvalve.physics.optics.actual_displacement` (Eqs. 37-40 inverted). The
    per-sample standard uncertainty is GUM first order over the geometry and indices (their errors are
    common to all samples: fully correlated in time), with sensitivities by the complex step,
    evaluated for all samples at once.
    """
    dV = np.asarray(dV, dtype=float)
    v = manifold.nominal()
    names = ("C1", "C2", "L_s", "n_a", "n_p", "n_o", "t_a", "t_p", "C_app")
    with np.errstate(invalid="ignore", divide="ignore"):  # an invalid sample (NaN) stays NaN, silently
        x = optics.actual_displacement(dV, *(v[n] for n in names))
        var = np.zeros_like(x)
        h = 1e-30
        for inp in manifold.inputs:
            u = inp.standard_uncertainty
            if u == 0.0:
                continue
            args = [complex(v[n]) + (1j * h if n == inp.name else 0.0) for n in names]
            dx = np.imag(optics.actual_displacement(dV.astype(complex), *args)) / h
            var += (dx * u) ** 2
    return x, np.sqrt(var)


def scale_factor_uncertainty(path: str | Path, manifold: str) -> float | None:
    """The relative standard uncertainty of a manifold's actual scale factor, from a ``calibrate lts``
    result (``lts.json``: its Monte Carlo value); None for a geometry TOML, which has no result yet."""
    path = Path(path)
    if path.suffix == ".toml":
        return None
    try:
        return float(json.loads(path.read_text())["manifolds"][manifold]["monte_carlo"]["std_percent"]) / 100.0
    except (OSError, json.JSONDecodeError, KeyError, TypeError, ValueError):
        raise DatasetError(
            f"{path}: no manifolds.{manifold}.monte_carlo.std_percent (a calibrate lts result)"
        ) from None


def load_lts_manifolds(path: str | Path) -> dict[str, LtsManifold]:
    """The LTS manifolds of a geometry TOML or of a ``calibrate lts`` result (``lts.json``), by name."""
    path = Path(path)
    if path.suffix == ".toml":
        return {m.name: m for m in load_lts_geometry(path)[0]}
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise DatasetError(f"{path}: no such file") from None
    except json.JSONDecodeError as exc:
        raise DatasetError(f"{path}: not valid JSON ({exc})") from None
    out = {}
    for name, m in data.get("manifolds", {}).items():
        try:
            inputs = tuple(
                UncertainInput(
                    n, float(m["inputs"][n]["value"]), tolerance=m["inputs"][n]["tolerance"], std=m["inputs"][n]["std"]
                )
                for n in _LTS_NAMES
            )
        except (KeyError, TypeError, ValueError):
            raise DatasetError(
                f"{path}: manifolds.{name} lacks the geometry inputs of a calibrate lts result"
            ) from None
        out[name] = LtsManifold(name, inputs)
    if not out:
        raise DatasetError(f"{path}: no manifolds (expected a calibrate lts result or a geometry TOML)")
    return out
