"""The Python API for notebooks and scripts: each calibration step as one function that returns its result.

The functions call the library functions the ``calibrate`` subcommands call (and, given ``out``, the
very stage functions of :mod:`checkvalve.workflow.stages`, which also write the result files), so a
result here is the result the command line prints. Every result shows as a table in a notebook
(``_repr_html_``) and draws its report figures with ``plot()``.

========================  ===========================================  ===============================
function                  what                                         command line
========================  ===========================================  ===============================
:func:`load_parameters`   the parameter set (Table 1 + overlays)       ``calibrate params``
:func:`load_condition`    an operating condition                       ``calibrate conditions``
:func:`simulate`          the cyclic steady state of a condition       ``calibrate simulate``
:func:`fit_cd`            the Cd correlation from flow-bench data      ``calibrate cd``
:func:`read_traces`       a trace file                                 (input of ``calibrate contact``)
:func:`fit_contact`       seat and stop parameters from traces         ``calibrate contact``
:func:`import_recording`  a rig recording through its channel map      ``calibrate import``
:func:`propagate`         the calibrated uncertainty into predictions  the ``pump`` recipe
:func:`run_report`        every recipe and the HTML report             ``calibrate report``
========================  ===========================================  ===============================
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from checkvalve import _API
from checkvalve.errors import ParameterError
from checkvalve.io.rig import import_recording as import_recording  # re-exported: the package top's API
from checkvalve.io.traces import Traces
from checkvalve.io.traces import read_traces as read_traces
from checkvalve.parameters import ParameterSet
from checkvalve.parameters import load_condition as load_condition
from checkvalve.parameters import load_parameters as load_parameters

if TYPE_CHECKING:
    import pandas as pd

    from checkvalve.design.cd_result import CdDesign
    from checkvalve.estimation.cd import CdFit
    from checkvalve.estimation.contact import ContactFit
    from checkvalve.parameters import OperatingCondition
    from checkvalve.simulation import SimulationResult, SolverSettings

__all__ = list(_API)  # the names the package top exports (checkvalve/__init__.py)

#: what ``params`` may be: a parameter set, an overlay TOML, several, or None for Table 1
Params = ParameterSet | str | Path | Sequence[str | Path] | None


def _overlays(params: Params) -> tuple[str | Path, ...]:
    if params is None:
        return ()
    if isinstance(params, ParameterSet):
        raise ParameterError("this call writes result files and needs the parameters as overlay paths, not a set")
    return (params,) if isinstance(params, str | Path) else tuple(params)


def _parameters(params: Params, sets: Sequence[str] = ()) -> ParameterSet:
    if isinstance(params, ParameterSet):
        if sets:
            raise ParameterError("sets apply to loaded parameters: give params as overlay paths (or None)")
        return params
    return load_parameters(overlays=_overlays(params), sets=sets)


def simulate(
    condition: str | OperatingCondition = "baseline",
    params: Params = None,
    *,
    sets: Sequence[str] = (),
    solver: SolverSettings | Mapping[str, str] | None = None,
    progress: Callable[[int, float], None] | None = None,
) -> SimulationResult:
    """The cyclic steady state of one operating condition (what ``calibrate simulate`` prints).

    Parameters
    ----------
    condition : str or OperatingCondition, optional
        A condition name (``calibrate conditions`` lists them) or a loaded condition.
    params : ParameterSet, path, sequence of paths or None, optional
        The parameter set, or overlay TOML files on Table 1 (e.g. a ``cd_overlay.toml``), or None for
        Table 1.
    sets : sequence of str, optional
        ``KEY=VALUE`` assignments as ``--set`` takes them: ``condition.*`` keys change the condition
        (given by name), the others the parameters.
    solver : SolverSettings or mapping of str to str, optional
        Solver settings, or ``--set solver.KEY=VALUE`` style overrides of the defaults (``{"rtol": "1e-9"}``).
    progress : callable, optional
        ``progress(revolution, residual)`` after each Newton revolution.

    Returns
    -------
    SimulationResult
        Metrics, the periodic revolution and warnings; ``result.periodic.converged`` says whether it converged.

    Raises
    ------
    checkvalve.errors.ParameterError
        An unknown condition or key, a bad value or unit.

    Examples
    --------
    >>> result = simulate("baseline")  # doctest: +SKIP
    >>> round(result.to_dict()["delivery_cc_per_rev"], 2)  # doctest: +SKIP
    1.76
    """
    from checkvalve.simulation import PumpSimulator, SolverSettings, apply_solver_settings

    condition_sets = [s for s in sets if s.partition("=")[0].strip().startswith("condition.")]
    pset = _parameters(params, [s for s in sets if s not in condition_sets])
    if isinstance(condition, str):
        condition = load_condition(condition, condition_sets)
    elif condition_sets:
        raise ParameterError("condition.* sets apply to a condition given by name")
    if not isinstance(solver, SolverSettings):
        solver = apply_solver_settings(SolverSettings(), dict(solver or {}))
    return PumpSimulator(pset, solver).steady_state(condition, progress=progress)


def fit_cd(
    table: str | Path | pd.DataFrame,
    params: Params = None,
    *,
    columns: str | Mapping[str, str] | None = None,
    sheet: str | None = None,
    loss: str = "linear",
    starts: int = 8,
    drop_invalid: bool = False,
    drop_duplicates: bool = False,
    absolute_sigma: bool = False,
    out: str | Path | None = None,
) -> CdFit:
    """The discharge-coefficient correlation (Eq. 27) fitted to flow-bench data (``calibrate cd``).

    Parameters
    ----------
    table : path or pandas.DataFrame
        A CSV/TXT, ``.xlsx`` or ``.ods`` table, or a DataFrame whose column labels are header cells with
        units: ``"opening [mm]"``, ``"flow_rate [L/min]"``, ``"pressure_drop [kPa]"``, optional
        ``"flow_rate_sigma [...]"``, ``"pressure_drop_sigma [...]"``, ``"temperature [degC]"``, ``"run"``
        (``"Öffnung (mm)"`` style too). Both go through the same checks
        (:func:`checkvalve.estimation.cd.load_bench_data`).
    params : ParameterSet, path, sequence of paths or None, optional
        The parameter set (the oil and the port diameter), overlays on Table 1, or None.
    columns : str or mapping of str to str, optional
        Schema name -> the table's column name: ``"flow_rate=Q"`` (as ``--columns``) or ``{"flow_rate": "Q"}``.
    sheet : str, optional
        The workbook sheet (default: the first with the bench columns).
    loss : str, optional
        ``"linear"``, ``"soft_l1"`` or ``"huber"``.
    starts : int, optional
        Multi-start count of the least-squares fit.
    drop_invalid : bool, optional
        Leave out rows with non-finite or non-positive values instead of failing.
    drop_duplicates : bool, optional
        Fit a repeated row once.
    absolute_sigma : bool, optional
        Take the stated uncertainties as absolute (no scaling of the covariance by the reduced chi-square).
    out : path, optional
        Also write what ``calibrate cd --out`` writes into this folder (``cd_fit.json``,
        ``cd_overlay.toml``, the figures; replaced), for :func:`propagate` and :func:`simulate`; then
        ``table`` must be a file and ``params`` overlay paths.

    Returns
    -------
    CdFit
        The coefficients with their covariance, the data and the fit statistics.

    Raises
    ------
    checkvalve.errors.DatasetError
        A one-line error naming the file (or ``DataFrame``), the column and the line (row).

    Examples
    --------
    >>> fit = fit_cd("datasets/cd_runs.csv")  # doctest: +SKIP
    >>> fit.reynolds_range  # doctest: +SKIP
    """
    if isinstance(columns, Mapping):
        columns = ",".join(f"{ours}={theirs}" for ours, theirs in columns.items())
    reading = {"drop_invalid": drop_invalid, "sheet": sheet, "drop_duplicates": drop_duplicates}
    fitting = {"loss": loss, "starts": starts, "absolute_sigma": absolute_sigma}
    if out is not None:
        from checkvalve.workflow.stages import calibrate_cd

        if not isinstance(table, str | Path):
            raise ParameterError("fit_cd: out needs the table as a file (a DataFrame is not written anywhere)")
        run = calibrate_cd(table, out, overlays=_overlays(params), columns=columns, **reading, **fitting, force=True)
        return run.result
    from checkvalve.estimation.cd import fit_discharge_coefficient, load_bench_data
    from checkvalve.io.tables import parse_column_mapping

    data = load_bench_data(table, parse_column_mapping(columns), **reading)
    return fit_discharge_coefficient(data, _parameters(params), **fitting)


def fit_contact(
    traces: str | Path | Traces | Sequence[str | Path | Traces],
    valve: str,
    *,
    free: Sequence[str] = ("k_seat", "c_seat", "k_stop", "c_stop"),
    lts: str | Path | None = None,
    scale_factor: float | None = None,
    params: Params = None,
    mask_invalid: bool = False,
    keep_outliers: bool = False,
    profiles: bool = True,
    progress: Callable[[str], None] | None = None,
    out: str | Path | None = None,
) -> ContactFit:
    """The seat and stop parameters of one valve fitted to position traces (``calibrate contact``).

    Parameters
    ----------
    traces : path, Traces, or a sequence of them
        Trace files (or traces read), fitted jointly.
    valve : str
        ``"inlet"`` or ``"delivery"``.
    free : sequence of str, optional
        The free parameters (:data:`checkvalve.estimation.contact.FREE_PARAMETERS`).
    lts : path, optional
        An LTS geometry TOML or a ``calibrate lts`` result (``lts.json``): positions from the LTS voltages
        (``--lts``).
    scale_factor : float, optional
        A constant LTS scale factor [m/V] instead (``--scale-factor`` is in mm/V).
    params : ParameterSet, path, sequence of paths or None, optional
        The parameter set (starting values, the valve), overlays on Table 1, or None.
    mask_invalid : bool, optional
        Leave invalid (NaN) samples out; a window ends at them (``--mask-invalid``).
    keep_outliers : bool, optional
        Keep isolated spikes in the data (``--keep-outliers``).
    profiles : bool, optional
        Compute the profile likelihoods and identifiability verdicts (the slow part).
    progress : callable, optional
        ``progress(message)`` on the fit's progress.
    out : path, optional
        Also write what ``calibrate contact --out`` writes into this folder (``contact_fit.json`` with the
        scale-factor sensitivity, ``contact_overlay.toml``, figures; replaced), for :func:`propagate` and
        :func:`simulate`; then ``traces`` must be files and ``params`` overlay paths.

    Returns
    -------
    ContactFit
        One estimate per free parameter, the fit statistics, the prepared experiments.

    Raises
    ------
    checkvalve.errors.DatasetError
        A bad trace file or LTS file, or a valve the LTS file has no manifold for.
    checkvalve.errors.ParameterError
        An unknown valve or free parameter.
    """
    from checkvalve.estimation.contact import ContactSettings, prepare_experiments
    from checkvalve.estimation.contact import fit_contact as fit

    items = [traces] if isinstance(traces, str | Path | Traces) else list(traces)
    settings = ContactSettings(mask_invalid=mask_invalid, reject_outliers=not keep_outliers)
    if out is not None:
        from checkvalve.workflow.stages import calibrate_contact

        if not all(isinstance(t, str | Path) for t in items):
            raise ParameterError("fit_contact: out needs the traces as files")
        return calibrate_contact(
            items, valve, free, _overlays(params), (), out, lts, scale_factor, settings, profiles, True, progress
        ).result
    pset = _parameters(params)
    read = [_read(item, i) for i, item in enumerate(items)]
    experiments = prepare_experiments(read, valve, pset, settings, lts, scale_factor)
    return fit(experiments, pset, valve, tuple(free), settings, profiles=profiles, progress=progress)


def _read(item: str | Path | Traces, i: int) -> tuple[Traces, str]:
    """Traces and what messages call them: the file, or ``traces[i]`` (its condition, if recorded)."""
    if isinstance(item, Traces):
        condition = item.attributes.get("condition")
        return item, f"traces[{i}]" + (f" ({condition})" if condition else "")
    return read_traces(item), str(item)


def _stage(item):
    """A calibration for :func:`propagate`: a stage result as it is, else a folder's cd or contact result."""
    from checkvalve.workflow.results import STAGE_RESULTS
    from checkvalve.workflow.runner import RESULT_FILE, StageResult

    if isinstance(item, StageResult):
        return item
    folder = Path(getattr(item, "out_dir", item))  # a CalibrationRun of the stages, or a folder
    for kind in ("cd", "contact"):
        path = folder / RESULT_FILE[kind]
        if path.is_file():
            data = STAGE_RESULTS[kind].from_json(path.read_text())
            return StageResult(name=folder.name, kind=kind, status="ok", hash="", out_dir=folder, data=data)
    raise ParameterError(
        f"{folder}: not a calibration result (expected {RESULT_FILE['cd']} or {RESULT_FILE['contact']} in it)"
    )


