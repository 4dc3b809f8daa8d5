"""The report page's coverage lines: beside each calibrated group, what the coverage study of its estimator
measured (:mod:`checkvalve.report.coverage`), or that there is none."""

from __future__ import annotations

from collections.abc import Collection, Mapping

from checkvalve.report.coverage import CoverageQuantity, CoverageStudy, CoverageSummary
from checkvalve.report.markup import esc, num, table

__all__ = ["coverage_of", "coverage_note", "no_coverage_note"]


def coverage_of(results: Mapping) -> CoverageSummary | None:
    """The coverage summary that ``results.json`` holds.

    Parameters
    ----------
    results : Mapping
        The content of ``results.json`` (:func:`checkvalve.report.content.build_results`).

    Returns
    -------
    CoverageSummary or None
        Its ``"coverage"`` entry as the record, or None where it has none.
    """
    data = results.get("coverage")
    return CoverageSummary.from_dict(data) if data else None


def _verdict(word: str | None) -> str:
    if word is None:
        return "-"
    return f"<span class='{'ok' if word == 'ok' else 'failed'}'>{esc(word)}</span>"


def _percent(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.1f} %"


def _interval(pair) -> str:
    return "-" if pair is None else f"[{_percent(pair[0])}, {_percent(pair[1])}]"


def _held(q: CoverageQuantity) -> str:
    """``k of n`` and how many more were left out (not counted)."""
    return f"{q.covered} of {q.n}" + (f" ({q.left_out} more not counted)" if q.left_out else "")


def _source(study: CoverageStudy) -> str:
    """``— <command>, <date>, commit <hash>``: how the numbers were made."""
    commit = f"commit {esc(study.commit[:12])}" if study.commit else "commit unknown"
    if study.modified:
        commit += f" with {len(study.modified)} modified file(s)"
    return f" — <code>{esc(study.command)}</code>, {esc(study.created.split(' ')[0])}, {commit}"


def no_coverage_note(why: str = "") -> str:
    """The note for an estimator that has no coverage study.

    Parameters
    ----------
    why : str, optional
        Why there is none, shown in brackets.

    Returns
    -------
    str
        The HTML paragraph, "Coverage: no coverage study for this estimator (why)."
    """
    return f"<p class='note'>Coverage: no coverage study for this estimator{f' ({esc(why)})' if why else ''}.</p>"


def _matches(q: CoverageQuantity, labels: Mapping[str, str | Collection[str]]) -> bool:
    """Whether each label of ``labels`` is the quantity's (a text) or holds it (a collection of texts)."""
    return all(q.labels.get(k) == v if isinstance(v, str) else q.labels.get(k) in v for k, v in labels.items())


def coverage_note(
    coverage: CoverageSummary | None, study: str, labels: Mapping[str, str | Collection[str]] | None = None
) -> str:
    """What the study ``study`` measured for the quantities whose labels include ``labels``.

    One quantity: one sentence, "95 % intervals of <estimator> held the truth in k of n SYNTHETIC experiments
    (coverage x % [lo, hi], verdict; sd of z s, verdict) — <command>, <date>, <commit>". Several: that sentence's
    head and source, then a small table, a row per quantity.

    Parameters
    ----------
    coverage : CoverageSummary or None
        The summary (:func:`checkvalve.report.coverage.load_coverage`); None where there is none.
    study : str
        The study of this estimator (``cd``, ``prediction``, ``contact``).
    labels : Mapping of str to str or a collection of str, optional
        Only the quantities with these labels, each one value or any of several (the contact study:
        ``{"valve": "delivery", "parameter": ("k_seat", "c_seat")}``).

    Returns
    -------
    str
        The HTML paragraph (and table); "no coverage study for this estimator" where the summary, the study or
        any matching quantity is missing.
    """
    s = coverage.study(study) if coverage is not None else None
    if s is None:
        return no_coverage_note(f"benchmarks/bench_coverage.py --only {study} has not been written into the summary")
    labels = dict(labels or {})
    quantities = [q for q in s.quantities if _matches(q, labels)]
    if not quantities:
        where = "; ".join(f"{k} {v if isinstance(v, str) else ' or '.join(v)}" for k, v in labels.items())
        return no_coverage_note(f"the {study} study has no quantity for {where}")
    head = f"Coverage study: 95 % intervals of {esc(s.estimator)}"
    if len(quantities) == 1:
        q = quantities[0]
        if q.coverage is None:
            return f"<p class='note'>{head}: {_held(q)} SYNTHETIC experiments counted, too few to show{_source(s)}.</p>"
        spread = f"; sd of z {num(q.z_sd, 3)}, {_verdict(q.z_sd_verdict)}" if q.z_sd is not None else ""
        left = f"{q.left_out} more not counted, as misses {q.covered} of {q.n + q.left_out}; " if q.left_out else ""
        return (
            f"<p class='note'>{head} held the truth in {q.covered} of {q.n} SYNTHETIC experiments "
            f"({left}coverage {_percent(q.coverage)} {_interval(q.coverage_ci95)}, {_verdict(q.verdict)}{spread})"
            f"{_source(s)}.</p>"
        )
    rows = [
        [
            esc(q.name),
            _held(q),
            f"{_percent(q.coverage)} {_interval(q.coverage_ci95)}",
            _interval(q.band),
            _verdict(q.verdict),
            num(q.z_mean, 2),
            f"{num(q.z_sd, 3)} [{num(q.z_sd_band[0], 3)}, {num(q.z_sd_band[1], 3)}]" if q.z_sd_band else "-",
            _verdict(q.z_sd_verdict),
        ]
        for q in quantities
    ]
    head_row = ["quantity", "held the truth", "coverage [95 %]", "band of a true 95 %", "verdict", "mean z",
                "sd of z [band]", "verdict"]  # fmt: skip
    notes = "; ".join((s.summary, *s.notes))  # how the study ran: it may not be this fit's regime
    return (
        f"<p class='note'>{head}, in SYNTHETIC experiments with a known truth{_source(s)}:</p>"
        + table(head_row, rows)
        + f"<p class='note'>The study: {esc(notes)}.</p>"
    )
