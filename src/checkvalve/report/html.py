"""The report page: one self-contained HTML file (figures embedded as data URIs, no script, no network).

:func:`render_page` reads the stages' typed results (:class:`checkvalve.workflow.runner.StageResult`,
written into ``results.json`` as they are), the report's own entries of ``results.json`` (summary, force
budget, versions, figures: every number on the page is in it) and the PNG files it names; it computes
nothing but formatting.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from checkvalve.display import digits_for
from checkvalve.report.coverage import CONTACT_SECTIONS
from checkvalve.report.html_coverage import coverage_note, coverage_of, no_coverage_note
from checkvalve.report.html_design import design_section
from checkvalve.report.html_pump import budgets_section, force_budget_section, predictions_section
from checkvalve.report.markup import esc, figures, num, status, table

__all__ = ["render_page"]

_CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;margin:0 auto;max-width:1180px;padding:0 18px 60px;
color:#1d1d1f;line-height:1.45}
h1{margin-top:28px}h2{border-bottom:2px solid #ddd;padding-bottom:4px;margin-top:40px}h3{margin-top:26px}
table{border-collapse:collapse;margin:10px 0 16px;font-size:14px}th,td{border:1px solid #ccc;padding:4px 8px;
text-align:right}th{background:#f3f3f3}td.l,th.l{text-align:left}
.ok{color:#176b2c;font-weight:600}.failed,.skipped{color:#b00020;font-weight:600}.note{color:#555;font-size:13px}
.banner{padding:10px 14px;border-radius:6px;margin:14px 0}.banner.ok{background:#e8f5e9}
.banner.failed{background:#fdecea}
img{max-width:100%;border:1px solid #eee;margin:6px 0}code{background:#f5f5f5;padding:1px 4px}
nav a{margin-right:14px}
"""


# ----------------------------------------------------------------------------------------------
# sections
# ----------------------------------------------------------------------------------------------


def _summary(results: dict, stages: Mapping) -> str:
    rows = [[esc(k), esc(v["value"]), esc(v["source"])] for k, v in results["summary"].items()]
    out = ["<h2 id='summary'>Summary</h2>"]
    failed = [n for n, s in stages.items() if not s.ok]
    if failed:
        out.append(
            '<div class="banner failed">Not every calibration succeeded: '
            + ", ".join(f"<b>{esc(n)}</b> ({esc(stages[n].status)})" for n in failed)
            + ". Their numbers are not results; what depends on them was not computed.</div>"
        )
    else:
        out.append(
            '<div class="banner ok">Every calibration converged; the predictions below carry their uncertainty.</div>'
        )
    out.append(
        table(["quantity", "value (± standard uncertainty)", "from"], rows)
        + "<p class='note'>Standard uncertainties (k = 1) unless an interval is given. Data: the shipped datasets "
        "(synthetic where labelled so in datasets/README.md).</p>"
    )
    return "".join(out)


#: the columns of both optics tables that give an item's uncertainty: Eq. 31, the paper's, GUM and Monte Carlo
_UNCERTAINTY_COLUMNS = [
    ("Eq. 31 [%]", lambda k, m: num(m.u_eq31_percent, 3)),
    ("paper Eq. 31 [%]", lambda k, m: num(m.paper.get("paper_u_eq31_percent"), 4)),
    ("GUM u [%]", lambda k, m: num(m.u_gum_percent, 3)),
    ("MC u [%]", lambda k, m: num(m.monte_carlo.std_percent, 3)),
]

#: the optics tables: (heading, field of the stage result holding the items, [(column, value of an item)], note)
_OPTICS = {
    "refractive": (
        "refractive indices (Eq. 30)",
        "materials",
        [
            ("material", lambda k, m: esc(k)),
            ("n", lambda k, m: num(m.n, 5)),
            ("paper n", lambda k, m: num(m.paper.get("paper_n"), 4)),
            *_UNCERTAINTY_COLUMNS,
            ("MC 95 %", lambda k, m: "[{}, {}]".format(*(num(x, 5) for x in m.monte_carlo.ci95))),
            ("GUM validated (JCGM 101 §8)", lambda k, m: num(m.monte_carlo.gum_validated)),
        ],
        "",
    ),
    "lts": (
        "LTS actual scale factors (Eqs. 32-41)",
        "manifolds",
        [
            ("manifold", lambda k, m: esc(k)),
            ("scale factor [mm/V]", lambda k, m: num(m.scale_factor_mm_per_v, 5)),
            ("paper [mm/V]", lambda k, m: num(m.paper.get("paper_scale_factor"), 4)),
            *_UNCERTAINTY_COLUMNS,
            ("linearity [µm]", lambda k, m: num(m.linearity_um, 3)),
        ],
        "<p class='note'>The Monte Carlo standard uncertainty of each scale factor is what the contact fits and "
        "the pump predictions carry forward.</p>",
    ),
}


