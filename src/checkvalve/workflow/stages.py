"""The calibration stages end to end: read the inputs, fit (or predict), write the result files.

Each ``calibrate_*`` function is what one CLI subcommand calls; the recipes of ``calibrate run`` /
``calibrate report`` call the same functions (:mod:`checkvalve.workflow.runner`), and the pump stage,
:func:`predict_pump`, too.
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
from checkvalve.io.output import file_sha256, json_safe, write_files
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
    "predict_pump",
    "import_rig",
    "IMPORTED_TRACE",
]

#: the trace file an import stage writes into its folder
IMPORTED_TRACE = "trace.h5"


#: the files a Cd calibration writes into its output folder
CD_FILES = ("cd_fit.json", "cd_overlay.toml", "cd_fit.png", "cd_residuals.png")


@dataclass(frozen=True)
class CalibrationRun:
    """What a calibration run produced: its result object, the output folder and the files written."""

    result: object
    out_dir: Path
    files: tuple[Path, ...]


def import_rig(recording: str | Path, map_path: str | Path, out_dir: str | Path) -> CalibrationRun:
    """A rig recording through its channel map into ``out_dir``: the trace file (:data:`IMPORTED_TRACE`)
    and ``import.json`` (what became of each channel), both replaced (the import stage of a recipe)."""
    from checkvalve.io.rig import import_recording

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summary = import_recording(recording, map_path, out / IMPORTED_TRACE, overwrite=True)
    payload = summary.to_dict()
    payload["provenance"] = {
        "checkvalve": __version__,
        "created": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "recording": {"path": str(recording), "sha256": file_sha256(recording)},
        "map": {"path": str(map_path), "sha256": file_sha256(map_path)},
    }
    files = write_files({out / "import.json": lambda p: p.write_text(json.dumps(json_safe(payload), indent=2))}, True)
    return CalibrationRun(result=summary, out_dir=out, files=(out / IMPORTED_TRACE, *files))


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
    sheet: str | None = None,
    drop_duplicates: bool = False,
    force: bool = False,
) -> CalibrationRun:
    """Fit the discharge-coefficient correlation to a flow-bench table (CSV, .xlsx, .ods) and write the
    result files; ``sheet`` picks a workbook's sheet, ``drop_duplicates`` fits a repeated row once.

    ``out_dir`` defaults to ``reports/cd/<file stem>/``. Written (all or none): ``cd_fit.json``,
    ``cd_overlay.toml`` (only for a converged fit; loadable by ``calibrate simulate --params``),
    ``cd_fit.png`` and ``cd_residuals.png``. Existing files are kept unless ``force``.
    """
    from checkvalve.report.cd import plot_cd_fit, plot_cd_residuals

    csv_path = Path(csv_path)
    out = Path(out_dir) if out_dir is not None else Path("reports") / "cd" / csv_path.stem
    pset = load_parameters(overlays=overlays, sets=sets)
    data = load_bench_data(
        csv_path, parse_column_mapping(columns), drop_invalid, sheet=sheet, drop_duplicates=drop_duplicates
    )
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
    """What an optics calibration produced: its results, the output folder, the files, the JSON payload."""

    results: list
    out_dir: Path
    files: tuple[Path, ...]
    payload: dict

    def summary(self) -> str:
        """The indices (``calibrate refractive``) or scale factors (``calibrate lts``) as a table, with the
        paper's values beside them."""
        prov = self.payload["provenance"]
        out: list[str] = []
        if "materials" in self.payload:
            out.append(
                f"Refractive indices from {prov['input']} (Eq. 30); "
                "uncertainties: Eq. 31 bound, GUM and Monte Carlo std"
            )
            out.append(
                f"  {'material':16s}{'n':>9s}{'Eq.31 [%]':>11s}{'GUM [%]':>9s}{'MC [%]':>8s}{'MC 95% interval':>20s}"
                f"{'GUM ok':>8s}{'err [%]':>9s}   {'Table 3: n':>10s}{'Eq.31 [%]':>11s}{'err [%]':>9s}"
            )
            for name, d in self.payload["materials"].items():
                mc, p = d["monte_carlo"], d["paper"]
                lo, hi = mc["ci95"]
                out.append(
                    f"  {name:16s}{d['n']:9.4f}{d['u_eq31_percent']:11.4f}{d['u_gum_percent']:9.4f}"
                    f"{mc['std_percent']:8.4f}   [{lo:.4f}, {hi:.4f}]{'yes' if mc['gum_validated'] else 'no':>8s}"
                    f"{_g4(d['error_percent']):>9s}"
                    f"   {_g4(p.get('paper_n')):>10s}{_g4(p.get('paper_u_eq31_percent')):>11s}"
                    f"{_g4(p.get('paper_error_percent')):>9s}"
                )
            out.append(
                "  largest share of the GUM variance: "
                + "; ".join(f"{r.sample.name} {r.gum.dominant()}" for r in self.results)
            )
            out.append(
                "  GUM ok: the GUM interval agrees with the Monte Carlo one within the JCGM 101 8 tolerance (2 digits)"
            )
        else:
            source = f"indices from {prov['indices']}" if prov.get("indices") else "indices from the geometry file"
            out.append(f"LTS actual scale factors from {prov['input']} (Eqs. 32-41; {source})")
            out.append(
                f"  {'manifold':10s}{'C_act [mm/V]':>13s}{'Eq.31 [%]':>11s}{'GUM [%]':>9s}{'MC [%]':>8s}{'GUM ok':>8s}"
                f"{'linearity [um]':>16s}{'oil gap [mm]':>14s}   {'paper [mm/V]':>12s}{'Eq.31 [%]':>11s}"
            )
            for name, d in self.payload["manifolds"].items():
                mc, p = d["monte_carlo"], d["paper"]
                out.append(
                    f"  {name:10s}{d['scale_factor_mm_per_v']:13.4f}{d['u_eq31_percent']:11.4f}"
                    f"{d['u_gum_percent']:9.4f}{mc['std_percent']:8.4f}{'yes' if mc['gum_validated'] else 'no':>8s}"
                    f"{d['linearity_um']:16.4f}"
                    f"{d['oil_gap_mm']:14.3f}   {_g4(p.get('paper_scale_factor')):>12s}"
                    f"{_g4(p.get('paper_u_eq31_percent')):>11s}"
                )
            out.append(
                "  largest share of the GUM variance: "
                + "; ".join(f"{r.manifold.name} {r.gum.dominant()}" for r in self.results)
            )
        return "\n".join(out)


