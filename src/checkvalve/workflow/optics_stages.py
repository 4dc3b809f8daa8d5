"""The optics stages end to end: refractive indices (``calibrate refractive``) and the LTS scale factors
(``calibrate lts``, with ``--convert`` voltages to positions), written as result files.

The shared parameters (``toml_path``, ``out_dir``, ``trials``, ``seed``, ``force``) are those of
:mod:`checkvalve.workflow.stages`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from checkvalve import __version__
from checkvalve.choices import VALVES
from checkvalve.io.output import file_sha256
from checkvalve.io.ownership import check_result_folder, write_result_set
from checkvalve.workflow import results as res
from checkvalve.workflow.stages import _stamp

__all__ = ["OpticsRun", "calibrate_refractive", "calibrate_lts_geometry"]


@dataclass(frozen=True)
class OpticsRun:
    """What an optics calibration produced: its results, the output folder, the files, the result written."""

    results: list
    out_dir: Path
    files: tuple[Path, ...]
    payload: res.RefractiveStageResult | res.LtsStageResult

    def summary(self) -> str:
        """The indices (``calibrate refractive``) or scale factors (``calibrate lts``) as a table, with the
        paper's values beside them.

        Returns
        -------
        str
            The table as plain text, one row per material or manifold.
        """
        return self.payload.summary()


def _provenance(path: Path, trials, seed, indices=None) -> res.OpticsProvenance:
    return res.OpticsProvenance(
        checkvalve=__version__,
        created=_stamp(),
        input=str(path),
        sha256=file_sha256(path),
        monte_carlo_trials=trials if trials is not None else "adaptive (JCGM 101 7.9)",
        seed=seed,
        indices=None if indices is None else str(indices),
    )


def calibrate_refractive(
    toml_path: str | Path,
    out_dir: str | Path | None = None,
    trials: int | None = None,
    seed: int = 0,
    force: bool = False,
) -> OpticsRun:
    """Refractive indices (Eq. 30) with Eq. 31, GUM and Monte Carlo uncertainties; writes ``refractive.json``
    and ``refractive_budget.png`` into ``out_dir`` (default ``reports/refractive/<file stem>/``).

    Parameters
    ----------
    toml_path, out_dir, trials, seed, force
        The shared stage parameters (see the module docstring).

    Returns
    -------
    OpticsRun
        One result per material, the files written and the ``refractive.json`` content.

    Raises
    ------
    DatasetError
        If the experiment file is missing or malformed.
    OutputExistsError
        If a result file exists and ``force`` is false.
    """
    from checkvalve.estimation.optics import calibrate_refractive_indices, load_refractive_experiment
    from checkvalve.report.optics import plot_budgets

    path = Path(toml_path)
    out = Path(out_dir) if out_dir is not None else Path("reports") / "refractive" / path.stem
    check_result_folder(out, "calibrate refractive", force)
    results = calibrate_refractive_indices(load_refractive_experiment(path), trials, seed)
    payload = res.RefractiveStageResult(
        {r.sample.name: r.to_record() for r in results}, _provenance(path, trials, seed)
    )
    budgets = {r.sample.name: [r.eq31, r.gum, r.monte_carlo] for r in results}
    writers = {
        "refractive.json": lambda p: p.write_text(payload.to_json()),
        "refractive_budget.png": lambda p: plot_budgets(budgets, p, "Refractive index: uncertainty budget"),
    }
    files = write_result_set(out, writers, "calibrate refractive", force)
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

    Parameters
    ----------
    toml_path, out_dir, trials, seed, force
        The shared stage parameters (see the module docstring).
    indices : str or Path or None, optional
        A ``refractive.json`` (see above); ``None`` keeps the geometry file's indices.
    convert : str or Path or None, optional
        A trace file with LTS voltage channels [V] to convert to positions [m] (see above).

    Returns
    -------
    OpticsRun
        One result per manifold, the files written and the ``lts.json`` content.

    Raises
    ------
    DatasetError
        If the geometry or ``indices`` file is missing or malformed, or ``convert`` has no voltage channel
        or one of a valve the geometry has no manifold for.
    OutputExistsError
        If a result file exists and ``force`` is false.
    """
    from checkvalve.estimation.optics import calibrate_lts, load_lts_geometry
    from checkvalve.report.optics import plot_budgets, plot_lts_calibration

    path = Path(toml_path)
    out = Path(out_dir) if out_dir is not None else Path("reports") / "lts" / path.stem
    check_result_folder(out, "calibrate lts", force)
    manifolds, x_act = load_lts_geometry(path, indices)
    converted = _converted_traces(convert, manifolds) if convert is not None else None
    results = calibrate_lts(manifolds, x_act, trials, seed)
    payload = res.LtsStageResult(
        {r.manifold.name: r.to_record() for r in results}, _provenance(path, trials, seed, indices)
    )
    budgets = {r.manifold.name: [r.eq31, r.gum, r.monte_carlo] for r in results}
    writers = {
        "lts.json": lambda p: p.write_text(payload.to_json()),
        "lts_calibration.png": lambda p: plot_lts_calibration(results, p),
        "lts_budget.png": lambda p: plot_budgets(budgets, p, "LTS actual scale factor: uncertainty budget"),
    }
    if converted is not None:
        from checkvalve.io.traces import write_traces

        writers[f"{Path(convert).stem}_positions.h5"] = lambda p: write_traces(p, converted, overwrite=True)
    files = write_result_set(out, writers, "calibrate lts", force)
    return OpticsRun(results, out, tuple(files), payload)


def _converted_traces(trace_path, manifolds):
    """The trace file with positions (and their uncertainty) from its LTS voltage channels."""
    from dataclasses import replace

    from checkvalve.errors import DatasetError
    from checkvalve.estimation.lts_positions import positions_from_voltages
    from checkvalve.io.traces import read_traces

    traces = read_traces(trace_path)
    by_name = {m.name: m for m in manifolds}
    channels = dict(traces.channels)
    done = []
    for valve in VALVES:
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
