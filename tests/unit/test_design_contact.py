"""The rig design for the contact parameters (``checkvalve.design.contact``): options, candidates, the information
of one revolution, the record and its files, the "none in range" answer, and the proof by simulation.

The simulated experiments are SYNTHETIC (:func:`checkvalve.design.contact_candidates.planned_traces`: the pump at
cyclic steady state with Table 1's values plus normal noise of 3 um on positions and 3 kPa on each pressure, the
sensor model of ``datasets/generate_lts_traces.py`` without its LTS voltages; seeds ``SEEDS``), fitted with
``fit_contact`` as ``calibrate contact`` fits them (``profiles=False``). ``benchmarks/bench_design.py --only contact``
repeats it with more seeds and the default grid.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from checkvalve.design.contact import candidate_information, design_contact, design_files, read_candidates
from checkvalve.design.contact_candidates import DP_SIGMA, default_candidates, planned_traces
from checkvalve.design.contact_result import ContactDesign
from checkvalve.errors import ParameterError
from checkvalve.estimation.contact import ContactSettings, fit_contact, prepare_experiment, prepare_experiments
from checkvalve.estimation.contact.transcription import build_problem, covariance
from checkvalve.io.output import write_files
from checkvalve.parameters import OperatingCondition, load_parameters
from checkvalve.simulation import PumpSimulator

SEEDS = (11, 12)  # the SYNTHETIC noise of the planned experiments
SETTINGS = ContactSettings(position_sigma=3e-6, pressure_sigma=DP_SIGMA)  # 3 kPa on each pressure channel
FREE = ("k_seat", "c_seat")


def _condition(rpm: float, mpa: float) -> OperatingCondition:
    name = f"{rpm:g} rpm, {mpa:g} MPa"
    return OperatingCondition(
        name, name, speed=rpm * math.pi / 30, charge_pressure=2.71e6, load_pressure_mean=mpa * 1e6
    )


@pytest.fixture(scope="module")
def pset():
    return load_parameters()


@pytest.fixture(scope="module")
def seat_design():
    """The delivery seat, 4 revolutions over three candidates (and the paper's three conditions)."""
    cands = [_condition(600, 3.715), _condition(750, 3.715), _condition(750, 4.655)]
    return design_contact("delivery", candidates=cands, revolutions=4, free=FREE, settings=SETTINGS)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"valve": "outlet"}, r"--valve must be 'inlet' or 'delivery', not 'outlet'"),
        ({"free": ("k_seat", "k_sea")}, r"unknown free parameter\(s\) k_sea; valid: k_seat"),
        ({"revolutions": 0}, r"--revolutions must be a whole number of at least 1, not 0"),
        ({"revolutions": 2.5}, r"--revolutions must be a whole number"),
        ({"target": "k_stop", "free": FREE}, r"--target 'k_stop' is not a free parameter; expected one of k_seat"),
    ],
)
def test_bad_options_are_one_line_parameter_errors(kwargs, match):
    args = {"valve": "delivery", **kwargs}
    with pytest.raises(ParameterError, match=match) as info:
        design_contact(args.pop("valve"), **args)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (
            'speed = ["600 rpm"]\nload_pressure = ["3 MPa"]\n',
            r"unknown key 'load_pressure'; did you mean 'load_pressure_mean'",
        ),
        ("speed = []\n", r"speed is an empty list"),
        ('speed = ["600 blorps"]\n', r"speed has unknown unit 'blorps'"),
        ('speed = ["600 rpm"]\nload_pressure_mean = ["3 MPa"]\nvo_area = [2e-7]\n', r"not both"),
        ('load_pressure_mean = ["3 MPa"]\n', r"no 'speed'"),
        ("speed = [-5]\n", r"outside the allowed range"),
        ('speed = ["fast"]\n', r"not a number with a unit"),
    ],
)
def test_bad_candidate_files_name_the_file_and_the_key(tmp_path, text, match):
    path = tmp_path / "grid.toml"
    path.write_text(text)
    with pytest.raises(ParameterError, match=match) as info:
        design_contact("delivery", candidates=path)  # fails before any simulation
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_candidate_file_units_and_product_grid(tmp_path):
    path = tmp_path / "grid.toml"
    path.write_text('speed = ["450 rpm", 94.24777960769379]\nvo_area = ["2.3e-7 m^2"]\ncharge_pressure = "3 MPa"\n')
    conds = read_candidates(path)
    assert [round(c.speed_rpm, 6) for c in conds] == [450.0, 900.0]  # a bare number is SI (rad/s)
    assert all(c.vo_area == pytest.approx(2.3e-7) and c.load_pressure_mean is None for c in conds)
    assert all(c.charge_pressure == pytest.approx(3e6) for c in conds)
    assert len(default_candidates()) == 9


