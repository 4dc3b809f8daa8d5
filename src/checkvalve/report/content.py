"""The report's content from the stages' results: the summary, the force budget, ``results.json``, the page."""

from __future__ import annotations

import platform
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from checkvalve import __version__
from checkvalve.io.output import json_safe, utc_now, write_files
from checkvalve.report.coverage import load_coverage
from checkvalve.schemas.strict import dumps
from checkvalve.workflow.force_estimates import NEGLIGIBLE_FORCE_RATIO

__all__ = ["REPORT_FILES", "versions", "build_results", "write_report"]

#: the files the report writes into its output folder (beside the recipes' folders), in this order
REPORT_FILES = ("results.json", "index.html")


def versions() -> dict[str, str]:
    """Versions of checkvalve, Python and the numerical libraries, for the provenance."""
    import casadi
    import scipy

    return {
        "checkvalve": __version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "casadi": casadi.__version__,
        "platform": platform.platform(),
    }


def _summary(stages: Mapping) -> dict[str, dict[str, str]]:
    """The key numbers, formatted with their standard uncertainty, for the top of the page."""
    out: dict[str, dict[str, str]] = {}
    # a valve fitted by several contact stages (the shipped LTS traces and the rig recording) is labelled
    # with the stage, so that one does not hide the other
    fitted = [st.data.fit.valve for st in stages.values() if st.kind == "contact" and st.ok and st.data is not None]
    for name, st in stages.items():
        d = st.data
        if not st.ok or d is None:
            out[f"{name}"] = {"value": st.status + (f": {st.message}" if st.message else ""), "source": name}
            continue
        if st.kind == "import":
            s = d.summary
            invalid = sum(c.nonfinite + c.saturated + c.outside for c in s.channels)
            how = "estimated" if s.pump_speed_estimated else "from the map"
            out[f"rig recording, {name}"] = {
                "value": f"{s.samples} samples at {s.sample_rate:.5g} Hz, {s.pump_speed_rpm:.5g} rpm "
                f"({how}); {invalid} invalid channel samples (NaN)",
                "source": name,
            }
        elif st.kind == "refractive":
            for mat in ("hydraulic_oil", "acrylic"):
                if mat in d.materials:
                    m = d.materials[mat]
                    out[f"refractive index, {mat}"] = {"value": f"{m.n:.5f} ± {m.monte_carlo.std:.2g}", "source": name}
        elif st.kind == "lts":
            for man, m in d.manifolds.items():
                out[f"LTS scale factor, {man}"] = {
                    "value": f"{m.scale_factor_mm_per_v:.5g} ± {m.monte_carlo.std:.2g} mm/V "
                    f"({m.monte_carlo.std_percent:.2g} %)",
                    "source": name,
                }
        elif st.kind == "cd":
            for n, p in d.fit.parameters.items():
                out[f"Cd correlation {n}"] = {"value": f"{p.value:.5g} ± {p.stderr:.2g}", "source": name}
        elif st.kind == "contact":
            total = d.scale_factor.stderr_with_scale if d.scale_factor else {}
            for n in d.fit.parameter_order:
                p = d.fit.estimate(n)
                label = f"{d.fit.valve} {n}" + (f" ({name})" if fitted.count(d.fit.valve) > 1 else "")
                if p.identifiability == "identifiable":
                    u = total.get(n, p.stderr)
                    out[label] = {"value": f"{p.value:.5g} ± {u:.2g} {p.unit}", "source": name}
                else:
                    bound = f" (bound {p.bound:.3g} {p.unit})" if p.bound else ""
                    out[label] = {"value": f"{p.identifiability}{bound}", "source": name}
        elif st.kind == "pump":
            for c, entry in d.predictions.conditions.items():
                p = entry.predictions["delivery"]
                mc = p.monte_carlo
                interval = f", 95 % [{mc.ci95[0]:.5g}, {mc.ci95[1]:.5g}]" if mc else ""
                out[f"delivery, {c}"] = {"value": f"{p.nominal:.5g} cc/rev{interval}", "source": name}
    return out