def _g4(x) -> str:
    return "-" if x is None else f"{x:.4g}"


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


def predict_pump(
    calibrations: Sequence,
    conditions: Sequence[str],
    out_dir: str | Path,
    overlays: Sequence[str | Path] = (),
    samples: int = 200,
    seed: int = 0,
    scheduler: str | None = None,
    workers: int | None = None,
    say=None,
) -> CalibrationRun:
    """The pump's predictions at cyclic steady state with the calibrated uncertainty propagated.

    ``calibrations`` are the earlier stages (:class:`checkvalve.workflow.runner.StageResult`) whose results
    make the calibrated set (:func:`checkvalve.workflow.calibrated.calibrated_model`); ``conditions`` are
    condition names. Monte Carlo (``samples`` draws, ``seed``) and GUM run on local processes or the Dask
    ``scheduler``. Writes ``pump.json`` and the pump figures into ``out_dir`` (replacing them).
    """
    import time

    import numpy as np

    from checkvalve.parameters import load_condition
    from checkvalve.report.pump import plot_budgets, plot_prediction_histograms, plot_pressures, plot_valve_flows
    from checkvalve.workflow.calibrated import calibrated_model
    from checkvalve.workflow.executors import open_executor
    from checkvalve.workflow.prediction import propagate_to_predictions

    out = Path(out_dir)
    base = load_parameters(overlays=overlays)
    pset, groups, held = calibrated_model(base, calibrations)
    conditions = [load_condition(c) for c in conditions]
    t0 = time.perf_counter()
    last = [0.0]
    say = say or (lambda m: None)

    def progress(done: int, total: int) -> None:
        now = time.perf_counter()
        if done == total or now - last[0] > 5.0:
            last[0] = now
            say(f"{done}/{total} cyclic steady states ({now - t0:.0f} s)")

    say(
        f"{samples} Monte Carlo samples x {len(conditions)} conditions on "
        + (scheduler or f"{workers or 'all'} local process(es)")
    )
    with open_executor(scheduler, workers) as executor:
        result = propagate_to_predictions(pset, groups, conditions, samples, seed, executor, progress)
    nominal = result.pop("nominal")
    result["groups"] = [
        {
            "name": g.name,
            "label": g.label,
            "coordinates": list(g.coordinates),
            "std": np.sqrt(np.diag(g.covariance)).tolist(),
            "keys": list(g.keys),
        }
        for g in groups
    ]
    result["held_fixed"] = held
    result["stiction_film_h_m"] = pset.disc.film_thickness
    result["nominal"] = {name: res.to_dict() for name, res in nominal.items()}
    result["calibrated_values"] = {k: v for k, v in pset.flat().items() if any(k in g.keys for g in groups)}
    result["wall_time_s"] = time.perf_counter() - t0
    writers = {
        out / "pump.json": lambda p: p.write_text(json.dumps(json_safe(result), indent=1)),
        out / "pump_pressures.png": lambda p: plot_pressures(nominal, p),
        out / "pump_valve_flows.png": lambda p: plot_valve_flows(nominal, p),
        out / "pump_histograms.png": lambda p: plot_prediction_histograms(result, p),
        out / "pump_budgets.png": lambda p: plot_budgets(result, p),
    }
    return CalibrationRun(result=result, out_dir=out, files=tuple(write_files(writers, overwrite=True)))