def test_one_revolution_information_is_symmetric_psd_and_per_revolution(pset):
    cond = _condition(600, 3.715)
    c = candidate_information(cond, "delivery", pset, ("k_seat", "c_seat", "k_stop", "c_stop"), SETTINGS)
    F = np.array(c.information)
    assert c.status == "ok" and c.windows == {"seat": 2, "stop": 0}  # one seat window per revolution, no stop
    np.testing.assert_allclose(F, F.T, atol=0)
    assert np.linalg.eigvalsh(F)[0] >= 0.0
    assert F[2:, :].max() == 0.0 and F[:, 2:].max() == 0.0  # no stop window: the stop parameters are not seen
    # per revolution: the contact fit's own covariance of a record of four revolutions has four times it
    sim = PumpSimulator(pset)
    ss = sim.steady_state(cond)
    tr = sim.traces(cond, ss.periodic.z0, 5, vo_area=ss.periodic.vo_area, sample_rate=1e4)
    e = prepare_experiment(tr, "delivery", pset, SETTINGS, "four revolutions")
    prob = build_problem([e], pset, "delivery", FREE, SETTINGS)
    cov = covariance(prob, prob.w0_builder(prob.theta_prior))
    assert e.revolutions == 4
    np.testing.assert_allclose(np.linalg.inv(cov) - np.diag(prob.prior_sigma**-2.0), 4 * F[:2, :2], rtol=1e-3)
    assert c.margin_n["stop"] < 0 < c.margin_n["seat"]  # the disc reaches its stop, but below the noise force


def test_plan_predicts_the_fitted_standard_errors_and_beats_the_paper(seat_design, pset):
    """The point of the design: its predicted errors are what the fit then reports, and its plan is better."""
    d = seat_design
    assert d.d_ratio > 1.0  # predicted: the plan beats the paper's conditions by the D-criterion
    ratios, det_plan, det_paper = [], [], []
    for seed in SEEDS:
        for paper, dets in ((False, det_plan), (True, det_paper)):
            exps = prepare_experiments(planned_traces(d, seed, pset, paper=paper), "delivery", pset, SETTINGS)
            assert [e.revolutions for e in exps] == list((d.paper_plan if paper else d.plan).values())
            # the design assumes the seating repeatability (settings.seating_sigma); so does this fit, where by
            # default it estimates it from the windows' scatter (none in these SYNTHETIC traces: smaller errors)
            fit = fit_contact(exps, pset, "delivery", FREE, replace(SETTINGS, seating_estimate=False), profiles=False)
            se = np.array([fit.estimate(n).stderr / (fit.estimate(n).value * math.log(10)) for n in FREE])
            dets.append(np.linalg.det(np.asarray(fit.correlation) * np.outer(se, se)))
            for n, s in zip(FREE, se, strict=True):
                p = d.prediction(n)
                ratios.append(s / (p.se_paper_decades if paper else p.se_plan_decades))
                assert abs(math.log10(fit.estimate(n).value / p.value)) < 4 * s  # and the fit finds the truth
    assert np.mean(ratios) == pytest.approx(1.0, abs=0.2)  # fitted over predicted se, mean over seeds and both
    fitted_ratio = (np.mean(det_paper) / np.mean(det_plan)) ** (1 / len(FREE))
    assert fitted_ratio > 1.0 and fitted_ratio == pytest.approx(d.d_ratio, rel=0.2)


def test_record_round_trips_and_writes_its_files(seat_design, tmp_path):
    d = seat_design
    assert ContactDesign.from_json(d.to_json()) == d
    data = json.loads(d.to_json())
    assert data["plan"] == d.plan and sum(d.plan.values()) == 4 == sum(d.paper_plan.values())
    assert data["contacts"]["seat"]["answer"] == "plan" and d.answer("seat").revolutions >= 1
    assert d.prediction("k_seat").verdict_plan == "identifiable"
    text = d.summary()
    assert "se plan" in text and "[N/m]" in text and "D-ratio" in text
    written = write_files({tmp_path / name: writer for name, writer in design_files(d).items()})
    assert [p.name for p in written] == ["contact_design.json", "design_contact.png"] and all(
        p.stat().st_size > 0 for p in written
    )
    assert json.loads(Path(written[0]).read_text())["valve"] == "delivery"


def test_a_stop_without_firm_contact_is_none_in_range_with_the_rig_change():
    d = design_contact("inlet", candidates=[_condition(600, 3.715)], revolutions=3, free=("k_stop", "c_stop"))
    a = d.answer("stop")
    assert a.answer == "none" and a.plan == {} and a.revolutions is None
    text = a.explanation
    assert "never pressed onto its stop" in text and "margin -" in text and " N " in text and "4.24 kPa" in text
    lowered = float(text.split("x_stop = ")[1].split(" mm")[0])
    assert 0.25 * 1.19 < lowered < 1.19  # a lower stop [mm] at which the disc meets it firmly
    assert "more than 100000 revolutions" in text  # and even then a 1e9 N/m stop deflects by nanometres
    assert all(p.verdict_plan == "not_identifiable" for p in d.parameters)


def test_a_contact_fit_overlays_its_estimates_and_noise(pset):
    """``--fit``: its estimates become the parameters (the prior centres), its noise the design's; read by name."""
    from types import SimpleNamespace

    from checkvalve.design.contact import _settings_and_pset

    est = [SimpleNamespace(name="k_seat", value=2e6), SimpleNamespace(name="offset", value=1e-6)]
    files_ = [SimpleNamespace(position_sigma_um=2.0, pressure_sigma_kpa=5.0)] * 2  # as contact_fit.json keeps them
    fit = SimpleNamespace(valve="delivery", parameters=est, experiments=files_)
    out, settings, source = _settings_and_pset("delivery", pset, fit, None)
    assert out.valve("delivery").k_seat == 2e6 and out.valve("delivery").c_seat == pset.valve("delivery").c_seat
    assert settings.position_sigma == pytest.approx(2e-6) and settings.pressure_sigma == pytest.approx(5e3)
    assert source == "contact fit"
    with pytest.raises(ParameterError, match="a contact fit of the delivery valve, not of the inlet valve"):
        _settings_and_pset("inlet", pset, fit, None)
