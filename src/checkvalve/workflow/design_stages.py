"""The design stages: what to measure next, for the Cd correlation and for the contact fit, with their files.

Each ``plan_*`` function is what one ``calibrate design`` subcommand calls, and what a ``design_cd`` /
``design_contact`` recipe runs (:mod:`checkvalve.workflow.runner`); the shared parameters (``out_dir``,
``force``, ``overlays``, ``sets``) are those of :mod:`checkvalve.workflow.stages`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from checkvalve.io.ownership import check_result_folder, write_result_set
from checkvalve.parameters import load_parameters
from checkvalve.schemas.strict import read_record
from checkvalve.workflow.stages import CalibrationRun

__all__ = ["plan_cd", "plan_contact"]


def plan_cd(
    bench: str | Path | None = None,
    out_dir: str | Path | None = None,
    *,
    fit: str | Path | None = None,
    overlays: Sequence[str | Path] = (),
    sets: Sequence[str] = (),
    points: int | None = None,
    criterion: str = "I",
    re_range: str | None = None,
    openings: str | None = None,
    flow_max: float | None = None,
    flow_min: float | None = None,
    conditions: Sequence[str] | None = None,
    force: bool = False,
) -> CalibrationRun:
    """Plan the flow-bench runs for the Cd correlation and write ``cd_design.json``, ``plan.csv``, ``design_cd.png``.

    ``out_dir`` defaults to ``reports/design/cd/``; the files are written all or none.

    Parameters
    ----------
    bench : str or Path or None, optional
        The current flow-bench table (its limits and noise; fitted for the estimate when ``fit`` is
        None); default the table ``fit`` was fitted to.
    out_dir, overlays, sets, force
        The shared stage parameters (:mod:`checkvalve.workflow.stages`).
    fit : str or Path or None, optional
        A ``cd_fit.json``: the current estimate (default: the fit of ``bench``).
    points : int or None, optional
        Runs to plan (default: as many as the bench has).
    criterion : {"I", "D", "A"}, optional
        The design criterion (:mod:`checkvalve.design.optimal`).
    re_range : str or None, optional
        ``"LO:HI"``: the Reynolds range to predict [-] (default: the pump's, simulated).
    openings : str or None, optional
        ``"LO:HI:N"``: the candidate openings [mm].
    flow_max, flow_min : float or None, optional
        The bench's largest flow and the smallest its meter reads [L/min] (default: its data's).
    conditions : sequence of str or None, optional
        The operating conditions whose Reynolds range counts (default all).

    Returns
    -------
    CalibrationRun
        The design (:class:`checkvalve.design.cd_result.CdDesign`) and the files written.

    Raises
    ------
    ParameterError
        A malformed option, overlay or ``--set`` entry, or neither ``bench`` nor ``fit``.
    DatasetError
        ``bench`` or ``fit`` is missing or malformed.
    OutputExistsError
        A result file exists and ``force`` is false.
    """
    from checkvalve.design.cd import cd_design_options, design_cd
    from checkvalve.design.cd_result import design_files
    from checkvalve.estimation.cd import fit_discharge_coefficient, load_bench_data
    from checkvalve.workflow.results import CdStageResult

    options = cd_design_options(re_range, openings, flow_max, flow_min)  # the options first: no work on a bad one
    out = Path(out_dir) if out_dir is not None else Path("reports") / "design" / "cd"
    check_result_folder(out, "calibrate design cd", force)
    pset = load_parameters(overlays=overlays, sets=sets)
    data = load_bench_data(bench) if bench is not None else None
    if fit is not None:
        estimate = read_record(fit, CdStageResult, "Cd fit (cd_fit.json)").fit
    elif data is not None:
        estimate = fit_discharge_coefficient(data, pset)
    else:
        estimate = None  # design_cd names what is missing
    result = design_cd(
        data, fit=estimate, pset=pset, points=points, criterion=criterion, conditions=conditions, **options
    )
    files = write_result_set(out, design_files(result), "calibrate design cd", force)
    return CalibrationRun(result=result, out_dir=out, files=tuple(files))


def plan_contact(
    valve: str,
    out_dir: str | Path | None = None,
    *,
    fit: str | Path | None = None,
    candidates: str | Path | None = None,
    revolutions: int = 10,
    free: Sequence[str] | None = None,
    target: str | None = None,
    plausible_only: bool = True,
    overlays: Sequence[str | Path] = (),
    sets: Sequence[str] = (),
    force: bool = False,
    progress=None,
) -> CalibrationRun:
    """Plan the rig conditions and revolutions for a valve's seat and stop; write ``contact_design.json``, a figure.

    ``out_dir`` defaults to ``reports/design/contact/<valve>/``; the files are written all or none.

    Parameters
    ----------
    valve : str
        ``"inlet"`` or ``"delivery"``.
    out_dir, overlays, sets, force
        The shared stage parameters (:mod:`checkvalve.workflow.stages`).
    fit : str or Path or None, optional
        A ``contact_fit.json`` of the valve: its estimates and noise levels (default: the parameter set
        and the shipped traces' noise).
    candidates : str or Path or None, optional
        A TOML grid of operating conditions (default: around Table 5).
    revolutions : int, optional
        Revolutions to plan, at least 1.
    free : sequence of str or None, optional
        The parameters to determine (default ``k_seat, c_seat, k_stop, c_stop``).
    target : str or None, optional
        A-optimal for this parameter (default: D-optimal for all).
    plausible_only : bool, optional
        Plan only conditions whose ``(Cd A)_vo`` is in Table 1's plausible range (the others are shown).
    progress : callable or None, optional
        Called with one-line progress messages.

    Returns
    -------
    CalibrationRun
        The design (:class:`checkvalve.design.contact_result.ContactDesign`) and the files written.

    Raises
    ------
    ParameterError
        A bad valve, free parameter, target, revolutions, candidate file, overlay or ``--set`` entry.
    DatasetError
        ``fit`` is missing or malformed.
    EstimationError
        No candidate can be simulated, or the design problem is not solved.
    OutputExistsError
        A result file exists and ``force`` is false.
    """
    from checkvalve.design.contact import design_contact, design_files
    from checkvalve.estimation.contact.settings import DEFAULT_FREE
    from checkvalve.workflow.results import ContactStageResult

    out = Path(out_dir) if out_dir is not None else Path("reports") / "design" / "contact" / valve
    check_result_folder(out, "calibrate design contact", force)
    pset = load_parameters(overlays=overlays, sets=sets)
    estimate = read_record(fit, ContactStageResult, "contact fit (contact_fit.json)").fit if fit else None
    result = design_contact(
        valve,
        pset,
        estimate,
        candidates,
        revolutions,
        tuple(free) if free else DEFAULT_FREE,
        target,
        plausible_only=plausible_only,
        progress=progress,
    )
    files = write_result_set(out, design_files(result), "calibrate design contact", force)
    return CalibrationRun(result=result, out_dir=out, files=tuple(files))