def _optics(results: dict, stages: Mapping, root: Path) -> str:
    out = ["<h2 id='optics'>Optics chain: refractive indices → LTS scale factors → positions</h2>"]
    for name, st in stages.items():
        if st.kind not in _OPTICS:
            continue
        heading, key, columns, note = _OPTICS[st.kind]
        out.append(f"<h3>{esc(name)}: {heading} — {status(st.to_dict())}</h3>")
        if st.ok:
            rows = [[cell(k, m) for _, cell in columns] for k, m in getattr(st.data, key).items()]
            out.append(table([c for c, _ in columns], rows) + note)
            out.append(no_coverage_note("benchmarks/bench_coverage.py has no study of the optics chain"))
        out.append(figures(results, root, name))
    return "".join(out)


def _cd(results: dict, stages: Mapping, root: Path) -> str:
    out = []
    for name, st in stages.items():
        if st.kind != "cd":
            continue
        out.append(f"<h2 id='cd'>Discharge coefficient ({esc(name)}) — {status(st.to_dict())}</h2>")
        if st.data is not None:
            d = st.data.fit
            rows = [
                [esc(n), num(p.value, 6), num(p.stderr, 3), f"[{num(p.ci95[0], 5)}, {num(p.ci95[1], 5)}]"]
                for n, p in d.parameters.items()
            ]
            out.append(table(["coefficient", "value", "std. error", "95 % interval"], rows))
            lo, hi = d.reynolds_range
            out.append(
                f"<p>{d.n_points} points, openings {', '.join(num(x) for x in d.openings_mm)} mm; "
                f"valid for Re {num(lo)} to {num(hi)}; Cd residual std {num(d.cd_residual_std, 3)}; "
                f"reduced chi-square {num(d.chi2_reduced, 3)}; largest relative difference from the paper's "
                f"Eq. 28 over the range {num(100 * d.max_relative_difference_from_eq28, 3)} %; "
                f"does Cd depend on the opening? F-test p = {num(d.opening_dependence_p_value, 3)}. "
                f"Converged: {num(d.success)} ({esc(d.message)}).</p>"
            )
            out.append(coverage_note(coverage_of(results), "cd"))
        out.append(figures(results, root, name))
    return "".join(out)


def _contact(results: dict, stages: Mapping, root: Path) -> str:
    out = ["<h2 id='contact'>Seat and stop contact (LTS traces)</h2>"]
    for name, st in stages.items():
        if st.kind != "contact":
            continue
        out.append(f"<h3>{esc(name)} — {status(st.to_dict())}</h3>")
        if st.data is None:
            continue
        d, scale = st.data.fit, st.data.scale_factor
        with_scale = scale.stderr_with_scale if scale else {}
        rows = []
        for n in d.parameter_order:
            p = d.estimate(n)
            lo, hi = p.ci95_profile
            digits = digits_for(p.value, p.stderr, 5)  # enough to tell the interval's ends apart
            rows.append(
                [
                    esc(n),
                    num(p.value, digits),
                    num(p.stderr, 3),
                    "∞" if p.dof is None else num(p.dof, 3),
                    num(with_scale.get(n), 3),
                    f"[{num(lo, digits)}, {num(hi, digits)}]",
                    f"<b>{esc(p.identifiability)}</b>" + (f" (bound {num(p.bound, 4)})" if p.bound else ""),
                    esc(p.unit),
                    esc(p.note),
                ]
            )
        out.append(
            table(
                [
                    "parameter",
                    "value",
                    "std. error (fit)",
                    "its dof",
                    "with scale factor",
                    "95 % profile interval",
                    "verdict",
                    "unit",
                    "note",
                ],
                rows,
            )
        )
        exps = "; ".join(
            f"{esc(Path(e.source).name)}: {num(e.speed_rpm, 5)} rpm, {e.revolutions} rev., noise "
            f"{num(e.position_sigma_um, 3)} µm / {num(e.pressure_sigma_kpa, 3)} kPa"
            + "".join(f", {r.count} {esc(r.reason)} sample(s) of {esc(r.channel)} left out" for r in e.rejected_samples)
            for e in d.experiments
        )
        pairs = ", ".join(f"{esc(a)}–{esc(b)} ({r:+.3f})" for a, b, r in d.correlated_pairs) or "none"
        out.append(
            f"<p>{esc(d.valve)} valve, {d.n_samples} samples in {d.n_windows} windows of firm contact; "
            f"rms residual {num(d.rms_residual_um, 3)} µm, reduced chi-square {num(d.chi2_reduced, 3)}; "
            f"IPOPT {esc(d.status)} in {d.iterations} iterations. Correlations above 0.95: {pairs}.</p>"
            f"<p class='note'>Data: {exps}.</p>"
        )
        terms = "; ".join(esc(t.describe()) for t in d.seating)
        out.append(
            f"<p class='note'>Seating repeatability (the per-seating, load-proportional position error): {terms}. "
            "Where it was estimated, a standard error's dof are those of the scatter's share (Welch-Satterthwaite), "
            "and its profile threshold is Student's t squared.</p>"
        )
        if scale:
            out.append(
                f"<p class='note'>Scale factor: relative standard uncertainty {num(100 * scale.u_relative, 3)} %; "
                "the fit's optimum moves with the scale of every position as d ln p / d ln s = "
                + ", ".join(f"{esc(k)} {num(v, 3)}" for k, v in scale.sensitivity.items())
                + ".</p>"
            )
        out.append(_contact_coverage(coverage_of(results), d))
        out.append(figures(results, root, name))
    return "".join(out)