def propagate(
    calibrations: Sequence,
    conditions: Sequence[str] = ("baseline",),
    samples: int = 100,
    seed: int = 0,
    workers: int | None = None,
    *,
    params: str | Path | Sequence[str | Path] | None = None,
    out: str | Path | None = None,
    progress: Callable[[str], None] | None = None,
):
    """The calibrated uncertainty carried into the pump's predictions (the ``pump`` recipe).

    The calibrated parameter set and its uncertainty groups come from the results
    (:func:`checkvalve.workflow.calibrated.calibrated_model`); Monte Carlo and GUM run through
    :func:`checkvalve.workflow.stages.predict_pump`, as in ``calibrate report``.

    Parameters
    ----------
    calibrations : sequence
        Cd and contact results: folders holding ``cd_fit.json`` / ``contact_fit.json`` (written by
        ``fit_cd(..., out=...)``, ``fit_contact(..., out=...)``, ``calibrate cd/contact --out`` or a
        recipe), the stages' :class:`~checkvalve.workflow.stages.CalibrationRun`, or
        :class:`~checkvalve.workflow.runner.StageResult` objects.
    conditions : sequence of str, optional
        Condition names.
    samples : int, optional
        Monte Carlo samples per condition (at least 2).
    seed : int, optional
        The seed of the draws: the numbers depend on it and on nothing else.
    workers : int, optional
        Local processes (default: every core).
    params : path or sequence of paths, optional
        Overlays on Table 1 under the calibrated values.
    out : path, optional
        The folder for ``pump.json`` and the pump figures (default: a new temporary folder).
    progress : callable, optional
        ``progress(message)`` now and then.

    Returns
    -------
    object
        The prediction result of :func:`checkvalve.workflow.stages.predict_pump` (what ``pump.json`` holds).

    Raises
    ------
    checkvalve.errors.ParameterError
        A calibration that is no cd or contact result, fewer than 2 samples, an unknown condition.
    """
    from checkvalve.workflow.stages import predict_pump

    if samples < 2:
        raise ParameterError(f"samples must be at least 2, not {samples}")
    stages = [_stage(c) for c in calibrations]
    out = Path(out) if out is not None else Path(tempfile.mkdtemp(prefix="checkvalve-pump-"))
    run = predict_pump(stages, list(conditions), out, _overlays(params), samples, seed, workers=workers, say=progress)
    return run.result


