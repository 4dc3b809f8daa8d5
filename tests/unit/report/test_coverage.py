"""The coverage studies' summary (``checkvalve.report.coverage``): reading it, merging one study's section into
it, ``benchmarks/bench_coverage.py --write``, and the page's coverage lines (``checkvalve.report.html_coverage``).

The summaries built here are test data (made-up counts, not results); the one figure that is a result comes
from running the benchmark's cd study on 3 SYNTHETIC benches and is compared with what it printed.
"""

from __future__ import annotations

import importlib.util
import json
import re
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from checkvalve.errors import DatasetError
from checkvalve.report.content import build_results
from checkvalve.report.coverage import (
    CONTACT_SECTIONS,
    SHIPPED_COVERAGE,
    CoverageQuantity,
    CoverageStudy,
    CoverageSummary,
    load_coverage,
    write_coverage_studies,
)
from checkvalve.report.html_coverage import coverage_note, coverage_of
from tests.conftest import REPO


def _quantity(name, covered=19, n=20, labels=None):
    return CoverageQuantity(
        name, n=n, covered=covered, left_out=1, coverage=covered / n, coverage_ci95=(0.75, 0.999),
        band=(0.85, 1.0), verdict="ok", z_mean=0.1, z_sd=0.6, z_sd_band=(0.68, 1.32), z_sd_verdict="WIDE",
        labels=labels or {},
    )  # fmt: skip


def _study(name, *quantities, command=None):
    return CoverageStudy(
        name, estimator=f"the {name} estimator", command=command or f"python benchmarks/bench_coverage.py --only {name}",
        experiments=20, seeds=(5000, 5019), created="2026-12-15 06:00:00 UTC", wall_time_s=1.5,
        commit="0123456789abcdef0123456789abcdef01234567", modified=(), checkvalve="0.1.0",
        summary=f"{name}: 20 SYNTHETIC experiments", quantities=quantities or (_quantity("x"),),
    )  # fmt: skip


# ----------------------------------------------------------------------------------------------
# the file
# ----------------------------------------------------------------------------------------------


def test_a_summary_written_reads_back_equal_and_an_absent_one_is_none(tmp_path):
    path = tmp_path / "coverage.json"
    assert load_coverage(path) is None  # no file: the report says there is no study
    cd = _study("cd", _quantity("Cd_inf"), _quantity("A", 20))
    write_coverage_studies(path, [cd, _study("prediction")])
    back = load_coverage(path)
    assert back == CoverageSummary((cd, _study("prediction")))
    assert back.study("cd").quantity("A").covered == 20 and back.study("contact") is None


@pytest.mark.parametrize(
    "edit, key",
    [
        (lambda d: d["studies"]["cd"]["quantities"]["A"].update(n="twenty"), "studies.cd.quantities.A.n"),
        (lambda d: d["studies"]["cd"]["quantities"]["A"].update(verdict="fine"), "studies.cd.quantities.A.verdict"),
        (lambda d: d["studies"]["cd"]["quantities"]["A"].update(z_sd_verdict="ok?"), "studies.cd.quantities.A.z_sd"),
        (lambda d: d["studies"]["cd"]["quantities"]["A"].update(covered=21), "studies.cd.quantities.A: covered 21"),
        (lambda d: d["studies"]["cd"].pop("commit"), "studies.cd: no 'commit'"),
        (lambda d: d["studies"].update(cd=[1, 2]), "studies.cd: expected an object"),
    ],
)
def test_a_malformed_summary_is_one_line_naming_the_file_and_the_key(tmp_path, edit, key):
    path = tmp_path / "coverage.json"
    write_coverage_studies(path, [_study("cd", _quantity("A"))])
    data = json.loads(path.read_text())
    edit(data)
    path.write_text(json.dumps(data))
    with pytest.raises(DatasetError) as info:
        load_coverage(path)
    message = str(info.value)
    assert message.startswith(f"{path}: not a coverage summary") and key in message and "\n" not in message