def _contact_coverage(coverage, fit) -> str:
    """The contact study's quantities of this fit's valve and free parameters, from each section of
    :data:`~checkvalve.report.coverage.CONTACT_SECTIONS` that holds the valve, and the parameters they lack."""
    labels = {"valve": fit.valve, "parameter": tuple(fit.parameter_order)}
    found = [coverage.study(n) for n in CONTACT_SECTIONS] if coverage is not None else []
    held = {
        s.name: {q.labels.get("parameter") for q in s.quantities if q.labels.get("valve") == fit.valve}
        for s in found
        if s
    }
    sections = [n for n, parameters in held.items() if parameters]
    if not sections:
        return coverage_note(coverage, "contact", labels)  # the note that there is none, or none for this valve
    out = "".join(coverage_note(coverage, n, labels) for n in sections)
    missing = [n for n in fit.parameter_order if not any(n in held[s] for s in sections)]
    if missing:
        out += no_coverage_note(f"for {', '.join(missing)}: the contact study holds them at their true values")
    return out


def _provenance(results: dict, stages: Mapping) -> str:
    out = ["<h2 id='provenance'>Provenance</h2>"]
    out.append(
        f"<p>Command: <code>{esc(results['command'])}</code><br>Created {esc(results['created'])}; recipes in "
        f"<code>{esc(results['recipes'])}</code>.</p>"
    )
    out.append(table(["package", "version"], [[esc(k), esc(v)] for k, v in results["versions"].items()]))
    rows = []
    for name, st in stages.items():
        files = "<br>".join(
            f"{esc(k)}: {esc(Path(f.path).name)} <code>{esc(f.sha256[:16])}</code>"
            for k, fs in st.inputs.items()
            for f in fs
        )
        rows.append(
            [
                esc(name),
                esc(st.kind),
                status(st.to_dict()),
                f"<code>{esc(st.hash[:16])}</code>",
                "cache" if st.cached else "this run",
                num(st.wall_time_s, 3),
                esc(st.created),
                files,
            ]
        )
    out.append(
        table(
            ["recipe", "kind", "status", "content hash", "result from", "run time [s]", "created", "inputs (sha256)"],
            rows,
        )
    )
    return "".join(out)


def render_page(results: dict, stages: Mapping, root: str | Path) -> str:
    """The whole page as HTML text.

    Parameters
    ----------
    results : dict
        The content of ``results.json`` (:func:`checkvalve.report.content.build_results`).
    stages : Mapping of str to StageResult
        The :class:`checkvalve.workflow.runner.StageResult` objects by name.
    root : str or Path
        The folder the figure paths in ``results`` are under.

    Returns
    -------
    str
        A complete, self-contained HTML document.
    """
    root = Path(root)
    nav = "".join(
        f'<a href="#{a}">{t}</a>'
        for a, t in (
            ("summary", "Summary"),
            ("optics", "Optics"),
            ("cd", "Cd"),
            ("contact", "Contact"),
            ("pump", "Predictions"),
            ("forces", "Forces"),
            ("budgets", "Budgets"),
            *((("design", "Next"),) if any(s.kind.startswith("design_") for s in stages.values()) else ()),
            ("provenance", "Provenance"),
        )
    )
    body = "".join(
        [
            f"<h1>{esc(results['title'])}</h1><nav>{nav}</nav>",
            _summary(results, stages),
            _optics(results, stages, root),
            _cd(results, stages, root),
            _contact(results, stages, root),
            predictions_section(results, stages, root),
            force_budget_section(results),
            budgets_section(stages),
            design_section(results, stages, root),
            _provenance(results, stages),
        ]
    )
    return (
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><link rel='icon' href='data:,'>"
        f"<title>{esc(results['title'])}</title><style>{_CSS}</style></head><body>{body}</body></html>\n"
    )