def run_report(
    recipes: str | Path = "calibration",
    out: str | Path = "reports",
    samples: int | None = None,
    workers: int | None = None,
    force: bool = False,
    progress: Callable[[str], None] | None = None,
) -> Path:
    """Every recipe (cached where its inputs are unchanged) and the HTML report (``calibrate report``).

    Parameters
    ----------
    recipes : path, optional
        The folder of recipe files.
    out : path, optional
        Where each recipe's folder and the report go.
    samples : int, optional
        Monte Carlo samples of the pump recipe (default: the recipe's).
    workers : int, optional
        Local processes (default: every core).
    force : bool, optional
        Run every recipe again, ignoring the cache.
    progress : callable, optional
        ``progress(message)`` as the recipes run.

    Returns
    -------
    pathlib.Path
        The report's ``index.html``; a recipe that failed shows there.

    Raises
    ------
    checkvalve.errors.CheckvalveError
        Bad input of a recipe (a one-line error naming it).
    """
    from checkvalve.io.lock import folder_lock
    from checkvalve.io.ownership import claim_files
    from checkvalve.report.content import REPORT_FILES, write_report
    from checkvalve.workflow import RunContext, load_recipes, run_recipes

    if samples is not None and samples < 2:
        raise ParameterError(f"samples must be at least 2, not {samples}")
    command = f"checkvalve.run_report({str(recipes)!r}, {str(out)!r})"
    ctx = RunContext(Path(out), samples, workers=workers, force=force, progress=progress, command=command)
    recipes_found = load_recipes(recipes)
    with folder_lock(ctx.out_root, say=progress):  # as calibrate report: one run per folder, waiting its turn
        claim_files(ctx.out_root, REPORT_FILES, command, force=force)
        stages = run_recipes(recipes_found, None, ctx)
        files = write_report(stages, Path(recipes), ctx.out_root, command)
    return next(Path(f) for f in files if Path(f).name == "index.html")


