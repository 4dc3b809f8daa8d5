"""The calibration stages end to end: read the inputs, fit (or predict), write the result files.

Each ``calibrate_*`` function is what one CLI subcommand calls (the optics stages are in
:mod:`checkvalve.workflow.optics_stages`); the recipes of ``calibrate run`` /
``calibrate report`` call the same functions (:mod:`checkvalve.workflow.runner`), and the pump stage,
:func:`predict_pump`, too.

The shared parameters: the stage functions take these with the same meaning; each function's docstring
names the ones it takes and refers here.

out_dir : str or Path or None
    The output folder, created if needed; ``None`` (where allowed) for the function's default under
    ``reports/``. It holds the command's owner record (:mod:`checkvalve.io.ownership`); a folder that
    another command or a recipe owns is an :class:`OutputExistsError`, raised before any work.
force : bool
    Replace the command's earlier result set in the folder, as a whole; without it an earlier result is
    an :class:`OutputExistsError`, raised before any work. A file that no owner record lists is never
    replaced.
overlays : sequence of str or Path
    Parameter-set overlay TOML files applied, in order, over the packaged parameter set.
sets : sequence of str
    ``--set``-style ``key=value`` entries applied after the overlays.
toml_path : str or Path
    The experiment description (TOML) the optics calibration reads.
trials : int or None
    Monte Carlo trials of the uncertainty evaluation; ``None`` for the adaptive procedure of
    JCGM 101 section 7.9.
seed : int
    Seed of the Monte Carlo generator; the results depend on it and on nothing else.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from checkvalve import __version__
from checkvalve.estimation.cd import fit_discharge_coefficient, load_bench_data
from checkvalve.io.output import file_sha256, write_files
from checkvalve.io.ownership import check_result_folder, write_result_set
from checkvalve.io.tables import parse_column_mapping
from checkvalve.parameters import load_parameters, overlay_toml
from checkvalve.workflow import results as res

__all__ = [
    "CalibrationRun",
    "calibrate_cd",
    "CD_FILES",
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
    """What a calibration run produced: its result object (for the pump: the :class:`PumpStageResult`
    written), the output folder and the files written."""

    result: object
    out_dir: Path
    files: tuple[Path, ...]


def import_rig(recording: str | Path, map_path: str | Path, out_dir: str | Path) -> CalibrationRun:
    """A rig recording through its channel map into ``out_dir``: the trace file (:data:`IMPORTED_TRACE`)
    and ``import.json`` (what became of each channel), both replaced (the import stage of a recipe).

    Parameters
    ----------
    recording : str or Path
        The rig recording.
    map_path : str or Path
        The channel map (TOML): which recorded channel is which quantity, in which unit.
    out_dir : str or Path
        The output folder (see the module docstring).

    Returns
    -------
    CalibrationRun
        The import summary as ``result``, and the trace file and ``import.json`` as ``files``.

    Raises
    ------
    DatasetError
        If the recording or the map cannot be read or do not match.
    """
    from checkvalve.io.rig import import_recording

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summary = import_recording(recording, map_path, out / IMPORTED_TRACE, overwrite=True)
    payload = res.ImportStageResult(
        summary,
        res.ImportProvenance(
            __version__,
            _stamp(),
            res.FileRef(str(recording), file_sha256(recording)),
            res.FileRef(str(map_path), file_sha256(map_path)),
        ),
    )
    files = write_files({out / "import.json": lambda p: p.write_text(payload.to_json())}, True)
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

    Parameters
    ----------
    csv_path : str or Path
        The flow-bench table.
    out_dir, overlays, sets, force
        The shared stage parameters (see the module docstring).
    columns : str or None, optional
        The ``--columns`` mapping, ``"flow_rate=Q,pressure_drop=dP"`` (schema name = the file's column).
    loss : str, optional
        ``"linear"`` (least squares), or the robust ``"soft_l1"`` or ``"huber"``.
    starts : int, optional
        Starting points of the multi-start fit.
    drop_invalid : bool, optional
        Drop rows with non-finite or non-positive values instead of failing.
    absolute_sigma : bool, optional
        Take the effective-variance sigmas [-] as absolute (covariance not scaled by the reduced
        chi-square).
    sheet : str or None, optional
        The sheet of a workbook (.xlsx, .ods); default the first.
    drop_duplicates : bool, optional
        Fit a repeated row once.

    Returns
    -------
    CalibrationRun
        The fit result and the files written (``cd_overlay.toml`` only for a converged fit).

    Raises
    ------
    ParameterError
        If an overlay, a ``--set`` entry, the column mapping or the loss is not valid.
    DatasetError
        If the table is missing, malformed or has an invalid row (and ``drop_invalid`` is false).
    OutputExistsError
        If a result file exists and ``force`` is false.
    """
    from checkvalve.report.cd import cd_fit_figure, cd_residuals_figure
    from checkvalve.report.figures import save_figure

    csv_path = Path(csv_path)
    out = Path(out_dir) if out_dir is not None else Path("reports") / "cd" / csv_path.stem
    check_result_folder(out, "calibrate cd", force)
    pset = load_parameters(overlays=overlays, sets=sets)
    data = load_bench_data(
        csv_path, parse_column_mapping(columns), drop_invalid, sheet=sheet, drop_duplicates=drop_duplicates
    )
    result = fit_discharge_coefficient(data, pset, loss=loss, starts=starts, absolute_sigma=absolute_sigma)
    stamp = _stamp()
    payload = res.CdStageResult(result.to_record(), res.CdProvenance(__version__, stamp, loss, starts))
    writers = {
        "cd_fit.json": lambda p: p.write_text(payload.to_json()),
        "cd_fit.png": lambda p: save_figure(cd_fit_figure(result), p),
        "cd_residuals.png": lambda p: save_figure(cd_residuals_figure(result), p),
    }
    if result.fit.success:
        text = overlay_toml(
            result.overlay_values(),
            source=f"calibrate cd {csv_path.name} (sha256 {data.sha256[:12]}, {stamp})",
            header=f"Discharge-coefficient correlation fitted by checkvalve {__version__} to {csv_path}\n"
            f"Valid for Re {result.reynolds_range[0]:.4g} to {result.reynolds_range[1]:.4g}",
        )
        writers["cd_overlay.toml"] = lambda p: p.write_text(text)
    files = write_result_set(out, writers, "calibrate cd", force)
    return CalibrationRun(result=result, out_dir=out, files=tuple(files))


