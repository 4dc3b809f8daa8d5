"""The flow-bench design for the Cd correlation (``checkvalve.design.cd``): options, candidates, the record, the
plan's table, the figure, and the proof by simulation.

The simulated benches are SYNTHETIC (:func:`checkvalve.design.cd.simulate_bench`: the noise model of
``datasets/generate_cd_runs.py``, seeds ``SEEDS``), fitted with ``fit_discharge_coefficient`` as ``calibrate cd``
fits them. The benchmark ``benchmarks/bench_design.py --only cd`` repeats it with more seeds.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from checkvalve.design.cd import (
    cd_design_options,
    design_cd,
    design_files,
    parse_range,
    pump_reynolds,
    reynolds_grid,
    simulate_bench,
)
from checkvalve.design.cd_result import PLAN_COLUMNS, CdDesignRecord
from checkvalve.errors import ParameterError
from checkvalve.estimation.cd import cd_standard_deviation, fit_discharge_coefficient, load_bench_data
from checkvalve.io.output import write_files
from checkvalve.parameters import load_parameters

BENCH = Path(__file__).resolve().parents[2] / "datasets" / "cd_runs.csv"
#: seeds of the SYNTHETIC benches: 12 per layout (the mean of 12 fitted standard errors scatters ~3 %; over
#: six blocks of 16 seeds the mean ratios fitted/predicted stayed within 0.87-1.09, the factor within 1.64-1.74)
SEEDS = range(100, 112)


@pytest.fixture(scope="module")
def pset():
    return load_parameters()


@pytest.fixture(scope="module")
def bench():
    return load_bench_data(BENCH)


@pytest.fixture(scope="module")
def pump(pset):
    return pump_reynolds(pset)


@pytest.fixture(scope="module")
def design(bench, pset, pump):
    return design_cd(bench, pset=pset, reynolds=pump)


def _fits(opening, flow, pset):
    return [fit_discharge_coefficient(simulate_bench(opening, flow, s, pset=pset), pset) for s in SEEDS]


def _realised_sd(fits, re):
    """Mean over the range of the fitted sd of Cd (each fit's own covariance), averaged over the seeds."""
    return float(np.mean([np.mean(cd_standard_deviation(re, f.fit.values, f.fit.covariance)) for f in fits]))


def _plan_layout(d):
    i = np.repeat(np.arange(d.exact.counts.size), d.exact.counts)
    return d.candidate_opening[i], d.candidate_flow[i]


# --- options and errors ---------------------------------------------------------------------------------------


def test_parse_range_reads_the_two_forms():
    assert parse_range("5:200", "--re-range") == (5.0, 200.0)
    assert parse_range(" 0.2 : 1.2 : 6 ", "--openings", count=True) == (0.2, 1.2, 6)
    assert parse_range("1e-1:2.5e2", "--re-range") == (0.1, 250.0)


@pytest.mark.parametrize(
    ("text", "count", "option"),
    [
        ("200:5", False, "--re-range"),
        ("5:5", False, "--re-range"),
        ("0:10", False, "--re-range"),
        ("-1:10", False, "--re-range"),
        ("5-200", False, "--re-range"),
        ("0.2:1.2", True, "--openings"),
        ("0.2:1.2:x", True, "--openings"),
        ("1.2:0.2:4", True, "--openings"),
        ("0.2:1.2:0", True, "--openings"),
    ],
)
def test_parse_range_rejects_with_the_option_named(text, count, option):
    with pytest.raises(ParameterError, match=option) as err:
        parse_range(text, option, count=count)
    assert "\n" not in str(err.value)


def test_cli_options_convert_to_si():
    out = cd_design_options("5:200", "0.25:1.2:4", 12.0)
    assert out["re_range"] == (5.0, 200.0)
    assert out["openings"] == pytest.approx((0.25e-3, 1.2e-3, 4))
    assert out["flow_max"] == pytest.approx(12.0 / 60_000)
    with pytest.raises(ParameterError, match="--flow-max"):
        cd_design_options(flow_max=-1.0)


@pytest.mark.parametrize(
    ("kwargs", "option"),
    [
        ({"points": 5}, "--points"),
        ({"points": 12.5}, "--points"),
        ({"flow_max": 0.1 / 60_000}, "--flow-max"),
        ({"re_range": (60.0, 5.0)}, "--re-range"),
        ({"re_range": (0.0, 5.0)}, "--re-range"),
        ({"openings": (1.2e-3, 0.25e-3, 4)}, "--openings"),
        ({"criterion": "E"}, "--criterion"),
    ],
)
def test_bad_options_are_parameter_errors(bench, pset, pump, kwargs, option):
    with pytest.raises(ParameterError, match=option):
        design_cd(bench, pset=pset, reynolds=pump, **kwargs)


def test_without_bench_or_fit_it_says_what_it_needs(pset, pump):
    with pytest.raises(ParameterError, match="BENCH.csv"):
        design_cd(pset=pset, reynolds=pump)


# --- the range and the information ------------------------------------------------------------------------------


def test_pump_range_is_pooled_open_valve_time(pump, bench):
    assert pump.source == "simulated" and len(pump.conditions) >= 3
    assert 0 < pump.low < np.median(pump.points) < pump.high
    assert np.all(np.diff(pump.points) >= 0) and pump.points.size == 64
    # the delivery valve's short peaks reach beyond the bench: some, but little, open time up there
    outside = pump.fraction_outside(2.79, 68.7)
    assert all(0.0 < above < 0.01 for _, above in outside.values())
    # and the valves open and close through Reynolds numbers below the bench's lowest
    assert all(0.0 < below < 0.5 for below, _ in outside.values())
    assert all(0.3 < f < 0.6 for f in pump.open_fraction.values())


def test_re_range_replaces_the_distribution():
    g = reynolds_grid(5.0, 200.0, 16)
    assert g.source == "--re-range" and g.points[0] == pytest.approx(5.0) and g.points[-1] == pytest.approx(200.0)
    assert np.allclose(np.diff(np.log(g.points)), np.log(40.0) / 15)


def test_current_information_is_the_fits_own(bench, pset, pump):
    """Inverse of the bench's information = calibrate cd's covariance with absolute sigma (to 1e-4: the fit's
    last weighting pass uses the previous pass's coefficients)."""
    f = fit_discharge_coefficient(bench, pset, absolute_sigma=True)
    d = design_cd(bench, fit=f, pset=pset, reynolds=pump)
    assert np.sqrt(np.diag(d.covariance("current"))) == pytest.approx(f.fit.stderr, rel=1e-4)


def test_pressure_drop_limit_drops_candidates(bench, pset, pump):
    d = design_cd(bench, pset=pset, reynolds=pump, flow_max=3 * float(np.max(bench.flow_rate)))
    assert d.dropped > 0
    assert np.all(d.candidate_pressure_drop <= d.pressure_drop_limit)
    assert d.pressure_drop_limit == pytest.approx(1.1 * np.max(bench.pressure_drop))
    # above the smallest opening's range the plan moves to a larger opening
    assert np.max(d.candidate_reynolds[d.exact.counts > 0]) > np.max(d.bench_reynolds)


@pytest.mark.parametrize("criterion", ["D", "A"])
def test_other_criteria_design_too(bench, pset, pump, criterion):
    d = design_cd(bench, pset=pset, reynolds=pump, criterion=criterion, points=20)
    assert d.n_runs == 20 and d.to_record().criterion == criterion
    assert np.count_nonzero(d.exact.counts) >= 4  # four coefficients need four distinct Reynolds numbers


# --- the result, its files --------------------------------------------------------------------------------------


def test_record_round_trips_and_summary_has_units(design, bench):
    rec = design.to_record()
    assert CdDesignRecord.from_json(design.to_json()) == rec
    assert rec.n_runs == len(bench) and rec.absolute_sigma
    assert sum(p.runs for p in rec.plan) == rec.n_runs
    assert all(p.weight > 1e-3 for p in rec.approximate)
    assert rec.sd_factor == pytest.approx(rec.current_prediction.cd_sd_mean / rec.plan_prediction.cd_sd_mean)
    # the approximate optimum is the solver's, to its tolerance: the exact plan may beat it by ~1e-4
    assert 0.99 < rec.efficiency <= 1.0 + 1e-3
    text = design.summary()
    for unit in ("mm", "L/min", "kPa", "[-]"):
        assert unit in text


def test_plan_csv_reads_back_with_a_measured_column(design, tmp_path):
    text = design.plan_csv()
    header = next(line for line in text.splitlines() if not line.startswith("#"))
    assert header.split(",") == list(PLAN_COLUMNS)
    rows = design.plan_runs()
    assert len(rows) == design.n_runs
    keys = [(x, q) for _, x, q, _, _ in rows]
    assert keys == sorted(keys)  # by opening, then increasing flow
    # the user adds the measured pressure drop: calibrate cd reads it (the predicted columns are ignored)
    lines = text.splitlines()
    at = lines.index(header)
    filled = lines[: at + 1]
    filled[at] += ",pressure_drop [kPa]"
    filled += [f"{line},{row[3]:.4f}" for line, row in zip(lines[at + 1 :], rows, strict=True)]
    path = tmp_path / "plan_measured.csv"
    path.write_text("\n".join(filled) + "\n")
    data = load_bench_data(path)
    assert len(data) == design.n_runs
    assert data.opening == pytest.approx(np.array([r[1] for r in rows]) * 1e-3, rel=1e-3)


def test_files_write_design_plan_and_figure(design, tmp_path):
    writers = design_files(design)
    assert set(writers) == {"cd_design.json", "plan.csv", "design_cd.png"}
    written = write_files({tmp_path / k: w for k, w in writers.items()})
    assert all(p.stat().st_size > 0 for p in written)
    assert json.loads((tmp_path / "cd_design.json").read_text())["criterion"] == "I"
    fig = design.plot()
    assert len(fig.axes) == 2 and fig.axes[0].get_xscale() == "log"


def test_design_from_a_cd_fit_json_reads_its_bench(bench, pset, pump):
    f = fit_discharge_coefficient(bench, pset)
    d = design_cd(fit=type(f).from_json(f.to_json()), pset=pset, reynolds=pump, points=10)
    assert len(d.bench) == len(bench) and "cd_fit.json" in d.estimate_source
    assert d.estimate == pytest.approx(f.coefficients)


# --- the proof by simulation --------------------------------------------------------------------------------------


def test_simulation_confirms_the_predicted_errors_and_factor(design, bench, pset, pump):
    """(a) fitted standard errors = predicted within 20 % on average over the seeds, for the plan and for the
    current bench's layout; (b) the plan's realised mean sd of Cd over the pump's range is lower than the
    current bench's by the predicted factor within 20 %; and a plan designed for the wrong range (Re 1-8)
    does not pass (b): the check can fail."""
    rec = design.to_record()
    re = pump.points
    layouts = {"plan": _plan_layout(design), "current": (bench.opening, bench.flow_rate)}
    realised = {}
    for name, (x, q) in layouts.items():
        fits = _fits(x, q, pset)
        predicted = np.array(list(getattr(rec, f"{name}_prediction").stderr.values()))
        ratio = np.mean([f.fit.stderr for f in fits], axis=0) / predicted
        assert np.all(np.abs(ratio - 1) < 0.2), (name, ratio)
        realised[name] = _realised_sd(fits, re)
    factor = realised["current"] / realised["plan"]

    def passes(measured):
        return measured > 1 and abs(measured / design.sd_factor - 1) < 0.2

    assert passes(factor), (factor, design.sd_factor)
    wrong = design_cd(bench, pset=pset, re_range=(1.0, 8.0))
    wrong_factor = realised["current"] / _realised_sd(_fits(*_plan_layout(wrong), pset), re)
    assert not passes(wrong_factor), wrong_factor


def test_runs_below_the_bench_cover_the_low_reynolds_numbers_the_pump_passes(bench, pset, pump):
    """Today's bench starts at Re 2.8 while ~10 % of the valves' open time is below it: a lower flow limit
    lets the plan go there, and its largest sd of Cd over the pump's range falls."""
    low = float(np.min(bench.flow_rate)) / 10
    d = design_cd(bench, pset=pset, reynolds=pump, flow_min=low)
    assert np.min(d.candidate_flow) == pytest.approx(low)
    planned = d.candidate_reynolds[d.exact.counts > 0]
    assert np.min(planned) < np.min(d.bench_reynolds)
    today = design_cd(bench, pset=pset, reynolds=pump)
    assert np.max(d.cd_sd(pump.points)) < 0.8 * np.max(today.cd_sd(pump.points))