def design_cd(
    bench: str | Path | pd.DataFrame | None = None, params: Params = None, *, fit: CdFit | None = None, **options
) -> CdDesign:
    """What to run on the flow bench next (``calibrate design cd``): the optimal runs for Eq. 27 over the
    Reynolds range the pump visits.

    Parameters
    ----------
    bench : path or pandas.DataFrame, optional
        Today's bench table (as :func:`fit_cd` reads it): its limits, its noise, the comparison; default
        the data of ``fit``.
    params : ParameterSet, path, sequence of paths or None, optional
        The parameter set (the oil, the port, the pump whose Reynolds range counts).
    fit : CdFit, optional
        The current estimate (default: ``bench`` fitted by :func:`fit_cd`).
    **options
        The keywords of :func:`checkvalve.design.cd.design_cd` (SI): ``points``, ``criterion`` (``"I"``,
        ``"D"``, ``"A"``), ``re_range`` ``(lo, hi)`` [-], ``openings`` ``(lo, hi, n)`` [m], ``flow_max``
        [m^3/s], ``conditions``.

    Returns
    -------
    CdDesign
        The plan, its predicted precision against today's bench, ``plan_csv()``, ``summary()``, ``plot()``.

    Raises
    ------
    checkvalve.errors.ParameterError
        A bad option, or neither ``bench`` nor ``fit``.
    checkvalve.errors.DatasetError
        ``bench`` cannot be read (one line naming the file, the column and the row).
    """
    from checkvalve.design.cd import design_cd as plan

    pset = _parameters(params)
    if fit is None and bench is not None:
        fit = fit_cd(bench, pset)
    return plan(None if fit is None else fit.data, fit=fit, pset=pset, **options)


def design_contact(valve: str, params: Params = None, *, fit: ContactFit | str | Path | None = None, **options):
    """Which rig conditions, and how many revolutions, identify a valve's seat and stop (``calibrate design contact``).

    Parameters
    ----------
    valve : str
        ``"inlet"`` or ``"delivery"``.
    params : ParameterSet, path, sequence of paths or None, optional
        The parameter set the conditions are simulated with.
    fit : ContactFit, path or None, optional
        The current estimate and noise levels (a :func:`fit_contact` result or a ``contact_fit.json``).
    **options
        The keywords of :func:`checkvalve.design.contact.design_contact`: ``candidates`` (a TOML grid or
        conditions), ``revolutions``, ``free``, ``target``, ``plausible_only``, ``progress``.

    Returns
    -------
    checkvalve.design.contact_result.ContactDesign
        The plan, the predicted errors and verdicts under it and under the paper's conditions, and per
        contact the answer ("these conditions, this many revolutions" or "none in range, because ...").

    Raises
    ------
    checkvalve.errors.ParameterError
        A bad valve, free parameter, target, revolutions or candidate file.
    """
    from checkvalve.design.contact import design_contact as plan

    return plan(valve, _parameters(params), fit, **options)