def test_a_file_that_is_not_json_is_named(tmp_path):
    path = tmp_path / "coverage.json"
    path.write_text('{"studies": {"cd": NaN}}')
    with pytest.raises(DatasetError, match=re.escape(str(path)) + ".*not valid JSON"):
        load_coverage(path)


def test_writing_one_study_replaces_only_its_section_and_keeps_the_others_in_order(tmp_path):
    path = tmp_path / "coverage.json"
    cd, prediction = _study("cd"), _study("prediction")
    write_coverage_studies(path, [cd, prediction])
    contact = _study("contact", _quantity("inlet seat x 1: ln k_seat (Wald)", labels={"valve": "inlet"}))
    write_coverage_studies(path, [contact])  # --only contact --write: added at the end, the others kept
    assert [s.name for s in load_coverage(path).studies] == ["cd", "prediction", "contact"]
    rerun = _study("cd", _quantity("Cd_inf", 18), command="python benchmarks/bench_coverage.py --only cd --benches 7")
    assert CoverageSummary((cd, prediction)).with_study(rerun).studies == (rerun, prediction)
    write_coverage_studies(path, [rerun])  # --only cd again: replaced in its place
    assert load_coverage(path) == CoverageSummary((rerun, prediction, contact))
    assert not list(tmp_path.glob("*.tmp*")) and [p.name for p in tmp_path.iterdir()] == ["coverage.json"]


def test_an_existing_file_that_is_not_a_summary_is_left_as_it_was(tmp_path):
    path = tmp_path / "coverage.json"
    path.write_text('{"results": 1}')
    with pytest.raises(DatasetError, match="not a coverage summary"):
        write_coverage_studies(path, [_study("cd")])
    assert path.read_text() == '{"results": 1}'


def test_the_shipped_summary_reads_and_was_written_by_the_benchmark():
    shipped = load_coverage(SHIPPED_COVERAGE)
    assert shipped is not None, f"{SHIPPED_COVERAGE} is missing: run benchmarks/bench_coverage.py --write"
    for study in shipped.studies:
        only = "contact" if study.name in CONTACT_SECTIONS else study.name  # contact_shipped: --section
        assert study.command.startswith(f"python benchmarks/bench_coverage.py --only {only} ")
        assert (f"--section {study.name}" in study.command) == (study.name != only)
        assert "--write src/checkvalve/report/data/coverage.json" in study.command
        assert all(q.n + q.left_out == study.experiments for q in study.quantities)  # per case, every one counted
        # from a clean checkout of a commit: the figures belong to that commit's code
        assert study.commit is not None and study.modified == (), (study.name, study.modified)


# ----------------------------------------------------------------------------------------------
# the benchmark's --write
# ----------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("bench_coverage", REPO / "benchmarks" / "bench_coverage.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_coverage_stats_gives_the_verdicts_the_benchmark_prints(bench):
    rng = np.random.default_rng(1)
    z = rng.standard_normal(200)
    low = bench.coverage_stats("low", np.arange(200) < 150, z)  # 75 % covered: below the band of a true 95 %
    assert (low.n, low.covered, low.verdict) == (200, 150, "LOW")
    assert low.coverage_ci95[0] < 0.75 < low.coverage_ci95[1] and low.band[0] > 0.75
    assert bench.coverage_stats("wide", np.ones(200, bool), 0.5 * z).z_sd_verdict == "WIDE"
    assert bench.coverage_stats("narrow", np.ones(200, bool), 2.0 * z).z_sd_verdict == "NARROW"
    few = bench.coverage_stats("one", np.ones(1, bool), z[:1])
    assert few.coverage is None and "no coverage to show" in bench.coverage_line(few)
    profile = bench.coverage_stats("profile", np.ones(20, bool), None)  # an interval without a z
    assert profile.z_sd is None and "(20 of 20)" in bench.coverage_line(profile)


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["--section", "contact_shipped"], "--section names the contact study's section"),
        (["--only", "cd", "--section", "contact_shipped", "--write", "{path}"], "--section names the contact study's"),
        (["--only", "cd", "--benches", "1", "--write", "{path}"], "not a coverage summary"),
    ],
)
def test_bad_arguments_are_one_line_and_exit_2_before_any_study(bench, tmp_path, capsys, argv, expected):
    path = tmp_path / "coverage.json"
    path.write_text('{"results": 1}')
    with pytest.raises(SystemExit) as info:
        bench.main([a.format(path=path) for a in argv])
    err = capsys.readouterr()
    assert info.value.code == 2 and err.out == "" and expected in err.err.splitlines()[-1]
    assert path.read_text() == '{"results": 1}'