def _stamp() -> str:
    return datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")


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

    Parameters
    ----------
    trace_paths : sequence of str or Path
        The trace files (HDF5) with the valve's position [m] and the pressures [Pa].
    valve : str
        ``"inlet"`` or ``"delivery"``.
    free : sequence of str or None, optional
        The parameters to fit; default
        :data:`checkvalve.estimation.contact.DEFAULT_FREE`.
    overlays, sets, out_dir, force
        The shared stage parameters (see the module docstring; ``out_dir`` may be ``None``).
    lts : str or Path or None, optional
        An ``lts.json`` whose calibrated scale factor turns the traces' LTS voltages into positions, and
        whose uncertainty is propagated into the parameters' standard errors.
    scale_factor : float or None, optional
        A given LTS scale factor [m/V] instead (no uncertainty).
    settings : ContactSettings or None, optional
        The fit's options (phases, averaging, bounds, iterations, ...); default ``ContactSettings()``.
    profiles : bool, optional
        Compute profile-likelihood intervals (they decide identifiability).
    progress : callable or None, optional
        Called with one-line progress messages.

    Returns
    -------
    CalibrationRun
        The fit result and the files written.

    Raises
    ------
    ParameterError
        If the valve, a free parameter, an overlay or a ``--set`` entry is not valid.
    DatasetError
        If a trace file or ``lts`` is missing or malformed, or lacks a channel the fit needs.
    EstimationError
        If the fit cannot be set up or IPOPT does not solve it.
    OutputExistsError
        If a result file exists and ``force`` is false.
    """
    from checkvalve.estimation.contact import (
        DEFAULT_FREE,
        FREE_PARAMETERS,
        ContactSettings,
        fit_contact,
        prepare_experiments,
    )
    from checkvalve.estimation.lts_positions import scale_factor_uncertainty
    from checkvalve.io.traces import read_traces
    from checkvalve.report.contact import contact_positions_figure, contact_residuals_figure, profiles_figure
    from checkvalve.report.figures import save_figure

    out = Path(out_dir) if out_dir is not None else Path("reports") / "contact" / valve
    check_result_folder(out, "calibrate contact", force)
    settings = settings or ContactSettings()
    free = tuple(free) if free else DEFAULT_FREE
    pset = load_parameters(overlays=overlays, sets=sets)
    experiments = prepare_experiments(
        [(read_traces(p), str(p)) for p in trace_paths], valve, pset, settings, lts, scale_factor
    )
    u_scale = scale_factor_uncertainty(lts, valve) if lts is not None else None
    result = fit_contact(
        experiments,
        pset,
        valve,
        free,
        settings,
        profiles=profiles,
        progress=progress,
        scale_sensitivity=u_scale is not None,
    )
    stamp = _stamp()
    sensitivity = _scale_factor_sensitivity(result, u_scale) if u_scale is not None else None
    provenance = res.ContactProvenance(
        checkvalve=__version__,
        created=stamp,
        traces=tuple(str(p) for p in trace_paths),
        lts=str(lts) if lts else None,
        scale_factor_mm_per_v=scale_factor * 1e3 if scale_factor else None,
        settings=dict(vars(settings)),
    )
    payload = res.ContactStageResult(result.to_record(), sensitivity, provenance)
    keep = {
        p.name: p for p in result.parameters if p.identifiability != "not_identifiable" and FREE_PARAMETERS[p.name].key
    }
    values = {FREE_PARAMETERS[n].key.format(v=valve): p.value for n, p in keep.items()}
    writers = {
        "contact_fit.json": lambda p: p.write_text(payload.to_json()),
        "contact_positions.png": lambda p: save_figure(contact_positions_figure(result), p, 100),
        "contact_residuals.png": lambda p: save_figure(contact_residuals_figure(result), p, 100),
    }
    if profiles:
        writers["contact_profiles.png"] = lambda p: save_figure(profiles_figure(result), p, 100)
    if values:
        skipped = [p.name for p in result.parameters if p.name not in keep]
        text = overlay_toml(
            values,
            source=f"calibrate contact {valve} ({len(trace_paths)} file(s), {stamp})",
            header=f"Contact parameters of the {valve} valve fitted by checkvalve {__version__}\n"
            + (f"Not written (not identifiable or not a model parameter): {', '.join(skipped)}" if skipped else ""),
        )
        writers["contact_overlay.toml"] = lambda p: p.write_text(text)
    files = write_result_set(out, writers, "calibrate contact", force)
    return CalibrationRun(result=result, out_dir=out, files=tuple(files))


def _scale_factor_sensitivity(result, u_scale: float) -> res.ScaleFactorSensitivity:
    """How the fitted contact parameters move with the LTS scale factor (Eq. 41 scales every position).

    ``result.scale_sensitivity`` holds ``d ln p / d ln s`` per parameter (``d p / d ln s`` [SI] for the
    linear ones, offset and delay) at the optimum (:func:`~checkvalve.estimation.contact.fit_contact` with
    ``scale_sensitivity``); the standard error with the scale factor's uncertainty ``u_scale`` (relative)
    added in quadrature.
    """
    from checkvalve.estimation.contact import FREE_PARAMETERS

    sens, total = dict(result.scale_sensitivity), {}
    for p in result.parameters:
        scale = p.value if FREE_PARAMETERS[p.name].scale == "log" else 1.0
        total[p.name] = math.hypot(p.stderr, scale * sens[p.name] * u_scale)
    return res.ScaleFactorSensitivity(u_scale, sens, "d ln p / d ln s (offset, delay: d p / d ln s in SI)", total)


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
    condition names. The nominal states, Figure 16's stiction runs, then Monte Carlo (``samples`` draws,
    ``seed``) and GUM run on local processes or the Dask ``scheduler``; then the force estimates (the
    paper's Section 5 from the contact stages' traces beside the model's, and Figure 16:
    :mod:`checkvalve.workflow.force_estimates`). Writes
    ``pump.json`` and the pump figures (``pump_stiction.png``: Figure 16) into ``out_dir`` (replacing them).

    Parameters
    ----------
    calibrations : sequence of StageResult
        The successful ``cd`` and ``contact`` stages.
    conditions : sequence of str
        Names of packaged operating conditions.
    out_dir, overlays, seed
        The shared stage parameters (see the module docstring; ``out_dir`` is required).
    samples : int, optional
        Monte Carlo draws per condition (at least 2).
    scheduler : str or None, optional
        A Dask scheduler's address; ``None`` for local processes.
    workers : int or None, optional
        Local processes; default one per core.
    say : callable or None, optional
        Called with one-line progress messages.

    Returns
    -------
    CalibrationRun
        The :class:`PumpStageResult` written to ``pump.json``, and the files.

    Raises
    ------
    ParameterError
        If a condition or an overlay is not valid, or the scheduler cannot be reached.
    SolverError
        If the nominal cyclic steady state of a condition does not converge.
    """
    import time

    import numpy as np

    from checkvalve.parameters import load_condition
    from checkvalve.report.figures import save_figure, stiction_figure
    from checkvalve.report.pump import plot_budgets, plot_prediction_histograms, revolution_figure
    from checkvalve.workflow.calibrated import calibrated_model
    from checkvalve.workflow.executors import open_executor
    from checkvalve.workflow.figure16 import FIGURE16_CONDITION, start_stiction_runs
    from checkvalve.workflow.force_estimates import estimate_forces
    from checkvalve.workflow.prediction import nominal_states, propagate_to_predictions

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
        # the nominal states side by side; Figure 16's stiction runs queued ahead of the Monte Carlo solves
        solved = nominal_states(pset, conditions, executor)
        fig16 = solved.get(FIGURE16_CONDITION)
        films = start_stiction_runs(fig16[0], executor) if fig16 else None
        predictions, nominal = propagate_to_predictions(
            pset, groups, conditions, samples, seed, executor, progress, nominal=solved
        )
        films = [f.result() for f in films] if films else None
    forces, stiction = estimate_forces(nominal, calibrations, say, films)  # Section 5 and Figure 16
    result = res.PumpStageResult(
        predictions=predictions,
        groups=tuple(
            res.PumpGroup(g.name, g.label, g.coordinates, tuple(np.sqrt(np.diag(g.covariance)).tolist()), g.keys)
            for g in groups
        ),
        held_fixed=tuple(held),
        stiction_film_h_m=pset.disc.film_thickness,
        nominal={name: res.NominalRun.from_dict(r.to_dict()) for name, r in nominal.items()},
        calibrated_values={k: v for k, v in pset.flat().items() if any(k in g.keys for g in groups)},
        wall_time_s=time.perf_counter() - t0,
        force_estimates=forces,
    )
    writers = {
        out / "pump.json": lambda p: p.write_text(result.to_json()),
        out / "pump_pressures.png": lambda p: save_figure(revolution_figure(nominal, ("pressures",)), p),
        out / "pump_valve_flows.png": lambda p: save_figure(revolution_figure(nominal, ("flows",)), p),
        out / "pump_histograms.png": lambda p: plot_prediction_histograms(predictions, p),
        out / "pump_budgets.png": lambda p: plot_budgets(predictions, p),
    }
    if stiction is not None:
        writers[out / "pump_stiction.png"] = lambda p: save_figure(stiction_figure(stiction), p)
    return CalibrationRun(result=result, out_dir=out, files=tuple(write_files(writers, overwrite=True)))
