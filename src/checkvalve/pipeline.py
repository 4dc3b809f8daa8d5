"""Calibration runs end to end: read the inputs, fit, write the result files.

Each function here is what one CLI subcommand calls; the report will call the same functions.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from checkvalve import __version__
from checkvalve.estimation.cd import CdFit, fit_discharge_coefficient, load_bench_data
from checkvalve.io.output import write_files
from checkvalve.io.tables import parse_column_mapping
from checkvalve.parameters import load_parameters, overlay_toml

__all__ = ["CdRun", "calibrate_cd", "CD_FILES"]


#: the files a Cd calibration writes into its output folder
CD_FILES = ("cd_fit.json", "cd_overlay.toml", "cd_fit.png", "cd_residuals.png")


@dataclass(frozen=True)
class CdRun:
    result: CdFit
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
) -> CdRun:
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
    return CdRun(result=result, out_dir=out, files=tuple(files))
