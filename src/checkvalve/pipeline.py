"""Calibration runs end to end: read the inputs, fit, write the result files.

Each function here is what one CLI subcommand calls; the report will call the same functions.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from checkvalve import __version__
from checkvalve.estimation.cd import fit_discharge_coefficient, load_bench_data
from checkvalve.io.output import file_sha256, write_files
from checkvalve.io.tables import parse_column_mapping
from checkvalve.parameters import load_parameters, overlay_toml

__all__ = [
    "CalibrationRun",
    "calibrate_cd",
    "CD_FILES",
    "OpticsRun",
    "calibrate_refractive",
    "calibrate_lts_geometry",
    "calibrate_contact",
]


#: the files a Cd calibration writes into its output folder
CD_FILES = ("cd_fit.json", "cd_overlay.toml", "cd_fit.png", "cd_residuals.png")


@dataclass(frozen=True)
class CalibrationRun:
    """What a calibration run produced: its result object, the output folder and the files written."""

    result: object
    out_dir: Path
    files: tuple[Path, ...]


def calibrate_cd(
    csv_path: str | Path,
    out_dir: str | Path | None = None,
    overlays: Sequence[str | Path] = (),
    sets: Sequence[str] = (),
    columns: str | None = None,
    loss: str = "linear",
    starts: int = 8,
    drop_invalid: bool = False,
    absolute_sigma: bool = False,
    force: bool = False,
) -> CalibrationRun:
    """Fit the discharge-coefficient correlation to a flow-bench CSV and write the result files.

    ``out_dir`` defaults to ``reports/cd/<file stem>/``. Written (all or none): ``cd_fit.json``,
    ``cd_overlay.toml`` (only for a converged fit; loadable by ``calibrate simulate --params``),
    ``cd_fit.png`` and ``cd_residuals.png``. Existing files are kept unless ``force``.
    """
    from checkvalve.report.cd import plot_cd_fit, plot_cd_residuals

    csv_path = Path(csv_path)
    out = Path(out_dir) if out_dir is not None else Path("reports") / "cd" / csv_path.stem
    pset = load_parameters(overlays=overlays, sets=sets)
    data = load_bench_data(csv_path, parse_column_mapping(columns), drop_invalid)
    result = fit_discharge_coefficient(data, pset, loss=loss, starts=starts, absolute_sigma=absolute_sigma)
    stamp = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    payload = result.to_dict()
    payload["provenance"] = {"checkvalve": __version__, "created": stamp, "loss": loss, "starts": starts}
    writers = {
        out / "cd_fit.json": lambda p: p.write_text(json.dumps(payload, indent=2, allow_nan=True)),
        out / "cd_fit.png": lambda p: plot_cd_fit(result, p),
        out / "cd_residuals.png": lambda p: plot_cd_residuals(result, p),
    }
    if result.fit.success:
        text = overlay_toml(
            result.overlay_values(),
            source=f"calibrate cd {csv_path.name} (sha256 {data.sha256[:12]}, {stamp})",
            header=f"Discharge-coefficient correlation fitted by checkvalve {__version__} to {csv_path}\n"
            f"Valid for Re {result.reynolds_range[0]:.4g} to {result.reynolds_range[1]:.4g}",
        )
        writers[out / "cd_overlay.toml"] = lambda p: p.write_text(text)
    files = write_files(writers, overwrite=force)
    return CalibrationRun(result=result, out_dir=out, files=tuple(files))


@dataclass(frozen=True)
class OpticsRun:
    results: list
    out_dir: Path
    files: tuple[Path, ...]
    payload: dict


def _provenance(path: Path, trials, seed) -> dict:
    return {
        "checkvalve": __version__,
        "created": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "input": str(path),
        "sha256": file_sha256(path),
        "monte_carlo_trials": trials if trials is not None else "adaptive (JCGM 101 7.9)",
        "seed": seed,
    }


def calibrate_refractive(
    toml_path: str | Path,
    out_dir: str | Path | None = None,
    trials: int | None = None,
    seed: int = 0,
    force: bool = False,
) -> OpticsRun:
    """Refractive indices (Eq. 30) with Eq. 31, GUM and Monte Carlo uncertainties; writes ``refractive.json``
    and ``refractive_budget.png`` into ``out_dir`` (default ``reports/refractive/<file stem>/``)."""
    from checkvalve.estimation.optics import calibrate_refractive_indices, load_refractive_experiment
    from checkvalve.report.optics import plot_budgets

    path = Path(toml_path)
    out = Path(out_dir) if out_dir is not None else Path("reports") / "refractive" / path.stem
    results = calibrate_refractive_indices(load_refractive_experiment(path), trials, seed)
    payload = {
        "materials": {r.sample.name: r.to_dict() for r in results},
        "provenance": _provenance(path, trials, seed),
    }
    budgets = {r.sample.name: [r.eq31, r.gum, r.monte_carlo] for r in results}
    files = write_files(
        {
            out / "refractive.json": lambda p: p.write_text(json.dumps(payload, indent=2)),
            out / "refractive_budget.png": lambda p: plot_budgets(budgets, p, "Refractive index: uncertainty budget"),
        },
        overwrite=force,
    )
    return OpticsRun(results, out, tuple(files), payload)


def calibrate_lts_geometry(
    toml_path: str | Path,
    out_dir: str | Path | None = None,
    indices: str | Path | None = None,
    trials: int | None = None,
    seed: int = 0,
    convert: str | Path | None = None,
    force: bool = False,
) -> OpticsRun:
    """LTS actual scale factors (Eqs. 32-41) with their uncertainties; writes ``lts.json``,
    ``lts_calibration.png`` and ``lts_budget.png`` into ``out_dir`` (default ``reports/lts/<file stem>/``).

    ``indices``: a ``refractive.json`` whose oil and acrylic indices replace the file's. ``convert``: a
    trace file whose ``*_lts_voltage`` channels become ``*_position`` (exact relation) and
    ``*_position_sigma`` channels, written as ``<trace stem>_positions.h5`` in ``out_dir``.
    """
    from checkvalve.estimation.optics import calibrate_lts, load_lts_geometry
    from checkvalve.report.optics import plot_budgets, plot_lts_calibration

    path = Path(toml_path)
    out = Path(out_dir) if out_dir is not None else Path("reports") / "lts" / path.stem
    manifolds, x_act = load_lts_geometry(path, indices)
    converted = _converted_traces(convert, manifolds) if convert is not None else None
    results = calibrate_lts(manifolds, x_act, trials, seed)
    payload = {
        "manifolds": {r.manifold.name: r.to_dict() for r in results},
        "provenance": _provenance(path, trials, seed),
    }
    if indices is not None:
        payload["provenance"]["indices"] = str(indices)
    budgets = {r.manifold.name: [r.eq31, r.gum, r.monte_carlo] for r in results}
    writers = {
        out / "lts.json": lambda p: p.write_text(json.dumps(payload, indent=2)),
        out / "lts_calibration.png": lambda p: plot_lts_calibration(results, p),
        out / "lts_budget.png": lambda p: plot_budgets(budgets, p, "LTS actual scale factor: uncertainty budget"),
    }
    if converted is not None:
        from checkvalve.io.traces import write_traces

        target = out / f"{Path(convert).stem}_positions.h5"
        writers[target] = lambda p: write_traces(p, converted, overwrite=True)
    files = write_files(writers, overwrite=force)
    return OpticsRun(results, out, tuple(files), payload)


def _converted_traces(trace_path, manifolds):
    """The trace file with positions (and their uncertainty) from its LTS voltage channels."""
    from dataclasses import replace

    from checkvalve.errors import DatasetError
    from checkvalve.estimation.optics import positions_from_voltages
    from checkvalve.io.traces import read_traces

    traces = read_traces(trace_path)
    by_name = {m.name: m for m in manifolds}
    channels = dict(traces.channels)
    done = []
    for valve in ("inlet", "delivery"):
        voltage = f"{valve}_lts_voltage"
        if voltage not in channels:
            continue
        if valve not in by_name:
            raise DatasetError(f"{trace_path}: has {voltage!r} but the geometry has no [manifolds.{valve}]")
        x, u = positions_from_voltages(channels[voltage], by_name[valve])
        channels[f"{valve}_position"] = x
        channels[f"{valve}_position_sigma"] = u
        done.append(valve)
    if not done:
        raise DatasetError(
            f"{trace_path}: no voltage channel to convert (expected 'inlet_lts_voltage' or 'delivery_lts_voltage')"
        )
    attrs = dict(traces.attributes)
    attrs["positions_from_lts"] = ", ".join(done) + " (exact relation, Eqs. 37-40 inverted)"
    return replace(traces, channels=channels, attributes=attrs)


def calibrate_contact(
    trace_paths: Sequence[str | Path],
    valve: str,
    free: Sequence[str] | None = None,
    overlays: Sequence[str | Path] = (),
    sets: Sequence[str] = (),
    out_dir: str | Path | None = None,
    lts: str | Path | None = None,
    scale_factor: float | None = None,
    settings=None,
    profiles: bool = True,
    force: bool = False,
    progress=None,
) -> CalibrationRun:
    """Fit the seat and stop parameters of one valve to one or more trace files; write the results.

    Written into ``out_dir`` (default ``reports/contact/<valve>/``), all or nothing, after a successful
    fit only: ``contact_fit.json``, ``contact_overlay.toml`` (the parameters the data determine at
    least on one side; loadable by ``calibrate simulate --params``), ``contact_positions.png``,
    ``contact_residuals.png`` and, with profiles, ``contact_profiles.png``.
    """
    from checkvalve.estimation.contact import (
        DEFAULT_FREE,
        FREE_PARAMETERS,
        ContactSettings,
        fit_contact,
        prepare_experiment,
    )
    from checkvalve.io.traces import read_traces
    from checkvalve.report.contact import plot_contact_positions, plot_contact_residuals, plot_profiles

    settings = settings or ContactSettings()
    free = tuple(free) if free else DEFAULT_FREE
    pset = load_parameters(overlays=overlays, sets=sets)
    manifold = None
    if lts is not None:
        from checkvalve.errors import DatasetError
        from checkvalve.estimation.optics import load_lts_manifolds, scale_factor_uncertainty

        manifolds = load_lts_manifolds(lts)
        if valve not in manifolds:
            raise DatasetError(f"{lts}: no manifold {valve!r} (manifolds: {', '.join(manifolds)})")
        manifold = manifolds[valve]
    experiments = [
        prepare_experiment(read_traces(p), valve, pset, settings, str(p), manifold, scale_factor) for p in trace_paths
    ]
    result = fit_contact(experiments, pset, valve, free, settings, profiles=profiles, progress=progress)
    out = Path(out_dir) if out_dir is not None else Path("reports") / "contact" / valve
    stamp = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    payload = result.to_dict()
    if manifold is not None and (u_scale := scale_factor_uncertainty(lts, valve)) is not None:
        if progress:
            progress("scale-factor sensitivity: refitting with positions scaled by 1%")
        payload["scale_factor"] = _scale_factor_sensitivity(result, experiments, pset, free, settings, u_scale)
    payload["provenance"] = {
        "checkvalve": __version__,
        "created": stamp,
        "traces": [str(p) for p in trace_paths],
        "lts": str(lts) if lts else None,
        "scale_factor_mm_per_v": scale_factor * 1e3 if scale_factor else None,
        "settings": {k: v for k, v in vars(settings).items()},
    }
    keep = {
        p.name: p for p in result.parameters if p.identifiability != "not_identifiable" and FREE_PARAMETERS[p.name][1]
    }
    values = {FREE_PARAMETERS[n][1].format(v=valve): p.value for n, p in keep.items()}
    writers = {
        out / "contact_fit.json": lambda p: p.write_text(json.dumps(payload, indent=2)),
        out / "contact_positions.png": lambda p: plot_contact_positions(result, p),
        out / "contact_residuals.png": lambda p: plot_contact_residuals(result, p),
    }
    if profiles:
        writers[out / "contact_profiles.png"] = lambda p: plot_profiles(result, p)
    if values:
        skipped = [p.name for p in result.parameters if p.name not in keep]
        text = overlay_toml(
            values,
            source=f"calibrate contact {valve} ({len(trace_paths)} file(s), {stamp})",
            header=f"Contact parameters of the {valve} valve fitted by checkvalve {__version__}\n"
            + (f"Not written (not identifiable or not a model parameter): {', '.join(skipped)}" if skipped else ""),
        )
        writers[out / "contact_overlay.toml"] = lambda p: p.write_text(text)
    files = write_files(writers, overwrite=force)
    return CalibrationRun(result=result, out_dir=out, files=tuple(files))


_SCALE_STEP = 0.01  # relative change of the positions for the scale-factor sensitivity


def _scale_factor_sensitivity(result, experiments, pset, free, settings, u_scale: float) -> dict:
    """How the fitted contact parameters move with the LTS scale factor (Eq. 41 scales every position).

    The fit is repeated on positions scaled by ``1 + _SCALE_STEP`` (no profiles, started at the optimum);
    ``d ln p / d ln s`` per parameter (``d p / d ln s`` [SI] for the linear ones, offset and delay), and
    the standard error with the scale factor's uncertainty ``u_scale`` (relative) added in quadrature.
    """
    from dataclasses import replace

    from checkvalve.estimation.contact import FREE_PARAMETERS, fit_contact

    scaled = [
        replace(e, position=e.position * (1 + _SCALE_STEP), sigma_x=e.sigma_x * (1 + _SCALE_STEP)) for e in experiments
    ]
    start = {p.name: p.value for p in result.parameters}
    moved = fit_contact(scaled, pset, result.valve, free, settings, start=start, profiles=False)
    dlns = math.log1p(_SCALE_STEP)
    sens, total = {}, {}
    for p in result.parameters:
        q = moved.estimate(p.name).value
        if FREE_PARAMETERS[p.name][0] == "log":
            sens[p.name] = math.log(q / p.value) / dlns
            total[p.name] = math.hypot(p.stderr, p.value * sens[p.name] * u_scale)
        else:
            sens[p.name] = (q - p.value) / dlns
            total[p.name] = math.hypot(p.stderr, sens[p.name] * u_scale)
    return {
        "u_relative": u_scale,
        "sensitivity": sens,
        "sensitivity_note": "d ln p / d ln s (offset, delay: d p / d ln s in SI)",
        "stderr_with_scale": total,
    }