def test_only_cd_write_updates_the_cd_section_and_keeps_the_others(bench, tmp_path, capsys):
    path = tmp_path / "coverage.json"
    prediction = _study("prediction")
    write_coverage_studies(path, [_study("cd"), prediction])
    bench.main(["--only", "cd", "--benches", "3", "--write", str(path)])
    printed = capsys.readouterr().out
    summary = load_coverage(path)
    assert [s.name for s in summary.studies] == ["cd", "prediction"] and summary.study("prediction") == prediction
    cd = summary.study("cd")
    assert cd.command == f"python benchmarks/bench_coverage.py --only cd --benches 3 --write {path}"
    assert (cd.experiments, cd.seeds) == (3, (5000, 5002)) and cd.summary in printed
    assert cd.commit is None or re.fullmatch("[0-9a-f]{40}", cd.commit)
    assert [q.name for q in cd.quantities][:6] == ["Cd_inf", "A", "B", "C", "ln B", "ln C"]
    # what was written is what was printed: the same numbers, formatted once
    for q in cd.quantities:
        assert bench.coverage_line(q) in printed
    assert all(q.n + q.left_out == 3 for q in cd.quantities)


# ----------------------------------------------------------------------------------------------
# the page
# ----------------------------------------------------------------------------------------------


def test_one_quantity_is_one_sentence_with_counts_interval_verdicts_and_source():
    summary = CoverageSummary((_study("prediction", _quantity("delivery [cc/rev]", 19, 20)),))
    html = coverage_note(summary, "prediction")
    assert html.count("<p") == 1 and "<table" not in html
    assert "95 % intervals of the prediction estimator held the truth in 19 of 20" in html
    assert "SYNTHETIC experiments (1 more not counted, as misses 19 of 21; coverage 95.0 % [75.0 %, 99.9 %], " in html
    assert "<span class='ok'>ok</span>" in html and "sd of z 0.6, <span class='failed'>WIDE</span>" in html
    assert "<code>python benchmarks/bench_coverage.py --only prediction</code>, 2026-12-15, commit 0123456789ab" in html


def test_several_quantities_are_a_table_and_labels_choose_them():
    summary = CoverageSummary(
        (
            _study(
                "contact",
                _quantity("inlet seat x 1: ln k_seat (Wald)", labels={"valve": "inlet", "parameter": "k_seat"}),
                _quantity("delivery seat x 1: ln k_seat (Wald)", labels={"valve": "delivery", "parameter": "k_seat"}),
                _quantity("delivery seat x 1: ln c_seat (Wald)", labels={"valve": "delivery", "parameter": "c_seat"}),
            ),
        )
    )
    html = coverage_note(summary, "contact", {"valve": "delivery", "parameter": ("k_seat", "c_seat", "k_stop")})
    assert html.count("<tr>") == 3 and "delivery seat x 1: ln c_seat" in html and "inlet seat" not in html
    assert "[0.68, 1.32]" in html and html.count("WIDE") == 2
    assert "no coverage study" not in html
    none = coverage_note(summary, "contact", {"valve": "delivery", "parameter": "k_stop"})
    assert "no coverage study for this estimator (the contact study has no quantity for valve delivery" in none


@pytest.mark.parametrize("summary", [None, CoverageSummary((_study("cd"),))])
def test_without_the_study_the_page_says_so(summary):
    html = coverage_note(summary, "contact")
    assert "no coverage study for this estimator" in html and "--only contact" in html and "<table" not in html