def _force_budget(stages: Mapping) -> dict | None:
    """The flow forces during the valves' openings by the paper's method (Section 5: the flow swept by the
    disc, from the traces) beside the model's (Eqs. 23-24), against the pressure force, per condition and
    valve; and the paper's Figure 16 argument on stiction. Does the paper's Section 5 claim hold here?"""
    pump = next((s for s in stages.values() if s.kind == "pump" and s.ok and s.data is not None), None)
    if pump is None:
        return None
    # the paper's Section 5 numbers (baseline, delivery valve) and the tolerance we accept: a factor of 2,
    # because the shipped traces are synthetic (this model, not the paper's rig) and the estimate moves by
    # more than that with the differentiation's window, which the paper does not state
    paper = {"condition": "baseline", "valve": "delivery", "steady_flow_n": 0.2, "transient_flow_n": 2.2,
             "pressure_n_above": 85.0, "tolerance_factor": 2.0}  # fmt: skip
    est = pump.data.force_estimates

    def verdict(row: dict | None) -> dict:
        if not row:
            return {"flow_ratio": None, "negligible": None}
        ratio = max(row["steady_flow_n"], row["transient_flow_n"]) / row["pressure_n"]
        return {"flow_ratio": ratio, "negligible": bool(ratio < NEGLIGIBLE_FORCE_RATIO)}

    conditions = {}
    for c, nominal in pump.data.nominal.items():
        conditions[c] = {}
        for v, terms in nominal.force_budget_open_n.items():
            e = est.conditions.get(c, {}).get(v) if est else None
            model = e.model.to_dict() if e else {"pressure_n": terms.pressure, "steady_flow_n": terms.steady_flow,
                                                 "transient_flow_n": terms.transient_flow}  # fmt: skip
            traces = e.traces.to_dict() if e and e.traces else None
            note = e.traces_note if e else "no force estimates in this pump result (written by an earlier version)"
            conditions[c][v] = {"model": model, "traces": traces, "traces_note": note,
                                "model_verdict": verdict(model), "traces_verdict": verdict(traces),
                                "stiction_at_assumed_film_n": terms.stiction}  # fmt: skip
    reproduced = None
    row = conditions.get(paper["condition"], {}).get(paper["valve"], {}).get("traces")
    if row:
        ratios = {k: row[k] / paper[k] for k in ("steady_flow_n", "transient_flow_n")}
        f = paper["tolerance_factor"]
        reproduced = {"ratios": ratios, "within_tolerance": all(1 / f <= r <= f for r in ratios.values())}
    figure16 = None
    if est and est.figure16:
        figure16 = est.figure16.to_dict()
        free = est.figure16.stiction_free.rms_vs_traces_mm
        # a film whose run departs from the trace by more than twice the stiction-free model (whose RMS is the
        # trace's noise where the model fits) is ruled out by the measurement, as in the paper's Figure 16
        for run in figure16["runs"]:
            rms = run["rms_vs_traces_mm"]
            run["consistent_with_traces"] = None if rms is None or free is None else bool(rms <= 2.0 * free)
    return {
        "threshold": NEGLIGIBLE_FORCE_RATIO,
        "paper": paper,
        "reproduced": reproduced,
        "smoothing": est.smoothing if est else None,
        "stiction_film_h_m": pump.data.stiction_film_h_m,
        "conditions": conditions,
        "figure16": figure16,
        "wall_time_s": est.wall_time_s if est else None,
    }


def build_results(stages: Mapping, recipes_dir: Path, command: str, coverage: Path | None = None) -> dict:
    """``results.json``: every stage's record and result, the summary, the force budget, provenance.

    Parameters
    ----------
    stages : Mapping of str to StageResult
        The :class:`checkvalve.workflow.runner.StageResult` objects by recipe name.
    recipes_dir : Path
        The folder the recipes were read from (recorded as provenance).
    command : str
        The command line that made the report (recorded as provenance).
    coverage : Path, optional
        The coverage studies' summary (default: the one shipped with the package,
        :data:`checkvalve.report.coverage.SHIPPED_COVERAGE`).

    Returns
    -------
    dict
        The JSON-safe content of ``results.json``: ``title``, ``created``, ``command``, ``recipes``,
        ``status``, ``versions``, ``summary``, ``force_budget`` (``None`` without a pump stage), ``coverage``
        (what the coverage studies of the estimators measured, :class:`~checkvalve.report.coverage.CoverageSummary`;
        ``None`` without a summary), ``stages`` and ``figures`` (PNG paths relative to the output root, by stage).

    Raises
    ------
    DatasetError
        The coverage summary exists but is malformed (one line naming the file and the key).
    """
    summary = load_coverage(coverage)
    return json_safe(
        {
            "title": "checkvalve calibration report",
            "created": utc_now(),
            "command": command,
            "recipes": str(recipes_dir),
            "status": "ok" if all(s.ok for s in stages.values()) else "failed",
            "versions": versions(),
            "summary": _summary(stages),
            "force_budget": _force_budget(stages),
            "coverage": summary.to_dict() if summary is not None else None,
            "stages": {
                n: {**s.to_dict(), "cached": s.cached, "data": s.data.to_dict() if s.data is not None else {}}
                for n, s in stages.items()
            },
            "figures": {n: [f"{n}/{f}" for f in s.files if f.endswith(".png")] for n, s in stages.items()},
        }
    )


def write_report(stages: Mapping, recipes_dir: Path, out_root: Path, command: str) -> list[Path]:
    """Write ``index.html`` and ``results.json`` into ``out_root`` (both or neither).

    Parameters
    ----------
    stages : Mapping of str to StageResult
        The :class:`checkvalve.workflow.runner.StageResult` objects by name.
    recipes_dir : Path
        The recipes' folder, for the provenance.
    out_root : Path
        The output folder; the stages' figures are under ``out_root / <stage name>``. Existing report files
        are overwritten.
    command : str
        The command line, for the provenance.

    Returns
    -------
    list of Path
        The files written.
    """
    from checkvalve.report.html import render_page

    results = build_results(stages, recipes_dir, command)
    page = render_page(results, stages, out_root)
    root = out_root
    writers = {"results.json": lambda p: p.write_text(dumps(results, indent=1)),
               "index.html": lambda p: p.write_text(page, encoding="utf-8")}  # fmt: skip
    return write_files({root / name: writers[name] for name in REPORT_FILES}, overwrite=True)