def test_the_cd_section_of_the_page_shows_the_summary_that_results_json_holds(tmp_path, pset):
    from checkvalve.estimation.cd import fit_discharge_coefficient, load_bench_data
    from checkvalve.report.html import _cd

    fit = fit_discharge_coefficient(load_bench_data(REPO / "datasets" / "cd_runs.csv"), pset)
    stage = SimpleNamespace(kind="cd", data=SimpleNamespace(fit=fit.to_record()), to_dict=lambda: {"status": "ok"})
    path = tmp_path / "coverage.json"
    cd = _study("cd", _quantity("Cd_inf", 18), _quantity("A", 20))
    write_coverage_studies(path, [cd])
    results = build_results({}, tmp_path, "calibrate report", coverage=path)
    assert coverage_of(results) == CoverageSummary((cd,))  # results.json holds every number on the page
    page = _cd(results | {"figures": {}}, {"cd": stage}, tmp_path)
    assert "95 % intervals of the cd estimator, in SYNTHETIC experiments" in page and "18 of 20" in page
    absent = build_results({}, tmp_path, "calibrate report", coverage=tmp_path / "none.json")
    assert absent["coverage"] is None
    assert "no coverage study for this estimator" in _cd(absent | {"figures": {}}, {"cd": stage}, tmp_path)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"studies": {"cd": replace(cd, commit=None).to_dict() | {"seeds": "5000"}}}))
    with pytest.raises(DatasetError, match="studies.cd.seeds"):
        build_results({}, tmp_path, "calibrate report", coverage=bad)


def test_a_contact_fit_shows_its_valves_parameters_and_names_those_the_study_does_not_free():
    from checkvalve.report.html import _contact_coverage

    quantities = [
        _quantity(f"{v} seat x {f}: ln {n} (Wald)", labels={"valve": v, "parameter": n, "seat_factor": f})
        for v in ("inlet", "delivery")
        for f in ("0.5", "1")
        for n in ("k_seat", "c_seat")
    ]
    summary = CoverageSummary((_study("contact", *quantities),))
    fit = SimpleNamespace(valve="delivery", parameter_order=("k_seat", "c_seat", "k_stop", "c_stop"))
    html = _contact_coverage(summary, fit)
    assert html.count("<tr>") == 1 + 4 and "inlet seat" not in html and "delivery seat x 0.5: ln c_seat" in html
    assert "no coverage study for this estimator (for k_stop, c_stop: the contact study holds them" in html
    seat_only = _contact_coverage(summary, SimpleNamespace(valve="inlet", parameter_order=("k_seat", "c_seat")))
    assert "no coverage study" not in seat_only and "inlet seat x 1: ln k_seat" in seat_only
    assert "has not been written" in _contact_coverage(CoverageSummary((_study("cd"),)), fit)


def test_the_shipped_regime_section_shows_beside_the_contact_study_for_the_valves_it_holds():
    from checkvalve.report.html import _contact_coverage

    def q(name, valve, parameter):
        return _quantity(name, labels={"valve": valve, "parameter": parameter})

    contact = _study("contact", q("inlet seat x 1: ln c_seat (Wald)", "inlet", "c_seat"))
    shipped = _study("contact_shipped", q("inlet seat x 1: c_seat (profile)", "inlet", "c_seat"))
    summary = CoverageSummary((contact, shipped))
    inlet = _contact_coverage(summary, SimpleNamespace(valve="inlet", parameter_order=("c_seat",)))
    assert "of the contact estimator held" in inlet and "of the contact_shipped estimator held" in inlet
    # the shipped regime holds no delivery quantity: the delivery's fit shows the contact study alone
    delivery = _contact_coverage(summary, SimpleNamespace(valve="delivery", parameter_order=("c_seat",)))
    assert "the contact study has no quantity for valve delivery" in delivery and "contact_shipped" not in delivery
    only_shipped = CoverageSummary((_study("cd"), shipped))
    html = _contact_coverage(only_shipped, SimpleNamespace(valve="inlet", parameter_order=("c_seat", "k_seat")))
    assert "of the contact_shipped estimator held" in html and "for k_seat: the contact study holds them" in html
